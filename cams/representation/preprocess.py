"""Motion files -> one training file (npz, no pickle): the representation of every sequence.

The file holds, for N sequences of one category with S stages and P parts (shapes below), the
arrays of :class:`~cams.representation.sequence.SequenceRepresentation` stacked on a first
axis, the condition's surface points once per instance, and ``manifest`` (UTF-8 JSON as a
uint8 array): the format, the category, stage and part names, the parameters, the files used
(with their dataset split and grasp mode when a dataset's ``manifest.json`` names them) and
those skipped, with why.

=================  ===========================  ==========================================
array              shape                        what
=================  ===========================  ==========================================
targets            (N, S + 1, P, 5, 7)          flag, NPCS position, normal per transition
target_positions   (N, S + 1, P, 5, 3)          the targets in the part frames (metres)
even_times         (L,)                         evenly spaced normalised sample times
random_times       (N, S, L)                    random normalised sample times
even_start, ...    (N, S, P, L, 5, 15)          embeddings (even/random x start/end)
even_contact, ...  (N, S, P, L, 5)              flags f_c, f_n (even/random)
goals              (N, S + 1, P, 9)             part poses at the transitions (6D + t)
start_hand         (N, 54)                      H0 (6D rotation, wrist, finger pose)
hand_shape         (N, B)                       the hand's shape coefficients
stage_frames       (N, S)                       frames per stage
frame_hands        (N, F, 54)                   the hand at every frame, in the goals' frame
frame_parts        (N, F, P, 9)                 the parts' poses at every frame (6D + t), ditto
frame_count        (N,)                         frames of each sequence (F: the longest; the
                                                rest repeat their last frame)
instance           (N,)                         row of ``points`` / ``npcs_*`` it shows
points             (I, P, M, 6)                 surface points (NPCS) and normals
npcs_lower/upper   (I, P, 3)                    each part's normalisation (metres)
=================  ===========================  ==========================================
"""

from __future__ import annotations

import json
import os
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cams import __version__
from cams.constants import (
    REPRESENTATION_CONTACT_DISTANCE,
    REPRESENTATION_NEAR_DISTANCE,
    REPRESENTATION_SURFACE_POINTS,
    REPRESENTATION_TARGET_SPREAD,
    REPRESENTATION_TIME_SAMPLES,
)
from cams.errors import InvalidInputError, MotionFileError
from cams.motion import Motion, load_motion

#: Suffixes of the released CAMS meta files (``torch.save`` archives).
_META_SUFFIXES = (".torch", ".pt")

__all__ = [
    "PREPROCESS_FORMAT",
    "PREPROCESS_VERSION",
    "Found",
    "describe",
    "find_motions",
    "preprocess",
    "read_training_file",
]

PREPROCESS_FORMAT = "cams-representation"
PREPROCESS_VERSION = 2

#: Arrays of one sequence, stacked over the file's sequences.
_PER_SEQUENCE = (
    "targets", "target_positions", "random_times", "even_start", "even_end", "random_start",
    "random_end", "even_contact", "even_near", "random_contact", "random_near", "goals",
    "start_hand", "hand_shape", "stage_frames",
)  # fmt: skip


#: Arrays of every frame of one sequence, padded to the longest sequence.
_PER_FRAME = ("frame_hands", "frame_parts")


def _pad_frames(values: np.ndarray, frames: int) -> np.ndarray:
    """``values`` (F, ...) made ``frames`` long by repeating its last frame."""
    return np.concatenate([values, np.repeat(values[-1:], frames - len(values), axis=0)])


#: One sequence to represent: a motion file, or an imported (name, motion).
Item = Path | tuple[str, Motion]


@dataclass(frozen=True)
class Found:
    """What the paths given hold: motion files, imported sequences, and what a dataset says.

    Attributes:
        files: the motion files, sorted.
        labels: per file name, what a dataset's ``manifest.json`` records (split, mode,
            instance), where one does.
        imported: (name, motion) per sequence read by an importer (HOI4D, released meta).
        skipped: what the importers left out: ``{"file", "reason"}`` each.
    """

    files: tuple[Path, ...]
    labels: dict[str, dict[str, Any]]
    imported: tuple[tuple[str, Motion], ...] = ()
    skipped: tuple[dict[str, str], ...] = ()

    @property
    def items(self) -> list[Item]:
        return [*self.files, *self.imported]


def _name(item: Item) -> str:
    return item.name if isinstance(item, Path) else item[0]


