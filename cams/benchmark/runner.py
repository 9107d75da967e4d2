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

import numpy as np

from cams.errors import InvalidInputError

__all__ = [
    "BENCHMARK_METHODS",
    "Case",
    "builtin_cases",
    "check_checkpoints",
    "dataset_cases",
    "motion_cases",
    "motion_goals",
    "run_benchmark",
    "run_case",
]

#: The paper's Table 2 rows after GT, in its order.
BENCHMARK_METHODS = (
    "cams", "cams-", "grasptta", "grasptta-opt", "manipnet", "manipnet-opt",
)  # fmt: skip


@dataclass(frozen=True)
class Case:
    """One test instance: ``category:seed``, with its demonstrations (GT) where known; or one
    test sequence of motion files (``motion``: its object, goals and start hand are the
    methods' task, and it is the GT)."""

    category: str
    instance: int
    demonstrations: tuple[str, ...] = ()
    motion: str | None = None

    @property
    def name(self) -> str:
        if self.motion is not None:
            return Path(self.motion).stem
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


def motion_cases(
    paths: Sequence[str | os.PathLike[str]],
    categories: Sequence[str],
    out: str | os.PathLike[str],
    hand: str = "builtin",
    mano_dir: str | None = None,
    instances: int | None = None,
) -> list[Case]:
    """The test sequences among motion files, a HOI4D folder or released meta files
    (:func:`cams.representation.preprocess.find_motions`): the sequences of every fifth shape
    (the planner's split where none is recorded), each one case. Imported sequences are written
    as motion files into ``OUT/gt`` (they are the GT row).

    Raises:
        InvalidInputError: nothing readable, or no test sequence of the categories.
    """
    import zlib

    from cams.motion import load_motion, save_motion
    from cams.representation.preprocess import find_motions

    found = find_motions(paths, hand=hand, mano_dir=mano_dir)
    shapes: dict[int, int] = {}
    cases = []
    folder = Path(out) / "gt"
    for item in found.items:
        name, motion = (item.stem, load_motion(item)) if isinstance(item, Path) else item
        obj = motion.object
        if obj.category not in categories:
            continue
        key = zlib.crc32(b"".join(p.vertices.tobytes() for p in obj.parts))
        shape = shapes.setdefault(key, len(shapes))
        split = found.labels.get(f"{name}.npz", {}).get("split")
        if split != "test" and (split is not None or shape % 5 != 4):
            continue
        if isinstance(item, Path):
            path = item
        else:
            path = folder / f"{Path(name).stem}.npz"
            folder.mkdir(parents=True, exist_ok=True)
            save_motion(motion, path)
        cases.append(Case(obj.category, shape, (os.fspath(path),), os.fspath(path)))
    if not cases:
        shown = ", ".join(repr(os.fspath(p)) for p in paths)
        raise InvalidInputError(f"no test-split sequence of {', '.join(categories)} in {shown}")
    kept = sorted({c.instance for c in cases})[:instances]
    return [c for c in cases if c.instance in kept]


def motion_goals(motion: Any) -> Any:
    """The goal sequence a motion follows: its start state and each stage's end state (the
    joint values and the root part's pose at the stage boundaries)."""
    from cams.objects.goals import GoalSequence, Stage, State

    bounds = [int(b) for b in motion.stage_boundaries]
    names = list(motion.joint_names)

    def state(frame: int) -> State:
        joints = {n: float(motion.joint_values[frame, j]) for j, n in enumerate(names)}
        return State(joints, np.array(motion.part_poses[frame, 0]))

    stages = tuple(
        Stage(name, bounds[s + 1] - bounds[s], state(bounds[s + 1]))
        for s, name in enumerate(motion.stage_names)
    )
    return GoalSequence(category=motion.object.category, start=state(0), stages=stages)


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

    start = None
    if case.motion is not None:  # the task of a test sequence: its object, goals and H0
        from cams.motion import load_motion
        from cams.synthesis.start import load_start_hand

        given = load_motion(case.motion)
        obj, goals, start = given.object, motion_goals(given), load_start_hand(case.motion)
    else:
        obj = resolve_object(f"{case.category}:{case.instance}", None, None)
        goals = parse_goals(example_goal_document(case.category), obj)
    seconds: dict[str, float] = {}
    results = synthesize_methods(
        obj, goals, start, methods=methods, samples=samples, seed=seed, hand=hand,
        mano_dir=mano_dir, threads=1, timings=seconds,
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
