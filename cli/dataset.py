"""``cams dataset``: make the built-in demonstration dataset, and show what a dataset holds.

Only typer, the standard library and the CLI's own helpers are imported here: the generator
(torch, the engine) is imported when a command runs, so ``cams --help`` stays fast.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from cams.constants import DATASET_SEQUENCES, DATASET_TEST_INSTANCES, DATASET_TRAIN_INSTANCES
from cli._console import plain, print_error, print_note, stderr_console
from cli._options import ManoDirOpt, SeedOpt, WorkersOpt

if TYPE_CHECKING:
    from rich.table import Table

app = typer.Typer(help="The built-in demonstration dataset.", no_args_is_help=True)

#: Exit status when sequences failed: bad input, as click's usage errors.
_EXIT_BAD_INPUT = 2
#: Defaults of ``make``: per category 30 training and 10 test instances, 10 sequences each.
DEFAULT_TRAIN, DEFAULT_TEST, DEFAULT_SEQUENCES = (
    DATASET_TRAIN_INSTANCES,
    DATASET_TEST_INSTANCES,
    DATASET_SEQUENCES,
)


def _categories(name: str) -> tuple[str, ...]:
    from cams.errors import InvalidInputError
    from cams.objects.model import CATEGORIES

    if name == "all":
        return tuple(CATEGORIES)
    if name not in CATEGORIES:
        raise InvalidInputError(
            f"unknown category {name!r}; choose one of {sorted(CATEGORIES)} or 'all'"
        )
    return (name,)


@app.command()
def make(
    out: Annotated[Path, typer.Option("--out", help="The dataset folder (new or empty).")],
    category: Annotated[
        str, typer.Option("--category", help="A category, or 'all'.", show_default=True)
    ] = "all",
    train_instances: Annotated[
        int, typer.Option("--train-instances", help="Training instances per category.", min=0)
    ] = DEFAULT_TRAIN,
    test_instances: Annotated[
        int,
        typer.Option(
            "--test-instances", help="Test instances per category (unseen shapes).", min=0
        ),
    ] = DEFAULT_TEST,
    sequences: Annotated[
        int, typer.Option("--sequences", help="Sequences per instance (modes take turns).", min=1)
    ] = DEFAULT_SEQUENCES,
    hand: Annotated[str, typer.Option("--hand", help="Hand model: builtin or mano.")] = "builtin",
    workers: WorkersOpt = 0,
    seed: SeedOpt = 0,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue a dataset whose run stopped.")
    ] = False,
    effort: Annotated[
        float,
        typer.Option(
            "--effort",
            help="Fitting steps as a fraction of the generator's defaults (quick trials: 0.1).",
            min=0.01,
            max=4.0,
        ),
    ] = 1.0,
    modes: Annotated[
        Path | None,
        typer.Option(
            "--modes",
            help="Folder of grasp-mode files (CATEGORY.json) to use instead of the built-in ones.",
            show_default=False,
        ),
    ] = None,
    mano_dir: ManoDirOpt = None,
    ray: Annotated[
        str | None,
        typer.Option(
            "--ray",
            metavar="ADDRESS",
            help="Run on an existing Ray cluster (e.g. 'auto', 'ray://HOST:10001') instead of "
            "local workers; needs the extra cams[ray].",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Generate demonstrations: one motion file per sequence, and a manifest.json.

    Per category, instance and sequence one motion file, scored like captured data; the same
    seed gives the same files byte for byte. A run that stops continues with --resume.
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from cams.dataset.grasp_modes import load_grasp_modes
    from cams.dataset.storage import DatasetParameters, make_dataset

    if hand not in ("builtin", "mano"):
        print_error(f"--hand must be 'builtin' or 'mano', got {hand!r}")
        raise typer.Exit(_EXIT_BAD_INPUT)
    params = DatasetParameters(
        categories=_categories(category),
        train_instances=train_instances,
        test_instances=test_instances,
        sequences=sequences,
        seed=seed,
        hand=hand,
        effort=effort,
    )
    for name in params.categories:  # every mode file read (and checked) before any work
        load_grasp_modes(name, modes)
    columns = ("{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=stderr_console(), transient=True) as bar:
        task = bar.add_task("generating", total=None)

        def planned(todo: int, done: int) -> None:
            bar.update(task, total=todo)
            if done:
                print_note(f"Resuming: {done} sequence{'s' if done != 1 else ''} already made.")

        report = make_dataset(
            out,
            params,
            workers=workers,
            resume=resume,
            progress=lambda _: bar.advance(task),
            modes_folder=modes,
            mano_dir=mano_dir,
            planned=planned,
            ray=ray,
        )
    for error in report.errors:
        print_error(error.message)
    if report.errors:
        print_note(
            f"{len(report.errors)} instance{'s' if len(report.errors) != 1 else ''} failed "
            f"({report.planned - report.skipped - report.made} of {report.planned} sequences "
            "not made); fix the cause and run again with --resume."
        )
        raise typer.Exit(_EXIT_BAD_INPUT)
    stderr_console().print(
        plain(f"wrote {report.made} sequences to {report.out} ({report.planned} in the dataset)"),
        soft_wrap=True,
    )


def _cell(value: float | None, digits: int = 3) -> str:
    return "N/A" if value is None else f"{value:.{digits}f}"


def _tables(summary: dict[str, Any]) -> list[Table]:
    from rich.table import Table

    counts = Table(title="Sequences per category, split and grasp mode")
    for name in ("category", "split", "mode", "instances", "sequences", "frames"):
        counts.add_column(
            name, justify="right" if name in ("instances", "sequences", "frames") else "left"
        )
    for row in summary["groups"]:
        counts.add_row(
            *(
                plain(str(row[k]))
                for k in ("category", "split", "mode", "instances", "sequences", "frames")
            )
        )
    scores = Table(title="Scores (Pen % lower is better; Mov and Art higher is better)")
    for name in ("category", "sequences", "Pen (%)", "Mov", "Art"):
        scores.add_column(name, justify="left" if name == "category" else "right")
    groups = [*summary["per_category"].items(), ("Overall", summary["overall"])]
    for name, row in groups:
        scores.add_row(
            plain(name),
            plain(str(row["sequences"])),
            plain(_cell(row["pen_percent"], 2)),
            plain(_cell(row["mov"])),
            plain(_cell(row["art"])),
        )
    return [counts, scores]


@app.command()
def show(
    folder: Annotated[Path, typer.Argument(metavar="DIR", help="A dataset folder.")],
) -> None:
    """Print a dataset's counts per category, split and mode, and its mean scores."""
    from rich.console import Console

    from cams.dataset.storage import read_manifest, summarize_manifest

    summary = summarize_manifest(read_manifest(folder))
    console = Console()
    if summary["status"] != "complete":
        print_note(f"{folder} holds an interrupted run: make it again with --resume to finish it.")
    for table in _tables(summary):
        console.print(table)


@app.command()
def filmstrips(
    folder: Annotated[Path, typer.Argument(metavar="DIR", help="A dataset folder.")],
    out: Annotated[Path, typer.Option("--out", help="Folder for the PNGs.")],
) -> None:
    """Render the first sequence of each category's grasp mode in DIR as a filmstrip: six
    frames, hand and object (PNG, CATEGORY-MODE.png)."""
    from cams.dataset.storage import read_manifest
    from cams.motion import load_motion
    from cams.viz import write_png
    from cams.viz.filmstrip import filmstrip

    seen: dict[tuple[str, str], str] = {}
    for record in read_manifest(folder)["sequences"]:
        seen.setdefault((record["category"], record["mode"]), record["file"])
    if not seen:
        print_error(f"{folder} lists no sequences (an interrupted run: finish it with --resume)")
        raise typer.Exit(_EXIT_BAD_INPUT)
    for (category, mode), name in sorted(seen.items()):
        path = out / f"{category}-{mode}.png"
        write_png(path, filmstrip(load_motion(folder / Path(name).name)))
        stderr_console().print(plain(f"wrote {path}"), soft_wrap=True)
