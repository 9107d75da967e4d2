"""``cams object``: look at objects and their goals."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import numpy as np
import typer
from rich.console import Console

from cams.errors import InvalidInputError
from cams.objects import CATEGORIES, ArticulatedObject, load_goals, load_object
from cams.objects.examples import example_goals

if TYPE_CHECKING:
    from cams.viz import Shape

app = typer.Typer(help="Look at objects and their goals.", no_args_is_help=True)
out = Console(stderr=True)

PART_COLORS = ((0.55, 0.62, 0.75), (0.85, 0.55, 0.35), (0.5, 0.75, 0.5), (0.8, 0.75, 0.4))


def resolve_object(spec: str) -> ArticulatedObject:
    """A URDF or mesh path, or a procedural instance written CATEGORY[:SEED] (e.g. laptop:3)."""
    category, _, seed = spec.partition(":")
    if category in CATEGORIES and not Path(spec).exists():
        from cams.objects.generators import generate

        if seed and not seed.isdigit():
            raise InvalidInputError(f"the seed in {spec!r} must be a non-negative integer")
        return generate(category, int(seed or 0))
    return load_object(spec)


def _table(points: np.ndarray) -> Shape:
    """A light table top at z = 0 under the points, a little larger than their footprint."""
    from cams.viz import Shape

    lo, hi = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
    pad = 0.15 * float((hi - lo).max())
    (x0, y0), (x1, y1) = lo - pad, hi + pad
    vertices = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
    return Shape(vertices, np.array([[0, 1, 2], [0, 2, 3]]), (0.93, 0.93, 0.9))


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
    from cams.viz import Camera, Shape, contact_sheet, write_png
    from cams.viz import render as draw

    target = resolve_object(obj)
    sequence = load_goals(goals, target) if goals is not None else example_goals(target)
    states = [sequence.start, *(stage.end for stage in sequence.stages)]
    camera = Camera(direction=(-0.8, 1.0, -0.7), up=(0.0, 0.0, 1.0))
    scenes = [target.world_meshes(s.joints, s.root_pose) for s in states]
    # One framing for every state, so that motion shows; a table under it all at z = 0.
    everything = np.concatenate([v for scene in scenes for v, _ in scene])
    table = _table(everything)
    images = []
    for meshes in scenes:
        shapes = [Shape(v, f, PART_COLORS[k % len(PART_COLORS)]) for k, (v, f) in enumerate(meshes)]
        images.append(draw([table, *shapes], camera, (size, size), fit=everything))
    path = output or Path(f"{target.name or target.category}.png")
    write_png(path, contact_sheet(images, columns=len(images)))
    names = ["start", *(stage.name for stage in sequence.stages)]
    out.print(f"wrote {path} ({', '.join(names)})")
