"""``cams object``: look at objects and their goals.

Only typer, the standard library and the shared options are imported here: the library (numpy,
trimesh, the generators) is imported when a command runs, so ``cams --help`` stays fast.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from cli._options import CategoryOpt, PackageDirOpt

app = typer.Typer(help="Look at objects and their goals.", no_args_is_help=True)

#: Most views per row of the contact sheet (a long goal file wraps onto more rows).
SHEET_COLUMNS = 8


def default_png(spec: str) -> Path:
    """The PNG a render of ``spec`` writes when no ``--out`` is given, in the working folder.

    Named after the input itself, never after what a file holds (a URDF's robot name could be
    ``../escaped/owned``): ``CATEGORY_SEED.png`` for a procedural instance, else the file's own
    name with ``.png`` for its suffix. Only the last path component is used, so the PNG lands in
    the working folder whatever folder the input is in.
    """
    from cams.objects.resolve import parse_instance

    instance = None if os.path.exists(spec) else parse_instance(spec)
    if instance is not None:
        return Path(f"{instance[0]}_{instance[1]}.png")
    stem = Path(spec).stem or "object"
    return Path(f"{stem}.png")


@app.command()
def render(
    obj: Annotated[
        str,
        typer.Argument(
            metavar="OBJECT",
            help="A .urdf or mesh file, or a procedural instance CATEGORY[:SEED] (e.g. laptop:3).",
        ),
    ],
    goals: Annotated[
        Path | None,
        typer.Option(
            help="Goal file (JSON). Default: the category's example task.", show_default=False
        ),
    ] = None,
    output: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="PNG to write. Default: OBJECT's file name (or CATEGORY_SEED) with .png, "
            "in the working folder.",
            show_default=False,
        ),
    ] = None,
    size: Annotated[int, typer.Option(help="Pixels per view.", min=64, max=2048)] = 360,
    category: CategoryOpt = None,
    package_dir: PackageDirOpt = None,
) -> None:
    """Render OBJECT at the start and at each stage's end state to a PNG (CPU, headless)."""
    from cams.objects import load_goals, resolve_object
    from cams.objects.examples import example_goals
    from cams.viz import contact_sheet, render_states, write_png
    from cli._console import plain, stderr_console

    target = resolve_object(obj, category=category, package_dir=package_dir)
    sequence = load_goals(goals, target) if goals is not None else example_goals(target)
    states = [sequence.start, *(stage.end for stage in sequence.stages)]
    scenes = [target.world_meshes(s.joints, s.root_pose) for s in states]
    images = render_states(scenes, size=size)
    path = output if output is not None else default_png(obj)
    write_png(path, contact_sheet(images, columns=min(len(images), SHEET_COLUMNS)))
    names = ["start", *(stage.name for stage in sequence.stages)]
    stderr_console().print(plain(f"wrote {path} ({', '.join(names)})"), soft_wrap=True)
