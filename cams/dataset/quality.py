"""Human-likeness measurements of a demonstration (what the dataset's tests hold it to).

All in the world frame, metres, radians, seconds (frame t at ``t / MOTION_FPS``):

- joint angles against the anatomical limits (:data:`cams.hand.anatomy.JOINT_LIMITS_DEG`);
- at each contact (a pad within ``CONTACT_DISTANCE`` of its contact point), the angle between
  the pad's palmar normal and the surface's inward normal;
- the hand's own self-penetration: how deep the two distal segments of each finger go inside
  the rest of the hand (the engine's winding-number inside test and its distances);
- the largest acceleration of the wrist and of the 21 joints (second differences);
- the frames where a part moves while no hand vertex is within ``CONTACT_DISTANCE`` of it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from cams.constants import CONTACT_DISTANCE, MOTION_FPS
from cams.motion import Motion

if TYPE_CHECKING:
    from cams.dataset.grasp_modes import ContactTargets
    from cams.fitting import HandRig
    from cams.hand import HandModel, HandOutput

__all__ = ["SequenceQuality", "measure_quality"]

#: A part moves between two frames when a vertex moves more than this (metres).
_MOVING = 1e-6


@dataclass(frozen=True)
class SequenceQuality:
    """Measurements of one sequence (see the module docstring).

    Attributes:
        limit_excess: largest amount (radians) by which any joint angle leaves its limits
            (0 when every angle is inside).
        pad_angles: (N,) degrees between pad normal and inward surface normal, per contact
            and frame where a pad touches.
        self_penetration: metres, deepest point of a finger inside the rest of the hand.
        wrist_acceleration: m/s^2, the wrist's largest acceleration.
        joint_acceleration: m/s^2, the largest acceleration of any of the 21 joints.
        untouched_moving_frames: frames where a part moves and no hand vertex touches it.
    """

    limit_excess: float
    pad_angles: np.ndarray
    self_penetration: float
    wrist_acceleration: float
    joint_acceleration: float
    untouched_moving_frames: tuple[int, ...]


def _posed(motion: Motion) -> tuple[HandRig, HandOutput, HandModel]:
    import torch

    from cams.fitting import HandRig
    from cams.hand import create_hand_model

    hand = create_hand_model(motion.hand.model, motion.hand.side, dtype=torch.float64)
    rig = HandRig(hand)
    with torch.no_grad():
        out = hand(
            torch.as_tensor(motion.hand_pose),
            torch.as_tensor(motion.wrist),
            torch.as_tensor(motion.hand.shape)[None].expand(motion.frames, -1),
        )
    return rig, out, hand


def _self_penetration(
    vertices: np.ndarray,
    faces: np.ndarray,
    finger: np.ndarray,
    segment: np.ndarray,
    distal: list[set[int]],
) -> float:
    """Deepest distal-finger vertex inside the rest of the hand (metres) in one frame."""
    from cams.geometry import Mesh

    deepest = 0.0
    for k in range(1, 6):
        mine = finger == k
        rest = faces[~mine[faces].any(axis=1)]
        query = np.flatnonzero(mine & np.isin(segment, list(distal[k - 1])))
        mesh = Mesh(vertices, rest)
        inside = mesh.winding_number(vertices[query]) > 0.5
        if inside.any():
            depth = np.abs(mesh.signed_distance(vertices[query[inside]]).distance)
            deepest = max(deepest, float(depth.max()))
    return deepest


def measure_quality(
    motion: Motion, targets: ContactTargets | None = None, frames_for_self: int = 6
) -> SequenceQuality:
    """Measure ``motion`` (and, with the mode's ``targets``, its pads at the contacts).

    Args:
        motion: the sequence.
        targets: the :class:`~cams.dataset.grasp_modes.ContactTargets` it was made on; the
            pad angles are measured only when given.
        frames_for_self: frames (evenly spread, from the grasp on) checked for self-penetration.
    """
    import torch

    from cams.fitting import axis_angle_to_angles
    from cams.hand.anatomy import JOINT_LIMITS_DEG
    from cams.hand.model import FINGER_JOINTS, FINGERS

    rig, out, hand = _posed(motion)
    vertices = out.vertices.numpy()
    joints = out.joints.numpy()
    angles = axis_angle_to_angles(
        torch.as_tensor(motion.hand_pose[:, 3:]),
        rig.frames.double(),
        motion.hand.side,
    ).numpy()
    limits = np.radians(np.array(JOINT_LIMITS_DEG))
    excess = np.maximum(limits[..., 0] - angles, angles - limits[..., 1]).max(initial=0.0)
    fps2 = MOTION_FPS**2
    second = motion.wrist[2:] - 2 * motion.wrist[1:-1] + motion.wrist[:-2]
    wrist_acceleration = float(np.linalg.norm(second, axis=-1).max(initial=0.0) * fps2)
    second = joints[2:] - 2 * joints[1:-1] + joints[:-2]
    joint_acceleration = float(np.linalg.norm(second, axis=-1).max(initial=0.0) * fps2)

    obj = motion.object
    untouched = []
    for t in range(motion.frames - 1):
        for k, part in enumerate(obj.parts):
            a, b = motion.part_poses[t, k], motion.part_poses[t + 1, k]
            step = part.vertices @ (b[:3, :3] - a[:3, :3]).T + (b[:3, 3] - a[:3, 3])
            if np.abs(step).max() <= _MOVING:
                continue
            local = (vertices[t] - a[:3, 3]) @ a[:3, :3]
            distance = part.engine_mesh().signed_distance(local).distance
            if distance.min() > CONTACT_DISTANCE:
                untouched.append(t)
                break

    pad_angles: list[float] = []
    if targets is not None:
        pad_points = vertices[:, rig.pad_ids.numpy()].mean(2)
        pad_normals = rig.pad_normals(out.transforms[..., :3, :3]).numpy()
        start = int(motion.stage_boundaries[1])
        for t in range(start, motion.frames):
            points, normals = targets.world(motion.part_poses[t])
            for k, name in enumerate(targets.fingers):
                if targets.sides[k] != "pad":
                    continue
                f = FINGERS.index(name)
                if np.linalg.norm(pad_points[t, f] - points[k]) > 2 * CONTACT_DISTANCE + 0.002:
                    continue
                cosine = float(np.clip(pad_normals[t, f] @ -normals[k], -1.0, 1.0))
                pad_angles.append(float(np.degrees(np.arccos(cosine))))

    faces = hand.faces.numpy()
    finger = hand.vertex_finger.numpy()
    segment = hand.vertex_segment.numpy()
    distal = [set(FINGER_JOINTS[f][1:]) for f in FINGERS]
    start = int(motion.stage_boundaries[1]) if len(motion.stage_boundaries) > 2 else 0
    checked = np.unique(np.linspace(start, motion.frames - 1, frames_for_self).round().astype(int))
    self_depth = max(
        _self_penetration(vertices[t], faces, finger, segment, distal) for t in checked
    )
    return SequenceQuality(
        limit_excess=float(excess),
        pad_angles=np.array(pad_angles),
        self_penetration=self_depth,
        wrist_acceleration=wrist_acceleration,
        joint_acceleration=joint_acceleration,
        untouched_moving_frames=tuple(untouched),
    )
