"""The motion file (``.npz``, version 1): a hand sequence, its object and the object's motion.

Keys (T frames, P parts, J revolute joints, S stages, N object joints; every array a plain
``.npy`` member, loadable with ``np.load(..., allow_pickle=False)``):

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
method, seed, cams_version   str, int, str   provenance (optional)
object_*                     arrays          the object itself, embedded (see below)
===========================  ==============  ================================================

The object is embedded so that a motion file reloads exactly without its source files:
``object_category`` (one of :data:`cams.objects.CATEGORIES`), ``object_name``,
``object_root_pose`` (4, 4), ``object_part_names`` (P,), ``object_part{k}_vertices`` (V, 3) /
``object_part{k}_faces`` (F, 3) int, and per joint ``object_joint_names``, ``_kinds``,
``_parents``, ``_children`` (N,) str, ``_origins`` (N, 4, 4), ``_axes`` (N, 3), ``_limits``
(N, 2) (all optional for an object without joints).

**Reading an untrusted file.** :func:`load_motion` opens the archive itself instead of calling
``np.load``: it reads only the members named above (anything else in the archive is never
inflated), refuses a member whose declared uncompressed size exceeds
:data:`~cams.constants.MAX_MOTION_ARRAY_BYTES` (or, together, ``MAX_MOTION_FILE_BYTES``), reads
each ``.npy`` header before its data and refuses a motion longer than
:data:`~cams.constants.MAX_MOTION_FRAMES` from ``hand_pose``'s header, before any frame is
read. Every member must be a ``.npy`` array of the right kind (text, integer or real; never
Python objects), shape and finite values. Every failure is one :class:`MotionFileError`
sentence that names the file.
"""

from __future__ import annotations

import io
import math
import os
import zipfile
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from cams import __version__
from cams.constants import (
    MAX_MOTION_ARRAY_BYTES,
    MAX_MOTION_FILE_BYTES,
    MAX_MOTION_FRAMES,
    MOTION_FPS,
    MOTION_JOINT_LIMIT_TOLERANCE,
)
from cams.errors import CamsError, MotionFileError
from cams.io.atomic import atomic_write
from cams.objects.model import ArticulatedObject, Joint, Part

if TYPE_CHECKING:
    from cams.hand import HandModel

__all__ = [
    "HAND_MODELS",
    "HAND_SIDES",
    "MOTION_FORMAT",
    "MOTION_VERSION",
    "HandSpec",
    "Motion",
    "detected_stage_names",
    "hand_segment_poses",
    "hand_vertices",
    "load_motion",
    "motion_bytes",
    "posed_hand",
    "save_motion",
]

MOTION_FORMAT = "cams-motion"
MOTION_VERSION = 1
#: The hand models a motion may name (``cams.hand.create_hand_model``'s kinds).
HAND_MODELS = ("builtin", "mano")
HAND_SIDES = ("right", "left")

#: Frames posed per call of the hand model in :func:`hand_vertices`: bounds torch's
#: intermediate arrays (the skinning transforms are 16 times the vertices) on long motions.
_HAND_CHUNK_FRAMES = 512


@dataclass(frozen=True)
class HandSpec:
    """Which hand model drives the sequence: ``model`` "builtin" or "mano", ``side`` "right"
    or "left", ``shape`` (B,) its shape coefficients."""

    model: str = "builtin"
    side: str = "right"
    shape: np.ndarray = field(default_factory=lambda: np.zeros(1))


@dataclass(frozen=True)
class Motion:
    """One hand-object sequence (see the module docstring for the file layout).

    Arrays are stored as float64 (``stage_boundaries`` int64); ``cams_version`` is the CAMS
    that made the motion (this one, unless given).
    """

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
    cams_version: str = __version__

    @property
    def frames(self) -> int:
        return int(self.hand_pose.shape[0])

    def __post_init__(self) -> None:
        try:
            for key in ("hand_pose", "wrist", "part_poses", "joint_values"):
                object.__setattr__(self, key, np.asarray(getattr(self, key), dtype=np.float64))
            hand = HandSpec(self.hand.model, self.hand.side, _floats(self.hand.shape))
            object.__setattr__(self, "hand", hand)
            object.__setattr__(
                self, "stage_boundaries", np.asarray(self.stage_boundaries, dtype=np.int64)
            )
        except (TypeError, ValueError) as err:
            raise MotionFileError(f"motion: an array is not numeric: {err}") from None
        object.__setattr__(self, "joint_names", tuple(str(n) for n in self.joint_names))
        object.__setattr__(self, "stage_names", tuple(str(n) for n in self.stage_names))
        _check(self, "motion")


