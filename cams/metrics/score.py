"""Scoring motion files: one score per file, then means per method and category."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from cams.errors import CamsError
from cams.metrics.params import ScoreParams
from cams.metrics.physics import score_sequence

__all__ = ["FileScore", "default_workers", "expand", "score_file", "score_files", "summarize"]


@dataclass(frozen=True)
class FileScore:
    """The scores of one motion file (``art`` is None for rigid objects)."""

    file: str
    method: str
    category: str
    pen_percent: float
    mov: float
    art: float | None
    max_depth_mm: float
    contact_ratio: float


def score_file(
    path: str | os.PathLike[str],
    params: ScoreParams | None = None,
    mano_dir: str | os.PathLike[str] | None = None,
) -> FileScore:
    """Score one motion file."""
    from cams.motion import hand_vertices, load_motion

    motion = load_motion(path)
    score = score_sequence(
        motion.object,
        hand_vertices(motion, mano_dir),
        motion.part_poses,
        motion.joint_values,
        motion.joint_names,
        params,
    )
    return FileScore(
        file=os.fspath(path),
        method=motion.method,
        category=motion.object.category,
        pen_percent=score.pen_percent,
        mov=score.mov,
        art=score.art,
        max_depth_mm=score.max_depth_mm,
        contact_ratio=score.contact_ratio,
    )


def _worker(args: tuple[str, ScoreParams, str | None, bool]) -> FileScore | tuple[str, str]:
    path, params, mano_dir, single_thread = args
    if single_thread:  # one engine thread per worker process: the processes fill the cores
        from cams.geometry import set_num_threads

        set_num_threads(1)
    try:
        return score_file(path, params, mano_dir)
    except (CamsError, OSError) as err:
        return (path, str(err))


def score_files(
    paths: Sequence[str | os.PathLike[str]],
    params: ScoreParams | None = None,
    mano_dir: str | os.PathLike[str] | None = None,
    workers: int = 1,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Score many files (in ``workers`` processes); bad files are reported, not fatal.

    Returns the report :func:`summarize` builds.
    """
    params = params or ScoreParams()
    jobs = [
        (os.fspath(p), params, None if mano_dir is None else os.fspath(mano_dir), workers > 1)
        for p in paths
    ]
    results: list[FileScore | tuple[str, str]] = []
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            results.append(_worker(job))
            if progress:
                progress(job[0])
    else:
        # "spawn": the engine's and torch's thread pools do not survive a fork.
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
            for job, result in zip(jobs, pool.map(_worker, jobs), strict=True):
                results.append(result)
                if progress:
                    progress(job[0])
    scores = [r for r in results if isinstance(r, FileScore)]
    errors = [{"file": r[0], "message": r[1]} for r in results if not isinstance(r, FileScore)]
    return summarize(scores, errors)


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
    return out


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
        "per_file": [asdict(s) for s in scores],
        "errors": list(errors or []),
    }


def default_workers() -> int:
    """The cores this process may use."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def expand(paths: Sequence[Path]) -> list[Path]:
    """Files given directly, plus the ``*.npz`` inside given folders (sorted)."""
    out: list[Path] = []
    for path in paths:
        out += sorted(path.glob("*.npz")) if path.is_dir() else [path]
    return out
