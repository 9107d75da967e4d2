"""``cams synthesize``: hand motions from an object, its goals and a start hand.

Only typer, the standard library and the CLI's own helpers are imported here: torch, the
planner and the engine are imported when the command runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from cli._console import plain, print_error, stderr_console
from cli._options import CategoryOpt, ManoDirOpt, PackageDirOpt, SeedOpt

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
        str, typer.Option("--method", help="cams, or cams- (no contact term in stage 2).")
    ] = "cams",
    ablation: Annotated[
        str | None,
        typer.Option("--ablation", help="no-contact: the paper's CAMS- (same as --method cams-)."),
    ] = None,
    checkpoint: Annotated[
        Path | None,
        typer.Option("--checkpoint", help="Planner checkpoint (default: the package's)."),
    ] = None,
    hand: Annotated[str, typer.Option("--hand", help="Hand model: builtin or mano.")] = "builtin",
    mano_dir: ManoDirOpt = None,
    category: CategoryOpt = None,
    package_dir: PackageDirOpt = None,
    score: Annotated[bool, typer.Option("--score", help="Print each sample's scores.")] = False,
    preview: Annotated[
        bool, typer.Option("--preview/--no-preview", help="Write the GLB, PNG and GIF.")
    ] = True,
) -> None:
    """Synthesize hand motions that take an object through its goals: the planner's samples,
    then stage 1 (finger embeddings) and stage 2 (contact and penetration). Per sample a
    motion file, an animated GLB, a PNG filmstrip and a GIF in --out."""
    import os

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from cams.errors import OutputFileError
    from cams.objects.examples import example_goal_document
    from cams.objects.goals import load_goals, parse_goals
    from cams.objects.resolve import resolve_object
    from cams.synthesis import METHODS, load_start_hand, synthesize

    if ablation is not None:
        if ablation != "no-contact":
            print_error(f"--ablation must be no-contact, got {ablation!r}")
            raise typer.Exit(_EXIT_BAD_INPUT)
        method = "cams-"
    if method not in METHODS:
        print_error(f"--method must be one of {', '.join(METHODS)}, got {method!r}")
        raise typer.Exit(_EXIT_BAD_INPUT)
    spec = target or DEFAULT_OBJECT
    obj = resolve_object(spec, category, package_dir)
    goal_sequence = (
        parse_goals(example_goal_document(obj.category), obj)
        if goals is None
        else load_goals(goals, obj)
    )
    start = None if start_hand is None else load_start_hand(start_hand)
    _check_writable(out, OutputFileError)
    stem = Path(spec).stem if os.path.exists(spec) else spec.replace(":", "-")
    with Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=stderr_console(),
        transient=True,
    ) as bar:
        tasks = {}

        def progress(sample: int, done: int, total: int) -> None:
            if sample not in tasks:
                tasks[sample] = bar.add_task(f"sample {sample}: fitting", total=total)
            bar.update(tasks[sample], completed=done)

        results = synthesize(
            obj,
            goal_sequence,
            start,
            samples=samples,
            seed=seed,
            method=method,
            planner=checkpoint,
            hand=hand,
            mano_dir=mano_dir,
            progress=progress,
        )
    _write(results, out, stem, preview, score, mano_dir)


def _check_writable(out: Path, error: type[Exception]) -> None:
    """Refuse an --out that cannot hold files before any work is done."""
    import tempfile

    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as err:
        raise error(f"cannot write into {str(out)!r}: {err.strerror or err}") from None


def _write(
    results: list, out: Path, stem: str, preview: bool, score: bool, mano_dir: Path | None
) -> None:
    from rich.table import Table

    from cams.metrics import score_sequence
    from cams.motion import hand_vertices, save_motion
    from cams.viz.preview import write_previews

    table = Table(title="Pen (%) lower is better; Mov and Art higher is better")
    for column in ("sample", "motion file", "Pen", "Mov", "Art"):
        table.add_column(column, justify="left" if column == "motion file" else "right")
    for k, result in enumerate(results):
        motion = result.motion
        name = out / f"{stem}-{motion.method}-s{motion.seed}"
        if preview:
            write_previews(motion, name)
        # The motion file last: its presence says the sample's outputs are all there.
        save_motion(motion, f"{name}.npz")
        if score:
            found = score_sequence(
                motion.object,
                hand_vertices(motion, mano_dir),
                motion.part_poses,
                motion.joint_values,
                motion.joint_names,
            )
            art = "N/A" if found.art is None else f"{found.art:.3f}"
            table.add_row(
                str(k), plain(f"{name}.npz"), f"{found.pen_percent:.2f}", f"{found.mov:.3f}", art
            )
        else:
            stderr_console().print(plain(f"wrote {name}.npz"), soft_wrap=True)
    if score:
        from rich.console import Console

        Console().print(table)
