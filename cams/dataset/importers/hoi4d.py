"""Import HOI4D-layout captures (leolyliu/HOI4D-Instructions) as CAMS motions.

What is read
------------
A *sequence* is a folder ``ZY2021080000*/H*/C*/N*/S*/s*/T*/`` (camera / human / category /
instance / room / layout / task) that holds an ``objpose`` folder. :func:`import_hoi4d` finds
every such folder at any depth under ``root`` (``root`` may be a sequence folder itself); it
does not descend into ``handpose``, the CAD release, or a sequence's video and segmentation
folders. The last seven folder names give the sequence's key; ``C<n>`` its category
(:data:`CATEGORY_FOLDERS`: C3 laptop, C8 bucket, C9 scissors, C11 pliers, C12 kettle; other
categories are skipped) and ``N<n>`` its CAD instance.

- ``objpose/<frame>.json``: the parts' poses in the camera frame. The frame number is the file
  stem (zero padding allowed). A dict with ``dataList`` (or ``objects``): one entry per rigid
  object or articulated part with ``label``, ``center`` {x, y, z} (metres) and ``rotation``
  {x, y, z} (radians, intrinsic Euler XYZ: ``R = Rx(x) @ Ry(y) @ Rz(z)``, scipy's
  ``from_euler("XYZ")``). ``dimensions`` is not used (the CAD mesh gives the size); a frame
  marked ``isEffective: 0`` counts as missing. The text is parsed as JSON, or else as a Python
  literal (``ast.literal_eval``); it is never evaluated as code.
- ``3Dseg/output.log`` (optional): the camera-to-world pose of each frame in open3d's
  PinholeCameraTrajectory ``.log`` text (per frame one line of three integers, then four rows of
  the 4x4 matrix); the k-th entry is frame k, as open3d reads it. Without it the camera is taken
  as fixed: the first frame's camera frame is the world (and a record says so).
- ``refinehandpose_right/<key>/<frame>.pickle``: the right hand, a pickled dict with
  ``poseCoeff`` (48: global + 15 finger axis-angles, MANO's flat-hand mean, as CAMS's
  ``hand_pose``), ``beta`` (10) and ``trans`` (3, camera frame, metres). Read with
  :func:`cams.io.unpickle.read_pickle_file` and numpy's array globals only: a pickle that names
  any other global is refused, and nothing in it runs. The tree is looked for, in this order, in
  ``root``, the folder above ``root``, the folder that holds the sequence's camera folder
  (``ZY…``) and the folder above that; in each as ``refinehandpose_right``,
  ``handpose/refinehandpose_right``, or either of these one folder down (e.g.
  ``HOI4D_Handpose/handpose/refinehandpose_right``). The first that holds ``<key>`` wins. This
  accepts the released download (annotations, hand poses and CAD side by side), a root that
  holds all three, and a single sequence folder.
- CAD models, ``HOI4D_CAD_Model_for_release/`` (``cad_root``, or found as the hand tree is, in
  the same four folders, directly or one folder down): the kettle is rigid,
  ``rigid/Kettle/<id>.obj``; the other categories are articulated,
  ``articulated/<Category>/<id>/``: ``objs/<name>_align.obj`` (each part in the canonical frame
  its pose refers to: the part meshes used here), ``objs/<name>.obj`` (the same part in the
  whole object's frame), ``result.json`` (the part tree: which ``objs`` make each part) and
  ``mobility_v2.json`` (PartNet-Mobility joints: ``joint`` "hinge", ``jointData.axis``
  ``origin`` / ``direction`` in the object's frame, ``jointData.limit`` ``a`` / ``b`` in
  degrees, ``noLimit``). ``<id>`` is the instance number, zero-padded to three digits or not.

Parts
-----
Parts are named as the built-in categories name them (laptop base / lid, bucket body / handle,
scissors and pliers lower / upper, kettle). A pose entry's ``label`` (and a part-tree node's
``name`` and ``text``) maps to a part by the keywords of :data:`PART_KEYWORDS` (lower case
substrings, the moving part's tried first, so "Buckethandle" is the handle); a part no keyword
finds takes the entries no keyword claims, in file order (for the part tree, then the
``*_align.obj`` files in name order).

Joint
-----
The hinge of ``mobility_v2.json`` is used when the frame between each part's ``<name>.obj`` and
its ``<name>_align.obj`` can be found (the same vertices, a rigid fit) and the joint explains
the part poses (within :data:`MOBILITY_TOLERANCE`): the joint value is then the angle from the
CAD model's own configuration minus the lower limit ``a``, and the limits are
``[0, b - a]``. Otherwise the revolute joint is fitted to the part poses
(:func:`~cams.dataset.importers.common.fit_revolute_joint`; its smallest value is 0, its limits
the observed range) and a record says why. The joint is found from the good frames only (a pose
interpolated part by part would not turn about the hinge). Either way the moving part's frame
is moved onto the axis (its mesh shifted to match), and its poses are rebuilt from the root
part's pose and the joint value.

Frames and time
---------------
The camera-frame poses go to the world through ``output.log``; the hand's global rotation
turns about joint 0, so its world wrist (CAMS's convention: the position of joint 0) is
``W @ (J0(beta) + trans)``, J0 the rest hand's joint 0 for the sequence's shape (the median
``beta``; with ``hand="builtin"`` the built-in hand at ``BUILTIN_STAND_IN_SHAPE``, whose
joint 0 is its origin). Then everything moves into the table frame
(:func:`~cams.dataset.importers.common.table_frame`): the root part's :data:`ROOT_UP` (HOI4D's
canonical frames are NOCS-like, +y up) on +z and the object's lowest point on z = 0 in the first
frame. HOI4D is annotated at :data:`HOI4D_FPS`; the motion is resampled from ``source_fps``
(that, by default) to CAMS's ``MOTION_FPS``, interpolating between good frames as a gap is
filled: the root part's pose (geodesic rotation, linear translation), the joint value and the
wrist linearly, the hand's joint rotations geodesically. Source frame ``k`` lands on motion
frame ``(k - first) * MOTION_FPS / source_fps``, ``first`` the first frame kept.

HOI4D has no stage labels: the motion has one stage, ``detected_stage_names(1)``, from frame 0
to the last frame; run ``cams preprocess --stages motion`` to find the stages from the object's
motion. Its name is the key's folders joined by "-", its ``method`` "hoi4d".

Missing frames
--------------
A frame is missing when its pose file or hand pickle is absent, corrupt, refused or malformed
(a ``poseCoeff`` that is not 48 numbers, a part without an entry), or the camera trajectory has
no rigid pose for it. Gaps of at most :data:`MAX_GAP_FRAMES` frames between good frames are
filled by interpolation; at a longer gap the sequence is cut, keeping its longest stretch, and
missing frames at either end are dropped. A sequence left with fewer than :data:`MIN_FRAMES`
frames is skipped. Every filled or dropped frame range, every skipped sequence and every file
not used as it should have been is one ``{"file": where, "reason": one sentence}`` record of
:attr:`Imported.skipped`; frames are written ``<sequence>:<frame>`` or ``<sequence>:<a>-<b>``,
``<sequence>`` relative to ``root``.
"""

