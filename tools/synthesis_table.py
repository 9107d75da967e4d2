"""The synthesizer's quality on the built-in test instances: CAMS and CAMS- per category, with
the paper's Table 2 beside them, and the diversity of samples on one laptop.

Run: ``python tools/synthesis_table.py --out DIR [--instances N] [--samples K]
[--minus-samples K2] [--workers W] [--categories C,C] [--methods cams,cams-]
[--merge TABLE.json ...]``. Every motion file lands in DIR (score
them again with ``cams score DIR``); the table is printed as Markdown and written to
``DIR/table.json``. The test instances are the default built-in dataset's
(``cams dataset make --seed 0``), which no shipped planner was trained on.
"""

from __future__ import annotations

import argparse
import functools
import json
from pathlib import Path

import numpy as np

#: The paper's Table 2 overall Pen (%), Mov, Art as issue 11 quotes them (its per-category
#: figures and its CAMS- row are not in this project's references, so they are not here).
PAPER = {
    "cams": {"overall": (0.221, 0.983, 0.997)},
    "ground truth (HOI4D)": {"overall": (0.211, 1.0, 0.992)},
}


def test_instances(category: str, count: int) -> list[int]:
    """The first ``count`` test-split instances of the default built-in dataset."""
    from cams.dataset.storage import DatasetParameters, _instance_seeds

    params = DatasetParameters(
        categories=(category,), train_instances=30, test_instances=10, sequences=10
    )
    return _instance_seeds(params, category, None)["test"][:count]


def _diversity(out: Path, category: str = "laptop") -> dict[str, object]:
    """How the 5 CAMS samples on the first test laptop differ: their grasp modes (the
    planner's mode classifier, fitted on the training file when it is at /tmp) and the spread
    of their contact targets (mean pairwise distance of the flagged targets, metres)."""
    from cams.motion import load_motion
    from cams.representation import represent_motion

    files = sorted(out.glob(f"{category}-*-cams-s*.npz"))[:5]
    targets = [represent_motion(load_motion(f), 0).targets for f in files]
    flags = np.stack([t.flags for t in targets])
    positions = np.stack([t.positions for t in targets])
    spread = []
    for a in range(len(files)):
        for b in range(a + 1, len(files)):
            both = flags[a] & flags[b]
            if both.any():
                spread.append(
                    float(np.linalg.norm(positions[a] - positions[b], axis=-1)[both].mean())
                )
    patterns = {"".join(str(int(x)) for x in f.reshape(-1)) for f in flags}
    return {
        "files": [f.name for f in files],
        "distinct_contact_patterns": len(patterns),
        "mean_pairwise_target_distance_m": float(np.mean(spread)) if spread else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--instances", type=int, default=5)
    parser.add_argument("--samples", type=int, default=5)
    parser.add_argument("--minus-samples", type=int, default=2)
    parser.add_argument("--workers", type=int, default=0)
    parser.add_argument("--categories", default="laptop,bucket,scissors,pliers,kettle")
    parser.add_argument("--methods", default="cams,cams-", help="which of cams, cams- to run")
    parser.add_argument(
        "--merge", type=Path, nargs="*", default=[], help="table.json files of earlier runs"
    )
    args = parser.parse_args()
    from cams.io.atomic import write_bytes_atomic, write_json_atomic
    from cams.jobs import JobError, run_jobs
    from cams.synthesis.requests import Request, run_request

    categories = [c for c in args.categories.split(",") if c]  # "" with --merge: no new runs
    requests = [
        Request(object=f"{c}:{i}", samples=k, method=m)
        for c in categories
        for i in test_instances(c, args.instances)
        for m, k in (("cams", args.samples), ("cams-", args.minus_samples))
        if m in args.methods.split(",")
    ]
    job = functools.partial(run_request, preview=False, score=True)
    results = run_jobs(job, requests, args.workers, label=lambda r: f"{r.object} {r.method}")
    rows = []
    for request, outcome in zip(requests, results.outcomes, strict=True):
        if isinstance(outcome, JobError):
            print(f"FAILED {outcome.message}")
            continue
        for sample in outcome:
            for name, data in sample.files.items():
                write_bytes_atomic(args.out / name, data)
            rows.append({"category": request.object.split(":")[0], "method": request.method,
                         **sample.scores})  # fmt: skip
    for earlier in args.merge:
        merged = json.loads(earlier.read_text())["rows"]
        rows += merged
        categories += sorted({r["category"] for r in merged} - set(categories))
    table: dict[str, dict[str, list[float | None]]] = {}
    for method in ("cams", "cams-"):
        for group in [*categories, "overall"]:
            chosen = [
                r for r in rows if r["method"] == method and group in (r["category"], "overall")
            ]
            arts = [r["art"] for r in chosen if r["art"] is not None]
            table.setdefault(method, {})[group] = [
                float(np.mean([r["pen_percent"] for r in chosen])),
                float(np.mean([r["mov"] for r in chosen])),
                float(np.mean(arts)) if arts else None,
            ]
    header = "| method | " + " | ".join(f"{g} Pen / Mov / Art" for g in [*categories, "overall"])
    print(header + " |")
    print("|---" * (len(categories) + 2) + "|")
    for method, groups in table.items():
        cells = []
        for values in groups.values():
            pen, mov, art = values
            cells.append(f"{pen:.2f} / {mov:.3f} / " + ("N/A" if art is None else f"{art:.3f}"))
        print(f"| {method} (ours) | " + " | ".join(cells) + " |")
    document = {"rows": rows, "table": table, "paper": PAPER}
    if (args.out / "laptop-392026-cams-s0.npz").exists():
        document["diversity"] = _diversity(args.out)
        print("diversity:", document["diversity"])
    write_json_atomic(args.out / "table.json", document)


if __name__ == "__main__":
    main()
