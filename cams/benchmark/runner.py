"""The paper's comparison: every method on every test instance, scored, resumable.

A benchmark is a list of :class:`Case` (a category's test instance) taken from the built-in
dataset's test split or from a dataset folder's manifest; each case is one job that runs every
method on it with :func:`cams.synthesis.synthesize_methods` (which shares the planner's samples
and CAMS's motions among the methods), writes each sample's motion file under
``OUT/motions`` and its scores in ``OUT/cases/<case>.json`` last, so that a case whose scores
are there is done and a stopped run goes on where it stopped. The ground truth (GT) row scores
a dataset folder's own test sequences of those instances.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cams.errors import InvalidInputError

__all__ = [
    "BENCHMARK_METHODS",
    "Case",
    "builtin_cases",
    "check_checkpoints",
    "dataset_cases",
    "run_benchmark",
    "run_case",
]

#: The paper's Table 2 rows after GT, in its order.
BENCHMARK_METHODS = (
    "cams", "cams-", "grasptta", "grasptta-opt", "manipnet", "manipnet-opt",
)  # fmt: skip


@dataclass(frozen=True)
class Case:
    """One test instance: ``category:seed``, with its demonstrations (GT) where known."""

    category: str
    instance: int
    demonstrations: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        return f"{self.category}-{self.instance}"


def builtin_cases(categories: Sequence[str], instances: int | None = None) -> list[Case]:
    """The default built-in dataset's test instances (``cams dataset make --seed 0``): the
    first ``instances`` of each category (all ten if None)."""
    from cams.constants import (
        DATASET_SEQUENCES,
        DATASET_TEST_INSTANCES,
        DATASET_TRAIN_INSTANCES,
    )
    from cams.dataset.storage import DatasetParameters, plan_dataset

    cases = []
    for category in categories:
        params = DatasetParameters(
            (category,), DATASET_TRAIN_INSTANCES, DATASET_TEST_INSTANCES, DATASET_SEQUENCES
        )
        seeds = dict.fromkeys(s.instance for s in plan_dataset(params) if s.split == "test")
        cases += [Case(category, seed) for seed in list(seeds)[:instances]]
    return cases


def dataset_cases(
    folders: Sequence[str | os.PathLike[str]],
    categories: Sequence[str],
    instances: int | None = None,
) -> list[Case]:
    """The test instances of dataset folders (``manifest.json`` of ``cams dataset make``),
    each with its test sequences as the GT.

    Raises:
        InvalidInputError: a folder that is not a dataset, or no test sequence in them.
    """
    from cams.dataset.storage import read_manifest

    found: dict[tuple[str, int], list[str]] = {}
    for folder in folders:
        try:
            manifest = read_manifest(folder)
        except FileNotFoundError:
            raise InvalidInputError(
                f"{os.fspath(folder)!r} is not a dataset folder (no manifest.json)"
            ) from None
        for record in manifest.get("sequences", []):
            if record.get("split") == "test" and record.get("category") in categories:
                key = (str(record["category"]), int(record["instance"]))
                found.setdefault(key, []).append(os.fspath(Path(folder) / record["file"]))
    if not found:
        shown = ", ".join(repr(os.fspath(f)) for f in folders)
        raise InvalidInputError(f"no test-split sequence of {', '.join(categories)} in {shown}")
    cases = []
    for category in categories:
        keys = [k for k in found if k[0] == category][:instances]
        cases += [Case(c, i, tuple(sorted(found[(c, i)]))) for c, i in keys]
    return cases


def check_checkpoints(categories: Sequence[str], methods: Sequence[str], hand: str) -> None:
    """Every network the methods need for the categories is there (one sentence if not).

    Raises:
        ModelFileError: a planner or a baseline is missing or does not fit.
    """
    from cams.baselines.grasptta import load_grasptta
    from cams.baselines.manipnet import load_manipnet
    from cams.planner.checkpoint import load_planner

    for category in categories:
        if set(methods) & {"cams", "cams-", "manipnet", "manipnet-opt"}:
            load_planner(None, category=category, hand=f"{hand} right")
        if set(methods) & {"grasptta", "grasptta-opt"}:
            load_grasptta(category, hand=f"{hand} right")
        if set(methods) & {"manipnet", "manipnet-opt"}:
            load_manipnet(category, hand=f"{hand} right")


def case_path(out: Path, case: Case) -> Path:
    return out / "cases" / f"{case.name}.json"


def run_case(
    case: Case,
    methods: tuple[str, ...],
    samples: int,
    seed: int = 0,
    hand: str = "builtin",
    mano_dir: str | None = None,
) -> tuple[dict[str, Any], dict[str, bytes]]:
    """Run and score every method on ``case`` (a worker's job, or a Ray task: it writes
    nothing): its record (the scores) and the motion files' bytes by name."""
    from cams.metrics import score_file, score_sequence
    from cams.motion import hand_vertices, motion_bytes
    from cams.objects.examples import example_goal_document
    from cams.objects.goals import parse_goals
    from cams.objects.resolve import resolve_object
    from cams.synthesis import synthesize_methods

    obj = resolve_object(f"{case.category}:{case.instance}", None, None)
    goals = parse_goals(example_goal_document(case.category), obj)
    seconds: dict[str, float] = {}
    results = synthesize_methods(
        obj, goals, methods=methods, samples=samples, seed=seed, hand=hand, mano_dir=mano_dir,
        threads=1, timings=seconds,
    )  # fmt: skip
    rows, files = [], {}
    for method, syntheses in results.items():
        for result in syntheses:
            motion = result.motion
            name = f"{case.name}-{method}-s{motion.seed}.npz"
            files[name] = motion_bytes(motion)
            found = score_sequence(
                motion.object, hand_vertices(motion, mano_dir), motion.part_poses,
                motion.joint_values, motion.joint_names,
            )  # fmt: skip
            rows.append(_row(case, method, name, found.pen_percent, found.mov, found.art))
    for path in case.demonstrations:
        shown = score_file(path, mano_dir=mano_dir)
        rows.append(_row(case, "gt", Path(path).name, shown.pen_percent, shown.mov, shown.art))
    record = {"case": case.name, "category": case.category, "instance": case.instance,
              "samples": samples, "seed": seed, "methods": list(methods), "rows": rows,
              "seconds": seconds}  # fmt: skip
    return record, files


