"""The motion file (``.npz``, version 1): a hand sequence, its object and the object's motion.

Keys (T frames, P parts, J revolute joints, S stages; all loadable with
``np.load(..., allow_pickle=False)``):

===========================  ==============  ================================================
key                          shape / type    meaning
===========================  ==============  ================================================
format, version              str, int        "cams-motion", 1
hand_model, hand_side        str             "builtin" or "mano"; "right" or "left"
hand_shape                   (B,) float      shape coefficients (MANO betas; built-in: scale)
hand_pose                    (T, 48) float   axis-angle, MANO joint order, radians
wrist                        (T, 3) float    world position of joint 0, metres
part_poses                   (T, P, 4, 4)    world pose of each part
joint_values                 (T, J) float    revolute joint values, radians
joint_names                  (J,) str        the revolute joints, in ``joint_values`` order
stage_boundaries             (S + 1,) int    first frame of each stage, then the last frame
stage_names                  (S,) str
method, seed, cams_version   str, int, str   provenance
object_*                     arrays          the object itself, embedded (see below)
===========================  ==============  ================================================

The object is embedded so that a motion file reloads exactly without its source files:
``object_category``, ``object_name``, ``object_root_pose`` (4, 4), ``object_part_names`` (P,),
``object_part{k}_vertices`` / ``object_part{k}_faces``, and per joint ``object_joint_names``,
``_kinds``, ``_parents``, ``_children`` (str), ``_origins`` (4, 4), ``_axes`` (3,),
``_limits`` (2,).
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from cams.errors import MotionFileError
from cams.objects.model import ArticulatedObject, Joint, Part

__all__ = [
    "MOTION_FORMAT",
    "MOTION_VERSION",
    "HandSpec",
    "Motion",
    "hand_vertices",
    "load_motion",
    "save_motion",
]

MOTION_FORMAT = "cams-motion"
MOTION_VERSION = 1


@dataclass(frozen=True)
class HandSpec:
    """Which hand model drives the sequence."""

    model: str = "builtin"
    side: str = "right"
    shape: np.ndarray = field(default_factory=lambda: np.zeros(1))


@dataclass(frozen=True)
class Motion:
    """One hand-object sequence (see the module docstring for the file layout)."""

    hand: HandSpec
    hand_pose: np.ndarray
    wrist: np.ndarray
    object: ArticulatedObject
    part_poses: np.ndarray
    joint_values: np.ndarray
    joint_names: tuple[str, ...]
    stage_boundaries: np.ndarray
    stage_names: tuple[str, ...]
    method: str = "unknown"
    seed: int = 0
    cams_version: str = ""

    @property
    def frames(self) -> int:
        return int(self.hand_pose.shape[0])

    def __post_init__(self) -> None:
        _check(self, "motion")


def _check(m: Motion, where: str) -> None:
    t, parts = m.hand_pose.shape[0], len(m.object.parts)
    expected = {
        "hand_pose": (m.hand_pose, (t, 48)),
        "wrist": (m.wrist, (t, 3)),
        "part_poses": (m.part_poses, (t, parts, 4, 4)),
        "joint_values": (m.joint_values, (t, len(m.joint_names))),
        "stage_boundaries": (m.stage_boundaries, (len(m.stage_names) + 1,)),
    }
    for key, (array, shape) in expected.items():
        if array.shape != shape:
            raise MotionFileError(
                f"{where}: {key} has shape {array.shape}, expected {shape} "
                f"({t} frames, {parts} parts, {len(m.joint_names)} joints)"
            )
    for key in ("hand_pose", "wrist", "part_poses", "joint_values"):
        if not np.isfinite(expected[key][0]).all():
            raise MotionFileError(f"{where}: {key} holds NaN or inf values")
    if m.hand.model not in ("builtin", "mano") or m.hand.side not in ("right", "left"):
        raise MotionFileError(f"{where}: unknown hand {m.hand.model!r} / {m.hand.side!r}")
    bounds = m.stage_boundaries
    if len(bounds) and (bounds[0] != 0 or bounds[-1] != t - 1 or np.any(np.diff(bounds) <= 0)):
        raise MotionFileError(
            f"{where}: stage_boundaries must rise from 0 to the last frame {t - 1}"
        )


def save_motion(motion: Motion, path: str | os.PathLike[str]) -> None:
    """Write a motion file atomically (a temporary name in the same folder, then a rename)."""
    obj = motion.object
    arrays: dict[str, np.ndarray] = {
        "format": np.array(MOTION_FORMAT),
        "version": np.array(MOTION_VERSION),
        "hand_model": np.array(motion.hand.model),
        "hand_side": np.array(motion.hand.side),
        "hand_shape": np.asarray(motion.hand.shape, dtype=np.float64),
        "hand_pose": motion.hand_pose,
        "wrist": motion.wrist,
        "part_poses": motion.part_poses,
        "joint_values": motion.joint_values,
        "joint_names": np.array(motion.joint_names, dtype=str),
        "stage_boundaries": np.asarray(motion.stage_boundaries, dtype=np.int64),
        "stage_names": np.array(motion.stage_names, dtype=str),
        "method": np.array(motion.method),
        "seed": np.array(motion.seed),
        "cams_version": np.array(motion.cams_version),
        "object_category": np.array(obj.category),
        "object_name": np.array(obj.name),
        "object_root_pose": obj.root_pose,
        "object_part_names": np.array(obj.part_names, dtype=str),
        "object_joint_names": np.array([j.name for j in obj.joints], dtype=str),
        "object_joint_kinds": np.array([j.kind for j in obj.joints], dtype=str),
        "object_joint_parents": np.array([j.parent for j in obj.joints], dtype=str),
        "object_joint_children": np.array([j.child for j in obj.joints], dtype=str),
        "object_joint_origins": np.array([j.origin for j in obj.joints]).reshape(-1, 4, 4),
        "object_joint_axes": np.array([j.axis for j in obj.joints]).reshape(-1, 3),
        "object_joint_limits": np.array([[j.lower, j.upper] for j in obj.joints]).reshape(-1, 2),
    }
    for k, part in enumerate(obj.parts):
        arrays[f"object_part{k}_vertices"] = part.vertices
        arrays[f"object_part{k}_faces"] = part.faces
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, tmp = tempfile.mkstemp(dir=target.parent, suffix=".npz.tmp")
    try:
        with os.fdopen(handle, "wb") as f:
            np.savez_compressed(f, **arrays)  # type: ignore[arg-type]
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


_REQUIRED = (
    "format", "version", "hand_model", "hand_side", "hand_shape", "hand_pose", "wrist",
    "part_poses", "joint_values", "joint_names", "stage_boundaries", "stage_names",
    "object_category", "object_part_names", "object_root_pose",
)  # fmt: skip


def load_motion(path: str | os.PathLike[str]) -> Motion:
    """Read a motion file.

    Raises:
        FileNotFoundError: no file.
        MotionFileError: not a motion file, an unknown version, missing arrays, mismatched frame
            counts or non-finite values (one sentence each).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no motion file at {os.fspath(path)!r}")
    where = os.fspath(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            raw = {k: data[k] for k in data.files}
    except Exception as err:  # zip errors, pickled objects, truncation
        raise MotionFileError(f"{where} is not a readable .npz motion file: {err}") from None
    if str(raw.get("format", "")) != MOTION_FORMAT:
        raise MotionFileError(f"{where} is not a CAMS motion file (format {raw.get('format')!r})")
    version = int(raw.get("version", -1))
    if version != MOTION_VERSION:
        raise MotionFileError(
            f"{where} is motion format version {version}; this CAMS reads version {MOTION_VERSION}"
        )
    missing = [k for k in _REQUIRED if k not in raw]
    if missing:
        raise MotionFileError(f"{where} lacks the arrays {missing}")
    try:
        obj = _object(raw)
        return Motion(
            hand=HandSpec(
                str(raw["hand_model"]), str(raw["hand_side"]), raw["hand_shape"].astype(np.float64)
            ),
            hand_pose=raw["hand_pose"].astype(np.float64),
            wrist=raw["wrist"].astype(np.float64),
            object=obj,
            part_poses=raw["part_poses"].astype(np.float64),
            joint_values=raw["joint_values"].astype(np.float64),
            joint_names=tuple(str(n) for n in raw["joint_names"]),
            stage_boundaries=raw["stage_boundaries"].astype(np.int64),
            stage_names=tuple(str(n) for n in raw["stage_names"]),
            method=str(raw.get("method", "unknown")),
            seed=int(raw.get("seed", 0)),
            cams_version=str(raw.get("cams_version", "")),
        )
    except MotionFileError as err:
        raise MotionFileError(str(err).replace("motion:", f"{where}:", 1)) from None
    except (KeyError, ValueError, TypeError) as err:
        raise MotionFileError(f"{where} holds an inconsistent object or motion: {err}") from None


def _object(raw: dict[str, np.ndarray]) -> ArticulatedObject:
    names = [str(n) for n in raw["object_part_names"]]
    parts = tuple(
        Part(name, raw[f"object_part{k}_vertices"], raw[f"object_part{k}_faces"])
        for k, name in enumerate(names)
    )
    joints = tuple(
        Joint(
            str(n), str(kind), str(parent), str(child), origin, axis, float(lim[0]), float(lim[1])
        )
        for n, kind, parent, child, origin, axis, lim in zip(
            raw.get("object_joint_names", []),
            raw.get("object_joint_kinds", []),
            raw.get("object_joint_parents", []),
            raw.get("object_joint_children", []),
            raw.get("object_joint_origins", np.zeros((0, 4, 4))),
            raw.get("object_joint_axes", np.zeros((0, 3))),
            raw.get("object_joint_limits", np.zeros((0, 2))),
            strict=True,
        )
    )
    return ArticulatedObject(
        category=str(raw["object_category"]),
        parts=parts,
        joints=joints,
        root_pose=raw["object_root_pose"],
        name=str(raw.get("object_name", "")),
    )


def hand_vertices(motion: Motion, mano_dir: str | os.PathLike[str] | None = None) -> np.ndarray:
    """(T, V, 3) world hand vertices of a motion (the hand model it names)."""
    from cams.hand import create_hand_model

    hand = create_hand_model(motion.hand.model, motion.hand.side, mano_dir, dtype=torch.float64)
    if motion.hand.shape.shape != (hand.num_betas,):
        raise MotionFileError(
            f"the motion's hand_shape has {motion.hand.shape.size} values, but the "
            f"{hand.name} hand takes {hand.num_betas}"
        )
    shape = torch.as_tensor(motion.hand.shape, dtype=torch.float64)[None].expand(motion.frames, -1)
    with torch.no_grad():
        out = hand(torch.as_tensor(motion.hand_pose), torch.as_tensor(motion.wrist), shape)
    return out.vertices.numpy()
