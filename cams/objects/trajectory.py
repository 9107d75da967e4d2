"""The object's motion between goals: per stage, an ease-in-out from its start to its end state.

Each joint value and the root pose move from a stage's start state to its end state along a
cubic Bézier ease-in-out with control points (0.4, 0) and (0.6, 1), as in the released CAMS
code: zero velocity at every stage boundary, monotone within a stage. Rotations interpolate
on SO(3) (the geodesic from start to end, at the eased fraction).

Frame 0 is the start state; stage j covers frames
``stage_boundaries[j] + 1 .. stage_boundaries[j + 1]`` and reaches its end state exactly at
``stage_boundaries[j + 1]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cams.objects.goals import GoalSequence, State
from cams.objects.model import ArticulatedObject
from cams.rotations import compose_pose, interpolate_rotation

__all__ = ["BEZIER_CONTROL", "ObjectTrajectory", "bezier_ease", "object_trajectory"]

#: The two inner control points of the ease curve; the outer ones are (0, 0) and (1, 1).
BEZIER_CONTROL = ((0.4, 0.0), (0.6, 1.0))


def _bezier(s: np.ndarray, a: float, b: float) -> np.ndarray:
    return 3 * (1 - s) ** 2 * s * a + 3 * (1 - s) * s**2 * b + s**3


def bezier_ease(t: np.ndarray) -> np.ndarray:
    """The eased fraction y(t) for times t in [0, 1] (solving x(s) = t to 1e-12 by bisection)."""
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    (x1, y1), (x2, y2) = BEZIER_CONTROL
    lo, hi = np.zeros_like(t), np.ones_like(t)
    for _ in range(45):  # 2^-45 < 1e-12; x(s) is increasing for these control points
        mid = 0.5 * (lo + hi)
        below = _bezier(mid, x1, x2) < t
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    eased = _bezier(0.5 * (lo + hi), y1, y2)
    return np.where(t <= 0.0, 0.0, np.where(t >= 1.0, 1.0, eased))


@dataclass(frozen=True)
class ObjectTrajectory:
    """The object's motion, frame by frame.

    Attributes:
        part_poses: (T, P, 4, 4) world pose of each part (the object's ``parts`` order).
        joint_values: (T, J) value of each revolute joint (``joint_names`` order), radians.
        joint_names: the revolute joints.
        root_poses: (T, 4, 4) the root part's pose.
        stage_boundaries: (S + 1,) frame where each stage starts, then the last frame.
        stage_names: the stages.
    """

    part_poses: np.ndarray
    joint_values: np.ndarray
    joint_names: tuple[str, ...]
    root_poses: np.ndarray
    stage_boundaries: np.ndarray
    stage_names: tuple[str, ...]

    @property
    def frames(self) -> int:
        return int(self.part_poses.shape[0])


def _interpolate(start: State, end: State, w: float, names: tuple[str, ...]) -> State:
    joints = {n: start.joints[n] + w * (end.joints[n] - start.joints[n]) for n in names}
    rotation = interpolate_rotation(start.root_pose[:3, :3], end.root_pose[:3, :3], w)
    t0, t1 = start.root_pose[:3, 3], end.root_pose[:3, 3]
    return State(joints, compose_pose(rotation, t0 + w * (t1 - t0)))


def object_trajectory(obj: ArticulatedObject, goals: GoalSequence) -> ObjectTrajectory:
    """Per-frame part poses and joint values that take ``obj`` through ``goals``."""
    names = tuple(j.name for j in obj.revolute_joints)
    states = [goals.start]
    starts = [goals.start, *(s.end for s in goals.stages[:-1])]
    for stage, start in zip(goals.stages, starts, strict=True):
        eased = bezier_ease(np.arange(1, stage.frames + 1) / stage.frames)
        states += [_interpolate(start, stage.end, float(w), names) for w in eased]
        states[-1] = stage.end  # exactly the goal at the boundary, not a rounded copy
    part_poses = np.stack([obj.part_poses(s.joints, s.root_pose) for s in states])
    joint_values = np.array([[s.joints[n] for n in names] for s in states]).reshape(
        len(states), len(names)
    )
    return ObjectTrajectory(
        part_poses=part_poses,
        joint_values=joint_values,
        joint_names=names,
        root_poses=np.stack([s.root_pose for s in states]),
        stage_boundaries=goals.stage_boundaries,
        stage_names=tuple(s.name for s in goals.stages),
    )