def _floats(values: Any) -> np.ndarray:
    return np.asarray(values, dtype=np.float64)


def _check(m: Motion, where: str) -> None:
    """The consistency of a motion, whether read from a file or built in memory."""
    if m.hand_pose.ndim != 2 or m.hand_pose.shape[0] == 0:
        raise MotionFileError(
            f"{where}: hand_pose has shape {m.hand_pose.shape}, expected (T, 48) with T >= 1 frames"
        )
    t, parts = m.hand_pose.shape[0], len(m.object.parts)
    if t > MAX_MOTION_FRAMES:
        raise MotionFileError(_too_long(where, t))
    expected = {
        "hand_pose": (m.hand_pose, (t, 48)),
        "wrist": (m.wrist, (t, 3)),
        "part_poses": (m.part_poses, (t, parts, 4, 4)),
        "joint_values": (m.joint_values, (t, len(m.joint_names))),
        "stage_boundaries": (m.stage_boundaries, (len(m.stage_names) + 1,)),
        "hand.shape": (m.hand.shape, (m.hand.shape.size,)),
    }
    for key, (array, shape) in expected.items():
        if array.shape != shape:
            raise MotionFileError(
                f"{where}: {key} has shape {array.shape}, expected {shape} "
                f"({t} frames, {parts} parts, {len(m.joint_names)} joint values)"
            )
    for key in ("hand_pose", "wrist", "part_poses", "joint_values", "hand.shape"):
        if not np.isfinite(expected[key][0]).all():
            raise MotionFileError(f"{where}: {key} holds NaN or inf values")
    if m.hand.model not in HAND_MODELS or m.hand.side not in HAND_SIDES:
        raise MotionFileError(
            f"{where}: unknown hand {m.hand.model!r} / {m.hand.side!r}; a motion names a hand "
            f"model in {list(HAND_MODELS)} and a side in {list(HAND_SIDES)}"
        )
    revolute = {j.name: j for j in m.object.revolute_joints}
    unknown = [name for name in m.joint_names if name not in revolute]
    if unknown:
        raise MotionFileError(
            f"{where}: joint_names {unknown} are not revolute joints of the object "
            f"(it has {sorted(revolute)})"
        )
    twice = sorted({name for name in m.joint_names if m.joint_names.count(name) > 1})
    if twice:
        raise MotionFileError(f"{where}: joint_names names {twice} more than once")
    for k, name in enumerate(m.joint_names):
        joint, values = revolute[name], m.joint_values[:, k]
        outside = np.flatnonzero(
            (values < joint.lower - MOTION_JOINT_LIMIT_TOLERANCE)
            | (values > joint.upper + MOTION_JOINT_LIMIT_TOLERANCE)
        )
        if len(outside):
            frame = int(outside[0])
            raise MotionFileError(
                f"{where}: joint {name!r} is {values[frame]:.4g} rad at frame {frame}, outside "
                f"its limits [{joint.lower:.4g}, {joint.upper:.4g}]"
            )
    bounds = m.stage_boundaries
    if bounds[0] != 0 or bounds[-1] != t - 1 or np.any(np.diff(bounds) <= 0):
        raise MotionFileError(
            f"{where}: stage_boundaries must rise from 0 to the last frame {t - 1}, "
            f"got {bounds.tolist()[:8]}"
        )


def _too_long(where: str, frames: int) -> str:
    minutes = MAX_MOTION_FRAMES / MOTION_FPS / 60
    return (
        f"{where} has {frames} frames: too long for CAMS, which reads motions of at most "
        f"{MAX_MOTION_FRAMES} frames (cams.constants.MAX_MOTION_FRAMES, {minutes:.1f} minutes "
        f"at {MOTION_FPS:g} fps); split it into shorter motions"
    )


def save_motion(motion: Motion, path: str | os.PathLike[str]) -> None:
    """Write a motion file atomically (a temporary name in the same folder, then a rename).

    Raises:
        OutputFileError: the file cannot be written (a folder in the way, no permission, a full
            disk); no temporary file is left and an old file at ``path`` stays intact.
    """
    with atomic_write(path, "wb") as f:
        f.write(motion_bytes(motion))


