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

Every key is checked: an unknown or misspelt one (``"positon"``, URDF's ``"xyz"``/``"rpy"``) is
an error, never ignored. A file holds at most :data:`~cams.constants.MAX_GOAL_STAGES` stages and
:data:`~cams.constants.MAX_GOAL_FRAMES` frames in all.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

from cams.constants import (
    GOAL_JOINT_LIMIT_TOLERANCE,
    MAX_COORDINATE,
    MAX_GOAL_FRAMES,
    MAX_GOAL_STAGES,
    PART_POSE_JOINT_TOLERANCE,
    PART_POSE_LIMIT_TOLERANCE,
)
from cams.errors import GoalError
from cams.io.atomic import write_json_atomic
from cams.objects.model import ArticulatedObject
from cams.rotations import axis_angle_to_matrix, matrix_to_axis_angle, pose_from_axis_angle

__all__ = [
    "FORMAT",
    "VERSION",
    "GoalSequence",
    "Stage",
    "State",
    "load_goals",
    "parse_goals",
    "write_goals",
]

FORMAT = "cams-goals"
VERSION = 1

#: The keys each part of a goal document may hold.
_TOP_KEYS = ("format", "version", "category", "task", "start", "stages", "part_poses")
_STAGE_KEYS = ("name", "frames", "end")
_STATE_KEYS = ("joints", "root_pose")
_POSE_KEYS = ("position", "axis_angle")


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
                "axis_angle": matrix_to_axis_angle(self.root_pose[:3, :3]).tolist(),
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
    def stage_boundaries(self) -> np.ndarray:
        """(S + 1,) frame at which each stage starts, then the last frame (as in motion files)."""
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
    if not os.path.isfile(path):  # False, not an error, for a name the file system refuses
        raise FileNotFoundError(f"no goal file at {os.fspath(path)!r}")
    where = repr(os.fspath(path))
    try:
        data = json.loads(path.read_text(encoding="utf-8"), object_pairs_hook=_unique_keys)
    except _DuplicateKeyError as err:
        raise GoalError([f"{where} names the key {err.key!r} twice in one object"]) from None
    except json.JSONDecodeError as err:
        raise GoalError([f"{where} is not valid JSON: {err}"]) from None
    except (ValueError, UnicodeDecodeError):  # an integer with thousands of digits, bad UTF-8
        raise GoalError([f"{where} is not a UTF-8 JSON file of ordinary numbers"]) from None
    except RecursionError:
        raise GoalError([f"{where} is nested too deeply to be a goal file"]) from None
    except OSError as err:
        raise GoalError([f"cannot read {where}: {err.strerror or err}"]) from None
    return parse_goals(data, obj)


class _DuplicateKeyError(ValueError):
    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object's pairs as a dict; a key given twice is refused (JSON itself keeps the last,
    so a typo'd duplicate would silently win)."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKeyError(key)
        out[key] = value
    return out


def write_goals(goals: GoalSequence, path: str | os.PathLike[str]) -> None:
    """Write a goal file, atomically (:func:`cams.io.atomic.write_json_atomic`).

    Raises:
        OutputFileError: the file cannot be written (the old one, if any, stays intact).
    """
    write_json_atomic(path, goals.to_json())


def _unknown_keys(raw: dict[str, Any], known: tuple[str, ...], where: str) -> list[str]:
    """One problem naming every key of ``raw`` that is not in ``known`` (none if all are)."""
    unknown = sorted(str(k) for k in raw if k not in known)
    if not unknown:
        return []
    return [f"{where}: unknown keys {unknown} (it takes {', '.join(map(repr, known))})"]


def _positive_int(value: Any) -> TypeGuard[int]:
    return isinstance(value, int) and not isinstance(value, bool) and value > 0


def parse_goals(data: Any, obj: ArticulatedObject) -> GoalSequence:
    """Check a goal document (already parsed from JSON) against ``obj``.

    Raises:
        GoalError: every problem found, each one sentence in ``problems``.
    """
    problems: list[str] = []
    if not isinstance(data, dict):
        raise GoalError(["a goal file must hold a JSON object"])
    if data.get("format", FORMAT) != FORMAT:
        problems.append(f"format must be {FORMAT!r}, got {data.get('format')!r}")
    version = data.get("version", VERSION)
    if version != VERSION or isinstance(version, bool) or not isinstance(version, int):
        problems.append(f"goal format version {version!r} is not supported (CAMS reads {VERSION})")
    problems += _unknown_keys(data, _TOP_KEYS, "the goal file")
    category = data.get("category", obj.category)
    if not isinstance(category, str):
        problems.append(f"category must be a string, got {category!r:.60}")
    elif category != obj.category:
        problems.append(f"the goals are for a {category}, but the object is a {obj.category}")
    raw_stages = data.get("stages")
    if not isinstance(raw_stages, list) or not raw_stages:
        raise GoalError([*problems, "stages must be a non-empty list"])
    if len(raw_stages) > MAX_GOAL_STAGES:
        raise GoalError(
            [
                *problems,
                f"{len(raw_stages)} stages is too many: CAMS takes at most {MAX_GOAL_STAGES}",
            ]
        )

    names: list[str] = []
    frames: list[int] = []
    ends: list[Any] = []
    for k, stage in enumerate(raw_stages):
        name = f"stage{k}"
        if not isinstance(stage, dict):
            problems.append(f"stage {k} must be an object with 'name', 'frames' and 'end'")
            names.append(name)
            frames.append(1)
            ends.append({})
            continue
        if "name" in stage:
            if isinstance(stage["name"], str) and stage["name"]:
                name = stage["name"]
            else:
                problems.append(
                    f"stage {k}: name must be a non-empty string, got {stage['name']!r:.60}"
                )
        names.append(name)
        problems += _unknown_keys(stage, _STAGE_KEYS, f"stage {name!r}")
        n = stage.get("frames")
        if _positive_int(n) and n <= MAX_GOAL_FRAMES:
            frames.append(n)
        else:
            problems.append(
                f"stage {name!r}: frames must be a positive integer up to {MAX_GOAL_FRAMES}, "
                f"got {n!r:.60}"
            )
            frames.append(1)
        ends.append(stage.get("end", {}))
    if 1 + sum(frames) > MAX_GOAL_FRAMES:
        problems.append(
            f"the stages span {1 + sum(frames)} frames; CAMS takes at most {MAX_GOAL_FRAMES}"
        )

    if "part_poses" in data:
        given = ["start"] * ("start" in data) + [
            f"stage {n!r}'s end"
            for n, s in zip(names, raw_stages, strict=True)
            if isinstance(s, dict) and "end" in s
        ]
        if given:
            problems.append(
                f"part_poses gives every state, so {', '.join(given)} must not be given too"
            )
        states = _states_from_part_poses(data["part_poses"], obj, len(raw_stages), problems)
    else:
        start = _state(data.get("start", {}), obj, _initial_state(obj), "start", problems)
        states = [start]
        for name, end in zip(names, ends, strict=True):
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
    problems += _unknown_keys(raw, _STATE_KEYS, where)
    joints = dict(previous.joints)
    raw_joints = raw.get("joints", {})
    if not isinstance(raw_joints, dict):
        problems.append(
            f"{where}: joints must be an object of joint name -> value, got {raw_joints!r:.60}"
        )
        raw_joints = {}
    revolute = {j.name: j for j in obj.revolute_joints}
    for name, value in raw_joints.items():
        if name not in revolute:
            known = sorted(revolute) or "none"
            problems.append(f"{where}: unknown joint {name!r} (this {obj.category} has {known})")
            continue
        joint = revolute[name]
        if isinstance(value, dict) and set(value) == {"fraction"}:
            fraction = value["fraction"]
            if (
                not isinstance(fraction, int | float)
                or isinstance(fraction, bool)
                or not 0.0 <= fraction <= 1.0
            ):
                problems.append(
                    f"{where}: joint {name!r}: fraction must be between 0 and 1, got {fraction!r}"
                )
                continue
            value = joint.lower + fraction * (joint.upper - joint.lower)
        if not isinstance(value, int | float) or isinstance(value, bool) or not np.isfinite(value):
            problems.append(
                f"{where}: joint {name!r} must be a finite number or {{'fraction': f}}, "
                f"got {value!r:.60}"
            )
            continue
        slack = GOAL_JOINT_LIMIT_TOLERANCE
        if not joint.lower - slack <= value <= joint.upper + slack:
            problems.append(
                f"{where}: joint {name!r} = {value} is outside its limits "
                f"[{joint.lower:.4g}, {joint.upper:.4g}]"
            )
            continue
        joints[name] = float(value)
    root_pose = previous.root_pose
    if "root_pose" in raw:
        # Finite numbers can still overflow (an angle of 1e300, offsets adding up past 1e308):
        # the pose they make is checked, not only the numbers, and numpy's warnings kept quiet.
        with np.errstate(over="ignore", invalid="ignore"):
            root_pose = _root_pose(raw["root_pose"], where, problems, previous.root_pose)
        if not np.isfinite(root_pose).all():
            problems.append(f"{where}: root_pose values too large to make a finite pose")
            root_pose = previous.root_pose
        elif np.abs(root_pose[:3, 3]).max() > MAX_COORDINATE:
            problems.append(
                f"{where}: root_pose puts the object more than {MAX_COORDINATE:g} m from the origin"
            )
            root_pose = previous.root_pose
    return State(joints, root_pose)


def _root_pose(raw: Any, where: str, problems: list[str], previous: np.ndarray) -> np.ndarray:
    """An absolute root pose, or ``previous`` moved by an offset; ``previous`` on a problem."""
    if isinstance(raw, dict) and "offset" in raw:
        if set(raw) != {"offset"}:
            problems.append(
                f"{where}: a root_pose with an offset takes nothing else, got keys "
                f"{sorted(map(str, raw))}"
            )
            return previous
        offset = _pose_fields(raw["offset"], f"{where}: root_pose offset", problems, np.eye(4))
        pose = np.eye(4)
        pose[:3, :3] = offset[:3, :3] @ previous[:3, :3]
        pose[:3, 3] = previous[:3, 3] + offset[:3, 3]
        return pose
    return _pose_fields(raw, f"{where}: root_pose", problems, previous)


def _pose_fields(raw: Any, where: str, problems: list[str], fallback: np.ndarray) -> np.ndarray:
    """The pose of ``{"position": [3], "axis_angle": [3]}``, each defaulting to ``fallback``'s."""
    usage = "{'position': [x, y, z], 'axis_angle': [rx, ry, rz]}"
    if not isinstance(raw, dict):
        problems.append(f"{where} must be {usage}, got {raw!r:.60}")
        return fallback
    unknown = _unknown_keys(raw, _POSE_KEYS, where)
    if unknown:
        problems += unknown
        return fallback
    fields = {}
    for key, default in (
        ("position", fallback[:3, 3]),
        ("axis_angle", matrix_to_axis_angle(fallback[:3, :3])),
    ):
        value = raw.get(key, default)
        numbers = isinstance(value, list | np.ndarray) and all(
            isinstance(v, int | float | np.floating) and not isinstance(v, bool) for v in value
        )
        array = np.asarray(value, dtype=np.float64) if numbers else None
        if array is None or array.shape != (3,) or not np.isfinite(array).all():
            problems.append(f"{where}: {key} must be 3 finite numbers, got {value!r:.60}")
            return fallback
        fields[key] = array
    return pose_from_axis_angle(fields["axis_angle"], fields["position"])


def _states_from_part_poses(
    raw: Any, obj: ArticulatedObject, stages: int, problems: list[str]
) -> list[State]:
    usage = "part_poses must be finite numbers: [transition][part][rx, ry, rz, tx, ty, tz]"
    try:
        poses = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError, RecursionError):
        problems.append(usage)
        return [_initial_state(obj)] * (stages + 1)
    if not np.isfinite(poses).all():
        problems.append(usage)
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
                expected_rel[:3, :3] = axis_angle_to_matrix(joint.axis * value)
            error = np.abs(relative - expected_rel).max()
            if error > PART_POSE_JOINT_TOLERANCE:
                problems.append(
                    f"transition {t}: the pose of part {joint.child!r} breaks joint {joint.name!r} "
                    f"(off by {error:.3g} from any rotation about its axis)"
                )
            elif joint.kind == "revolute" and not (
                joint.lower - PART_POSE_LIMIT_TOLERANCE
                <= value
                <= joint.upper + PART_POSE_LIMIT_TOLERANCE
            ):
                problems.append(
                    f"transition {t}: joint {joint.name!r} = {value:.4g} is outside its limits "
                    f"[{joint.lower:.4g}, {joint.upper:.4g}]"
                )
            if joint.kind == "revolute":
                joints[joint.name] = value
        states.append(State(joints, matrices[obj.parts[0].name]))
    return states
