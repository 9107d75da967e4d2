"""The differentiable signed distance for torch (the one module of cams.geometry that imports it).

Sign convention: **negative inside**, positive outside.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from cams.checks import check_shape
from cams.constants import ROTATION_TOLERANCE
from cams.errors import DTypeError, InvalidInputError

if TYPE_CHECKING:
    from cams.geometry.mesh import Mesh, SignMode

__all__ = ["signed_distance_torch"]


class _SignedDistanceFunction(torch.autograd.Function):
    """Signed distance of points (T, N, 3) to a mesh posed per frame; gradient w.r.t. points."""

    @staticmethod
    def forward(
        ctx: Any,
        points: torch.Tensor,
        mesh: Mesh,
        rotations: np.ndarray,
        translations: np.ndarray,
        sign: str,
    ) -> torch.Tensor:
        world = points.detach().to("cpu", torch.float64).numpy()
        # World -> part frame: R^T (p - t), per frame.
        local = np.einsum("tji,tnj->tni", rotations, world - translations[:, None, :])
        flat = np.ascontiguousarray(local.reshape(-1, 3))
        sd = mesh.signed_distance(flat, sign=sign)
        grad_local = sd.gradient(flat).reshape(local.shape)
        grad_world = np.einsum("tij,tnj->tni", rotations, grad_local)
        ctx.save_for_backward(torch.from_numpy(grad_world).to(points.device, points.dtype))
        distance = sd.distance.reshape(local.shape[:2])
        return torch.from_numpy(distance).to(points.device, points.dtype)

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx: Any, grad_out: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        (grad_points,) = ctx.saved_tensors
        return grad_out.unsqueeze(-1) * grad_points, None, None, None, None


def signed_distance_torch(
    mesh: Mesh,
    points: torch.Tensor,
    poses: torch.Tensor | np.ndarray | None = None,
    sign: SignMode | str = "pseudonormal",
) -> torch.Tensor:
    """Differentiable signed distance (negative inside) of a batch of frames of points.

    The gradient w.r.t. ``points`` is the unit direction from the closest surface point
    (pointing out of the mesh), so a descent step on ``relu(-sd)`` pushes penetrating points
    out. Gradients flow to ``points`` only; poses are constants.

    Args:
        mesh: the mesh, in its own (part) frame.
        points: (T, N, 3) or (N, 3) float tensor, world frame, any device.
        poses: (T, 4, 4) rigid transforms part frame -> world per frame; identity when None.
        sign: how inside is decided (``"pseudonormal"`` or ``"winding"``).

    Returns:
        (T, N) or (N,) tensor of signed distances, same dtype and device as ``points``.
    """
    if not isinstance(points, torch.Tensor):
        raise DTypeError(f"points must be a torch.Tensor, got {type(points).__name__}")
    if not points.is_floating_point():
        raise DTypeError(f"points must be a floating-point tensor, got {points.dtype}")
    squeeze = points.dim() == 2
    batched = points.unsqueeze(0) if squeeze else points
    check_shape(batched, ("T", "N", 3), "points")
    if not torch.isfinite(batched).all():
        raise InvalidInputError("points holds NaN or inf values")
    frames = batched.shape[0]
    if poses is None:
        matrices = np.broadcast_to(np.eye(4), (frames, 4, 4))
    else:
        if isinstance(poses, torch.Tensor):
            if poses.requires_grad:
                raise InvalidInputError(
                    "gradients w.r.t. poses are not supported; pass poses.detach()"
                )
            poses = poses.detach().cpu().numpy()
        matrices = np.asarray(poses, dtype=np.float64)
        if matrices.ndim == 2:
            matrices = matrices[None]
        check_shape(matrices, (frames, 4, 4), "poses")
    rotations = np.ascontiguousarray(matrices[:, :3, :3])
    translations = np.ascontiguousarray(matrices[:, :3, 3])
    _check_rigid(rotations, matrices)
    out = _SignedDistanceFunction.apply(batched, mesh, rotations, translations, str(sign))
    return out[0] if squeeze else out


def _check_rigid(rotations: np.ndarray, matrices: np.ndarray) -> None:
    if not np.isfinite(matrices).all():
        raise InvalidInputError("poses holds NaN or inf values")
    gram = np.einsum("tji,tjk->tik", rotations, rotations)
    orthonormal = np.abs(gram - np.eye(3)).max(axis=(1, 2)) <= ROTATION_TOLERANCE
    proper = np.linalg.det(rotations) > 0
    last_row = (
        np.abs(matrices[:, 3] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1) <= ROTATION_TOLERANCE
    )
    bad = np.flatnonzero(~(orthonormal & proper & last_row))
    if bad.size:
        raise InvalidInputError(
            f"poses[{bad[0]}] is not a rigid transform: it needs a rotation block "
            "(orthonormal, determinant +1) and a last row of 0 0 0 1"
        )
