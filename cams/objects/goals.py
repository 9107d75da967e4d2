"""Goal sequences: what state an object must reach at the end of each stage.

A goal file is JSON, written by hand or by a tool::

    {
      "format": "cams-goals", "version": 1, "category": "laptop",
      "start": {"joints": {"lid_hinge": 0.0}},
      "stages": [
        {"name": "approach", "frames": 30, "end": {}},
        {"name": "open", "frames": 60, "end": {"joints": {"lid_hinge": 1.9}}}
      ]
    }

A state gives joint values by joint name (radians, or ``{"fraction": f}`` of the joint's range
from its lower limit, so one file fits every instance of a category) and/or the root pose: either
absolute, ``{"position": [x, y, z], "axis_angle": [rx, ry, rz]}`` (metres, radians, world frame),
or relative to the previous state, ``{"offset": {"position": [dx, dy, dz], "axis_angle": [...]}}``
(a world translation, and a rotation about the root's origin). Whatever a stage's end leaves out
stays as it was. The paper's raw form is accepted too: instead
of states, ``"part_poses"`` holds, for the start and each stage end, one 6D pose per part
(``[rx, ry, rz, tx, ty, tz]``: axis-angle then translation), which must respect the joints.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from cams.errors import GoalError
from cams.objects.model import ArticulatedObject, axis_angle_matrix

__all__ = [
    "FORMAT",
    "VERSION",
    "GoalSequence",
    "Stage",
    "State",
    "load_goals",
    "parse_goals",
    "pose_from_axis_angle",
    "write_goals",
]

FORMAT = "cams-goals"
VERSION = 1

#: How far a part pose may stray from its joint's constraint (metres, and radians).
JOINT_CONSTRAINT_TOLERANCE = 1e-4


def pose_from_axis_angle(axis_angle: Any, position: Any) -> np.ndarray:
    """(4, 4) rigid pose from an axis-angle rotation and a position."""
    rotvec = np.asarray(axis_angle, dtype=np.float64)
    angle = float(np.linalg.norm(rotvec))
    pose = np.eye(4)
    if angle > 0:
        pose[:3, :3] = axis_angle_matrix(rotvec / angle, angle)
    pose[:3, 3] = np.asarray(position, dtype=np.float64)
    return pose


def _axis_angle_of(rotation: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(rotation).as_rotvec()


@dataclass(frozen=True)
class State:
    """Joint values (radians, by joint name) and the root pose (4, 4) of an object."""

    joints: dict[str, float]
    root_pose: np.ndarray

    def to_json(self) -> dict[str, Any]:
        return {
            "joints": {k: float(v) for k, v in self.joints.items()},
            "root_pose": {
                "position": self.root_pose[:3, 3].tolist(),
                "axis_angle": _axis_angle_of(self.root_pose[:3, :3]).tolist(),
            },
        }


@dataclass(frozen=True)
class Stage:
    """A stage: its name, its duration in frames and the state at its end."""

    name: str
    frames: int
    end: State


@dataclass(frozen=True)
class GoalSequence:
    """The start state and the stages, checked against an object (:func:`parse_goals`)."""

    category: str
    start: State
    stages: tuple[Stage, ...] = field(default_factory=tuple)

    @property
    def total_frames(self) -> int:
        """Frames of the whole motion: the start frame plus every stage's frames."""
        return 1 + sum(s.frames for s in self.stages)

    @property
    def boundaries(self) -> np.ndarray:
        """(S + 1,) frame at which each stage starts, then the last frame."""
        return np.concatenate([[0], np.cumsum([s.frames for s in self.stages])]).astype(np.int64)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "version": VERSION,
            "category": self.category,
            "start": self.start.to_json(),
            "stages": [
                {"name": s.name, "frames": s.frames, "end": s.end.to_json()} for s in self.stages
            ],
        }


def load_goals(path: str | os.PathLike[str], obj: ArticulatedObject) -> GoalSequence:
    """Read and check a goal file against ``obj``.

    Raises:
        FileNotFoundError: no file.
        GoalError: malformed JSON or any problem with the goals (all of them listed).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no goal file at {os.fspath(path)!r}")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise GoalError([f"{os.fspath(path)!r} is not valid JSON: {err}"]) from None
    return parse_goals(data, obj)


def write_goals(goals: GoalSequence, path: str | os.PathLike[str]) -> None:
    """Write a goal file (atomically: a temporary name, then a rename)."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(goals.to_json(), indent=2) + "\n")
    os.replace(tmp, path)


