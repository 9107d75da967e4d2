"""``cams synthesize``: hand motions from an object, its goals and a start hand.

Only typer, the standard library and the CLI's own helpers are imported here: torch, the
planner and the engine are imported when the command runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from cli._console import plain, print_error, stderr_console
from cli._options import CategoryOpt, ManoDirOpt, PackageDirOpt, SeedOpt, WorkersOpt

#: Exit status for bad input, as click's usage errors.
_EXIT_BAD_INPUT = 2
#: The object synthesized when none is named: the built-in dataset's first test-split laptop.
DEFAULT_OBJECT = "laptop:392026"


def synthesize(
    target: Annotated[
        str | None,
        typer.Argument(
            metavar="[OBJECT]",
            help="A URDF, a mesh file (give --category) or CATEGORY[:SEED] (default: "
            f"{DEFAULT_OBJECT}, a test-split laptop of the built-in dataset).",
            show_default=False,
        ),
    ] = None,
    goals: Annotated[
        Path | None,
        typer.Option("--goals", help="Goal file (default: the category's example goals)."),
    ] = None,
    start_hand: Annotated[
        Path | None,
        typer.Option(
            "--start-hand",
            help='H0: JSON {"pose": [48], "wrist": [3]} or a motion file (its first frame); '
            "default: 30 cm from the object, palm toward it, fingers relaxed.",
        ),
    ] = None,
    samples: Annotated[int, typer.Option("--samples", min=1, max=1000, help="Samples.")] = 1,
    seed: SeedOpt = 0,
    out: Annotated[Path, typer.Option("--out", help="Folder for the outputs.")] = Path(
        "synthesized"
    ),
    method: Annotated[
        str,
        typer.Option(
            "--method",
            help="cams; cams- (stage 1 alone: no contact-aware optimisation); the baselines "
            "grasptta, manipnet, and grasptta-opt, manipnet-opt (then penetration-only "
            "optimisation).",
        ),
    ] = "cams",
    ablation: Annotated[
        str | None,
        typer.Option("--ablation", help="no-contact: the paper's CAMS- (same as --method cams-)."),
    ] = None,
    checkpoint: Annotated[
        Path | None,
        typer.Option("--checkpoint", help="Planner checkpoint (default: the package's)."),
    ] = None,
    baseline: Annotated[
        Path | None,
        typer.Option(
            "--baseline", help="The baseline's checkpoint for its methods (default: the package's)."
        ),
    ] = None,
    hand: Annotated[str, typer.Option("--hand", help="Hand model: builtin or mano.")] = "builtin",
    mano_dir: ManoDirOpt = None,
    category: CategoryOpt = None,
    package_dir: PackageDirOpt = None,
    effort: Annotated[
        float,
        typer.Option(
            "--effort", min=0.01, max=4.0, help="Fitting steps as a fraction of the defaults."
        ),
    ] = 1.0,
    score: Annotated[bool, typer.Option("--score", help="Print each sample's scores.")] = False,
    preview: Annotated[
        bool, typer.Option("--preview/--no-preview", help="Write the GLB, PNG and GIF.")
    ] = True,
    batch: Annotated[
        Path | None,
        typer.Option("--batch", help="A JSON list of requests (object, goals, samples, ...)."),
    ] = None,
    workers: WorkersOpt = 0,
    ray: Annotated[
        str | None,
        typer.Option("--ray", metavar="ADDRESS", help="Run a --batch on this Ray cluster."),
    ] = None,
) -> None:
    """Synthesize hand motions that take an object through its goals: the planner's samples,
    then stage 1 (finger embeddings) and stage 2 (contact and penetration). Per sample a
    motion file, an animated GLB, a PNG filmstrip and a GIF in --out. With --batch, every
    request of a JSON file, in worker processes (or on a Ray cluster with --ray)."""
    from cams.errors import OutputFileError
    from cams.synthesis import METHODS
    from cams.synthesis.requests import Request, read_batch

    if ablation is not None:
        if ablation != "no-contact":
            print_error(f"--ablation must be no-contact, got {ablation!r}")
            raise typer.Exit(_EXIT_BAD_INPUT)
        method = "cams-"
    if method not in METHODS:
        print_error(f"--method must be one of {', '.join(METHODS)}, got {method!r}")
        raise typer.Exit(_EXIT_BAD_INPUT)
    if batch is not None:
        if target is not None:
            print_error("give an OBJECT or --batch FILE, not both")
            raise typer.Exit(_EXIT_BAD_INPUT)
        requests = read_batch(batch)
    else:
        requests = [
            Request(
                object=target or DEFAULT_OBJECT,
                goals=None if goals is None else str(goals),
                start_hand=None if start_hand is None else str(start_hand),
                samples=samples,
                seed=seed,
                method=method,
                category=category,
                checkpoint=None if checkpoint is None else str(checkpoint),
                baseline=None if baseline is None else str(baseline),
                package_dir=None if package_dir is None else str(package_dir),
            )
        ]
    _check_writable(out, OutputFileError)
    common = {
        "hand": hand,
        "mano_dir": None if mano_dir is None else str(mano_dir),
        "effort": effort,
        "preview": preview,
        "score": score,
    }
    if batch is None:
        outcomes = [_run_one(requests[0], common)]
    else:
        outcomes = _run_batch(requests, common, workers, ray)
    failed = _report(requests, outcomes, out, score)
    if failed:
        raise typer.Exit(_EXIT_BAD_INPUT)


def _progress() -> Any:
    """A rich progress bar on stderr that goes away when done."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    return Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=stderr_console(),
        transient=True,
    )


