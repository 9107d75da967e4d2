"""``cams object``: look at objects and their goals."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from cams.errors import InvalidInputError
from cams.objects import CATEGORIES, ArticulatedObject, load_goals, load_object
from cams.objects.examples import example_goals

app = typer.Typer(help="Look at objects and their goals.", no_args_is_help=True)
out = Console(stderr=True)


def resolve_object(spec: str) -> ArticulatedObject:
    """A URDF or mesh path, or a procedural instance written CATEGORY[:SEED] (e.g. laptop:3)."""
    category, _, seed = spec.partition(":")
    if category in CATEGORIES and not Path(spec).exists():
        from cams.objects.generators import generate

        if seed and not seed.isdigit():
            raise InvalidInputError(f"the seed in {spec!r} must be a non-negative integer")
        return generate(category, int(seed or 0))
    return load_object(spec)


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
    output: Annotated[Path | None, typer.Option("--out", help="PNG to write.")] = None,
    size: Annotated[int, typer.Option(help="Pixels per view.", min=64, max=2048)] = 360,
) -> None:
    """Render OBJECT at the start and at each stage's end state to a PNG (CPU, headless)."""
    from cams.viz import contact_sheet, render_states, write_png

    target = resolve_object(obj)
    sequence = load_goals(goals, target) if goals is not None else example_goals(target)
    states = [sequence.start, *(stage.end for stage in sequence.stages)]
    scenes = [target.world_meshes(s.joints, s.root_pose) for s in states]
    images = render_states(scenes, size=size)
    path = output or Path(f"{target.name or target.category}.png")
    write_png(path, contact_sheet(images, columns=len(images)))
    names = ["start", *(stage.name for stage in sequence.stages)]
    out.print(f"wrote {path} ({', '.join(names)})")
