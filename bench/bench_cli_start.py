"""CLI start time: wall time of ``cams --help`` and ``cams object render --help``, median of N.

Each run is a fresh process, as a user's shell starts it: the ``cams`` console script found on
PATH, or the one given with ``--cams PATH`` (a pyenv shim on PATH adds its own ~0.1 s; give
the script from ``pyenv which cams`` to leave it out), or ``python -m cli.main`` with
``--module``. The 1-minute load average is printed beside the numbers, since a loaded machine
starts Python slower.

Run: ``python bench/bench_cli_start.py [--runs N] [--cams PATH | --module]``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import time

#: The help pages timed: the root one and the deepest one.
COMMANDS = (["--help"], ["object", "render", "--help"])


def time_runs(argv: list[str], runs: int) -> list[float]:
    """Seconds of wall time of ``runs`` fresh runs of ``argv``, each checked to succeed."""
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=11, help="runs per command (default 11)")
    parser.add_argument("--cams", help="the console script to run (default: `cams` on PATH)")
    parser.add_argument(
        "--module", action="store_true", help="run `python -m cli.main` instead of `cams`"
    )
    args = parser.parse_args()
    if args.module:
        prefix = [sys.executable, "-m", "cli.main"]
    else:
        script = args.cams or shutil.which("cams")
        if script is None:
            sys.exit("no `cams` on PATH: install the project (pip install -e .) or use --module")
        prefix = [script]
    time_runs([*prefix, "--help"], 1)  # warm the page cache and the bytecode cache
    load = os.getloadavg()[0]
    print(f"{' '.join(prefix)}; {args.runs} runs each; 1-min load average {load:.2f}")
    for command in COMMANDS:
        times = time_runs([*prefix, *command], args.runs)
        print(
            f"cams {' '.join(command):<24} median {statistics.median(times):.3f} s"
            f"  (min {min(times):.3f}, max {max(times):.3f})"
        )


if __name__ == "__main__":
    main()
