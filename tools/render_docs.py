"""Render the pictures in docs/ (deterministic; rerun after changing an asset or a pose).

    python tools/render_docs.py            # writes docs/builtin_hand.png

docs/builtin_hand.png: the built-in right hand, open (zero pose) and in a fist
(:func:`cams.hand.anatomy.fist_angles`), each seen from the palm side and in a three-quarter
view from the thumb side; top row open, bottom row fist.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from cams.hand import create_hand_model
from cams.hand.anatomy import anatomical_frames, angles_to_axis_angle, fist_angles
from cams.viz import Camera, Shape, contact_sheet, render, write_png

SKIN = (0.87, 0.72, 0.62)
VIEWS = (
    Camera(direction=(0.0, 1.0, 0.0), up=(0.0, 0.0, 1.0)),  # from the palm side
    Camera(direction=(0.35, 0.45, -1.0), up=(0.0, 1.0, 0.0)),  # three-quarter, thumb side
)


def hand_sheet() -> torch.Tensor:
    hand = create_hand_model(dtype=torch.float64)
    fist = angles_to_axis_angle(fist_angles(torch.float64)[None], anatomical_frames(hand), "right")
    images = []
    for fingers in (torch.zeros(1, 45, dtype=torch.float64), fist):
        pose = torch.cat([torch.zeros(1, 3, dtype=torch.float64), fingers], dim=1)
        vertices = hand(pose).vertices[0].numpy()
        for camera in VIEWS:
            images.append(render([Shape(vertices, hand.faces.numpy(), SKIN)], camera, (400, 400)))
    return contact_sheet(images, columns=2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs")
    args = parser.parse_args()
    write_png(args.out / "builtin_hand.png", hand_sheet())
    print(f"wrote {args.out / 'builtin_hand.png'}")


if __name__ == "__main__":
    main()