def motion_bytes(motion: Motion) -> bytes:
    """The bytes of ``motion``'s file (what :func:`save_motion` writes)."""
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
        "cams_version": np.array(motion.cams_version or __version__),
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
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)  # type: ignore[arg-type]
    return buffer.getvalue()


# --------------------------------------------------------------------------- reading
#: What each member must hold: a kind ("text", "int", "real") and a shape whose entries are
#: sizes or names; a name takes its size from the first member that has it, in this order
#: (so the frame count T comes from hand_pose, the first array with frames).
_MEMBERS: dict[str, tuple[str, tuple[int | str, ...], bool]] = {
    "format": ("text", (), True),
    "version": ("int", (), True),
    "hand_pose": ("real", ("T", 48), True),
    "wrist": ("real", ("T", 3), True),
    "hand_model": ("text", (), True),
    "hand_side": ("text", (), True),
    "hand_shape": ("real", ("B",), True),
    "object_category": ("text", (), True),
    "object_name": ("text", (), False),
    "object_root_pose": ("real", (4, 4), True),
    "object_part_names": ("text", ("P",), True),
    "part_poses": ("real", ("T", "P", 4, 4), True),
    "joint_names": ("text", ("J",), True),
    "joint_values": ("real", ("T", "J"), True),
    "stage_names": ("text", ("S",), True),
    "stage_boundaries": ("int", ("S + 1",), True),
    "method": ("text", (), False),
    "seed": ("int", (), False),
    "cams_version": ("text", (), False),
    "object_joint_names": ("text", ("N",), False),
    "object_joint_kinds": ("text", ("N",), False),
    "object_joint_parents": ("text", ("N",), False),
    "object_joint_children": ("text", ("N",), False),
    "object_joint_origins": ("real", ("N", 4, 4), False),
    "object_joint_axes": ("real", ("N", 3), False),
    "object_joint_limits": ("real", ("N", 2), False),
}
#: The sizes the shape names stand for, as a message explains them.
_SIZE_NAMES = {
    "T": "frames (hand_pose)",
    "P": "parts (object_part_names)",
    "J": "joint values (joint_names)",
    "S + 1": "stage boundaries (stage_names + 1)",
    "N": "joints (object_joint_names)",
}
#: numpy dtype kinds each member kind accepts (integers pass as reals; booleans never do).
_KINDS = {"text": "U", "int": "iu", "real": "fiu"}
_KIND_WORDS = {"text": "text", "int": "whole numbers", "real": "real numbers"}
_DTYPE_WORDS = {
    "b": "booleans",
    "i": "integers",
    "u": "integers",
    "f": "floats",
    "c": "complex numbers",
    "U": "text",
    "S": "bytes",
    "O": "Python objects",
    "V": "raw records",
    "M": "dates",
    "m": "time spans",
}
#: Errors the zip and zlib layers raise on damaged or unusual archives.
_ARCHIVE_ERRORS = (
    zipfile.BadZipFile,
    zlib.error,
    EOFError,
    OSError,
    NotImplementedError,  # an unsupported compression method
    RuntimeError,  # an encrypted member
    ValueError,
)


