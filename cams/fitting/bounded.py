"""The inverse of :class:`cams.hand.anatomy.BoundedHandPose`: MANO axis-angle -> bounded parameters.

:class:`~cams.hand.anatomy.BoundedHandPose` maps unbounded parameters ``raw`` (B, 15, 3) to
anatomical angles ``lower + (upper - lower) * sigmoid(raw)`` (twist, spread, bend per joint,
radians) and composes them in the joints' anatomical frames ``F`` as ``F Rx(twist) Ry(spread)
Rz(bend) F^T``. Going back: take each joint's rotation into its anatomical frame, read the
three intrinsic X-Y-Z angles, clamp them a little inside the limits, and apply the logit.

A pose outside the limits (or one that uses a degree of freedom the limits fix, e.g. a PIP
joint's spread) has no exact preimage; :func:`angles_to_raw` projects it onto the nearest
angles inside the limits, one angle at a time.
"""

from __future__ import annotations

import torch

from cams.constants import FIT_LIMIT_INSET
from cams.errors import InvalidInputError
from cams.rotations import axis_angle_to_matrix

__all__ = [
    "RELAXED_ANGLES_DEG",
    "angles_to_raw",
    "axis_angle_to_angles",
    "matrix_to_angles",
    "relaxed_angles",
]

#: A relaxed, slightly flexed right hand: (twist, spread, bend) degrees of the 15 finger joints
#: in MANO order (index, middle, little, ring, thumb; MCP/CMC, PIP/MCP, DIP/IP). Each finger is
#: flexed a little more than the one on its radial side (index least, little most), as a resting
#: hand is (reference/human-grasps.md).
RELAXED_ANGLES_DEG: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 10.0), (0.0, 0.0, 15.0), (0.0, 0.0, 8.0),  # index
    (0.0, 0.0, 14.0), (0.0, 0.0, 20.0), (0.0, 0.0, 10.0),  # middle
    (0.0, 0.0, 22.0), (0.0, 0.0, 30.0), (0.0, 0.0, 15.0),  # little
    (0.0, 0.0, 18.0), (0.0, 0.0, 25.0), (0.0, 0.0, 12.0),  # ring
    (10.0, 5.0, 5.0), (0.0, 0.0, 10.0), (0.0, 0.0, 10.0),  # thumb
)  # fmt: skip


def relaxed_angles(
    dtype: torch.dtype = torch.float32, device: torch.device | str | None = None
) -> torch.Tensor:
    """(15, 3) anatomical angles (radians) of :data:`RELAXED_ANGLES_DEG`."""
    return torch.tensor(RELAXED_ANGLES_DEG, dtype=dtype, device=device).deg2rad()


def _side_signs(side: str, like: torch.Tensor) -> torch.Tensor:
    # The left hand mirrors twist and spread (see cams.hand.anatomy).
    flip = -1.0 if side == "left" else 1.0
    return torch.tensor([flip, flip, 1.0], dtype=like.dtype, device=like.device)


def matrix_to_angles(rotations: torch.Tensor, frames: torch.Tensor, side: str) -> torch.Tensor:
    """Anatomical (twist, spread, bend) angles of finger-joint rotations.

    The inverse of ``F Rx(twist) Ry(spread) Rz(bend) F^T`` for spread in [-pi/2, pi/2] (every
    joint limit lies inside it).

    Args:
        rotations: (..., 15, 3, 3) local rotation of joints 1..15 (MANO order), model frame.
        frames: (15, 3, 3) anatomical frames (:func:`cams.hand.anatomy.anatomical_frames`).
        side: "right" or "left".

    Returns:
        (..., 15, 3) angles in radians.
    """
    local = frames.transpose(-1, -2) @ rotations @ frames
    # Rx(a) Ry(b) Rz(c): [0, 2] = sin b, [1, 2] = -sin a cos b, [2, 2] = cos a cos b,
    # [0, 1] = -cos b sin c, [0, 0] = cos b cos c.
    spread = torch.asin(local[..., 0, 2].clamp(-1.0, 1.0))
    twist = torch.atan2(-local[..., 1, 2], local[..., 2, 2])
    bend = torch.atan2(-local[..., 0, 1], local[..., 0, 0])
    return torch.stack([twist, spread, bend], dim=-1) * _side_signs(side, rotations)


def axis_angle_to_angles(
    finger_pose: torch.Tensor, frames: torch.Tensor, side: str
) -> torch.Tensor:
    """(..., 45) MANO finger axis-angle -> (..., 15, 3) anatomical angles (radians).

    The inverse of :func:`cams.hand.anatomy.angles_to_axis_angle` (see :func:`matrix_to_angles`).
    """
    if finger_pose.shape[-1] != 45:
        raise InvalidInputError(
            f"finger_pose must have 45 values in its last dimension, got {tuple(finger_pose.shape)}"
        )
    rotations = axis_angle_to_matrix(finger_pose.reshape(*finger_pose.shape[:-1], 15, 3))
    return matrix_to_angles(rotations, frames.to(finger_pose.dtype), side)


def angles_to_raw(
    angles: torch.Tensor,
    lower: torch.Tensor,
    upper: torch.Tensor,
    inset: float = FIT_LIMIT_INSET,
) -> torch.Tensor:
    """Unbounded parameters whose bounded angles are ``angles``, clamped inside the limits.

    Each angle is clamped to ``[lower + inset * width, upper - inset * width]`` (``width =
    upper - lower``) before the logit, so the parameters stay finite and the optimiser can move
    a joint that starts on its limit. Joints with a zero-width range get 0.

    Args:
        angles: (..., 15, 3) anatomical angles, radians.
        lower: (15, 3) lower limits, radians (``BoundedHandPose.lower``).
        upper: (15, 3) upper limits, radians.
        inset: fraction of each range kept free at both ends, in [0, 0.5).

    Returns:
        (..., 15, 3) parameters ``raw`` with ``BoundedHandPose.angles(raw)`` the clamped angles.
    """
    if not 0.0 <= inset < 0.5:
        raise InvalidInputError(f"inset must lie in [0, 0.5), got {inset}")
    width = upper - lower
    free = width > 0
    unit = (angles - lower) / torch.where(free, width, torch.ones_like(width))
    # Even with no inset the ends stay one float step inside: the logit of 0 or 1 is infinite.
    margin = max(inset, float(torch.finfo(angles.dtype).eps))
    unit = unit.clamp(margin, 1.0 - margin)
    return torch.where(free, torch.logit(unit), torch.zeros_like(unit))
