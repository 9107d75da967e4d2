"""A dataset on disk: one motion file per sequence, a manifest, resumable runs.

Layout of a dataset folder::

    DIR/manifest.json                                  what the dataset is and holds
    DIR/CATEGORY-SPLIT-iINSTANCE-MODE-sSEED.npz        one motion file per sequence
    DIR/.progress/NAME.json                            while a run goes on: each finished one

``manifest.json`` (format ``cams-dataset``, version 1) holds the generator's version and every
parameter the files depend on, ``status`` ("incomplete" until every sequence is written, then
"complete") and, once complete, one record per sequence in plan order: its file, category,
instance seed, split, grasp mode, sequence seed, hand, frame counts and its scores
(:func:`cams.metrics.score_file` of the written file: Pen %, Mov, Art, deepest penetration,
contact ratio).

The worker jobs are instances: an instance's sequences are generated together (one batch of
fits, :func:`cams.dataset.sequence.generate_sequences`). Every file is written atomically
(:mod:`cams.io.atomic`): a motion file first, then its record in ``.progress/``, so a run killed
at any moment leaves only whole files, and ``resume`` generates again each instance with a
sequence without a record (the whole batch, as its bytes depend on the batch) and writes the
sequences that lack one. The plan, the files and the manifest are pure functions of the
parameters: a killed and resumed run writes the same bytes as one that was not interrupted,
whatever the number of workers.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cams import __version__
from cams.errors import InvalidInputError, ModelFileError, OutputFileError
from cams.io.atomic import write_bytes_atomic, write_json_atomic
from cams.jobs import JobError, run_jobs, run_on_ray

__all__ = [
    "DATASET_FORMAT",
    "DATASET_VERSION",
    "MANIFEST",
    "SPLITS",
    "DatasetParameters",
    "MakeReport",
    "make_dataset",
    "plan_dataset",
    "read_manifest",
    "summarize_manifest",
]

DATASET_FORMAT = "cams-dataset"
DATASET_VERSION = 1
MANIFEST = "manifest.json"
#: Where a running (or killed) run keeps the record of each finished sequence.
PROGRESS = ".progress"
SPLITS = ("train", "test")
#: Instance seeds are drawn from 0 .. this - 1.
_INSTANCE_SEEDS = 1_000_000


@dataclass(frozen=True)
class DatasetParameters:
    """Everything a dataset's files depend on (recorded in its manifest).

    Attributes:
        categories: the categories, in order.
        train_instances: training instances per category.
        test_instances: test instances per category (other shapes than the training ones).
        sequences: sequences per instance; the modes take turns, so they are balanced.
        seed: the dataset's seed: instance seeds and sequence seeds derive from it.
        hand: "builtin" or "mano".
        effort: the fits' Adam steps, as a fraction of the generator's defaults (0 < e <= 4).
    """

    categories: tuple[str, ...]
    train_instances: int
    test_instances: int
    sequences: int
    seed: int = 0
    hand: str = "builtin"
    effort: float = 1.0

    def __post_init__(self) -> None:
        from cams.objects.model import CATEGORIES

        if not self.categories:
            raise InvalidInputError("a dataset needs at least one category")
        for category in self.categories:
            if category not in CATEGORIES:
                raise InvalidInputError(
                    f"unknown category {category!r}; CAMS knows {sorted(CATEGORIES)}"
                )
        if len(set(self.categories)) != len(self.categories):
            raise InvalidInputError("each category may be named once")
        for name in ("train_instances", "test_instances", "sequences", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise InvalidInputError(f"{name} must be a whole number >= 0, got {value!r}")
        if self.train_instances + self.test_instances == 0 or self.sequences == 0:
            raise InvalidInputError("a dataset needs at least one instance and one sequence")
        if self.hand not in ("builtin", "mano"):
            raise InvalidInputError(f"hand must be 'builtin' or 'mano', got {self.hand!r}")
        if not 0.0 < self.effort <= 4.0:
            raise InvalidInputError(f"effort must lie in (0, 4], got {self.effort!r}")

    def settings(self) -> Any:
        """The generator's settings for this effort."""
        from cams.dataset.sequence import GeneratorSettings

        base = GeneratorSettings()

        def scaled(steps: int) -> int:
            return max(1, round(steps * self.effort))

        return GeneratorSettings(
            keyframe_steps=scaled(base.keyframe_steps),
            approach_steps=scaled(base.approach_steps),
            manipulation_steps=scaled(base.manipulation_steps),
            tracking_steps=scaled(base.tracking_steps),
            stride=base.stride,
            timing_jitter=base.timing_jitter,
            hand_scale_jitter=base.hand_scale_jitter,
        )