class _ArchiveReader:
    """Reads the known members of one motion archive, checking each before inflating it."""

    def __init__(self, archive: zipfile.ZipFile, where: str) -> None:
        self.archive = archive
        self.where = where
        self.members = {info.filename: info for info in archive.infolist()}
        self.sizes: dict[str, int] = {}
        self.budget = MAX_MOTION_FILE_BYTES

    def has(self, key: str) -> bool:
        return self._info(key) is not None

    def _info(self, key: str) -> zipfile.ZipInfo | None:
        # np.savez writes KEY.npy; np.load also accepts a member named KEY.
        return self.members.get(f"{key}.npy") or self.members.get(key)

    def read(self, key: str, kind: str, shape: Sequence[int | str]) -> np.ndarray:
        info = self._info(key)
        if info is None:
            raise MotionFileError(f"{self.where} lacks the array {key!r}")
        if info.file_size > MAX_MOTION_ARRAY_BYTES:
            raise MotionFileError(
                f"{self.where}: {key} declares {_mib(info.file_size)} uncompressed, more than "
                f"the {_mib(MAX_MOTION_ARRAY_BYTES)} a motion array may hold "
                "(cams.constants.MAX_MOTION_ARRAY_BYTES)"
            )
        if info.file_size > self.budget:
            raise MotionFileError(
                f"{self.where}: its arrays declare more than {_mib(MAX_MOTION_FILE_BYTES)} "
                "uncompressed (cams.constants.MAX_MOTION_FILE_BYTES)"
            )
        self.budget -= info.file_size
        try:
            with self.archive.open(info) as member:
                return self._array(member, key, kind, shape)
        except MotionFileError:  # a ValueError too: not an archive error
            raise
        except _ARCHIVE_ERRORS as err:
            raise MotionFileError(f"{self.where}: cannot read {key}: {err}") from None

    def _array(self, member: IO[bytes], key: str, kind: str, shape: Sequence[int | str]) -> Any:
        fmt = np.lib.format
        prefix = member.read(fmt.MAGIC_LEN)
        if len(prefix) < fmt.MAGIC_LEN or not prefix.startswith(fmt.MAGIC_PREFIX):
            raise MotionFileError(f"{self.where}: {key} is not a .npy array (a raw zip member)")
        major = prefix[-2]
        if major not in (1, 2):
            raise MotionFileError(f"{self.where}: {key} is a .npy array of unknown version {major}")
        try:
            read_header = fmt.read_array_header_1_0 if major == 1 else fmt.read_array_header_2_0
            found, fortran, dtype = read_header(member)
        except (ValueError, TypeError, SyntaxError):  # numpy's text would advise allow_pickle
            raise MotionFileError(f"{self.where}: {key} has a damaged .npy header") from None
        if dtype.hasobject or dtype.kind not in _KINDS[kind] or dtype.fields is not None:
            got = _DTYPE_WORDS.get(dtype.kind, str(dtype))
            extra = ", which CAMS never loads" if dtype.hasobject else ""
            raise MotionFileError(
                f"{self.where}: {key} must hold {_KIND_WORDS[kind]}, got {got}{extra}"
            )
        self._check_shape(key, tuple(found), shape)
        count = math.prod(found)
        if count * dtype.itemsize > MAX_MOTION_ARRAY_BYTES:  # the header may lie about its size
            raise MotionFileError(f"{self.where}: {key} claims {_mib(count * dtype.itemsize)}")
        data = member.read(count * dtype.itemsize)
        if len(data) != count * dtype.itemsize:
            raise MotionFileError(f"{self.where}: {key} is truncated")
        array = np.frombuffer(data, dtype=dtype, count=count)  # read-only: owned by ``data``
        return array.reshape(found, order="F" if fortran else "C").copy()

    def _check_shape(self, key: str, found: tuple[int, ...], shape: Sequence[int | str]) -> None:
        ok = len(found) == len(shape)
        for size, want in zip(found, shape, strict=False):
            if isinstance(want, int):
                ok = ok and size == want
            elif want in self.sizes:
                ok = ok and size == self.sizes[want]
        if not ok:
            pretty = tuple(self.sizes.get(w, w) if isinstance(w, str) else w for w in shape)
            legend = [
                f"{self.sizes[w]} {_SIZE_NAMES.get(w, w)}"
                for w in dict.fromkeys(shape)
                if isinstance(w, str) and w in self.sizes
            ]
            text = "(" + ", ".join(str(p) for p in pretty) + ("," if len(pretty) == 1 else "") + ")"
            raise MotionFileError(
                f"{self.where}: {key} has shape {found}, expected {text}"
                + (f" ({', '.join(legend)})" if legend else "")
            )
        for size, want in zip(found, shape, strict=True):
            if isinstance(want, str) and want not in self.sizes:
                self.sizes[want] = size
        if key == "hand_pose" and found[0] > MAX_MOTION_FRAMES:
            raise MotionFileError(_too_long(self.where, found[0]))
        if key == "stage_names":
            self.sizes["S + 1"] = found[0] + 1


def _mib(size: int) -> str:
    return f"{size / 2**20:.0f} MiB" if size >= 2**20 else f"{size} bytes"