def _motion(item: Item) -> Motion:
    return load_motion(item) if isinstance(item, Path) else item[1]


def find_motions(
    paths: Sequence[str | os.PathLike[str]],
    hand: str = "mano",
    mano_dir: str | os.PathLike[str] | None = None,
) -> Found:
    """The sequences among ``paths``, each a file or a folder:

    - motion files (``*.npz``; a folder's top level), with the labels of a built-in dataset's
      ``manifest.json`` beside them;
    - a released CAMS meta file (``*.torch`` / ``*.pt``; or a folder of them), imported;
    - a folder in the HOI4D layout (``objpose`` folders at any depth), imported.

    Imported sequences drive ``hand`` ("mano", which needs MANO, or "builtin" standing in).

    Raises:
        InvalidInputError: a path that does not exist, or no sequence at all.
    """
    from cams.dataset.importers import import_hoi4d, import_released

    files: set[Path] = set()
    labels: dict[str, dict[str, Any]] = {}
    imported: list[tuple[str, Motion]] = []
    skipped: list[dict[str, str]] = []
    for given in paths:
        path = Path(given)
        if path.is_dir():
            motions = [p for p in path.glob("*.npz") if p.is_file()]
            metas = sorted(p for p in path.iterdir() if p.suffix in _META_SUFFIXES and p.is_file())
            files.update(motions)
            manifest = path / "manifest.json"
            if manifest.is_file():
                labels.update(_dataset_labels(manifest))
            found = [import_released(p, hand=hand, mano_dir=mano_dir) for p in metas]
            if not motions and not metas and next(path.rglob("objpose"), None) is not None:
                found.append(import_hoi4d(path, hand=hand, mano_dir=mano_dir))
        elif path.is_file():
            if path.suffix in _META_SUFFIXES:
                found = [import_released(path, hand=hand, mano_dir=mano_dir)]
            else:
                files.add(path)
                found = []
        else:
            raise InvalidInputError(f"{str(path)!r} does not exist")
        for result in found:
            imported.extend(result.sequences)
            skipped.extend(result.skipped)
    if not files and not imported:
        shown = ", ".join(repr(str(p)) for p in paths)
        why = f" ({skipped[0]['file']}: {skipped[0]['reason']})" if skipped else ""
        raise InvalidInputError(
            f"no motion files (*.npz), released meta files (*.torch) or HOI4D sequences in "
            f"{shown}{why}"
        )
    return Found(tuple(sorted(files)), labels, tuple(imported), tuple(skipped))


def _dataset_labels(manifest: Path) -> dict[str, dict[str, Any]]:
    """File name -> split, mode and instance, from a built-in dataset's manifest (none if the
    file is not one)."""
    try:
        document = json.loads(manifest.read_text(encoding="utf-8"))
        records = document["sequences"]
        return {
            r["file"]: {"split": r["split"], "mode": r["mode"], "instance": r["instance"]}
            for r in records
        }
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def _sequence_seed(seed: int, name: str) -> np.random.SeedSequence:
    return np.random.SeedSequence([seed, zlib.crc32(name.encode())])


def _represent_file(item: Item, seed: int, mano_dir: str | None, stages: str) -> dict[str, Any]:
    """One sequence's arrays and facts (the worker job); a bad one answers why, not arrays."""
    from cams.representation.sequence import hands_in_frame, poses_in_frame, represent_motion

    name = _name(item)
    try:
        motion = _motion(item)
        rep = represent_motion(motion, _sequence_seed(seed, name), mano_dir=mano_dir, stages=stages)
    except (MotionFileError, InvalidInputError, FileNotFoundError, OSError) as err:
        return {"file": name, "skipped": str(err)}
    obj = motion.object
    first = motion.part_poses[0, 0]  # the goals' frame (planner_condition)
    arrays = {
        "targets": rep.targets.packed(),
        "target_positions": rep.targets.positions,
        "random_times": rep.random_times,
        "even_start": rep.even_start,
        "even_end": rep.even_end,
        "random_start": rep.random_start,
        "random_end": rep.random_end,
        "even_contact": rep.even_contact,
        "even_near": rep.even_near,
        "random_contact": rep.random_contact,
        "random_near": rep.random_near,
        "goals": rep.goals,
        "start_hand": rep.start_hand,
        "hand_shape": motion.hand.shape,
        "stage_frames": rep.stage_frames,
        # The whole motion, for the baselines (cams.baselines), which learn hands, not embeddings.
        "frame_hands": hands_in_frame(first, motion.hand_pose, motion.wrist),
        "frame_parts": poses_in_frame(first, motion.part_poses),
    }
    return {
        "file": name,
        "category": obj.category,
        "hand": f"{motion.hand.model} {motion.hand.side}",
        "stages": list(rep.stage_names),
        "parts": obj.part_names,
        # The instance, by its geometry: sequences of one shape share their surface points.
        "shape_key": zlib.crc32(
            b"".join(p.vertices.tobytes() + p.faces.tobytes() for p in obj.parts)
        ),
        "object": obj,
        "arrays": arrays,
    }


