"""`cams train` on one category's training file (what `cams preprocess` writes from the
built-in dataset): wall time per epoch and in all, and the card's validation figures.

Run: ``python bench/bench_train.py TRAINING_FILE [--epochs N] [--lr LR] [--batch-size B]
[--device cpu|cuda] [--out DIR]``. The target (DESIGN.md): one category in under 15 minutes on
2 CPU cores.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("data", type=Path)
    parser.add_argument("--epochs", type=int, default=300)
    parser.add_argument("--lr", type=float, default=1e-4)
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="cams-train-"))
    from cams.representation.preprocess import read_training_file

    category = read_training_file(args.data)[1]["category"]
    begin = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "cli.main", "train", "--category", category, "--data",
         str(args.data), "--out", str(out), "--epochs", str(args.epochs), "--lr", str(args.lr),
         "--batch-size", str(args.batch_size), "--device", args.device],
        check=True,
    )  # fmt: skip
    wall = time.perf_counter() - begin
    card = json.loads((out / f"{category}.json").read_text())
    per_epoch = card["seconds"] / card["epochs"]
    print(f"{category}: {card['epochs']} epochs in {wall:.0f} s wall ({per_epoch:.2f} s an epoch)")
    for key, value in card["validation"].items():
        print(f"  {key}: {value}")


if __name__ == "__main__":
    main()
