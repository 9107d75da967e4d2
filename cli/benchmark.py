"""``cams benchmark``: every method on every test instance, scored, in the paper's Table 2.

Only typer, the standard library and the CLI's own helpers are imported here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from cli._console import plain, print_error, stderr_console
from cli._options import ManoDirOpt, SeedOpt, WorkersOpt

#: Exit status for bad input, as click's usage errors.
_EXIT_BAD_INPUT = 2


def benchmark(
    data: Annotated[
        list[Path] | None,
        typer.Option(
            "--data",
            metavar="PATH",
            help="Repeatable. A dataset folder of `cams dataset make`: its test instances, with "
            "its test sequences as the GT row; or motion files, a HOI4D folder or released meta "
            "files: each test sequence (every fifth shape) is a task, and the GT (default: the "
            "built-in test split, no GT).",
        ),
    ] = None,
    samples: Annotated[int, typer.Option("--samples", min=1, max=100, help="Samples.")] = 5,
    instances: Annotated[
        int | None,
        typer.Option("--instances", min=1, help="Test instances per category (default: all)."),
    ] = None,
    categories: Annotated[
        str, typer.Option("--categories", help="Comma-separated categories.")
    ] = "laptop,bucket,scissors,pliers,kettle",
    methods: Annotated[
        str,
        typer.Option("--methods", help="Comma-separated methods (default: all six)."),
    ] = "cams,cams-,grasptta,grasptta-opt,manipnet,manipnet-opt",
    out: Annotated[Path, typer.Option("--out", help="Folder for the results.")] = Path("benchmark"),
    hand: Annotated[str, typer.Option("--hand", help="Hand model: builtin or mano.")] = "builtin",
    mano_dir: ManoDirOpt = None,
    workers: WorkersOpt = 0,
    ray: Annotated[
        str | None, typer.Option("--ray", metavar="ADDRESS", help="Run on this Ray cluster.")
    ] = None,
    seed: SeedOpt = 0,
) -> None:
    """Run every method on every test instance of every category, score them, and write
    table.md / table.json (the paper's Table 2 layout, its published figures beside) and
    contact_sheet.png in --out. Finished instances are not redone."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from cams.benchmark import (
        BENCHMARK_METHODS,
        benchmark_table,
        builtin_cases,
        check_checkpoints,
        contact_sheet_image,
        dataset_cases,
        method_seconds,
        motion_cases,
        run_benchmark,
        table_markdown,
    )
    from cams.io.atomic import write_bytes_atomic, write_json_atomic
    from cams.motion import load_motion
    from cams.objects import CATEGORIES
    from cams.viz.render import png_bytes

    chosen = [c for c in categories.split(",") if c]
    wrong = [c for c in chosen if c not in CATEGORIES]
    if wrong or not chosen:
        print_error(
            f"unknown category {wrong[0] if wrong else ''!r}; give some of {', '.join(CATEGORIES)}"
        )
        raise typer.Exit(_EXIT_BAD_INPUT)
    asked = tuple(m for m in methods.split(",") if m)
    unknown = [m for m in asked if m not in BENCHMARK_METHODS]
    if unknown or not asked:
        print_error(
            f"unknown method {unknown[0] if unknown else ''!r}; give some of "
            f"{', '.join(BENCHMARK_METHODS)}"
        )
        raise typer.Exit(_EXIT_BAD_INPUT)
    if hand not in ("builtin", "mano"):
        print_error(f"unknown hand model {hand!r}; choose builtin or mano")
        raise typer.Exit(_EXIT_BAD_INPUT)
    for path in data or []:
        if not path.exists():
            print_error(f"{str(path)!r} does not exist")
            raise typer.Exit(_EXIT_BAD_INPUT)
    check_checkpoints(chosen, asked, hand)  # a missing network: one sentence, before any work
    where = None if mano_dir is None else str(mano_dir)
    datasets = [p for p in data or [] if _is_dataset(p)]
    others = [p for p in data or [] if p not in datasets]
    cases = [] if data else builtin_cases(chosen, instances)
    if datasets:
        cases += dataset_cases(datasets, chosen, instances)
    if others:
        cases += motion_cases(others, chosen, out, hand, where, instances)
    out.mkdir(parents=True, exist_ok=True)
    columns = ("{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=stderr_console(), transient=True) as bar:
        task = bar.add_task("benchmark", total=len(cases))
        records, failures = run_benchmark(
            cases, out, asked, samples, seed, workers, hand, where, ray,
            progress=lambda name: bar.advance(task),
        )  # fmt: skip
    for failure in failures:
        print_error(failure)
    table = benchmark_table(records, chosen)
    note = (
        ""
        if data
        else (
            "No GT row: give --data with the dataset folders (`cams dataset make`) to score the "
            "demonstrations of these test instances."
        )
    )
    seconds = method_seconds(records)
    timing = "Seconds of each method's own work (one thread per worker), summed: " + ", ".join(
        f"{name} {value:.0f}" for name, value in seconds.items()
    )
    markdown = table_markdown(table, chosen, "\n\n".join(n for n in (note, timing) if n))
    write_bytes_atomic(out / "table.md", markdown.encode())
    write_json_atomic(
        out / "table.json",
        {"table": table, "categories": chosen, "methods": list(asked), "samples": samples,
         "seed": seed, "cases": [r["case"] for r in records], "seconds": seconds,
         "failures": failures},
    )  # fmt: skip
    firsts = {}
    for record in sorted(records, key=lambda r: r["case"]):
        for row in record["rows"]:
            key = (row["method"], row["category"])
            if key not in firsts and row["method"] != "gt":
                firsts[key] = load_motion(out / "motions" / row["file"])
    if firsts:
        write_bytes_atomic(
            out / "contact_sheet.png", png_bytes(contact_sheet_image(firsts, chosen))
        )
    typer.echo(markdown)
    stderr_console().print(plain(f"wrote {out / 'table.md'}, table.json, contact_sheet.png"))
    if failures:
        raise typer.Exit(_EXIT_BAD_INPUT)


def _is_dataset(path: Path) -> bool:
    """Whether ``path`` is a dataset folder of `cams dataset make` (its manifest says so)."""
    from cams.dataset.storage import read_manifest
    from cams.errors import ModelFileError

    try:
        read_manifest(path)
    except (FileNotFoundError, NotADirectoryError, ModelFileError):
        return False
    return True
