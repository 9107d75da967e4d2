"""`cams benchmark`'s cost: wall time of a run and each method's own seconds per sample.

Run: ``python bench/bench_benchmark.py OUT [--instances N] [--samples K] [--categories C,C]
[--workers W]`` (the defaults are the whole default benchmark: every test instance, 5
samples). OUT keeps the motions; a rerun on the same OUT only times what is left. The target
(issue 12): the whole default benchmark on 2 CPU cores in under 2 hours.
"""

from __future__ import annotations

import argparse
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("out")
    parser.add_argument("--instances", type=int, default=None)
    parser.add_argument("--samples", type=int, default=5)
    parser.add_argument("--categories", default="laptop,bucket,scissors,pliers,kettle")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    from cams.benchmark import BENCHMARK_METHODS, builtin_cases, method_seconds, run_benchmark

    categories = args.categories.split(",")
    cases = builtin_cases(categories, args.instances)
    started = time.perf_counter()
    records, failures = run_benchmark(
        cases, args.out, BENCHMARK_METHODS, args.samples, workers=args.workers
    )
    wall = time.perf_counter() - started
    seconds = method_seconds(records)
    samples = len(records) * args.samples
    shape = f"{len(records)} instances x {args.samples} samples, {args.workers} workers"
    print(f"{shape}: {wall:.0f} s wall")
    for name, value in seconds.items():
        print(f"  {name:14s} {value:8.0f} s  ({value / max(samples, 1):.1f} s a sample)")
    for failure in failures:
        print("FAILED", failure)


if __name__ == "__main__":
    main()