def parse_goals(data: Any, obj: ArticulatedObject) -> GoalSequence:
    """Check a goal document (already parsed from JSON) against ``obj``."""
    problems: list[str] = []
    if not isinstance(data, dict):
        raise GoalError(["a goal file must hold a JSON object"])
    if data.get("format", FORMAT) != FORMAT:
        problems.append(f"format must be {FORMAT!r}, got {data.get('format')!r}")
    if data.get("version", VERSION) != VERSION:
        problems.append(
            f"goal format version {data.get('version')!r} is not supported (CAMS reads {VERSION})"
        )
    unknown = set(data) - {"format", "version", "category", "task", "start", "stages", "part_poses"}
    if unknown:
        problems.append(f"unknown top-level keys {sorted(unknown)}")
    category = data.get("category", obj.category)
    if category != obj.category:
        problems.append(f"the goals are for a {category}, but the object is a {obj.category}")
    raw_stages = data.get("stages")
    if not isinstance(raw_stages, list) or not raw_stages:
        raise GoalError([*problems, "stages must be a non-empty list"])

    names, frames = [], []
    for k, stage in enumerate(raw_stages):
        if not isinstance(stage, dict):
            problems.append(f"stage {k} must be an object")
            names.append(f"stage{k}")
            frames.append(1)
            continue
        names.append(str(stage.get("name", f"stage{k}")))
        n = stage.get("frames")
        if not isinstance(n, int) or isinstance(n, bool) or n <= 0:
            problems.append(f"stage {names[-1]!r}: frames must be a positive integer, got {n!r}")
            n = 1
        frames.append(n)

    if "part_poses" in data:
        states = _states_from_part_poses(data["part_poses"], obj, len(raw_stages), problems)
    else:
        start = _state(data.get("start", {}), obj, _initial_state(obj), "start", problems)
        states = [start]
        for name, stage in zip(names, raw_stages, strict=True):
            end = stage.get("end", {}) if isinstance(stage, dict) else {}
            states.append(_state(end, obj, states[-1], f"stage {name!r}", problems))
    if problems:
        raise GoalError(problems)
    stages = tuple(
        Stage(name=n, frames=f, end=s) for n, f, s in zip(names, frames, states[1:], strict=True)
    )
    return GoalSequence(category=obj.category, start=states[0], stages=stages)


def _initial_state(obj: ArticulatedObject) -> State:
    return State({j.name: obj.rest_value(j) for j in obj.revolute_joints}, obj.root_pose.copy())


def _state(
    raw: Any, obj: ArticulatedObject, previous: State, where: str, problems: list[str]
) -> State:
    if not isinstance(raw, dict):
        problems.append(f"{where}: a state must be an object with 'joints' and/or 'root_pose'")
        return previous
    unknown_keys = set(raw) - {"joints", "root_pose"}
    if unknown_keys:
        problems.append(
            f"{where}: unknown keys {sorted(unknown_keys)} (a state has 'joints' and 'root_pose')"
        )
    joints = dict(previous.joints)
    revolute = {j.name: j for j in obj.revolute_joints}
    for name, value in (raw.get("joints") or {}).items():
        if name not in revolute:
            known = sorted(revolute) or "none"
            problems.append(f"{where}: unknown joint {name!r} (this {obj.category} has {known})")
            continue
        joint = revolute[name]
        if isinstance(value, dict) and set(value) == {"fraction"}:
            fraction = value["fraction"]
            if not isinstance(fraction, int | float) or not 0.0 <= fraction <= 1.0:
                problems.append(
                    f"{where}: joint {name!r}: fraction must be between 0 and 1, got {fraction!r}"
                )
                continue
            value = joint.lower + fraction * (joint.upper - joint.lower)
        if not isinstance(value, int | float) or isinstance(value, bool) or not np.isfinite(value):
            problems.append(
                f"{where}: joint {name!r} must be a finite number or {{'fraction': f}}, "
                f"got {value!r}"
            )
            continue
        if not joint.lower - 1e-9 <= value <= joint.upper + 1e-9:
            problems.append(
                f"{where}: joint {name!r} = {value} is outside its limits "
                f"[{joint.lower:.4g}, {joint.upper:.4g}]"
            )
            continue
        joints[name] = float(value)
    root_pose = previous.root_pose
    if "root_pose" in raw:
        root_pose = _root_pose(raw["root_pose"], where, problems, previous.root_pose)
    return State(joints, root_pose)