def load_motion(path: str | os.PathLike[str]) -> Motion:
    """Read a motion file (see the module docstring for what is checked, and in which order).

    Raises:
        FileNotFoundError: no file.
        MotionFileError: not a motion file, an unknown version, a missing or oversized array,
            a wrong kind, shape or value, or a motion longer than ``MAX_MOTION_FRAMES``
            (one sentence each, naming the file).
    """
    path = Path(path)
    where = os.fspath(path)
    if not path.is_file():
        raise FileNotFoundError(f"no motion file at {where!r}")
    try:
        archive = zipfile.ZipFile(path)
    except OSError as err:  # no permission, an I/O error
        raise MotionFileError(f"cannot read {where}: {err.strerror or err}") from None
    except _ARCHIVE_ERRORS:  # numpy's own message would advise allow_pickle: never here
        raise MotionFileError(
            f"{where} is not a readable .npz motion file (not a zip archive)"
        ) from None
    with archive:
        raw = _read_arrays(_ArchiveReader(archive, where))
    try:
        motion = Motion(
            hand=HandSpec(str(raw["hand_model"]), str(raw["hand_side"]), raw["hand_shape"]),
            hand_pose=raw["hand_pose"],
            wrist=raw["wrist"],
            object=_object(raw),
            part_poses=raw["part_poses"],
            joint_values=raw["joint_values"],
            joint_names=tuple(str(n) for n in raw["joint_names"]),
            stage_boundaries=raw["stage_boundaries"],
            stage_names=tuple(str(n) for n in raw["stage_names"]),
            method=str(raw.get("method", "unknown")),
            seed=int(raw.get("seed", 0)),
            cams_version=str(raw.get("cams_version", "")),
        )
    except MotionFileError as err:
        raise MotionFileError(str(err).replace("motion:", f"{where}:", 1)) from None
    except CamsError as err:  # the object's own checks: joints, parts, limits
        raise MotionFileError(f"{where} holds an inconsistent object: {err}") from None
    return motion


def _read_arrays(reader: _ArchiveReader) -> dict[str, np.ndarray]:
    where = reader.where
    fmt = reader.read("format", "text", ())
    if str(fmt) != MOTION_FORMAT:
        raise MotionFileError(f"{where} is not a CAMS motion file (format {str(fmt)!r})")
    version = int(reader.read("version", "int", ()))
    if version != MOTION_VERSION:
        raise MotionFileError(
            f"{where} is motion format version {version}; this CAMS reads version {MOTION_VERSION}"
        )
    missing = [k for k, (_, _, required) in _MEMBERS.items() if required and not reader.has(k)]
    if missing:
        raise MotionFileError(f"{where} lacks the arrays {missing}")
    raw: dict[str, np.ndarray] = {"format": fmt, "version": np.array(version)}
    for key, (kind, shape, _) in _MEMBERS.items():
        if key in raw:
            continue
        if reader.has(key):
            raw[key] = reader.read(key, kind, shape)
        elif key.startswith("object_joint_") and "N" not in reader.sizes:
            reader.sizes["N"] = 0  # an object without joints may leave them all out
    for k in range(reader.sizes["P"]):
        raw[f"object_part{k}_vertices"] = reader.read(
            f"object_part{k}_vertices", "real", (f"V{k}", 3)
        )
        raw[f"object_part{k}_faces"] = reader.read(f"object_part{k}_faces", "int", (f"F{k}", 3))
    for key, value in raw.items():
        if value.dtype.kind == "f" and not np.isfinite(value).all():
            raise MotionFileError(f"{where}: {key} holds NaN or inf values")
    _check_names(raw, reader)
    return raw


def _check_names(raw: dict[str, np.ndarray], reader: _ArchiveReader) -> None:
    """The joint members (all or none) and the face indices; the object's own constructor
    checks the rest (its category among :data:`~cams.objects.CATEGORIES`, joints, limits)."""
    where = reader.where
    joint_members = [k for k in _MEMBERS if k.startswith("object_joint_")]
    present = [k for k in joint_members if k in raw]
    if present and len(present) != len(joint_members) and reader.sizes["N"] > 0:
        missing = sorted(set(joint_members) - set(present))
        raise MotionFileError(f"{where} lacks the arrays {missing}")
    for k in range(reader.sizes["P"]):
        faces, count = raw[f"object_part{k}_faces"], len(raw[f"object_part{k}_vertices"])
        if faces.size and (faces.min() < 0 or faces.max() >= count):
            raise MotionFileError(
                f"{where}: object_part{k}_faces refers to vertices outside 0..{count - 1}"
            )