def _mode_digest(category: str, modes_folder: str | None) -> str:
    """The SHA-256 of the category's mode definitions (built-in or from the folder)."""
    from cams.dataset.grasp_modes import load_grasp_modes

    modes = load_grasp_modes(category, modes_folder)
    text = json.dumps(
        [
            {
                "name": m.name,
                "anchor": m.anchor,
                "palm": [m.palm_normal.tolist(), m.palm_fingers.tolist()],
                "curl": m.curl.tolist(),
                "contacts": [
                    [c.finger, c.part, c.position.tolist(), c.normal.tolist(), c.region, c.side]
                    for c in m.contacts
                ],
            }
            for m in modes
        ],
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()


def _generator_document(params: DatasetParameters, modes_folder: str | None) -> dict[str, Any]:
    """The manifest's ``generator`` entry: what must match for two runs to be one dataset."""
    from cams.dataset.sequence import GENERATOR_VERSION

    return {
        "name": "cams.dataset",
        "version": GENERATOR_VERSION,
        "cams_version": __version__,
        "parameters": {
            "categories": list(params.categories),
            "train_instances": params.train_instances,
            "test_instances": params.test_instances,
            "sequences": params.sequences,
            "seed": params.seed,
            "hand": params.hand,
            "effort": params.effort,
            "settings": params.settings().to_json(),
            "grasp_modes": {c: _mode_digest(c, modes_folder) for c in params.categories},
        },
    }


def _stands_at_start(obj: Any) -> bool:
    """Whether ``obj`` in its task's start state, the hand away, passes Mov (the scorer's
    defaults): wide-open pliers whose upper half swings its handle out over the table tip
    over, and a demonstration on them would fail every frame before the grasp."""
    from cams.metrics import score_sequence
    from cams.objects.examples import example_goal_document
    from cams.objects.goals import parse_goals
    from cams.objects.trajectory import object_trajectory

    start = object_trajectory(obj, parse_goals(example_goal_document(obj.category), obj))
    poses = np.repeat(start.part_poses[:1], 8, axis=0)  # six frames scored
    far = np.full((8, 1, 3), 10.0)  # one hand vertex ten metres away
    return score_sequence(obj, far, poses).mov == 1.0


def _instance_seeds(
    params: DatasetParameters, category: str, modes_folder: str | None
) -> dict[str, list[int]]:
    """Disjoint instance seeds for each split (train instances are never test instances).

    Seeds are drawn in a fixed order and an instance on which some grasp mode's templates do
    not land (a kettle whose handle bends away from where a hook would take it) is passed over,
    so every sequence of the plan can be made; so is one that cannot stand still on the table
    in the task's start state (:func:`_stands_at_start`).
    """
    from cams.dataset.grasp_modes import instantiate, load_grasp_modes
    from cams.objects.generators import generate

    rng = np.random.default_rng(
        np.random.SeedSequence([params.seed, zlib.crc32(category.encode())])
    )
    count = params.train_instances + params.test_instances
    modes = load_grasp_modes(category, modes_folder)
    drawn = [int(s) for s in rng.choice(_INSTANCE_SEEDS, size=4 * count + 16, replace=False)]
    seeds: list[int] = []
    for seed in drawn:
        if len(seeds) == count:
            break
        obj = generate(category, seed)
        try:
            for mode in modes:
                instantiate(mode, obj)
        except InvalidInputError:
            continue
        if not _stands_at_start(obj):
            continue
        seeds.append(seed)
    if len(seeds) < count:
        raise InvalidInputError(
            f"the {category} grasp modes land on (and stand in the start state) only "
            f"{len(seeds)} of {len(drawn)} instances drawn, fewer than the {count} asked for: "
            "check the modes' templates"
        )
    return {"train": seeds[: params.train_instances], "test": seeds[params.train_instances :]}


def plan_dataset(params: DatasetParameters, modes_folder: str | None = None) -> list[Any]:
    """Every sequence of the dataset (:class:`cams.dataset.sequence.SequenceSpec`), in order.

    Per category and split, per instance, ``sequences`` sequences whose modes take turns
    (starting one further with each instance), so each mode gets an equal share of every split.
    Instances every mode's templates land on and that stand in the start state (see
    :func:`_instance_seeds`).
    """
    from cams.dataset.grasp_modes import load_grasp_modes
    from cams.dataset.sequence import SequenceSpec

    specs = []
    for category in params.categories:
        names = [m.name for m in load_grasp_modes(category, modes_folder)]
        k = 0  # instances of the category so far, both splits
        for split, seeds in _instance_seeds(params, category, modes_folder).items():
            for instance in seeds:
                k += 1
                for j in range(params.sequences):
                    words = [params.seed, zlib.crc32(category.encode()), instance, j]
                    seed = int(np.random.SeedSequence(words).generate_state(1)[0] % 1_000_000)
                    mode = names[(k + j) % len(names)]
                    specs.append(SequenceSpec(category, instance, split, mode, seed, params.hand))
    return specs


def _record_path(out: Path, name: str) -> Path:
    return out / PROGRESS / f"{name}.json"


def make_instance(
    specs: Sequence[Any],
    out: str,
    settings: Any,
    modes_folder: str | None = None,
    mano_dir: str | None = None,
    skip: frozenset[str] = frozenset(),
) -> list[dict[str, Any]]:
    """Generate one instance's sequences together; write and score each one, its record last.

    The whole instance is always generated (a batch's bytes depend on the batch), but the
    sequences named in ``skip`` (written by an earlier run) are not written again.

    Returns:
        the records of the sequences written, in the order of ``specs``.
    """
    from cams.dataset.sequence import generate_sequences
    from cams.metrics import score_file
    from cams.motion import save_motion

    folder = Path(out)
    records = []
    for spec, made in zip(
        specs, generate_sequences(specs, settings, modes_folder, mano_dir), strict=True
    ):
        if spec.name in skip:
            continue
        path = folder / f"{spec.name}.npz"
        save_motion(made.motion, path)
        score = score_file(path, mano_dir=mano_dir)
        boundaries = made.motion.stage_boundaries
        record = {
            "file": path.name,
            "category": spec.category,
            "instance": spec.instance,
            "split": spec.split,
            "mode": spec.mode,
            "seed": spec.seed,
            "hand": spec.hand,
            "frames": made.motion.frames,
            "stage_frames": [int(b) for b in np.diff(boundaries)],
            "grasp_frame": made.grasp_frame,
            "scores": {
                "pen_percent": score.pen_percent,
                "mov": score.mov,
                "art": score.art,
                "max_depth_mm": score.max_depth_mm,
                "contact_ratio": score.contact_ratio,
            },
        }
        write_json_atomic(_record_path(folder, spec.name), record)
        records.append(record)
    return records


@dataclass(frozen=True)
class _InstanceJob:
    """One worker job: an instance's sequences, and those an earlier run already wrote."""

    label: str
    specs: tuple[Any, ...]
    skip: frozenset[str]


def _run_instance(job: _InstanceJob, **kwargs: Any) -> list[dict[str, Any]]:
    return make_instance(job.specs, skip=job.skip, **kwargs)


def _instance_files(job: _InstanceJob, **kwargs: Any) -> list[tuple[dict[str, Any], bytes]]:
    """:func:`make_instance` into a private folder: each record with its motion file's bytes
    (a Ray task's answer, which the driver writes: the cluster's nodes need not share a disk)."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="cams-dataset-") as folder:
        records = make_instance(job.specs, out=folder, skip=job.skip, **kwargs)
        return [(record, (Path(folder) / record["file"]).read_bytes()) for record in records]


def _run_on_ray(
    address: str,
    jobs: list[_InstanceJob],
    folder: Path,
    finished: Callable[[str], None],
    **kwargs: Any,
) -> list[list[dict[str, Any]] | JobError]:
    """Run the instance jobs as Ray tasks on the cluster at ``address`` and write each one's
    files here as it comes back, motion files first, then their records."""

    def received(index: int, answer: list[tuple[dict[str, Any], bytes]]) -> None:
        for record, data in answer:
            write_bytes_atomic(folder / record["file"], data)
            write_json_atomic(_record_path(folder, Path(record["file"]).stem), record)
        finished(jobs[index].label)

    outcomes = run_on_ray(
        address,
        functools.partial(_instance_files, **kwargs),
        jobs,
        label=lambda job: job.label,
        received=received,
    )
    return [o if isinstance(o, JobError) else [record for record, _ in o] for o in outcomes]


def _instance_jobs(specs: list[Any], done: dict[str, Any]) -> list[_InstanceJob]:
    """The instances (in plan order) with a sequence still to make."""
    groups: dict[tuple[str, int, str], list[Any]] = {}
    for spec in specs:
        groups.setdefault((spec.category, spec.instance, spec.split), []).append(spec)
    jobs = []
    for (category, instance, split), members in groups.items():
        skip = frozenset(spec.name for spec in members if done[spec.name] is not None)
        if len(skip) < len(members):
            jobs.append(_InstanceJob(f"{category}-{split}-i{instance:06d}", tuple(members), skip))
    return jobs


@dataclass(frozen=True)
class MakeReport:
    """What :func:`make_dataset` did.

    Attributes:
        out: the dataset folder.
        planned: sequences the dataset holds.
        skipped: sequences already written by an earlier run (resume).
        made: sequences written by this run.
        errors: the instances whose generation failed, one sentence each.
        complete: whether the manifest now lists every sequence.
        workers: worker processes used (0: the jobs ran on Ray).
    """

    out: str
    planned: int
    skipped: int
    made: int
    errors: tuple[JobError, ...]
    complete: bool
    workers: int


def read_manifest(out: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of a dataset folder.

    Raises:
        FileNotFoundError: no manifest there.
        ModelFileError: the manifest is not a CAMS dataset manifest.
    """
    path = Path(out) / MANIFEST
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FileNotFoundError(2, "no dataset manifest", os.fspath(path)) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ModelFileError(
            f"{os.fspath(path)}: not a readable dataset manifest ({err})"
        ) from None
    ok = isinstance(document, dict) and document.get("format") == DATASET_FORMAT
    ok = ok and document.get("version") == DATASET_VERSION
    ok = ok and isinstance(document.get("generator"), dict)
    ok = ok and isinstance(document.get("sequences"), list)
    if not ok:
        raise ModelFileError(
            f"{os.fspath(path)}: not a CAMS dataset manifest (format {DATASET_FORMAT!r}, "
            f"version {DATASET_VERSION})"
        )
    return document


def _first_difference(a: Any, b: Any, where: str = "") -> str:
    """The first key path at which two JSON documents differ ('' if equal)."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            found = _first_difference(a.get(key), b.get(key), f"{where}.{key}" if where else key)
            if found:
                return found
        return ""
    return "" if a == b else (where or "the generator")


def _check_folder(out: Path, generator: dict[str, Any], resume: bool) -> dict[str, Any] | None:
    """The existing manifest to resume from, None for a fresh start; refuse a wrong folder."""
    where = os.fspath(out)
    if out.exists() and not out.is_dir():
        raise OutputFileError(f"cannot make a dataset in {where!r}: it is a file")
    manifest_path = out / MANIFEST
    if not manifest_path.exists():
        if out.is_dir() and any(out.iterdir()):
            raise OutputFileError(
                f"{where!r} is not empty and holds no dataset manifest: choose an empty or new "
                "folder"
            )
        return None
    manifest = read_manifest(out)
    difference = _first_difference(manifest["generator"], generator)
    if difference:
        raise OutputFileError(
            f"{where!r} holds another dataset (its {difference} differs from this run's): "
            "choose another folder"
        )
    if not resume:
        state = "is complete" if manifest.get("status") == "complete" else "was interrupted"
        raise OutputFileError(
            f"{where!r} already holds this dataset, which {state}: add --resume to continue it"
        )
    return manifest


def _manifest(generator: dict[str, Any], records: list[dict[str, Any]] | None) -> dict[str, Any]:
    return {
        "format": DATASET_FORMAT,
        "version": DATASET_VERSION,
        "status": "complete" if records is not None else "incomplete",
        "generator": generator,
        "sequences": records or [],
    }


def _remove_stray_temporaries(out: Path) -> None:
    """Delete the temporary files a killed run's atomic writes left (``.NAME.XXXX.tmp``)."""
    for folder in (out, out / PROGRESS):
        if folder.is_dir():
            for path in folder.glob(".*.tmp"):
                # atomic_write's temporaries: "." + the target's name + a random part + ".tmp".
                if ".npz." in path.name or ".json." in path.name:
                    path.unlink(missing_ok=True)


def _done(out: Path, spec: Any, listed: dict[Any, dict[str, Any]]) -> dict[str, Any] | None:
    """The record of a sequence an earlier run finished (in ``.progress/``, or ``listed`` by a
    complete manifest, by file name), None if it did not."""
    name = f"{spec.name}.npz"
    if not (out / name).is_file():
        return None
    if name in listed:
        return listed[name]
    path = _record_path(out, spec.name)
    if not path.is_file():
        return None
    try:
        record: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None  # a damaged record: make the sequence again
    return record if record.get("file") == name else None


def make_dataset(
    out: str | os.PathLike[str],
    params: DatasetParameters,
    workers: int | None = 1,
    resume: bool = False,
    progress: Callable[[str], None] | None = None,
    modes_folder: str | os.PathLike[str] | None = None,
    mano_dir: str | os.PathLike[str] | None = None,
    planned: Callable[[int, int], None] | None = None,
    ray: str | None = None,
) -> MakeReport:
    """Make (or, with ``resume``, continue) the dataset ``params`` in the folder ``out``.

    Args:
        out: the dataset folder: new, empty, or (with ``resume``) holding this same dataset.
        params: the dataset's parameters.
        workers: worker processes (:func:`cams.jobs.run_jobs`); None or 0: one per core.
        resume: continue a run that stopped; only sequences without a record are made.
        progress: called with each sequence's name when it is done.
        modes_folder: grasp-mode files (``CATEGORY.json``) to use instead of the built-in ones.
        mano_dir: where MANO is, for ``params.hand == "mano"``.
        planned: called once with (sequences to make now, sequences already made).
        ray: run the instances as tasks on the Ray cluster at this address (``"auto"``,
            ``"ray://HOST:PORT"``; the Ray this process has started, if any) instead of local
            workers; the same files come back and are written here (``workers`` is unused).

    Returns:
        :class:`MakeReport`; the manifest lists the sequences only when ``complete``.

    Raises:
        OutputFileError: ``out`` holds something else (another dataset, other files), already
            holds this dataset and ``resume`` was not given, or cannot be written.
        ModelFileError: its manifest is damaged, or a grasp-mode file is invalid.
    """
    folder = Path(out)
    modes = None if modes_folder is None else os.fspath(modes_folder)
    generator = _generator_document(params, modes)
    existing = _check_folder(folder, generator, resume)
    specs = plan_dataset(params, modes)
    if existing is None:
        write_json_atomic(folder / MANIFEST, _manifest(generator, None))
    _remove_stray_temporaries(folder)
    listed = {
        r.get("file"): r for r in (existing or {}).get("sequences", []) if isinstance(r, dict)
    }
    done = {spec.name: _done(folder, spec, listed) for spec in specs}
    pending = [spec for spec in specs if done[spec.name] is None]
    if planned is not None:
        planned(len(pending), len(specs) - len(pending))
    jobs = _instance_jobs(specs, done)
    names = {job.label: [s.name for s in job.specs if s.name not in job.skip] for job in jobs}

    def finished(label: str) -> None:
        if progress is not None:
            for name in names[label]:
                progress(name)

    common: dict[str, Any] = {
        "settings": params.settings(),
        "modes_folder": modes,
        "mano_dir": None if mano_dir is None else os.fspath(mano_dir),
    }
    outcomes: Sequence[list[dict[str, Any]] | JobError]
    if ray is not None:
        outcomes = _run_on_ray(ray, jobs, folder, finished, **common)
        used = 0
    else:
        job = functools.partial(_run_instance, out=os.fspath(folder), **common)
        results = run_jobs(job, jobs, workers, finished, label=lambda job: job.label)
        outcomes, used = results.outcomes, results.workers
    made = 0
    errors = [outcome for outcome in outcomes if isinstance(outcome, JobError)]
    for outcome in outcomes:
        if not isinstance(outcome, JobError):
            for record in outcome:
                done[Path(record["file"]).stem] = record
                made += 1
    complete = all(done[spec.name] is not None for spec in specs)
    if complete:
        records = [done[spec.name] for spec in specs]
        write_json_atomic(folder / MANIFEST, _manifest(generator, records))  # type: ignore[arg-type]
        shutil.rmtree(folder / PROGRESS, ignore_errors=True)
    return MakeReport(
        out=os.fspath(folder),
        planned=len(specs),
        skipped=len(specs) - len(pending),
        made=made,
        errors=tuple(errors),
        complete=complete,
        workers=used,
    )


def _mean(values: Sequence[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return float(np.mean(present)) if present else None


def _scores(records: list[dict[str, Any]]) -> dict[str, Any]:
    return {
        "sequences": len(records),
        "pen_percent": _mean([r["scores"]["pen_percent"] for r in records]),
        "mov": _mean([r["scores"]["mov"] for r in records]),
        "art": _mean([r["scores"]["art"] for r in records]),
    }


def summarize_manifest(manifest: dict[str, Any]) -> dict[str, Any]:
    """Counts per (category, split, mode) and mean scores per category and overall.

    Returns:
        ``{"status", "generator", "groups": [{category, split, mode, sequences, instances,
        frames}], "per_category": {category: scores}, "overall": scores}`` with ``scores`` =
        ``{sequences, pen_percent, mov, art}``.
    """
    records = manifest["sequences"]
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for record in records:
        key = (record["category"], record["split"], record["mode"])
        groups.setdefault(key, []).append(record)
    rows = [
        {
            "category": category,
            "split": split,
            "mode": mode,
            "sequences": len(members),
            "instances": len({m["instance"] for m in members}),
            "frames": int(sum(m["frames"] for m in members)),
        }
        for (category, split, mode), members in sorted(groups.items())
    ]
    categories = sorted({r["category"] for r in records})
    return {
        "status": manifest.get("status"),
        "generator": manifest["generator"],
        "groups": rows,
        "per_category": {
            c: _scores([r for r in records if r["category"] == c]) for c in categories
        },
        "overall": _scores(records),
    }