def _root_pose(raw: Any, where: str, problems: list[str], fallback: np.ndarray) -> np.ndarray:
    if isinstance(raw, dict) and "offset" in raw:
        if set(raw) != {"offset"}:
            problems.append(f"{where}: a root_pose with an offset takes nothing else")
            return fallback
        offset = _root_pose(raw["offset"], where, problems, np.eye(4))
        pose = np.eye(4)
        pose[:3, :3] = offset[:3, :3] @ fallback[:3, :3]
        pose[:3, 3] = fallback[:3, 3] + offset[:3, 3]
        return pose
    try:
        position = np.asarray(raw.get("position", fallback[:3, 3]), dtype=np.float64)
        rotation = np.asarray(
            raw.get("axis_angle", _axis_angle_of(fallback[:3, :3])), dtype=np.float64
        )
        if position.shape != (3,) or rotation.shape != (3,):
            raise ValueError("position and axis_angle need 3 numbers each")
        if not (np.isfinite(position).all() and np.isfinite(rotation).all()):
            raise ValueError("values must be finite")
    except (AttributeError, TypeError, ValueError) as err:
        problems.append(
            f"{where}: root_pose must be "
            f"{{'position': [x, y, z], 'axis_angle': [rx, ry, rz]}} ({err})"
        )
        return fallback
    return pose_from_axis_angle(rotation, position)


def _states_from_part_poses(
    raw: Any, obj: ArticulatedObject, stages: int, problems: list[str]
) -> list[State]:
    try:
        poses = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        problems.append("part_poses must be numbers: [transition][part][rx, ry, rz, tx, ty, tz]")
        return [_initial_state(obj)] * (stages + 1)
    expected = (stages + 1, len(obj.parts), 6)
    if poses.ndim != 3 or poses.shape[0] != stages + 1 or poses.shape[2] != 6:
        problems.append(
            f"part_poses must have shape (stages + 1, parts, 6) = {expected}, got {poses.shape}"
        )
        return [_initial_state(obj)] * (stages + 1)
    if poses.shape[1] != len(obj.parts):
        problems.append(
            f"part_poses has {poses.shape[1]} parts per transition, but the object has "
            f"{len(obj.parts)} ({', '.join(obj.part_names)})"
        )
        return [_initial_state(obj)] * (stages + 1)
    states = []
    for t, transition in enumerate(poses):
        matrices = {
            p.name: pose_from_axis_angle(v[:3], v[3:])
            for p, v in zip(obj.parts, transition, strict=True)
        }
        joints: dict[str, float] = {}
        for joint in obj.joints:
            relative = (
                np.linalg.inv(joint.origin)
                @ np.linalg.inv(matrices[joint.parent])
                @ matrices[joint.child]
            )
            value = 0.0
            if joint.kind == "revolute":
                # The rotation about the axis that best explains the relative rotation.
                skew = relative[:3, :3] - relative[:3, :3].T
                sin = 0.5 * np.array([skew[2, 1], skew[0, 2], skew[1, 0]]) @ joint.axis
                cos = (np.trace(relative[:3, :3]) - 1) / 2
                value = float(np.arctan2(sin, cos))
            expected_rel = np.eye(4)
            if joint.kind == "revolute":
                expected_rel[:3, :3] = axis_angle_matrix(joint.axis, value)
            error = np.abs(relative - expected_rel).max()
            if error > JOINT_CONSTRAINT_TOLERANCE:
                problems.append(
                    f"transition {t}: the pose of part {joint.child!r} breaks joint {joint.name!r} "
                    f"(off by {error:.3g} from any rotation about its axis)"
                )
            elif joint.kind == "revolute" and not joint.lower - 1e-6 <= value <= joint.upper + 1e-6:
                problems.append(
                    f"transition {t}: joint {joint.name!r} = {value:.4g} is outside its limits "
                    f"[{joint.lower:.4g}, {joint.upper:.4g}]"
                )
            if joint.kind == "revolute":
                joints[joint.name] = value
        states.append(State(joints, matrices[obj.parts[0].name]))
    return states
