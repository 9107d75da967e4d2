"""Render the pictures in docs/ (deterministic; rerun after changing an asset or a pose).

    python tools/render_docs.py

docs/builtin_hand.png: the built-in right hand, open (zero pose) and in a fist
(:func:`cams.hand.anatomy.fist_pose`), each seen from the palm side and in a three-quarter
view from the thumb side; top row open, bottom row fist.

docs/objects_<category>.png: six procedural instances (seeds 0-5) of a category, each at the
start (top row) and the end (bottom row) of the category's example task.

docs/object_fixtures.png: the real third-party fixtures (tests/fixtures/objects), each at the
start and at the end of its category's example task.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from cams.hand import create_hand_model
from cams.hand.anatomy import fist_pose
from cams.objects import ArticulatedObject
from cams.viz import Camera, Shape, contact_sheet, render, render_states, write_png

SKIN = (0.87, 0.72, 0.62)
VIEWS = (
    Camera(direction=(0.0, 1.0, 0.0), up=(0.0, 0.0, 1.0)),  # from the palm side
    Camera(direction=(0.35, 0.45, -1.0), up=(0.0, 1.0, 0.0)),  # three-quarter, thumb side
)


def hand_sheet() -> np.ndarray:
    hand = create_hand_model(dtype=torch.float64)
    images = []
    for pose in (torch.zeros(1, 48, dtype=torch.float64), fist_pose(hand)):
        vertices = hand(pose).vertices[0].numpy()
        for camera in VIEWS:
            images.append(render([Shape(vertices, hand.faces.numpy(), SKIN)], camera, (400, 400)))
    return contact_sheet(images, columns=2)


def object_views(obj: ArticulatedObject, size: int = 260) -> list[np.ndarray]:
    """The object at the start and at the end of its category's example task."""
    from cams.objects.examples import example_goals

    goals = example_goals(obj)
    states = (goals.start, goals.stages[-1].end)
    return render_states([obj.world_meshes(s.joints, s.root_pose) for s in states], size=size)


def category_sheet(category: str) -> np.ndarray:
    from cams.objects.generators import generate

    views = [object_views(generate(category, seed)) for seed in range(6)]
    return contact_sheet([v[0] for v in views] + [v[1] for v in views], columns=6)


def fixtures_sheet() -> np.ndarray:
    from cams.objects import load_urdf

    root = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "objects"
    views = [object_views(load_urdf(path)) for path in sorted(root.glob("*/*.urdf"))]
    return contact_sheet([v[0] for v in views] + [v[1] for v in views], columns=len(views))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs")
    args = parser.parse_args()
    pictures = {"builtin_hand.png": hand_sheet, "object_fixtures.png": fixtures_sheet}
    for category in ("laptop", "bucket", "scissors", "pliers", "kettle"):
        pictures[f"objects_{category}.png"] = lambda c=category: category_sheet(c)
    for name, make in pictures.items():
        write_png(args.out / name, make())
        print(f"wrote {args.out / name}")


if __name__ == "__main__":
    main()
