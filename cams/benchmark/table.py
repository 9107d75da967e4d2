"""The benchmark's table in the paper's Table 2 layout, and its contact sheet.

Rows: GT and the methods; columns: Pen (%) / Mov / Art per category and overall, each the mean
over the sequences (Art over the sequences with an articulated part: the kettle has none).
The paper's published figures stand beside ours where this project's references hold them:
the overall CAMS and ground-truth rows (the per-category figures and the baselines' rows are
not in them, so they are left blank rather than guessed).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "PAPER",
    "ROW_NAMES",
    "benchmark_table",
    "contact_sheet_image",
    "method_seconds",
    "table_markdown",
]

#: The paper's Table 2, overall Pen (%), Mov, Art, as issue 11 quotes them.
PAPER = {
    "gt": {"overall": (0.211, 1.0, 0.992)},
    "cams": {"overall": (0.221, 0.983, 0.997)},
}

ROW_NAMES = {
    "gt": "GT",
    "cams": "CAMS",
    "cams-": "CAMS-",
    "grasptta": "GraspTTA",
    "grasptta-opt": "GraspTTA w/ opt",
    "manipnet": "ManipNet",
    "manipnet-opt": "ManipNet w/ opt",
}


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def benchmark_table(
    records: Sequence[dict[str, Any]], categories: Sequence[str]
) -> dict[str, dict[str, dict[str, float | int | None]]]:
    """method -> group (each category, "overall") -> pen_percent, mov, art, sequences."""
    rows = [row for record in records for row in record["rows"]]
    methods = [m for m in ROW_NAMES if any(r["method"] == m for r in rows)]
    table: dict[str, dict[str, dict[str, float | int | None]]] = {}
    for method in methods:
        for group in [*categories, "overall"]:
            chosen = [
                r for r in rows if r["method"] == method and group in (r["category"], "overall")
            ]
            table.setdefault(method, {})[group] = {
                "pen_percent": _mean([r["pen_percent"] for r in chosen]),
                "mov": _mean([r["mov"] for r in chosen]),
                "art": _mean([r["art"] for r in chosen if r["art"] is not None]),
                "sequences": len(chosen),
            }
    return table


def method_seconds(records: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Each piece of work's seconds (:func:`cams.synthesis.synthesize_methods`' timings),
    summed over the cases."""
    seconds: dict[str, float] = {}
    for record in records:
        for name, value in record.get("seconds", {}).items():
            seconds[name] = seconds.get(name, 0.0) + value
    return seconds


def _cell(values: dict[str, Any] | None) -> str:
    if not values or values.get("sequences") == 0:
        return "—"
    pen, mov, art = values["pen_percent"], values["mov"], values["art"]
    return f"{pen:.3f} / {mov:.3f} / " + ("N/A" if art is None else f"{art:.3f}")


def table_markdown(table: dict[str, Any], categories: Sequence[str], note: str = "") -> str:
    """The table as Markdown, ours then the paper's rows."""
    groups = [*categories, "overall"]
    lines = [
        "| method | " + " | ".join(f"{g} Pen / Mov / Art" for g in groups) + " |",
        "|---" * (len(groups) + 1) + "|",
    ]
    for method, cells in table.items():
        lines.append(
            f"| {ROW_NAMES[method]} (ours) | "
            + " | ".join(_cell(cells.get(g)) for g in groups)
            + " |"
        )
    for method, published in PAPER.items():
        cells = []
        for g in groups:
            if g in published:
                pen, mov, art = published[g]
                cells.append(f"{pen:.3f} / {mov:.3f} / {art:.3f}")
            else:
                cells.append("—")
        lines.append(f"| {ROW_NAMES[method]} (paper, HOI4D) | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    return text + (f"\n{note}\n" if note else "")


def contact_sheet_image(
    motions: dict[tuple[str, str], Any], categories: Sequence[str]
) -> np.ndarray:
    """(H, W, 3) uint8: a row per method, a column per category, each cell one frame of one of
    its motions (two thirds into the last stage; white where there is none)."""
    from cams.viz import contact_sheet
    from cams.viz.filmstrip import scene_frames

    methods = [m for m in ROW_NAMES if any(k[0] == m for k in motions)]
    images = []
    size = 200
    for method in methods:
        for category in categories:
            motion = motions.get((method, category))
            if motion is None:
                images.append(np.full((size, size, 3), 255, dtype=np.uint8))
                continue
            bounds = motion.stage_boundaries
            frame = int(bounds[-2] + (bounds[-1] - bounds[-2]) * 2 // 3)
            images.append(scene_frames(motion, np.array([frame]), size=size)[0])
    return contact_sheet(images, columns=len(categories))