def _headers(found: Found) -> tuple[list[tuple[Item, dict[str, Any]]], list[dict[str, str]]]:
    """Each readable sequence's category, hand and stage layout; the unreadable ones (and what
    the importers skipped), with why."""
    readable: list[tuple[Item, dict[str, Any]]] = []
    unreadable = list(found.skipped)
    for item in found.items:
        try:
            motion = _motion(item)
        except (MotionFileError, OSError) as err:
            unreadable.append({"file": _name(item), "reason": str(err)})
            continue
        header = {
            "category": motion.object.category,
            "hand": f"{motion.hand.model} {motion.hand.side}",
            "stages": list(motion.stage_names),
        }
        readable.append((item, header))
    return readable, unreadable


def describe(found: Found) -> dict[str, Any]:
    """What :func:`preprocess` would find: the number of motion files and of imported
    sequences, the sequences per (category, hand, stages), the unreadable ones with why."""
    readable, unreadable = _headers(found)
    groups: dict[str, int] = {}
    for _, header in readable:
        key = f"{header['category']} | {header['hand']} | {' > '.join(header['stages'])}"
        groups[key] = groups.get(key, 0) + 1
    return {
        "files": len(found.files),
        "imported": len(found.imported),
        "groups": groups,
        "unreadable": unreadable,
    }


