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

import torch
from torch import nn

from cams.errors import InvalidInputError
from cams.hand.model import FINGER_JOINTS, HandModel
from cams.rotations import axis_angle_to_matrix, matrix_to_axis_angle

__all__ = [
    "JOINT_LIMITS_DEG",
    "BoundedHandPose",
    "anatomical_frames",
    "angles_to_axis_angle",
    "fist_angles",
    "fist_pose",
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


def anatomical_frames(model: HandModel) -> torch.Tensor:
    """(15, 3, 3) rest frames of joints 1..15 (columns: twist, spread, bend axes), model frame."""
    out = model(torch.zeros(1, model.pose_dim, dtype=model.v_template.dtype))
    joints, tips = out.joints16[0], out.vertices[0, model.tip_vertex_ids]
    palmar = torch.tensor(_PALMAR, dtype=joints.dtype)
    # The thumb opposes: it flexes palmward and toward the little finger's base.
    toward_little = joints[7] - joints[13]
    thumb_hint = toward_little / toward_little.norm() + 0.3 * palmar
    frames = torch.zeros(15, 3, 3, dtype=joints.dtype)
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


def _axis_rotation(angle: torch.Tensor, axis: int) -> torch.Tensor:
    vector = torch.zeros(*angle.shape, 3, dtype=angle.dtype, device=angle.device)
    vector[..., axis] = angle
    return axis_angle_to_matrix(vector)


def angles_to_axis_angle(angles: torch.Tensor, frames: torch.Tensor, side: str) -> torch.Tensor:
    """(B, 15, 3) (twist, spread, bend) radians -> (B, 45) MANO finger axis-angle."""
    if side == "left":
        angles = angles * torch.tensor([-1.0, -1.0, 1.0], dtype=angles.dtype, device=angles.device)
    local = (
        _axis_rotation(angles[..., 0], 0)
        @ _axis_rotation(angles[..., 1], 1)
        @ _axis_rotation(angles[..., 2], 2)
    )
    rotation = frames @ local @ frames.transpose(-1, -2)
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
        limits = torch.tensor(JOINT_LIMITS_DEG, dtype=model.v_template.dtype).deg2rad()
        self.register_buffer("lower", limits[..., 0])
        self.register_buffer("upper", limits[..., 1])
        self.register_buffer("frames", anatomical_frames(model))

    def angles(self, raw: torch.Tensor) -> torch.Tensor:
        """(B, 15, 3) anatomical angles (radians) of the unbounded parameters."""
        return self.lower + (self.upper - self.lower) * torch.sigmoid(raw)

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        return angles_to_axis_angle(self.angles(raw), self.frames, self.side)


def fist_angles(dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """(15, 3) anatomical angles (radians) of a closed fist, thumb folded over the fingers."""
    finger = ((0.0, 0.0, 80.0), (0.0, 0.0, 85.0), (0.0, 0.0, 40.0))  # MCP, PIP, DIP
    thumb = ((0.0, 0.0, 30.0), (0.0, 0.0, 45.0), (0.0, 0.0, 50.0))  # CMC, MCP, IP
    return torch.tensor((*finger * 4, *thumb), dtype=dtype).deg2rad()


def fist_pose(model: HandModel) -> torch.Tensor:
    """(1, 48) pose of a closed fist for ``model`` (no global rotation), in its dtype."""
    if model.use_pca:
        raise InvalidInputError("fist_pose needs a model without PCA (a 48-value pose)")
    dtype = model.v_template.dtype
    fingers = angles_to_axis_angle(fist_angles(dtype)[None], anatomical_frames(model), model.side)
    return torch.cat([torch.zeros(1, 3, dtype=dtype), fingers], dim=1)
