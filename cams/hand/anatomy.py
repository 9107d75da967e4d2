"""Anatomical joint frames, joint limits, and a bounded pose parameterisation.

Each finger joint gets a frame from the rest skeleton: x (twist) along the bone toward the
tip, y (spread) the palmar direction orthogonalised against it, z (bend) = x cross y, so that a
positive bend is flexion for every joint of either hand. The palmar direction is -y (MANO's
palm faces -y) for the fingers; for the thumb, which opposes, it is the sum of -y and the
direction from the thumb's base to the little finger's base. A pose is written as (twist, spread,
bend) angles per joint in those frames; :class:`BoundedHandPose` maps unbounded parameters
into the anatomical limits with a sigmoid and then to MANO axis-angles, differentiably, for
the optimisers.

For the left hand (a mirror image) twist and spread change sign before composing, so the same
limits mean the same motion on both hands.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from cams.errors import InvalidInputError
from cams.hand.model import FINGER_JOINTS, HandModel
from cams.rotations import matrix_to_axis_angle

__all__ = [
    "JOINT_LIMITS_DEG",
    "BoundedHandPose",
    "anatomical_frames",
    "anatomical_rotations",
    "angles_to_axis_angle",
    "fist_angles",
    "fist_pose",
    "joint_limits",
    "palm_rotation",
]

#: (twist, spread, bend) limits in degrees of the 15 finger joints, MANO order 1..15 (KailinLi's
#: mano_pybullet HandModel22, in manotorch-style anatomical axes; twist fixed for fingers).
_MCP = ((0.0, 0.0), (-10.0, 10.0), (0.0, 90.0))
_PIP = ((0.0, 0.0), (0.0, 0.0), (0.0, 100.0))
_DIP = ((0.0, 0.0), (0.0, 0.0), (0.0, 80.0))
_THUMB = (
    ((0.0, 45.0), (-15.0, 45.0), (-45.0, 45.0)),  # CMC
    ((0.0, 0.0), (-10.0, 10.0), (0.0, 90.0)),  # MCP
    ((0.0, 0.0), (0.0, 0.0), (0.0, 80.0)),  # IP
)
JOINT_LIMITS_DEG: tuple[tuple[tuple[float, float], ...], ...] = (
    *(_MCP, _PIP, _DIP) * 4,  # index, middle, little, ring (MANO order)
    *_THUMB,
)

#: Palmar direction in MANO's frame (either hand): fingers flex toward -y.
_PALMAR = (0.0, -1.0, 0.0)


def joint_limits(model: HandModel) -> tuple[torch.Tensor, torch.Tensor]:
    """(15, 3) lower and (15, 3) upper limits, radians, of :data:`JOINT_LIMITS_DEG`, in the
    model's dtype, on its device."""
    limits = model.v_template.new_tensor(JOINT_LIMITS_DEG).deg2rad()
    return limits[..., 0], limits[..., 1]


def anatomical_frames(model: HandModel) -> torch.Tensor:
    """(15, 3, 3) rest frames of joints 1..15 (columns: twist, spread, bend axes), model frame.

    Taken at the model's pose 0 (its mean finger pose when ``flat_hand_mean`` is False), in the
    model's dtype, on its device.
    """
    template = model.v_template  # new tensors take its dtype and device
    out = model(template.new_zeros(1, model.pose_dim))
    joints, tips = out.joints16[0], out.vertices[0, model.tip_vertex_ids]
    palmar = template.new_tensor(_PALMAR)
    # The thumb opposes: it flexes palmward and toward the little finger's base.
    toward_little = joints[7] - joints[13]
    thumb_hint = toward_little / toward_little.norm() + 0.3 * palmar
    frames = template.new_zeros(15, 3, 3)
    tip_of = {"thumb": 0, "index": 1, "middle": 2, "ring": 3, "little": 4}
    for finger, chain in FINGER_JOINTS.items():
        hint = thumb_hint if finger == "thumb" else palmar
        ends = [*chain[1:], None]
        for joint, child in zip(chain, ends, strict=True):
            end = tips[tip_of[finger]] if child is None else joints[child]
            twist = end - joints[joint]
            twist = twist / twist.norm()
            spread = hint - (hint @ twist) * twist
            spread = spread / spread.norm()
            frames[joint - 1] = torch.stack(
                [twist, spread, torch.linalg.cross(twist, spread)], dim=1
            )
    return frames


