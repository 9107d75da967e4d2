"""Options shared by several commands."""

from pathlib import Path
from typing import Annotated

import typer

SeedOpt = Annotated[int, typer.Option("--seed", help="Seed of every random choice.", min=0)]
ThreadsOpt = Annotated[
    int,
    typer.Option(
        "--threads",
        help="Engine threads (0: $CAMS_NUM_THREADS or all cores).",
        min=0,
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