from __future__ import annotations

import ast
import json
import math
import os
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from cams.constants import MOTION_FPS
from cams.dataset.importers.common import (
    BUILTIN_STAND_IN_SHAPE,
    FittedJoint,
    Imported,
    fit_revolute_joint,
    table_frame,
)
from cams.errors import CamsError, InvalidInputError
from cams.io.meshfile import read_mesh_file
from cams.io.unpickle import ARRAY_GLOBALS, read_pickle_file
from cams.motion import HandSpec, Motion, detected_stage_names
from cams.objects.model import CATEGORIES, ArticulatedObject, Joint, Part
from cams.rotations import (
    axis_angle_to_matrix,
    fit_rigid,
    interpolate_rotation,
    matrix_to_axis_angle,
)

__all__ = [
    "CATEGORY_FOLDERS",
    "HOI4D_FPS",
    "MAX_GAP_FRAMES",
    "MIN_FRAMES",
    "MOBILITY_TOLERANCE",
    "PART_KEYWORDS",
    "ROOT_UP",
    "import_hoi4d",
]

#: HOI4D's frame rate (utils/decode.py decodes the videos at 15 fps; the annotations follow).
HOI4D_FPS = 15.0
#: The longest run of missing frames (source frames) filled by interpolation.
MAX_GAP_FRAMES = 5
#: The fewest source frames a sequence keeps; shorter ones are skipped.
MIN_FRAMES = 10
#: The up direction of a root part's canonical frame (NOCS-like: +y up).
ROOT_UP = (0.0, 1.0, 0.0)
#: The built-in hand's shape coefficient for HOI4D's hands (MANO betas do not map onto it).
#: The largest error (metres, radians) of a mobility_v2.json joint against the part poses.
MOBILITY_TOLERANCE = (0.02, 0.2)

#: CAMS's categories by HOI4D's category folder number (``C<n>``).
CATEGORY_FOLDERS = {3: "laptop", 8: "bucket", 9: "scissors", 11: "pliers", 12: "kettle"}
#: HOI4D's category names by folder number (its README's mapping), for messages and CAD folders.
_HOI4D_NAMES = (
    "", "ToyCar", "Mug", "Laptop", "StorageFurniture", "Bottle", "Safe", "Bowl", "Bucket",
    "Scissors", "", "Pliers", "Kettle", "Knife", "TrashCan", "", "", "Lamp", "Stapler", "",
    "Chair",
)  # fmt: skip
#: Per category and part, the lower-case substrings of a label that name the part.
PART_KEYWORDS: dict[str, dict[str, tuple[str, ...]]] = {
    "laptop": {
        "lid": ("display", "screen", "lid", "monitor"),
        "base": ("base", "keyboard", "body", "laptop"),
    },
    "bucket": {"handle": ("handle",), "body": ("body", "bucket", "barrel")},
    "scissors": {"upper": ("upper", "top"), "lower": ("lower", "bottom")},
    "pliers": {"upper": ("upper", "top"), "lower": ("lower", "bottom")},
    "kettle": {"kettle": ("kettle", "body")},
}

_CAD_FOLDER = "HOI4D_CAD_Model_for_release"
_HAND_FOLDER = "refinehandpose_right"
#: Folders never searched for sequences: hand poses, CAD models, a sequence's media.
_PRUNE = frozenset(
    {"handpose", _HAND_FOLDER, "refinehandpose_left", _CAD_FOLDER, "align_rgb", "align_depth",
     "2Dseg", "3Dseg", "action"}
)  # fmt: skip
#: The six folder names after the camera folder: human, category, instance, room, layout, task.
_KEY_PATTERNS = tuple(re.compile(p) for p in (r"H\d+", r"C\d+", r"N\d+", r"S\d+", r"s\d+", r"T\d+"))
#: Size caps: a pose file or a hand pickle is a few kB, a camera log a few hundred kB.
_MAX_POSE_BYTES = 1 << 20
_MAX_HAND_BYTES = 1 << 20
_MAX_LOG_BYTES = 64 << 20
_MAX_CAD_JSON_BYTES = 4 << 20
#: A 3x3 block further than this from a rotation (entrywise) is not a camera pose.
_CAMERA_ROTATION_TOLERANCE = 1e-3


_NO_POSE = "the object pose file is missing"
_NO_HAND = "the hand pose pickle is missing"
_NO_FILES = f"{_NO_POSE}; {_NO_HAND}"


class _Skip(Exception):
    """The sequence is left out; the message is the record's reason."""


class _BadFrame(Exception):
    """A frame is missing or unusable; the message says why (the same words for every frame)."""


Record = dict[str, str]