def _object(raw: dict[str, np.ndarray]) -> ArticulatedObject:
    names = [str(n) for n in raw["object_part_names"]]
    parts = tuple(
        Part(name, raw[f"object_part{k}_vertices"], raw[f"object_part{k}_faces"])
        for k, name in enumerate(names)
    )
    count = len(raw.get("object_joint_names", ()))
    joints = tuple(
        Joint(
            str(raw["object_joint_names"][i]),
            str(raw["object_joint_kinds"][i]),
            str(raw["object_joint_parents"][i]),
            str(raw["object_joint_children"][i]),
            np.array(raw["object_joint_origins"][i], dtype=np.float64),
            np.array(raw["object_joint_axes"][i], dtype=np.float64),
            float(raw["object_joint_limits"][i, 0]),
            float(raw["object_joint_limits"][i, 1]),
        )
        for i in range(count)
    )
    return ArticulatedObject(
        category=str(raw["object_category"]),
        parts=parts,
        joints=joints,
        root_pose=np.array(raw["object_root_pose"], dtype=np.float64),
        name=str(raw.get("object_name", "")),
    )


def detected_stage_names(count: int) -> tuple[str, ...]:
    """Names of ``count`` stages found in unlabelled data: the approach, then the movements in
    order (``cams.representation.stages`` finds them; the importers name their one stage)."""
    return ("approach", *(f"movement {k}" for k in range(1, count)))


# --------------------------------------------------------------------------- the hand
def hand_vertices(motion: Motion, mano_dir: str | os.PathLike[str] | None = None) -> np.ndarray:
    """(T, V, 3) float64 world hand vertices of a motion, posed by the hand model it names.

    Imports torch (the hand models are torch modules); the rest of this module does not.

    Raises:
        MotionFileError: ``hand_shape`` does not fit the hand model.
        FileNotFoundError: the motion names MANO and no MANO file is found.
    """
    return posed_hand(motion, mano_dir)[0]


def posed_hand(
    motion: Motion,
    mano_dir: str | os.PathLike[str] | None = None,
    vertex_ids: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(T, V, 3) world hand vertices and (T, 21, 3) world joints (``JOINT_NAMES_21`` order) of a
    motion, float64, posed by the hand model it names (raises as :func:`hand_vertices`).
    With ``vertex_ids`` (N,), only those vertices are skinned: (T, N, 3)."""
    vertices, joints = [], []
    for out in _posed_chunks(motion, mano_dir, vertex_ids):
        vertices.append(out.vertices.numpy())
        joints.append(out.joints.numpy())
    return np.concatenate(vertices), np.concatenate(joints)


def hand_segment_poses(
    motion: Motion, mano_dir: str | os.PathLike[str] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(T, 16, 4, 4) world pose of each of the hand's 16 segments (its joint frames, MANO
    order) and (T, V, 3) world vertices, float64 (raises as :func:`hand_vertices`)."""
    transforms, vertices = [], []
    for out in _posed_chunks(motion, mano_dir, None):
        transforms.append(out.transforms.numpy())
        vertices.append(out.vertices.numpy())
    return np.concatenate(transforms), np.concatenate(vertices)


def _posed_chunks(
    motion: Motion, mano_dir: str | os.PathLike[str] | None, vertex_ids: np.ndarray | None
) -> Iterator[Any]:
    """The motion's hand posed a chunk of frames at a time (:class:`cams.hand.HandOutput`)."""
    import torch

    from cams.hand import create_hand_model
    from cams.rotations import axis_angle_to_matrix

    hand: HandModel = create_hand_model(
        motion.hand.model, motion.hand.side, mano_dir, dtype=torch.float64
    )
    if motion.hand.shape.shape != (hand.num_betas,):
        raise MotionFileError(
            f"the motion's hand_shape has {motion.hand.shape.size} values, but the "
            f"{motion.hand.model!r} hand takes {hand.num_betas}"
        )
    shape = torch.as_tensor(motion.hand.shape, dtype=torch.float64)[None]
    pose, wrist = torch.as_tensor(motion.hand_pose), torch.as_tensor(motion.wrist)
    ids = None if vertex_ids is None else torch.as_tensor(vertex_ids, dtype=torch.int64)
    with torch.no_grad():
        rest = hand.rest(shape[0])
        for start in range(0, motion.frames, _HAND_CHUNK_FRAMES):
            stop = min(start + _HAND_CHUNK_FRAMES, motion.frames)
            if ids is None:
                yield hand(pose[start:stop], wrist[start:stop], shape.expand(stop - start, -1))
            else:
                rotations = axis_angle_to_matrix(
                    hand.finger_pose(pose[start:stop]).reshape(stop - start, -1, 3)
                )
                yield hand.pose_rotations(rotations, wrist[start:stop], rest, ids)
