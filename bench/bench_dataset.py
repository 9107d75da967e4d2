"""The built-in dataset's generation: where one instance's time goes, and the whole default run.

Two parts:

- ``--phases`` (default): one instance of each category (its default 10 sequences, the modes
  taking turns, generated together as ``cams dataset make`` does), in this process on one
  torch thread; CPU seconds of each stage of the generator (keyframes, approach, the
  frame-by-frame tracking of the grip, the joint manipulation refinement, the rest: drawing,
  the object's motion, assembling) and of writing and scoring the files, per sequence.
- ``--full``: ``cams dataset make`` with its defaults (5 categories x 40 instances x 10
  sequences) into a new folder with ``--workers 2``; its wall time, and the scores from the
  manifest (``cams dataset show``).

Run: ``python bench/bench_dataset.py [--phases] [--full --out DIR]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cpu_timing import cpu_timed, time_functions

#: The generator's stages, as functions of cams.dataset.sequence.
STAGES = ("_solve_keyframes", "_refine_approaches", "_follow", "_refine_manipulations")


def phases() -> None:
    import torch

    import cams.dataset.sequence as sequence
    from cams.dataset.storage import DatasetParameters, make_instance, plan_dataset
    from cams.objects.model import CATEGORIES

    spent = time_functions(sequence, STAGES)
    # make_instance imports generate_sequences when it runs: it finds the timed one.
    sequence.generate_sequences = cpu_timed(spent, "generate", sequence.generate_sequences)
    torch.set_num_threads(1)
    print(
        f"{'category':10s} {'seq':>4s} "
        + " ".join(f"{n:>10s}" for n in (*STAGES, "other", "write+score", "total"))
    )
    for category in sorted(CATEGORIES):
        params = DatasetParameters(
            categories=(category,), train_instances=1, test_instances=0, sequences=10
        )
        specs = plan_dataset(params)
        make_instance(specs[:1], tempfile.mkdtemp(), params.settings())  # warm the caches
        spent.clear()
        with tempfile.TemporaryDirectory() as folder:
            start = time.process_time()
            make_instance(specs, folder, params.settings())
            total = time.process_time() - start
        stage_sum = sum(spent.get(n, 0.0) for n in STAGES)
        # _follow runs inside _refine_manipulations: count it once.
        inner = spent.get("_follow", 0.0)
        other = spent.get("generate", 0.0) - (stage_sum - inner)
        row = [spent.get(n, 0.0) for n in STAGES[:2]]
        row += [inner, spent.get("_refine_manipulations", 0.0) - inner, other]
        row += [total - spent.get("generate", 0.0), total]
        n = len(specs)
        print(f"{category:10s} {n:4d} " + " ".join(f"{v / n:10.2f}" for v in row))
    print("seconds of CPU per sequence; the manipulation column is without the tracking inside it")


def full(out: Path) -> None:
    if out.exists():
        sys.exit(f"{out} exists: give a new folder")
    start = time.perf_counter()
    subprocess.run(
        ["cams", "dataset", "make", "--out", os.fspath(out), "--workers", "2"], check=True
    )
    wall = time.perf_counter() - start
    manifest = json.loads((out / "manifest.json").read_text())
    print(f"{len(manifest['sequences'])} sequences in {wall / 60:.1f} min of wall time")
    subprocess.run(["cams", "dataset", "show", os.fspath(out)], check=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--phases", action="store_true", help="time the stages (the default)")
    parser.add_argument("--full", action="store_true", help="time the whole default dataset")
    parser.add_argument("--out", type=Path, help="the new folder of --full")
    args = parser.parse_args()
    if args.full:
        if args.out is None:
            sys.exit("--full needs --out DIR (a new folder)")
        full(args.out)
    if args.phases or not args.full:
        phases()


if __name__ == "__main__":
    main()