# --------------------------------------------------------------------------- the public call
def import_hoi4d(
    root: str | os.PathLike[str],
    cad_root: str | os.PathLike[str] | None = None,
    category: str | None = None,
    hand: str = "mano",
    mano_dir: str | os.PathLike[str] | None = None,
    *,
    source_fps: float = HOI4D_FPS,
) -> Imported:
    """Every HOI4D sequence under ``root`` as a motion (see the module docstring).

    Args:
        root: a folder holding sequence folders at any depth, or one sequence folder.
        cad_root: the CAD release (``HOI4D_CAD_Model_for_release`` or a folder holding it);
            found under or beside ``root`` when None.
        category: import only this CAMS category; all five when None.
        hand: "mano" (betas as the hand shape; needs MANO, ``mano_dir`` or ``$CAMS_MANO_DIR``)
            or "builtin" (the built-in hand at ``BUILTIN_STAND_IN_SHAPE``).
        mano_dir: MANO's folder, for ``hand="mano"``.
        source_fps: the frame rate of the annotations; the motions are resampled to
            ``MOTION_FPS``.

    Returns:
        :class:`~cams.dataset.importers.common.Imported`: (name, motion) per sequence, the name
        the key's folders joined by "-", and a record per sequence, frame range or file left
        out or repaired.

    Raises:
        InvalidInputError: ``root`` or ``cad_root`` is not a folder, ``root`` holds no sequence
            (no ``objpose`` folder) or none of ``category``, or an argument is unknown.
        FileNotFoundError: ``hand="mano"`` and no MANO file is found.
    """
    import torch

    from cams.hand import create_hand_model

    top = Path(root).absolute()
    if not top.is_dir():
        raise InvalidInputError(f"the HOI4D root {os.fspath(root)!r} is not a folder")
    if category is not None and category not in CATEGORIES:
        raise InvalidInputError(f"unknown category {category!r}; CAMS knows {sorted(CATEGORIES)}")
    if hand not in ("mano", "builtin"):
        raise InvalidInputError(f"hand must be 'mano' or 'builtin', got {hand!r}")
    if not (math.isfinite(source_fps) and source_fps > 0):
        raise InvalidInputError(f"source_fps must be a positive number, got {source_fps!r}")
    cad_top = None
    if cad_root is not None:
        cad_top = Path(cad_root).absolute()
        if not cad_top.is_dir():
            raise InvalidInputError(f"the CAD root {os.fspath(cad_root)!r} is not a folder")
        if (cad_top / _CAD_FOLDER).is_dir():
            cad_top = cad_top / _CAD_FOLDER
    folders = _find_sequences(top)
    if not folders:
        raise InvalidInputError(
            f"{os.fspath(root)!r} holds no HOI4D sequence (no 'objpose' folder at any depth)"
        )
    model = create_hand_model(hand, "right", mano_dir, dtype=torch.float64)

    def rest_wrist(shape: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            joints = model.rest(torch.as_tensor(shape, dtype=torch.float64)).joints
        return np.asarray(joints[0].numpy(), dtype=np.float64)

    context = _Context(top, cad_top, hand, rest_wrist, source_fps)
    sequences: list[tuple[str, Motion]] = []
    records: list[Record] = []
    seen: list[str] = []
    for folder in folders:
        key = _sequence_key(folder)
        where = context.where(folder, key)
        if key is None:
            records.append(
                {
                    "file": where,
                    "reason": "the folder is not named like HOI4D's ZY*/H*/C*/N*/S*/s*/T*, "
                    "so its category and instance are unknown",
                }
            )
            continue
        number = int(key[2][1:])
        name = CATEGORY_FOLDERS.get(number)
        seen.append(name or f"C{number}")
        if category is not None and name != category:
            continue  # not asked for: no record
        if name is None:
            label = _HOI4D_NAMES[number] if number < len(_HOI4D_NAMES) else ""
            records.append(
                {
                    "file": where,
                    "reason": f"category C{number}{f' ({label})' if label else ''} is not one "
                    f"of CAMS's {sorted(CATEGORIES)}",
                }
            )
            continue
        notes: list[Record] = []
        try:
            motion = _import_sequence(context, folder, key, name, where, notes)
        except _Skip as skip:
            records.append({"file": where, "reason": str(skip)})
            continue
        except (CamsError, OSError, ValueError, ArithmeticError, LookupError, TypeError) as err:
            # A bad sequence never stops the import: whatever it trips over is its record.
            records.append(
                {"file": where, "reason": f"cannot be imported ({type(err).__name__}: {err})"}
            )
            continue
        records.extend(notes)
        sequences.append(("-".join(key), motion))
    if category is not None and category not in seen:
        raise InvalidInputError(
            f"{os.fspath(root)!r} holds no {category} sequence (it holds "
            f"{', '.join(sorted(set(seen))) or 'no sequence named like HOI4D'})"
        )
    # A CAD model's record comes with each of its sequences: keep the first.
    unique = list({(r["file"], r["reason"]): r for r in reversed(records)}.values())[::-1]
    return Imported(sequences=tuple(sequences), skipped=tuple(unique))


# --------------------------------------------------------------------------- finding files
@dataclass
class _Context:
    root: Path
    cad_root: Path | None
    hand: str
    rest_wrist: Callable[[np.ndarray], np.ndarray]
    source_fps: float
    _listing: dict[Path, list[Path]] = field(default_factory=dict)
    _cad: dict[tuple[str, int], _Cad | str] = field(default_factory=dict)

    def where(self, path: Path, key: tuple[str, ...] | None = None) -> str:
        """``path`` relative to the root (the key for the root itself), else absolute."""
        try:
            relative = path.relative_to(self.root)
        except ValueError:
            return path.as_posix()
        if relative == Path("."):
            return "/".join(key) if key else path.name
        return relative.as_posix()

    def anchors(self, folder: Path) -> list[Path]:
        """Where the hand tree and the CAD release are looked for (module docstring)."""
        release = folder.parents[6] if len(folder.parents) > 6 else folder
        found: list[Path] = []
        for place in (self.root, self.root.parent, release, release.parent):
            if place not in found:
                found.append(place)
        return found

    def subfolders(self, place: Path) -> list[Path]:
        if place not in self._listing:
            try:
                self._listing[place] = sorted(p for p in place.iterdir() if p.is_dir())
            except OSError:
                self._listing[place] = []
        return self._listing[place]

    def candidates(self, folder: Path, suffixes: Sequence[Path]) -> Iterator[Path]:
        """``place/suffix`` and ``place/<sub>/suffix`` for each anchor place and suffix."""
        for place in self.anchors(folder):
            for suffix in suffixes:
                yield place / suffix
            for sub in self.subfolders(place):
                for suffix in suffixes:
                    yield sub / suffix


def _find_sequences(root: Path) -> list[Path]:
    """Every folder under ``root`` (itself included) that holds an ``objpose`` folder."""
    found: list[Path] = []
    for path, folders, _ in os.walk(root):
        if "objpose" in folders:
            found.append(Path(path))
            folders[:] = []  # a sequence holds no sequence
            continue
        folders[:] = sorted(f for f in folders if f not in _PRUNE)
    return sorted(found)


def _sequence_key(folder: Path) -> tuple[str, ...] | None:
    """The last seven folder names (camera, H, C, N, S, s, T), if they are named so."""
    parts = folder.parts
    if len(parts) < 8:
        return None
    tail = parts[-6:]
    if not all(p.fullmatch(name) for p, name in zip(_KEY_PATTERNS, tail, strict=True)):
        return None
    return tuple(parts[-7:])


def _numbered(folder: Path, suffix: str) -> dict[int, Path]:
    """Files ``<number><suffix>`` in ``folder`` by frame number (the first of duplicates)."""
    out: dict[int, Path] = {}
    try:
        names = sorted(os.listdir(folder))
    except OSError:
        return out
    for name in names:
        stem, ext = os.path.splitext(name)
        if ext.lower() == suffix and re.fullmatch(r"[0-9]+", stem):
            out.setdefault(int(stem), folder / name)
    return out


def _natural(text: str) -> list[Any]:
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", text)]


# --------------------------------------------------------------------------- parts by label
def _part_of(category: str, label: str) -> str | None:
    """The part a label names by :data:`PART_KEYWORDS` (the moving part's keywords first)."""
    lowered = label.lower()
    for part, words in PART_KEYWORDS[category].items():
        if any(word in lowered for word in words):
            return part
    return None


def _assign(category: str, labels: Sequence[str], parts: Sequence[str]) -> dict[str, int]:
    """Which of ``labels`` (by index) each part takes: by keyword, then unclaimed in order."""
    chosen: dict[str, int] = {}
    unclaimed: list[int] = []
    for k, label in enumerate(labels):
        part = _part_of(category, label)
        if part is None:
            unclaimed.append(k)
        elif part in parts and part not in chosen:
            chosen[part] = k
    for part in parts:
        if part not in chosen and unclaimed:
            chosen[part] = unclaimed.pop(0)
    return chosen


@cache
def _builtin_names(category: str) -> tuple[tuple[str, ...], str | None]:
    """The built-in category's part names and its revolute joint's name."""
    from cams.objects.generators import generate

    obj = generate(category, 0)
    revolute = obj.revolute_joints
    return tuple(obj.part_names), (revolute[0].name if revolute else None)


# --------------------------------------------------------------------------- CAD models
@dataclass(frozen=True)
class _Mobility:
    """One hinge of mobility_v2.json, in the whole object's (CAD) frame."""

    origin: np.ndarray
    direction: np.ndarray
    lower: float
    upper: float | None  # None: no limit


@dataclass(frozen=True)
class _Cad:
    """One instance's parts (align frames) and what is known of its joint.

    ``align_from_cad`` maps the object's frame into each part's align frame (None: unknown);
    ``mobility`` is the hinge, or the reason it cannot be used; ``notes`` are records.
    """

    meshes: tuple[tuple[np.ndarray, np.ndarray], ...]
    align_from_cad: tuple[np.ndarray | None, ...]
    mobility: _Mobility | str | None
    notes: tuple[Record, ...]


def _child_dir(parent: Path, name: str) -> Path | None:
    """``parent/name``, matched without regard to case."""
    if (parent / name).is_dir():
        return parent / name
    try:
        for entry in sorted(parent.iterdir()):
            if entry.is_dir() and entry.name.lower() == name.lower():
                return entry
    except OSError:
        return None
    return None


def _cad_root(context: _Context, folder: Path) -> Path:
    if context.cad_root is not None:
        return context.cad_root
    for path in context.candidates(folder, [Path(_CAD_FOLDER)]):
        if path.is_dir():
            return path
    raise _Skip(
        f"no CAD models: no {_CAD_FOLDER} folder under or beside the root or the sequence's "
        "release folder (pass cad_root)"
    )


def _load_cad(context: _Context, folder: Path, category: str, instance: int) -> _Cad:
    cache_key = (category, instance)
    if cache_key not in context._cad:
        try:
            cad = _cad_root(context, folder)
            context._cad[cache_key] = _read_cad(context, cad, category, instance)
        except _Skip as skip:
            context._cad[cache_key] = str(skip)
    found = context._cad[cache_key]
    if isinstance(found, str):
        raise _Skip(found)
    return found


def _hoi4d_name(category: str) -> str:
    """HOI4D's name of a CAMS category ("Laptop"), as its CAD folders are named."""
    return next(_HOI4D_NAMES[n] for n, c in CATEGORY_FOLDERS.items() if c == category)


def _read_cad(context: _Context, cad: Path, category: str, instance: int) -> _Cad:
    label = _hoi4d_name(category)
    names, _ = _builtin_names(category)
    ids = (f"{instance:03d}", str(instance))
    if len(names) == 1:
        kind_dir = _child_dir(cad, "rigid")
        cat_dir = _child_dir(kind_dir, label) if kind_dir else None
        for stem in ids:
            path = cat_dir / f"{stem}.obj" if cat_dir else None
            if path is not None and path.is_file():
                return _Cad((_read_mesh(path),), (None,), None, ())
        raise _Skip(
            f"no CAD model rigid/{label}/{ids[0]}.obj in {context.where(cad)} for instance "
            f"N{instance}"
        )
    kind_dir = _child_dir(cad, "articulated")
    cat_dir = _child_dir(kind_dir, label) if kind_dir else None
    base = next((d for d in (_child_dir(cat_dir, s) for s in ids) if d), None) if cat_dir else None
    if base is None:
        raise _Skip(
            f"no CAD model articulated/{label}/{ids[0]}/ in {context.where(cad)} for instance "
            f"N{instance}"
        )
    notes: list[Record] = []
    objs = _objs_per_part(context, base, category, names, notes)
    meshes, frames = [], []
    for stems in objs:
        meshes.append(_merge([_read_mesh(base / "objs" / f"{s}_align.obj") for s in stems]))
        frames.append(_align_from_cad(base / "objs", stems, meshes[-1][0]))
    mobility = _read_mobility(base / "mobility_v2.json", category, names[1])
    return _Cad(tuple(meshes), tuple(frames), mobility, tuple(notes))


def _read_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    if not path.is_file():
        raise _Skip(f"the CAD part mesh {path.name} is missing from {path.parent}")
    try:
        return read_mesh_file(path)
    except CamsError as err:
        raise _Skip(f"the CAD part mesh {path.name} cannot be read: {err}") from None


def _merge(meshes: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    vertices, faces, offset = [], [], 0
    for v, f in meshes:
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    return np.concatenate(vertices), np.concatenate(faces)


def _read_json_file(path: Path, limit: int) -> Any:
    """A JSON (or Python literal) file's value; ValueError with a reason when it is not one."""
    try:
        size = path.stat().st_size
        if size > limit:
            raise ValueError(f"it is {size:,} bytes, more than the {limit:,} read")
        text = path.read_bytes().decode("utf-8", errors="replace")
    except OSError as err:
        raise ValueError(f"it cannot be read ({err.strerror or err})") from None
    try:
        return json.loads(text)
    except (ValueError, RecursionError):
        pass
    try:  # HOI4D's own reader evals the text: some files are Python dict literals
        return ast.literal_eval(text.strip())
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        raise ValueError("it is neither JSON nor a Python literal") from None


def _tree_leaves(node: Any) -> Iterator[tuple[str, list[str]]]:
    """(label, objs) of each node of result.json that lists ``objs``."""
    if isinstance(node, list):
        for item in node:
            yield from _tree_leaves(item)
    elif isinstance(node, dict):
        objs = node.get("objs")
        if isinstance(objs, list) and objs and all(isinstance(o, str) for o in objs):
            yield f"{node.get('name', '')} {node.get('text', '')}", list(objs)
        yield from _tree_leaves(node.get("children", []))


def _objs_per_part(
    context: _Context, base: Path, category: str, names: Sequence[str], notes: list[Record]
) -> list[list[str]]:
    """The ``objs`` stems that make each part: from result.json, else the align files."""
    tree_file = base / "result.json"
    problem = "is missing"
    if tree_file.is_file():
        try:
            leaves = list(_tree_leaves(_read_json_file(tree_file, _MAX_CAD_JSON_BYTES)))
            problem = "names no part's objs"
        except (ValueError, RecursionError) as err:
            leaves, problem = [], f"is unusable ({err})"
        if leaves:
            # Every leaf a keyword gives to a part joins it; a part none names takes the next
            # leaf no keyword claims.
            per: dict[str, list[str]] = {n: [] for n in names}
            unclaimed: list[list[str]] = []
            for label, objs in leaves:
                part = _part_of(category, label)
                if part is None:
                    unclaimed.append(objs)
                elif part in per:
                    per[part].extend(o for o in objs if o not in per[part])
            for name in names:
                if not per[name] and unclaimed:
                    per[name] = unclaimed.pop(0)
            if all(per.values()):
                return [per[n] for n in names]
            problem = f"gives no objs to {[n for n in names if not per[n]]}"
    stems = sorted(
        (p.name[: -len("_align.obj")] for p in (base / "objs").glob("*_align.obj")), key=_natural
    )
    if len(stems) != len(names):
        raise _Skip(
            f"cannot tell which CAD part is which: result.json {problem} and "
            f"{context.where(base / 'objs')} holds {len(stems)} *_align.obj files for "
            f"{len(names)} parts"
        )
    notes.append(
        {
            "file": context.where(tree_file),
            "reason": f"result.json {problem}: the parts {list(names)} were taken as the "
            f"*_align.obj files {stems} in name order",
        }
    )
    return [[s] for s in stems]


def _align_from_cad(objs: Path, stems: Sequence[str], aligned: np.ndarray) -> np.ndarray | None:
    """(4, 4) the rigid map from the object's frame (``<name>.obj``) into the part's align
    frame (``<name>_align.obj``), or None when the two do not hold the same vertices."""
    try:
        whole = _merge([read_mesh_file(objs / f"{s}.obj") for s in stems])[0]
    except (CamsError, OSError):
        return None
    if whole.shape != aligned.shape:
        return None
    rotation, shift = fit_rigid(whole, aligned)
    error = np.abs(whole @ rotation.T + shift - aligned).max()
    size = float(np.ptp(aligned, axis=0).max())
    if not error <= 1e-4 + 1e-3 * size:  # not rigid (rescaled, or other vertices)
        return None
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, shift
    return out


def _vector(value: Any) -> np.ndarray | None:
    try:
        out = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        return None
    return out if out.shape == (3,) and np.isfinite(out).all() else None


def _read_mobility(path: Path, category: str, child: str) -> _Mobility | str | None:
    """The hinge that moves ``child``, or why there is none to use (None: no file)."""
    if not path.is_file():
        return None
    try:
        data = _read_json_file(path, _MAX_CAD_JSON_BYTES)
    except (ValueError, RecursionError) as err:
        return str(err)
    entries = data if isinstance(data, list) else []
    hinges = [e for e in entries if isinstance(e, dict) and e.get("joint") == "hinge"]
    if len(hinges) > 1:  # several: the one whose name names the moving part
        hinges = [e for e in hinges if _part_of(category, str(e.get("name", ""))) == child]
    if len(hinges) != 1:
        return f"it lists {len(hinges) or 'no'} hinge joints for the {child}, not one"
    joint = hinges[0].get("jointData")
    axis = joint.get("axis") if isinstance(joint, dict) else None
    limit = joint.get("limit") if isinstance(joint, dict) else None
    origin = _vector(axis.get("origin")) if isinstance(axis, dict) else None
    direction = _vector(axis.get("direction")) if isinstance(axis, dict) else None
    if origin is None or direction is None or np.linalg.norm(direction) < 1e-9:
        return "its hinge has no origin and direction of three numbers"
    if not isinstance(limit, dict) or limit.get("noLimit") is True:
        return _Mobility(origin, direction / np.linalg.norm(direction), 0.0, None)
    try:
        lower, upper = math.radians(float(limit["a"])), math.radians(float(limit["b"]))
    except (KeyError, TypeError, ValueError, OverflowError):
        return "its hinge's limits a and b are not numbers"
    if not (math.isfinite(lower) and math.isfinite(upper) and lower <= upper):
        return f"its hinge's limits [{limit['a']}, {limit['b']}] are not a range"
    return _Mobility(origin, direction / np.linalg.norm(direction), lower, upper)


# --------------------------------------------------------------------------- per-frame files
def _euler_xyz(angles: np.ndarray) -> np.ndarray:
    """Intrinsic XYZ Euler angles (radians) as a rotation matrix: Rx @ Ry @ Rz."""
    axes = np.eye(3)
    rx, ry, rz = (axis_angle_to_matrix(axes[k] * angles[k]) for k in range(3))
    return np.asarray(rx @ ry @ rz)


def _xyz(value: Any, what: str) -> np.ndarray:
    if not isinstance(value, dict):
        raise _BadFrame(f"an entry's {what} is not an {{x, y, z}} dict")
    out = []
    for axis in "xyz":
        number = value.get(axis)
        if isinstance(number, bool) or not isinstance(number, int | float):
            raise _BadFrame(f"an entry's {what}.{axis} is not a number")
        out.append(float(number) if abs(number) < 1e300 else math.inf)
    array = np.array(out)
    if not np.isfinite(array).all():
        raise _BadFrame(f"an entry's {what} is not finite")
    return array


def _read_pose_frame(path: Path, category: str, names: Sequence[str]) -> np.ndarray:
    """(P, 4, 4) each part's align frame in the camera frame, from one pose file."""
    try:
        data = _read_json_file(path, _MAX_POSE_BYTES)
    except (ValueError, RecursionError) as err:
        raise _BadFrame(f"the object pose file is unusable: {err}") from None
    if not isinstance(data, dict):
        raise _BadFrame("the object pose file is not a dict")
    if data.get("isEffective", 1) in (0, False):
        raise _BadFrame("the object pose file marks the frame as not effective (isEffective 0)")
    entries = data.get("dataList", data.get("objects"))
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise _BadFrame("the object pose file has no dataList (or objects) list of entries")
    chosen = _assign(category, [str(e.get("label", "")) for e in entries], names)
    missing = [n for n in names if n not in chosen]
    if missing:
        raise _BadFrame(f"the object pose file has no entry for the {' and '.join(missing)}")
    poses = np.tile(np.eye(4), (len(names), 1, 1))
    for k, part in enumerate(names):
        entry = entries[chosen[part]]
        poses[k, :3, :3] = _euler_xyz(_xyz(entry.get("rotation"), "rotation"))
        poses[k, :3, 3] = _xyz(entry.get("center"), "center")
    return poses


def _numbers(data: dict[Any, Any], key: str, size: int) -> np.ndarray:
    if key not in data:
        raise _BadFrame(f"the hand pose pickle has no {key}")
    try:
        array = np.asarray(data[key], dtype=np.float64).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise _BadFrame(f"the hand pose pickle's {key} is not numbers") from None
    if array.size != size:
        raise _BadFrame(f"the hand pose pickle's {key} holds {array.size} values, not {size}")
    if not np.isfinite(array).all():
        raise _BadFrame(f"the hand pose pickle's {key} holds NaN or inf values")
    return array


def _read_hand_frame(path: Path, need_beta: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """poseCoeff (48), trans (3) and beta (10, or empty when not needed) of one pickle."""
    try:
        data = read_pickle_file(
            path, ARRAY_GLOBALS, what="the hand pose pickle", max_bytes=_MAX_HAND_BYTES
        )
    except CamsError as err:
        detail = str(err).removeprefix("cannot read the hand pose pickle: ")
        raise _BadFrame(f"the hand pose pickle is refused or corrupt: {detail}") from None
    if not isinstance(data, dict):
        raise _BadFrame("the hand pose pickle is not a dict")
    pose = _numbers(data, "poseCoeff", 48)
    trans = _numbers(data, "trans", 3)
    beta = _numbers(data, "beta", 10) if need_beta else np.zeros(0)
    return pose, trans, beta


def _read_camera_log(path: Path) -> list[np.ndarray | None]:
    """Each entry's camera-to-world pose (None where it is not rigid); ValueError if the file
    is not a trajectory log."""
    size = path.stat().st_size
    if size > _MAX_LOG_BYTES:
        raise ValueError(f"it is {size:,} bytes, more than the {_MAX_LOG_BYTES:,} read")
    lines = [line.split() for line in path.read_text(errors="replace").splitlines()]
    lines = [line for line in lines if line]
    if not lines or len(lines) % 5:
        raise ValueError("it is not a list of 5-line entries (3 integers, a 4x4 matrix)")
    out: list[np.ndarray | None] = []
    for start in range(0, len(lines), 5):
        header, rows = lines[start], lines[start + 1 : start + 5]
        if len(header) != 3 or not all(re.fullmatch(r"-?\d+", h) for h in header):
            raise ValueError(f"entry {start // 5} does not start with three integers")
        if len(rows) != 4 or any(len(row) != 4 for row in rows):
            raise ValueError(f"entry {start // 5} is not a 4x4 matrix")
        try:
            matrix = np.array([[float(x) for x in row] for row in rows])
        except ValueError:
            raise ValueError(f"entry {start // 5} holds a value that is not a number") from None
        out.append(_rigid(matrix))
    return out


def _rigid(matrix: np.ndarray) -> np.ndarray | None:
    """``matrix`` with its rotation re-orthonormalised (text rounds it), or None if it is
    not near a rigid pose."""
    if not np.isfinite(matrix).all() or not np.allclose(matrix[3], [0, 0, 0, 1], atol=1e-6):
        return None
    block = matrix[:3, :3]
    if np.abs(block.T @ block - np.eye(3)).max() > _CAMERA_ROTATION_TOLERANCE:
        return None
    u, _, vt = np.linalg.svd(block)
    if np.linalg.det(u @ vt) <= 0:
        return None
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = u @ vt, matrix[:3, 3]
    return out


# --------------------------------------------------------------------------- one sequence
def _import_sequence(
    context: _Context,
    folder: Path,
    key: tuple[str, ...],
    category: str,
    where: str,
    notes: list[Record],
) -> Motion:
    names, joint_name = _builtin_names(category)
    instance = int(key[3][1:])
    suffixes = [Path(_HAND_FOLDER, *key), Path("handpose", _HAND_FOLDER, *key)]
    hand_dir = next((p for p in context.candidates(folder, suffixes) if p.is_dir()), None)
    if hand_dir is None:
        raise _Skip(
            f"no right-hand poses: no {_HAND_FOLDER}/{'/'.join(key)} folder under or beside the "
            "root (many released HOI4D sequences have none)"
        )
    pose_files = _numbered(folder / "objpose", ".json")
    hand_files = _numbered(hand_dir, ".pickle")
    if not pose_files:
        raise _Skip("no object pose files (objpose/<frame>.json)")
    if not hand_files:
        raise _Skip(f"no hand pose pickles in {context.where(hand_dir)}")
    cad = _load_cad(context, folder, category, instance)
    notes.extend(cad.notes)
    cameras = _cameras(context, folder, notes)
    numbers = sorted(set(pose_files) | set(hand_files))

    # Read every frame with a file; what fails is why the frame is missing.
    problems: dict[int, str] = {}
    parts_cam: dict[int, np.ndarray] = {}
    hands: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for frame in numbers:
        found: list[str] = []
        try:
            if frame not in pose_files:
                raise _BadFrame(_NO_POSE)
            parts_cam[frame] = _read_pose_frame(pose_files[frame], category, names)
        except _BadFrame as bad:
            found.append(str(bad))
        try:
            if frame not in hand_files:
                raise _BadFrame(_NO_HAND)
            hands[frame] = _read_hand_frame(hand_files[frame], context.hand == "mano")
        except _BadFrame as bad:
            found.append(str(bad))
        if cameras is not None and (frame >= len(cameras) or cameras[frame] is None):
            found.append("the camera trajectory has no rigid pose for the frame")
        if found:
            problems[frame] = "; ".join(found)
    good = [f for f in numbers if f not in problems]
    start, stop = _longest_stretch(good)
    if stop - start + 1 < MIN_FRAMES:
        reason = f"only {stop - start + 1} usable frames in a row" if good else "no usable frame"
        raise _Skip(f"{reason}, fewer than the {MIN_FRAMES} a motion needs")
    notes.extend(_frame_records(where, numbers, start, stop, problems))
    kept = [f for f in good if start <= f <= stop]

    # World poses at the good frames: parts, hand rotations (the global one in the world), wrist.
    if context.hand == "mano":
        shape = np.median(np.stack([hands[f][2] for f in kept]), axis=0)
    else:
        shape = np.array(BUILTIN_STAND_IN_SHAPE, dtype=np.float64)
    rest_wrist = context.rest_wrist(shape)
    world = np.stack([_camera(cameras, f) for f in kept])
    parts = world[:, None] @ np.stack([parts_cam[f] for f in kept])
    pose = np.stack([hands[f][0] for f in kept]).reshape(-1, 16, 3)
    rotations = axis_angle_to_matrix(pose)
    rotations[:, 0] = world[:, :3, :3] @ rotations[:, 0]
    local_wrist = rest_wrist + np.stack([hands[f][1] for f in kept])
    wrist = np.einsum("tij,tj->ti", world[:, :3, :3], local_wrist) + world[:, :3, 3]

    # The joint, from the good frames only: an interpolated part pose would not turn about
    # the hinge (its translation follows a chord, not the arc).
    meshes = list(cad.meshes)
    joints: list[Joint] = []
    values = np.zeros((len(kept), 0))
    if len(names) == 2 and joint_name is not None:
        fitted, lower, upper = _joint(cad, parts, where, notes)
        meshes[1] = (meshes[1][0] - fitted.pivot, meshes[1][1])
        joints.append(
            Joint(
                joint_name, "revolute", names[0], names[1], fitted.origin, fitted.axis, lower, upper
            )
        )
        values = fitted.values[:, None]

    # Fill the gaps and resample to CAMS's frame rate in one pass: the root part's pose, the
    # joint value and the hand; the other part follows from the joint.
    step = context.source_fps / MOTION_FPS
    times = start + step * np.arange(math.floor((stop - start) / step + 1e-9) + 1)
    lo, hi, weight = _brackets(np.array(kept, dtype=np.float64), times)
    root = _blend_poses(parts[:, :1], lo, hi, weight)[:, 0]
    values = values[lo] + weight[:, None] * (values[hi] - values[lo])
    rotations = interpolate_rotation(rotations[lo], rotations[hi], weight[:, None])
    wrist = wrist[lo] + weight[:, None] * (wrist[hi] - wrist[lo])
    parts = root[:, None].copy()
    if joints:
        child = joints[0].origin @ _turns(joints[0].axis, values[:, 0])
        parts = np.stack([root, root @ child], axis=1)
    vertices = np.concatenate(
        [v @ pose_[:3, :3].T + pose_[:3, 3] for (v, _), pose_ in zip(meshes, parts[0], strict=True)]
    )
    table = table_frame(parts[0, 0], np.array(ROOT_UP), vertices)
    parts = table @ parts
    rotations[:, 0] = table[:3, :3] @ rotations[:, 0]
    wrist = wrist @ table[:3, :3].T + table[:3, 3]
    obj = ArticulatedObject(
        category=category,
        parts=tuple(Part(n, v, f) for n, (v, f) in zip(names, meshes, strict=True)),
        joints=tuple(joints),
        root_pose=parts[0, 0],
        name=f"hoi4d-{_hoi4d_name(category)}-{instance:03d}",
    )
    frames = len(times)
    return Motion(
        hand=HandSpec(context.hand, "right", shape),
        hand_pose=matrix_to_axis_angle(rotations).reshape(frames, 48),
        wrist=wrist,
        object=obj,
        part_poses=parts,
        joint_values=values,
        joint_names=tuple(j.name for j in joints),
        stage_boundaries=np.array([0, frames - 1]),
        stage_names=detected_stage_names(1),
        method="hoi4d",
    )


def _camera(cameras: list[np.ndarray | None] | None, frame: int) -> np.ndarray:
    """The camera-to-world pose of a good frame (the identity without a trajectory)."""
    if cameras is None:
        return np.eye(4)
    pose = cameras[frame]
    assert pose is not None  # a good frame has a camera pose
    return pose


def _cameras(
    context: _Context, folder: Path, notes: list[Record]
) -> list[np.ndarray | None] | None:
    """The camera trajectory, or None (with a record) when there is none to use."""
    log = folder / "3Dseg" / "output.log"
    where = context.where(log)
    if not log.is_file():
        notes.append(
            {
                "file": where,
                "reason": "no camera trajectory: the camera is taken as fixed, the first "
                "frame's camera frame as the world",
            }
        )
        return None
    try:
        return _read_camera_log(log)
    except (OSError, ValueError) as err:
        notes.append(
            {
                "file": where,
                "reason": f"the camera trajectory is unusable ({err}): the camera is taken as "
                "fixed, the first frame's camera frame as the world",
            }
        )
        return None


def _longest_stretch(good: Sequence[int]) -> tuple[int, int]:
    """The first and last frame of the stretch of good frames, no gap in it longer than
    ``MAX_GAP_FRAMES``, that holds the most good frames (the first such; (0, -1) if none)."""
    best, best_count = (0, -1), 0
    begin, count = None, 0
    for k, frame in enumerate(good):
        if begin is None or frame - good[k - 1] - 1 > MAX_GAP_FRAMES:
            begin, count = frame, 0
        count += 1
        if count > best_count:
            best, best_count = (begin, frame), count
    return best


def _frame_records(
    where: str, numbers: Sequence[int], start: int, stop: int, problems: dict[int, str]
) -> list[Record]:
    """One record per range of frames filled or dropped, and why. ``numbers`` are the frames
    with a file (sorted); the frames between them have neither."""
    runs: list[list[Any]] = []  # [first, last, reason or None, inside the kept stretch]
    for k, frame in enumerate(numbers):
        pieces = [(frame, frame, problems.get(frame))]
        if k and frame - numbers[k - 1] > 1:  # no file at all for the frames in between
            pieces.insert(0, (numbers[k - 1] + 1, frame - 1, _NO_FILES))
        for a, b, reason in pieces:
            inside = start <= a <= stop
            if runs and runs[-1][2:] == [reason, inside] and runs[-1][1] + 1 == a:
                runs[-1][1] = b
            else:
                runs.append([a, b, reason, inside])
    records: list[Record] = []
    for a, b, reason, inside in runs:
        frames = f"{where}:{a}" if a == b else f"{where}:{a}-{b}"
        if reason is not None:
            action = "filled by interpolation" if inside else "dropped"
            records.append({"file": frames, "reason": f"{reason}; {action}"})
        elif not inside:
            records.append(
                {
                    "file": frames,
                    "reason": f"dropped: the sequence is cut to frames {start}-{stop}, its "
                    f"longest stretch without a gap of more than {MAX_GAP_FRAMES} missing frames",
                }
            )
    return records


def _brackets(known: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each time, the indices of the known frames at or just before and after it, and the
    weight of the later one."""
    hi = np.clip(np.searchsorted(known, times - 1e-9, side="left"), 0, len(known) - 1)
    exact = np.abs(known[hi] - times) < 1e-9
    lo = np.where(exact, hi, np.maximum(hi - 1, 0))
    gap = known[hi] - known[lo]
    weight = np.where(gap > 0, (times - known[lo]) / np.where(gap > 0, gap, 1.0), 0.0)
    return lo, hi, np.clip(weight, 0.0, 1.0)


def _blend_poses(
    poses: np.ndarray, lo: np.ndarray, hi: np.ndarray, weight: np.ndarray
) -> np.ndarray:
    """(T, P, 4, 4) poses between ``poses[lo]`` and ``poses[hi]``: geodesic rotation, linear
    translation."""
    a, b = poses[lo], poses[hi]
    out = np.tile(np.eye(4), (*a.shape[:2], 1, 1))
    out[..., :3, :3] = interpolate_rotation(a[..., :3, :3], b[..., :3, :3], weight[:, None])
    out[..., :3, 3] = a[..., :3, 3] + weight[:, None, None] * (b[..., :3, 3] - a[..., :3, 3])
    return out


# --------------------------------------------------------------------------- the joint
def _joint(
    cad: _Cad, parts: np.ndarray, where: str, notes: list[Record]
) -> tuple[FittedJoint, float, float]:
    """The revolute joint (from mobility_v2.json, else fitted) and its limits."""
    problem: str
    if cad.mobility is None:
        problem = "the CAD model has no mobility_v2.json"
    elif isinstance(cad.mobility, str):
        problem = f"the CAD model's mobility_v2.json is unusable: {cad.mobility}"
    elif cad.align_from_cad[0] is None or cad.align_from_cad[1] is None:
        problem = (
            "the frame of the CAD model's mobility_v2.json is unknown (the parts' <name>.obj and "
            "<name>_align.obj do not hold the same vertices)"
        )
    else:
        found = _mobility_joint(cad.mobility, cad.align_from_cad[0], cad.align_from_cad[1], parts)
        if isinstance(found, str):
            problem = f"the CAD model's mobility_v2.json {found}"
        else:
            fitted, lower, upper, widened = found
            if widened:
                notes.append(
                    {
                        "file": where,
                        "reason": "the part poses turn the joint beyond the limits of the CAD "
                        f"model's mobility_v2.json; they were widened to [{lower:.4g}, "
                        f"{upper:.4g}] rad",
                    }
                )
            return fitted, lower, upper
    try:
        fitted = fit_revolute_joint(parts[:, 0], parts[:, 1])
    except InvalidInputError as err:
        raise _Skip(f"{problem}, and no joint can be fitted: {err}") from None
    notes.append(
        {
            "file": where,
            "reason": f"{problem}: the revolute joint was fitted to the part poses (its values "
            "start from 0 at the most closed frame)",
        }
    )
    return fitted, 0.0, max(float(fitted.values.max()), 1e-6)


def _mobility_joint(
    mobility: _Mobility, parent_from_cad: np.ndarray, child_from_cad: np.ndarray, parts: np.ndarray
) -> tuple[FittedJoint, float, float, bool] | str:
    """The hinge of mobility_v2.json as the child's joint, checked against the part poses."""
    relative = np.linalg.inv(parts[:, 0]) @ parts[:, 1]  # child align frame in parent's
    at_cad = parent_from_cad @ np.linalg.inv(child_from_cad)  # the same in the CAD model
    axis = child_from_cad[:3, :3] @ mobility.direction  # child align frame
    point = child_from_cad[:3, :3] @ mobility.origin + child_from_cad[:3, 3]
    pivot = point - (point @ axis) * axis  # the axis point nearest the child's origin
    turn = np.swapaxes(at_cad[:3, :3], -1, -2) @ relative[:, :3, :3]
    angles = matrix_to_axis_angle(turn) @ axis  # from the CAD model's configuration
    shift = np.eye(4)
    shift[:3, 3] = pivot
    origin = at_cad @ shift @ _turn(axis, mobility.lower)
    values = angles - mobility.lower
    predicted = origin @ _turns(axis, values)
    measured = relative @ shift
    moved = float(np.linalg.norm(predicted[:, :3, 3] - measured[:, :3, 3], axis=-1).max())
    off = np.swapaxes(predicted[:, :3, :3], -1, -2) @ measured[:, :3, :3]
    twisted = float(np.linalg.norm(matrix_to_axis_angle(off), axis=-1).max())
    if moved > MOBILITY_TOLERANCE[0] or twisted > MOBILITY_TOLERANCE[1]:
        return f"does not fit the part poses (off by {moved:.3g} m and {twisted:.3g} rad)"
    if mobility.upper is None:
        lower, upper = float(values.min()), float(values.max())
        widened = False
    else:
        lower, upper = 0.0, mobility.upper - mobility.lower
        widened = bool(values.min() < lower - 1e-3 or values.max() > upper + 1e-3)
        lower, upper = min(lower, float(values.min())), max(upper, float(values.max()))
    return FittedJoint(origin=origin, axis=axis, values=values, pivot=pivot), lower, upper, widened


def _turn(axis: np.ndarray, angle: float) -> np.ndarray:
    return _turns(axis, np.array([angle]))[0]


def _turns(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    out = np.tile(np.eye(4), (len(angles), 1, 1))
    out[:, :3, :3] = axis_angle_to_matrix(angles[:, None] * axis)
    return out