def preprocess(
    found: Found,
    out: str | os.PathLike[str],
    seed: int = 0,
    workers: int | None = None,
    mano_dir: str | os.PathLike[str] | None = None,
    progress: Callable[[str], None] | None = None,
    stages: str = "labels",
    category: str | None = None,
    planned: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Represent every motion of ``found`` and write the training file ``out`` (atomically).

    Files that cannot be read or posed are skipped and recorded. The rest must share one
    category, hand model and stage layout, and their hand model must be at hand. ``stages``:
    "labels" (the motions' own) or "motion" (found from the object's motion; a sequence where
    another number of stages than in the first is found is skipped).

    Returns:
        the manifest written.

    Raises:
        InvalidInputError: mixed categories, hands or stage layouts, an unavailable hand
            model, or no usable file.
        OutputFileError: ``out`` cannot be written.
    """
    import functools

    from cams.io.atomic import atomic_write
    from cams.jobs import run_jobs
    from cams.representation.sequence import surface_condition

    readable, skipped = _headers(found)
    if category is not None:
        readable = [(item, header) for item, header in readable if header["category"] == category]
        if not readable:
            raise InvalidInputError(f"no {category} motion among the files given")
    if not readable:
        reasons = "; ".join(f"{s['file']}: {s['reason']}" for s in skipped[:3])
        raise InvalidInputError(f"no motion file could be read ({reasons})")
    if stages not in ("labels", "motion"):
        raise InvalidInputError(f"stages must be 'labels' or 'motion', got {stages!r}")
    _check_alike([header for _, header in readable], check_stages=stages == "labels")
    where = None if mano_dir is None else os.fspath(mano_dir)
    _check_hand(readable[0][1]["hand"], where)
    items = [item for item, _ in readable]
    if planned is not None:
        planned(len(items))
    job = functools.partial(_represent_file, seed=seed, mano_dir=where, stages=stages)
    results = run_jobs(job, items, workers, progress, label=_name)
    used: list[dict[str, Any]] = []
    for item, outcome in zip(items, results.outcomes, strict=True):
        if not isinstance(outcome, dict):  # a job that raised: say why, go on
            skipped.append({"file": _name(item), "reason": str(outcome.message)})
        elif "skipped" in outcome:
            skipped.append({"file": _name(item), "reason": outcome["skipped"]})
        elif used and len(outcome["stages"]) != len(used[0]["stages"]):
            here, there = len(outcome["stages"]), len(used[0]["stages"])
            reason = f"{here} stages found where the first sequence had {there}"
            skipped.append({"file": _name(item), "reason": reason})
        else:
            used.append(outcome)
    if not used:
        reasons = "; ".join(f"{s['file']}: {s['reason']}" for s in skipped[:3])
        raise InvalidInputError(f"no motion could be represented ({reasons})")
    shapes: dict[int, int] = {}
    for record in used:
        shapes.setdefault(record["shape_key"], len(shapes))
    objects = {record["shape_key"]: record["object"] for record in used}
    points = np.stack(
        [
            surface_condition(objects[key], _sequence_seed(seed, f"instance {row}"))
            for key, row in shapes.items()
        ]
    )
    arrays: dict[str, np.ndarray] = {
        name: np.stack([record["arrays"][name] for record in used]) for name in _PER_SEQUENCE
    }
    counts = [len(record["arrays"]["frame_hands"]) for record in used]
    for name in _PER_FRAME:
        arrays[name] = np.stack(
            [_pad_frames(record["arrays"][name], max(counts)) for record in used]
        )
    arrays["frame_count"] = np.array(counts)
    arrays["even_times"] = np.linspace(0.0, 1.0, REPRESENTATION_TIME_SAMPLES)
    arrays["instance"] = np.array([shapes[record["shape_key"]] for record in used])
    arrays["points"] = points.astype(np.float32)
    arrays["npcs_lower"] = np.stack(
        [np.stack([p.normalization.lower for p in objects[k].parts]) for k in shapes]
    )
    arrays["npcs_upper"] = np.stack(
        [np.stack([p.normalization.upper for p in objects[k].parts]) for k in shapes]
    )
    first = used[0]
    manifest = {
        "format": PREPROCESS_FORMAT,
        "version": PREPROCESS_VERSION,
        "cams_version": __version__,
        "category": first["category"],
        "hand": first["hand"],
        "stages": first["stages"],
        "parts": first["parts"],
        "parameters": {
            "seed": seed,
            "time_samples": REPRESENTATION_TIME_SAMPLES,
            "surface_points": REPRESENTATION_SURFACE_POINTS,
            "contact_distance": REPRESENTATION_CONTACT_DISTANCE,
            "near_distance": REPRESENTATION_NEAR_DISTANCE,
            "target_spread": REPRESENTATION_TARGET_SPREAD,
            "stages": stages,
        },
        "sequences": [
            {"file": record["file"], **found.labels.get(record["file"], {})} for record in used
        ],
        "skipped": skipped,
    }
    arrays["manifest"] = np.frombuffer(json.dumps(manifest, indent=1).encode(), dtype=np.uint8)
    with atomic_write(out) as f:
        np.savez_compressed(f, **arrays)  # type: ignore[arg-type]
    return manifest


def _check_alike(headers: list[dict[str, Any]], check_stages: bool) -> None:
    """One category, one hand, one stage layout: the planner learns one of each at a time."""
    keys = [("category", "categories"), ("hand", "hands")]
    if check_stages:
        keys.append(("stages", "stage layouts"))
    for key, what in keys:
        values = sorted({json.dumps(header[key]) for header in headers})
        if len(values) > 1:
            shown = " and ".join(values[:3])
            raise InvalidInputError(
                f"the motion files mix {what} ({shown}); preprocess one kind at a time"
            )


def _check_hand(hand: str, mano_dir: str | None) -> None:
    """The hand model the motions name can be loaded (MANO is the user's own file)."""
    from cams.hand import create_hand_model

    kind, side = hand.split()
    try:
        create_hand_model(kind, side, mano_dir)
    except FileNotFoundError as err:
        raise InvalidInputError(
            f"the motions use the {kind} hand, which is not available here ({err}); "
            "give --mano-dir or set CAMS_MANO_DIR"
        ) from None


def read_training_file(
    path: str | os.PathLike[str], manifest_only: bool = False
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and the manifest of a file :func:`preprocess` wrote (no pickle is read);
    with ``manifest_only`` no array is inflated but the manifest (the arrays come back empty).

    Raises:
        InvalidInputError: the file is not such a file.
    """
    try:
        with np.load(path, allow_pickle=False) as archive:
            names = ["manifest"] if manifest_only else archive.files
            arrays = {name: archive[name] for name in names}
        manifest = json.loads(arrays.pop("manifest").tobytes().decode())
    except (OSError, ValueError, KeyError, zlib.error) as err:
        raise InvalidInputError(f"{os.fspath(path)!r} is not a CAMS training file: {err}") from None
    if manifest.get("format") != PREPROCESS_FORMAT:
        raise InvalidInputError(f"{os.fspath(path)!r} is not a CAMS training file")
    return arrays, manifest
