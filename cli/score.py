"""``cams score``: Pen / Mov / Art of motion files, as a table and as JSON."""

import json
import os
import tempfile
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from cams.metrics import ScoreParams, score_files
from cams.metrics.score import default_workers, expand
from cli._options import ManoDirOpt, SeedOpt

out = Console()
err = Console(stderr=True)


def _cell(value: float | None, percent: bool = False) -> str:
    if value is None:
        return "N/A"
    return f"{value:.2f}" if percent else f"{value:.3f}"


def _table(report: dict[str, Any]) -> Table:
    categories = sorted(report["per_category"])
    table = Table(title="Pen (%) lower is better; Mov and Art higher is better")
    table.add_column("method", no_wrap=True)
    for group in [*categories, "Overall"]:
        for metric in ("Pen", "Mov", "Art"):
            table.add_column(f"{group}\n{metric}", justify="right")
    for method in sorted(report["overall"]):
        row = [method]
        for group in [*categories, "Overall"]:
            scores = report["overall" if group == "Overall" else "per_category"]
            cell = scores.get(method) if group == "Overall" else scores[group].get(method)
            if cell is None:
                row += ["-", "-", "-"]
            else:
                row += [_cell(cell["pen_percent"], True), _cell(cell["mov"]), _cell(cell["art"])]
        table.add_row(*row)
    return table


def _write_json(path: Path, report: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, tmp = tempfile.mkstemp(dir=path.parent, suffix=".json.tmp")
    with os.fdopen(handle, "w") as f:
        json.dump(report, f, indent=2)
    os.replace(tmp, path)


def score(
    motions: Annotated[
        list[Path],
        typer.Argument(metavar="MOTION...", help="Motion files (.npz), or folders of them."),
    ],
    json_path: Annotated[
        Path | None, typer.Option("--json", help="Also write the scores as JSON to this file.")
    ] = None,
    workers: Annotated[int, typer.Option(help="Worker processes (0: one per core).", min=0)] = 0,
    fps: Annotated[float, typer.Option(help="Frames per second of the motions.", min=1e-3)] = 30.0,
    seed: SeedOpt = 0,
    mano_dir: ManoDirOpt = None,
) -> None:
    """Score motions: Pen (% of hand vertices > 5 mm inside), Mov and Art (paper's Table 2).

    Prints one row per method found in the files, per category and overall. Files that cannot
    be scored are listed with the reason; the exit code is then 2.
    """
    files = expand(motions)
    params = ScoreParams(fps=fps, seed=seed)
    with Progress(console=err, transient=True) as progress:
        task = progress.add_task("scoring", total=len(files))
        report = score_files(
            files,
            params,
            mano_dir,
            workers or default_workers(),
            progress=lambda _: progress.advance(task),
        )
    if report["per_file"]:
        out.print(_table(report))
    if json_path is not None:
        _write_json(json_path, report)
    for problem in report["errors"]:
        err.print(f"[bold red]Error:[/] {problem['message']}", highlight=False, soft_wrap=True)
    if report["errors"]:
        raise typer.Exit(code=2)