def _run_one(request: Any, common: dict[str, Any]) -> Any:
    """One request in this process, with a progress bar per sample."""
    from cams.synthesis.requests import run_request

    with _progress() as bar:
        tasks: dict[int, Any] = {}

        def progress(sample: int, done: int, total: int) -> None:
            if sample not in tasks:
                tasks[sample] = bar.add_task(f"sample {sample}: fitting", total=total)
            bar.update(tasks[sample], completed=done)

        # Bad input in a single request is the user's to fix now: one sentence, exit 2.
        return run_request(request, progress=progress, **common)


def _run_batch(requests: list[Any], common: dict[str, Any], workers: int, ray: str | None) -> Any:
    """Every request in worker processes (or Ray tasks), each failure kept as a JobError."""
    import functools

    from cams.jobs import run_jobs, run_on_ray
    from cams.synthesis.requests import run_request

    job = functools.partial(run_request, **common)
    with _progress() as bar:
        task = bar.add_task("synthesizing", total=len(requests))
        if ray is not None:
            found = run_on_ray(
                ray,
                job,
                requests,
                label=lambda r: r.label,
                received=lambda index, value: bar.advance(task),
            )
            return found
        results = run_jobs(
            job, requests, workers, lambda name: bar.advance(task), label=lambda r: r.label
        )
        return list(results.outcomes)


def _check_writable(out: Path, error: type[Exception]) -> None:
    """Refuse an --out that cannot hold files before any work is done."""
    import tempfile

    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as err:
        raise error(f"cannot write into {str(out)!r}: {err.strerror or err}") from None


def _report(requests: list[Any], outcomes: list[Any], out: Path, score: bool) -> int:
    """Write each sample's files (the motion file last), print the scores or the files and
    each failure; the number of requests that failed."""
    from rich.console import Console
    from rich.table import Table

    from cams.io.atomic import write_bytes_atomic
    from cams.jobs import JobError

    table = Table(title="Pen (%) lower is better; Mov and Art higher is better")
    for column in ("request", "motion file", "Pen", "Mov", "Art"):
        table.add_column(column, justify="left" if column == "motion file" else "right")
    failed = 0
    for k, outcome in enumerate(outcomes):
        if isinstance(outcome, JobError):
            print_error(outcome.message)
            failed += 1
            continue
        for sample in outcome:
            for name, data in sample.files.items():
                write_bytes_atomic(out / name, data)
            motion_file = out / list(sample.files)[-1]
            if sample.scores is None:
                stderr_console().print(plain(f"wrote {motion_file}"), soft_wrap=True)
                continue
            s = sample.scores
            art = "N/A" if s["art"] is None else f"{s['art']:.3f}"
            table.add_row(
                str(k), plain(str(motion_file)), f"{s['pen_percent']:.2f}", f"{s['mov']:.3f}", art
            )
    if score:
        Console().print(table)
    if failed:
        print_error(f"{failed} of {len(requests)} requests failed")
    return failed