def _row(case: Case, method: str, file: str, pen: float, mov: float, art: float | None) -> dict:
    return {"category": case.category, "instance": case.instance, "method": method,
            "file": file, "pen_percent": pen, "mov": mov, "art": art}  # fmt: skip


def _write(folder: Path, case: Case, record: dict[str, Any], files: dict[str, bytes]) -> None:
    """A case's motion files, then its record (last: the case is done)."""
    from cams.io.atomic import write_bytes_atomic, write_json_atomic

    for name, data in files.items():
        write_bytes_atomic(folder / "motions" / name, data)
    write_json_atomic(case_path(folder, case), record)


def _run_and_write(case: Case, out: str, **settings: Any) -> dict[str, Any]:
    """:func:`run_case`, its files written as soon as it is done (a local worker's job)."""
    record, files = run_case(case, **settings)
    _write(Path(out), case, record, files)
    return record


def finished_case(
    out: Path, case: Case, methods: tuple[str, ...], samples: int, seed: int
) -> dict[str, Any] | None:
    """The record of a case an earlier run finished with the same methods, samples and seed."""
    path = case_path(out, case)
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    same = (record.get("methods"), record.get("samples"), record.get("seed"))
    return record if same == (list(methods), samples, seed) else None


def run_benchmark(
    cases: list[Case],
    out: str | os.PathLike[str],
    methods: tuple[str, ...] = BENCHMARK_METHODS,
    samples: int = 5,
    seed: int = 0,
    workers: int | None = None,
    hand: str = "builtin",
    mano_dir: str | None = None,
    ray: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> tuple[list[dict[str, Any]], list[str]]:
    """Every case not finished yet, in worker processes (or Ray tasks); the records of all
    cases and the failures (one line each)."""
    import functools

    from cams.jobs import JobError, run_jobs, run_on_ray

    folder = Path(out)
    records, todo = [], []
    for case in cases:
        done = finished_case(folder, case, methods, samples, seed)
        if done is None:
            todo.append(case)
        else:
            records.append(done)
            if progress is not None:
                progress(case.name)
    settings: dict[str, Any] = {"methods": methods, "samples": samples, "seed": seed, "hand": hand,
                "mano_dir": mano_dir}  # fmt: skip
    if ray is not None:

        def received(index: int, outcome: tuple[dict[str, Any], dict[str, bytes]]) -> None:
            _write(folder, todo[index], *outcome)  # here: the nodes need not share a disk
            if progress is not None:
                progress(todo[index].name)

        job: Any = functools.partial(run_case, **settings)
        outcomes: list[Any] = run_on_ray(ray, job, todo, label=lambda c: c.name, received=received)
    else:
        job = functools.partial(_run_and_write, out=os.fspath(folder), **settings)
        outcomes = list(run_jobs(job, todo, workers, progress, label=lambda c: c.name).outcomes)
    failures = []
    for case, outcome in zip(todo, outcomes, strict=True):
        if isinstance(outcome, JobError):
            failures.append(f"{case.name}: {outcome.message}")
        else:
            records.append(outcome[0] if isinstance(outcome, tuple) else outcome)
    return records, failures
