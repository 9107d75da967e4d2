"""`cams preprocess` on a built-in dataset: wall time per category and where a sequence's time
goes (posing the hand, the tip segments' distances, the contact targets, the rest).

A dataset folder holds all five categories; `cams preprocess` writes one category at a time, so
this runs it once per category (``--category``) with ``--workers 2``.

Run: ``python bench/bench_preprocess.py DATASET_DIR [--out FOLDER]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time
from pathlib import Path

from cpu_timing import time_functions


def phases(files: list[Path]) -> dict[str, float]:
    """CPU seconds per phase of representing ``files`` in this process."""
    import cams.representation.sequence as sequence
    from cams.motion import load_motion

    spent = time_functions(sequence, ("posed_hand", "tip_distances", "contact_targets"))
    start = time.process_time()
    for path in files:
        sequence.represent_motion(load_motion(path), seed=0)
    spent["total"] = time.process_time() - start
    return spent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("dataset", type=Path)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="cams-preprocess-"))
    out.mkdir(parents=True, exist_ok=True)
    from cams.objects.model import CATEGORIES

    total = 0.0
    for category in CATEGORIES:
        count = len(list(args.dataset.glob(f"{category}-*.npz")))
        if not count:
            continue
        target = out / f"{category}.npz"
        begin = time.perf_counter()
        subprocess.run(
            ["cams", "preprocess", "--data", str(args.dataset), "--category", category,
             "--out", str(target), "--workers", "2", "--force"],
            check=True,
        )  # fmt: skip
        wall = time.perf_counter() - begin
        total += wall
        size = os.path.getsize(target) / 2**20
        print(f"{category:<9} {count:>5} sequences  {wall:6.1f} s  {size:6.1f} MiB", flush=True)
    print(f"all       {total:6.1f} s wall (2 workers)")
    sample = sorted(args.dataset.glob("pliers-*.npz"))[:20]
    spent = phases(sample)
    per = {k: v / len(sample) for k, v in spent.items()}
    print("per sequence, CPU s (one process): " + ", ".join(f"{k} {v:.3f}" for k, v in per.items()))


if __name__ == "__main__":
    main()
