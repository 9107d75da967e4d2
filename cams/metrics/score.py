"""Scoring motion files: one score per file, then means per method and category."""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cams.errors import MotionFileError
from cams.jobs import run_jobs
from cams.metrics.params import ScoreParams
from cams.metrics.physics import score_sequence

if TYPE_CHECKING:
    from cams.simulation import SimSettings

__all__ = ["FileScore", "expand", "score_file", "score_files", "summarize"]


@dataclass(frozen=True)
class FileScore:
    """The scores of one motion file (``art`` is None for rigid objects; ``sim`` is the
    simulated replay's measures, :meth:`cams.simulation.SimResult.to_json`, when asked for)."""

    file: str
    method: str
    category: str
    pen_percent: float
    mov: float
    art: float | None
    max_depth_mm: float
    contact_ratio: float
    sim: dict[str, Any] | None = None


def score_file(
    path: str | os.PathLike[str],
    params: ScoreParams | None = None,
    mano_dir: str | os.PathLike[str] | None = None,
    sim: SimSettings | None = None,
) -> FileScore:
    """Score one motion file; with ``sim``, also replay it in the physics simulator
    (:func:`cams.simulation.simulate_motion`).

    Raises:
        FileNotFoundError: no file (or, for a MANO motion, no MANO model file).
        MotionFileError: the file is not a valid motion (the message names it).
        InvalidMeshError: with ``sim``, a part cannot be decomposed (the message names it).
        SimulationUnavailableError: with ``sim``, MuJoCo or CoACD is not installed.
    """
    from cams.motion import hand_vertices, load_motion

    where = os.fspath(path)
    motion = load_motion(path)
    try:
        vertices = hand_vertices(motion, mano_dir)
    except MotionFileError as err:  # the hand does not fit: say which file
        raise MotionFileError(f"{where}: {err}") from None
    score = score_sequence(
        motion.object,
        vertices,
        motion.part_poses,
        motion.joint_values,
        motion.joint_names,
        params,
    )
    replay = None
    if sim is not None:
        from cams.errors import InvalidMeshError
        from cams.simulation import simulate_motion

        try:
            replay = simulate_motion(motion, sim, mano_dir).to_json()
        except InvalidMeshError as err:
            raise InvalidMeshError(f"{where}: {err}") from None
    return FileScore(
        file=where,
        method=motion.method,
        category=motion.object.category,
        pen_percent=score.pen_percent,
        mov=score.mov,
        art=score.art,
        max_depth_mm=score.max_depth_mm,
        contact_ratio=score.contact_ratio,
        sim=replay,
    )


def score_files(
    paths: Sequence[str | os.PathLike[str]],
    params: ScoreParams | None = None,
    mano_dir: str | os.PathLike[str] | None = None,
    workers: int | None = 1,
    progress: Callable[[str], None] | None = None,
    sim: SimSettings | None = None,
) -> dict[str, Any]:
    """Score many files in worker processes (:func:`cams.jobs.run_jobs`), each also replayed
    in the physics simulator with ``sim``.

    A file that fails, for any reason, is reported in ``errors`` and the others are scored.

    Args:
        paths: motion files, each scored once (see :func:`expand` for folders and duplicates).
        params: the thresholds; the paper's by default.
        mano_dir: where MANO is, for motions that name it.
        workers: processes; ``None`` or 0 for one per core (capped at the cores and files).
        progress: called with each file's name when it is done.

    Returns:
        the report :func:`summarize` builds.
    """
    job = functools.partial(
        score_file,
        params=params or ScoreParams(),
        mano_dir=None if mano_dir is None else os.fspath(mano_dir),
        sim=sim,
    )
    results = run_jobs(job, [os.fspath(p) for p in paths], workers, progress)
    errors = [{"file": e.item, "message": e.message} for e in results.errors]
    return summarize(results.values, errors)


def _mean(values: list[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return sum(present) / len(present) if present else None


def _group(scores: list[FileScore]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for method in sorted({s.method for s in scores}):
        mine = [s for s in scores if s.method == method]
        out[method] = {
            "pen_percent": _mean([s.pen_percent for s in mine]),
            "mov": _mean([s.mov for s in mine]),
            "art": _mean([s.art for s in mine]),
            "sequences": len(mine),
        }
        replays = [s.sim for s in mine if s.sim is not None]
        if replays:
            out[method]["sim_success"] = _mean([float(r["success"]) for r in replays])
            # The worst stage end of each sequence (rigid objects have no joint errors).
            for key, field in (
                ("sim_joint_error", "joint_errors"),
                ("sim_root_position_error", "root_position_errors"),
                ("sim_root_rotation_error", "root_rotation_errors"),
            ):
                out[method][key] = _mean([max(r[field]) if r[field] else None for r in replays])
            out[method]["sim_max_joint_error"] = _mean([r["max_joint_error"] for r in replays])
            out[method]["sim_approach_displacement"] = _mean(
                [r["approach_displacement"] for r in replays]
            )
    return out


def _row(score: FileScore) -> dict[str, Any]:
    """A file's scores as JSON; ``sim`` only when the file was replayed."""
    row = asdict(score)
    if row["sim"] is None:
        del row["sim"]
    return row


def summarize(
    scores: list[FileScore], errors: list[dict[str, str]] | None = None
) -> dict[str, Any]:
    """The report: overall and per-category means per method, every file, every error."""
    return {
        "overall": _group(scores),
        "per_category": {
            category: _group([s for s in scores if s.category == category])
            for category in sorted({s.category for s in scores})
        },
        "per_file": [_row(s) for s in scores],
        "errors": list(errors or []),
    }


def expand(paths: Sequence[str | os.PathLike[str]]) -> tuple[list[Path], list[str]]:
    """The motion files named: files as given, plus the ``*.npz`` inside given folders (sorted).

    Each file counts once, however it was reached (twice on the command line, directly and
    through its folder, through another spelling of its path or a symbolic link): the first
    spelling is kept.

    Returns:
        the files, and one sentence for each folder that holds no ``.npz`` file.
    """
    files: list[Path] = []
    empty: list[str] = []
    seen: set[str] = set()
    for given in map(Path, paths):
        found = sorted(given.glob("*.npz")) if given.is_dir() else [given]
        if given.is_dir() and not found:
            empty.append(f"{os.fspath(given)} holds no motion files (*.npz)")
        for path in found:
            key = os.path.realpath(path)
            if key not in seen:
                seen.add(key)
                files.append(path)
    return files, empty
