"""``cams preprocess``: motion files -> one training file of the CAMS representation.

Only typer, the standard library and the CLI's own helpers are imported here: the
representation (numpy, the engine, torch) is imported when the command runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from cli._console import plain, print_error, print_note, stderr_console
from cli._options import ManoDirOpt, SeedOpt, WorkersOpt

#: Exit status for bad input, as click's usage errors.
_EXIT_BAD_INPUT = 2


def preprocess(
    data: Annotated[
        list[Path],
        typer.Option(
            "--data",
            metavar="DIR_OR_FILES",
            help="Motion files (.npz) or folders of them (a dataset's manifest.json is read), "
            "released CAMS meta files (*_meta.torch), or a HOI4D folder (imported).",
        ),
    ],
    out: Annotated[
        Path | None, typer.Option("--out", help="The training file to write (.npz).")
    ] = None,
    describe: Annotated[
        bool, typer.Option("--describe", help="Print what was found; write nothing.")
    ] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite --out.")] = False,
    category: Annotated[
        str | None,
        typer.Option("--category", help="Use only this category's motions (a dataset holds all)."),
    ] = None,
    stages: Annotated[
        str,
        typer.Option(
            "--stages",
            help="'labels': the motions' own stages; 'motion': found from the object's motion.",
        ),
    ] = "labels",
    hand: Annotated[
        str,
        typer.Option(
            "--hand",
            help="The hand imported data drive: 'mano' (its betas; needs MANO) or 'builtin' "
            "(standing in where MANO is absent). Motion files name their own.",
        ),
    ] = "mano",
    workers: WorkersOpt = 0,
    seed: SeedOpt = 0,
    mano_dir: ManoDirOpt = None,
) -> None:
    """Turn demonstrations into the planner's training data: contact targets, finger
    embeddings and flags per stage, the condition's surface points, goals and start hand."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn
    from rich.table import Table

    from cams.representation.preprocess import describe as describe_found
    from cams.representation.preprocess import find_motions
    from cams.representation.preprocess import preprocess as run

    if hand not in ("mano", "builtin"):
        print_error(f"--hand must be mano or builtin, got {hand!r}")
        raise typer.Exit(_EXIT_BAD_INPUT)
    found = find_motions(data, hand=hand, mano_dir=mano_dir)
    if describe:
        report = describe_found(found)
        title = f"{report['files']} motion files"
        if report["imported"]:
            title += f", {report['imported']} imported sequences"
        table = Table(title=title)
        table.add_column("category | hand | stages")
        table.add_column("sequences", justify="right")
        for key, count in sorted(report["groups"].items()):
            table.add_row(plain(key), str(count))
        Console().print(table)
        for problem in report["unreadable"]:
            print_error(f"{problem['file']}: {problem['reason']}")
        return
    if out is None:
        print_error("give --out FILE (or --describe to only look)")
        raise typer.Exit(_EXIT_BAD_INPUT)
    if out.is_dir():
        print_error(f"cannot write {str(out)!r}: it is a folder")
        raise typer.Exit(_EXIT_BAD_INPUT)
    if out.exists() and not force:
        print_error(f"{str(out)!r} exists; give --force to overwrite it")
        raise typer.Exit(_EXIT_BAD_INPUT)
    columns = ("{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=stderr_console(), transient=True) as bar:
        # The total is known once the files of the category are picked out.
        task = bar.add_task("representing", total=None)
        manifest = run(
            found,
            out,
            seed=seed,
            workers=workers,
            mano_dir=mano_dir,
            progress=lambda _: bar.advance(task),
            stages=stages,
            category=category,
            planned=lambda total: bar.update(task, total=total),
        )
    for problem in manifest["skipped"]:
        print_error(f"skipped {problem['file']}: {problem['reason']}")
    used, skipped = len(manifest["sequences"]), len(manifest["skipped"])
    if skipped:
        print_note(f"{skipped} file{'s' if skipped != 1 else ''} skipped (listed in the manifest).")
    stderr_console().print(
        plain(f"wrote {used} {manifest['category']} sequences to {out}"), soft_wrap=True
    )
