"""``cams score``: Pen / Mov / Art of motion files, as a table and as JSON.

Only typer, the standard library and the CLI's own helpers are imported here: the scorer (numpy,
the engine, torch) is imported when the command runs, so ``cams --help`` stays fast.
"""

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from cli._console import plain, print_error, print_note, stderr_console
from cli._options import FpsOpt, ManoDirOpt, SeedOpt, WorkersOpt

if TYPE_CHECKING:
    from rich.table import Table

#: Exit status when a file could not be scored or nothing was: bad input, as click's usage errors.
_EXIT_BAD_INPUT = 2


def _cell(value: float | None, percent: bool = False) -> str:
    if value is None:
        return "N/A"
    return f"{value:.2f}" if percent else f"{value:.3f}"


def _table(report: dict[str, Any], sim: bool = False) -> "Table":
    from rich.table import Table

    categories = sorted(report["per_category"])
    title = "Pen (%) lower is better; Mov and Art higher is better"
    if sim:
        title += "; Sim: share of sequences the simulated object follows"
    metrics = ("Pen", "Mov", "Art", "Sim") if sim else ("Pen", "Mov", "Art")
    table = Table(title=title)
    table.add_column("method", no_wrap=True)
    for group in [*categories, "Overall"]:
        for metric in metrics:
            # Method and category names come from the files: cells are literal text, not markup.
            header = plain(group)
            header.append(f"\n{metric}")
            table.add_column(header, justify="right")
    for method in sorted(report["overall"]):
        row = [plain(method)]
        for group in [*categories, "Overall"]:
            scores = report["overall" if group == "Overall" else "per_category"]
            cell = scores.get(method) if group == "Overall" else scores[group].get(method)
            if cell is None:
                row += [plain("-")] * len(metrics)
            else:
                row += [
                    plain(_cell(cell["pen_percent"], True)),
                    plain(_cell(cell["mov"])),
                    plain(_cell(cell["art"])),
                ]
                if sim:
                    row.append(plain(_cell(cell.get("sim_success"))))
        table.add_row(*row)
    return table


def score(
    motions: Annotated[
        list[Path],
        typer.Argument(metavar="MOTION...", help="Motion files (.npz), or folders of them."),
    ],
    json_path: Annotated[
        Path | None, typer.Option("--json", help="Also write the scores as JSON to this file.")
    ] = None,
    workers: WorkersOpt = 0,
    fps: FpsOpt = None,
    seed: SeedOpt = 0,
    mano_dir: ManoDirOpt = None,
    sim: Annotated[
        bool,
        typer.Option(
            "--sim",
            help="Also replay each motion in the MuJoCo physics simulator: does the object "
            "follow? (the optional extra: pip install 'cams[sim]')",
        ),
    ] = False,
) -> None:
    """Score motions: Pen (% of hand vertices deeper than the penetration depth inside a part),
    Mov and Art (the paper's Table 2; thresholds in cams.constants).

    Prints one row per method found in the files, per category and overall. Each file is
    scored once, however often it is named. Files that cannot be scored are listed with the
    reason and the others are still scored; the exit code is then 2, as when nothing was found.

    With --sim each motion is also replayed in MuJoCo, the hand driven along its path and the
    object free (cams.simulation): Sim is the share of sequences whose object ends every stage
    where the motion has it; the JSON gives each file's errors.
    """
    from rich.console import Console
    from rich.progress import Progress

    from cams.io.atomic import write_json_atomic
    from cams.jobs import plan_workers
    from cams.metrics import ScoreParams, score_files
    from cams.metrics.score import expand

    if json_path is not None and json_path.is_dir():  # before minutes of scoring, not after
        print_error(f"cannot write {str(json_path)!r}: it is a folder")
        raise typer.Exit(_EXIT_BAD_INPUT)
    files, empty_folders = expand(motions)
    for problem in empty_folders:
        print_error(problem)
    if not files:
        print_error("nothing to score: no motion files (*.npz) among the paths given")
        raise typer.Exit(_EXIT_BAD_INPUT)
    settings = None
    if sim:
        from cams.simulation import SimSettings, SimulationUnavailableError
        from cams.simulation.extra import require

        try:
            require("mujoco")
            require("coacd")
        except SimulationUnavailableError as err:
            print_error(str(err))
            raise typer.Exit(_EXIT_BAD_INPUT) from None
        settings = SimSettings() if fps is None else SimSettings(fps=fps)
    params = ScoreParams(seed=seed) if fps is None else ScoreParams(fps=fps, seed=seed)
    used = plan_workers(workers, len(files))
    if workers and used < workers:
        print_note(
            f"Using {used} worker process{'es' if used > 1 else ''}, not {workers}: one per "
            f"core at most, and no more than the {len(files)} file{'s' if len(files) > 1 else ''}."
        )
    with Progress(console=stderr_console(), transient=True) as progress:
        task = progress.add_task("scoring", total=len(files))
        report = score_files(
            files, params, mano_dir, used, progress=lambda _: progress.advance(task), sim=settings
        )
    if report["per_file"]:
        Console().print(_table(report, sim))
    for problem in report["errors"]:
        print_error(problem["message"])
    failed = bool(report["errors"] or empty_folders)
    if json_path is not None:
        from cams.errors import OutputFileError

        try:
            write_json_atomic(json_path, report)
        except OutputFileError as err:
            print_error(str(err))
            failed = True
    if failed:
        raise typer.Exit(_EXIT_BAD_INPUT)