def anatomical_rotations(angles: torch.Tensor, frames: torch.Tensor, side: str) -> torch.Tensor:
    """(..., 15, 3) (twist, spread, bend) radians -> (..., 15, 3, 3) local joint rotations.

    ``F Rx(twist) Ry(spread) Rz(bend) F^T`` in the anatomical frames ``F`` (15, 3, 3)
    (:func:`anatomical_frames`), written out in closed form; for the left hand twist and spread
    change sign first.
    """
    if side == "left":
        angles = angles * torch.tensor([-1.0, -1.0, 1.0], dtype=angles.dtype, device=angles.device)
    ca, cb, cc = torch.cos(angles).unbind(-1)
    sa, sb, sc = torch.sin(angles).unbind(-1)
    rows = (
        (cb * cc, -cb * sc, sb),
        (sa * sb * cc + ca * sc, ca * cc - sa * sb * sc, -sa * cb),
        (sa * sc - ca * sb * cc, ca * sb * sc + sa * cc, ca * cb),
    )
    local = torch.stack([torch.stack(row, dim=-1) for row in rows], dim=-2)
    return frames @ local @ frames.transpose(-1, -2)


def angles_to_axis_angle(angles: torch.Tensor, frames: torch.Tensor, side: str) -> torch.Tensor:
    """(B, 15, 3) (twist, spread, bend) radians -> (B, 45) MANO finger axis-angle."""
    rotation = anatomical_rotations(angles, frames, side)
    return matrix_to_axis_angle(rotation).reshape(angles.shape[0], 45)


class BoundedHandPose(nn.Module):
    """Unbounded parameters (B, 15, 3) -> finger axis-angles (B, 45) within the joint limits.

    ``angles = lower + (upper - lower) * sigmoid(raw)`` per (twist, spread, bend), then composed
    in the model's anatomical frames. Joints with a zero-width range stay at their bound.
    """

    lower: torch.Tensor
    upper: torch.Tensor
    frames: torch.Tensor

    def __init__(self, model: HandModel) -> None:
        super().__init__()
        self.side = model.side
        lower, upper = joint_limits(model)
        self.register_buffer("lower", lower)
        self.register_buffer("upper", upper)
        self.register_buffer("frames", anatomical_frames(model))

    def angles(self, raw: torch.Tensor) -> torch.Tensor:
        """(B, 15, 3) anatomical angles (radians) of the unbounded parameters."""
        return self.lower + (self.upper - self.lower) * torch.sigmoid(raw)

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        return angles_to_axis_angle(self.angles(raw), self.frames, self.side)


def fist_angles(
    dtype: torch.dtype = torch.float32, device: torch.device | str | None = None
) -> torch.Tensor:
    """(15, 3) anatomical angles (radians) of a closed fist, thumb folded over the fingers."""
    finger = ((0.0, 0.0, 80.0), (0.0, 0.0, 85.0), (0.0, 0.0, 40.0))  # MCP, PIP, DIP
    thumb = ((0.0, 0.0, 30.0), (0.0, 0.0, 45.0), (0.0, 0.0, 50.0))  # CMC, MCP, IP
    return torch.tensor((*finger * 4, *thumb), dtype=dtype, device=device).deg2rad()


def fist_pose(model: HandModel) -> torch.Tensor:
    """(1, 48) pose of a closed fist for ``model`` (no global rotation), its dtype and device."""
    if model.use_pca:
        raise InvalidInputError("fist_pose needs a model without PCA (a 48-value pose)")
    dtype, device = model.v_template.dtype, model.v_template.device
    angles = fist_angles(dtype, device)[None]
    fingers = angles_to_axis_angle(angles, anatomical_frames(model), model.side)
    return torch.cat([torch.zeros(1, 3, dtype=dtype, device=device), fingers], dim=1)


def palm_rotation(palm: np.ndarray, fingers: np.ndarray) -> np.ndarray:
    """The hand's global rotation (3, 3) whose palm faces ``palm`` and whose straight fingers
    point ``fingers`` (world unit vectors; ``fingers`` is made perpendicular to ``palm``).

    The hand models' palm faces -y and their fingers point -x (right hand: thumb +z).
    """
    palm = palm / np.linalg.norm(palm)
    fingers = fingers - (fingers @ palm) * palm
    fingers = fingers / np.linalg.norm(fingers)
    return np.stack([-fingers, -palm, np.cross(fingers, palm)], axis=1)
