"""``cams train``: the CVAE planner (or a baseline) from a training file of ``cams preprocess``.

Only typer, the standard library and the CLI's own helpers are imported here: torch and the
planner are imported when the command runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from cli._console import plain, print_error, stderr_console
from cli._options import SeedOpt

#: Exit status for bad input, as click's usage errors.
_EXIT_BAD_INPUT = 2


def train(
    category: Annotated[
        str, typer.Option("--category", help="laptop, bucket, scissors, pliers, kettle or all.")
    ],
    data: Annotated[
        Path,
        typer.Option(
            "--data",
            metavar="FILE_OR_DIR",
            help="A training file of `cams preprocess`, or a folder of them (one per category).",
        ),
    ],
    out: Annotated[Path, typer.Option("--out", help="Folder for checkpoints, cards and logs.")],
    method: Annotated[
        str,
        typer.Option(
            "--method",
            help="cams (the planner), grasptta or manipnet (the paper's baselines).",
        ),
    ] = "cams",
    epochs: Annotated[
        int | None,
        typer.Option("--epochs", min=1, help="Epochs to train. [default: cams 300, baselines 60]"),
    ] = None,
    batch_size: Annotated[int, typer.Option("--batch-size", min=1, help="Global batch.")] = 64,
    lr: Annotated[
        float | None,
        typer.Option(
            "--lr", min=0.0, help="AdamW learning rate. [default: cams 1e-4, baselines 1e-3]"
        ),
    ] = None,
    device: Annotated[str, typer.Option("--device", help="cpu or cuda.")] = "cpu",
    schedule: Annotated[
        str,
        typer.Option("--schedule", help="Learning rate: 'cosine' (down to 1/100) or 'constant'."),
    ] = "cosine",
    kl_warmup: Annotated[
        int,
        typer.Option("--kl-warmup", min=0, help="Epochs over which the KL weight ramps up."),
    ] = 20,
    width: Annotated[
        int,
        typer.Option("--width", min=4, max=4096, help="Hidden width of the planner's layers."),
    ] = 256,
    resume: Annotated[
        bool, typer.Option("--resume", help="Go on from the state file a stopped run left.")
    ] = False,
    seed: SeedOpt = 0,
) -> None:
    """Train the planner of one category (or all five in turn), or a baseline's network,
    validating on the test instances every epoch. Under `torchrun --nproc_per_node N` the
    planner trains data-parallel."""
    import os

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TimeElapsedColumn

    from cams.baselines import BASELINES, BaselineSettings, train_baseline
    from cams.errors import InvalidInputError
    from cams.objects import CATEGORIES
    from cams.planner import TrainSettings, load_training_data, planner_widths, train_planner
    from cams.planner.train import SCHEDULES
    from cams.representation.preprocess import read_training_file

    if method != "cams" and method not in BASELINES:
        print_error(f"unknown method {method!r}; give cams, grasptta or manipnet")
        raise typer.Exit(_EXIT_BAD_INPUT)
    if method != "cams" and (resume or device != "cpu"):
        print_error("--resume and --device are the planner's; the baselines train on the CPU")
        raise typer.Exit(_EXIT_BAD_INPUT)
    if category != "all" and category not in CATEGORIES:
        print_error(f"unknown category {category!r}; give one of {', '.join(CATEGORIES)} or all")
        raise typer.Exit(_EXIT_BAD_INPUT)
    if device not in ("cpu", "cuda") and not device.startswith("cuda:"):
        print_error(f"--device must be cpu or cuda, got {device!r}")
        raise typer.Exit(_EXIT_BAD_INPUT)
    if schedule not in SCHEDULES:
        print_error(f"--schedule must be cosine or constant, got {schedule!r}")
        raise typer.Exit(_EXIT_BAD_INPUT)
    if not data.exists():
        print_error(f"{str(data)!r} does not exist")
        raise typer.Exit(_EXIT_BAD_INPUT)
    wanted = list(CATEGORIES) if category == "all" else [category]
    files: dict[str, Path] = {}
    for path in sorted(data.glob("*.npz")) if data.is_dir() else [data]:
        try:
            found = read_training_file(path, manifest_only=True)[1]["category"]
        except InvalidInputError:
            if not data.is_dir():
                raise
            continue
        files.setdefault(found, path)
    missing = [c for c in wanted if c not in files]
    if missing and category != "all":
        where = f"in {str(data)!r}" if data.is_dir() else f"{str(data)!r} is {next(iter(files))}"
        print_error(f"no {category} training file: {where}")
        raise typer.Exit(_EXIT_BAD_INPUT)
    if not [c for c in wanted if c in files]:
        print_error(f"no training file in {str(data)!r}")
        raise typer.Exit(_EXIT_BAD_INPUT)
    for name in missing:
        print_error(f"skipping {name}: no training file for it in {str(data)!r}")
    defaults = TrainSettings() if method == "cams" else BaselineSettings()
    epochs = epochs or defaults.epochs
    lr = defaults.learning_rate if lr is None else lr
    baseline = BaselineSettings(epochs=epochs, batch_size=batch_size, learning_rate=lr, seed=seed)
    settings = TrainSettings(
        epochs=epochs,
        batch_size=batch_size,
        learning_rate=lr,
        seed=seed,
        device=device,
        widths=planner_widths(width),
        kl_warmup_epochs=kl_warmup,
        schedule=schedule,
    )
    rank0 = os.environ.get("RANK", "0") == "0"
    columns = (
        "{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        "{task.fields[terms]}",
    )
    with Progress(*columns, console=stderr_console(), transient=True, disable=not rank0) as bar:
        for name in wanted:
            if name not in files:
                continue
            training = load_training_data(files[name])
            task = bar.add_task(name, total=epochs, terms="")

            def report(row: dict, task: TaskID = task) -> None:
                shown = " ".join(
                    f"{k[6:]} {row[k]:.3g}"
                    for k in row
                    if k.startswith("train_") and k != "train_loss"
                )
                val = f" | val {row['val_loss']:.3g}" if "val_loss" in row else ""
                bar.update(
                    task,
                    completed=row["epoch"],
                    terms=f"loss {row['train_loss']:.3g} ({shown}){val}",
                )

            if method != "cams":
                card = train_baseline(method, training, out, baseline, report)
                v = card["validation"]
                stderr_console().print(
                    plain(
                        f"{name} {method}: {epochs} epochs; test joint error "
                        f"{v.get('joint_error_m', float('nan')):.4f} m -> "
                        f"{out / f'{name}-{method}.pt'}"
                    ),
                    soft_wrap=True,
                )
                continue
            card = train_planner(training, out, settings, resume=resume, report=report)
            if rank0:
                v = card.get("validation", {})
                figures = ", ".join(
                    f"{label} {v[key]:.3f}"
                    for key, label in (
                        ("flag_accuracy", "test flags"),
                        ("position_error", "position"),
                        ("normal_cosine", "normal cos"),
                        ("prior_valid", "prior valid"),
                    )
                    if key in v
                )
                written = out / f"{name}.pt"
                stderr_console().print(
                    plain(f"{name}: {card.get('epochs')} epochs; {figures} -> {written}"),
                    soft_wrap=True,
                )
