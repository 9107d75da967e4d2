"""Options shared by several commands (only typer and constants here: imported by --help)."""

from pathlib import Path
from typing import Annotated

import typer

from cams.constants import MAX_CLI_THREADS, MAX_CLI_WORKERS

SeedOpt = Annotated[int, typer.Option("--seed", help="Seed of every random choice.", min=0)]
# The maxima make the option parser refuse absurd counts (exit code 2, one sentence) before
# anything starts a thread or a process.
ThreadsOpt = Annotated[
    int,
    typer.Option(
        "--threads",
        help="Engine threads (0: $CAMS_NUM_THREADS or all cores).",
        min=0,
        max=MAX_CLI_THREADS,
    ),
]
WorkersOpt = Annotated[
    int,
    typer.Option(
        "--workers",
        help="Worker processes (0: one per core).",
        min=0,
        max=MAX_CLI_WORKERS,
    ),
]
JsonOpt = Annotated[
    bool, typer.Option("--json", help="Print the results as JSON on stdout instead of a table.")
]
ManoDirOpt = Annotated[
    Path | None,
    typer.Option(
        "--mano-dir",
        help="Folder holding MANO_RIGHT.pkl / MANO_LEFT.pkl (default: $CAMS_MANO_DIR).",
        show_default=False,
    ),
]
SideOpt = Annotated[str, typer.Option("--side", help="Which hand: right or left.")]
CategoryOpt = Annotated[
    str | None,
    typer.Option(
        "--category",
        help="The object's category (laptop, bucket, scissors, pliers, kettle): needed for a mesh "
        "file, and for a URDF that does not say it; overrides the URDF's.",
        show_default=False,
    ),
]
PackageDirOpt = Annotated[
    Path | None,
    typer.Option(
        "--package-dir",
        help="Folder that a URDF's package://NAME/ mesh paths point into (default: the nearest "
        "folder above the URDF named NAME).",
        show_default=False,
    ),
]
FpsOpt = Annotated[
    float | None,
    typer.Option(
        help="Frames per second of the motions [default: the scorer's, MOTION_FPS].",
        min=1e-3,
        show_default=False,
    ),
]
