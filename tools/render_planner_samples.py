"""Pictures of a planner's prior samples: the contact targets it draws for a test instance of
the built-in dataset, beside the demonstration's own, at the last transition (the object at
its goal pose there). A look by eye at what the planner plans (docs/planner_*.png).

Run: ``python tools/render_planner_samples.py CHECKPOINT TRAINING_FILE OUT.png [--samples N]``.
The training file must come from the built-in dataset (its manifest names each instance's
seed, from which the object is generated again).
"""

from __future__ import annotations

import argparse

import numpy as np
import trimesh

from cams.objects.generators import generate
from cams.objects.model import ArticulatedObject
from cams.planner import load_planner, load_training_data
from cams.planner.evaluate import prior_samples
from cams.rotations import rotation_6d_to_matrix
from cams.viz.render import PART_COLORS, Camera, Shape, contact_sheet, render, write_png

#: Thumb, index, middle, ring, little.
FINGER_COLORS = (
    (0.9, 0.1, 0.1),
    (0.1, 0.7, 0.1),
    (0.1, 0.3, 0.9),
    (0.9, 0.8, 0.1),
    (0.8, 0.2, 0.8),
)


def scene(
    obj: ArticulatedObject, goals: np.ndarray, flags: np.ndarray, npcs: np.ndarray
) -> list[Shape]:
    """The object at the goal poses ``goals`` (P, 9) and a ball per flagged target."""
    poses = np.tile(np.eye(4), (len(obj.parts), 1, 1))
    poses[:, :3, :3] = rotation_6d_to_matrix(goals[:, :6])
    poses[:, :3, 3] = goals[:, 6:]
    shapes = []
    ball = trimesh.creation.icosphere(subdivisions=1, radius=0.005)
    for k, part in enumerate(obj.parts):
        world = part.vertices @ poses[k, :3, :3].T + poses[k, :3, 3]
        shapes.append(Shape(world, part.faces, PART_COLORS[k % len(PART_COLORS)]))
        for f in np.flatnonzero(flags[k]):
            centre = part.normalization.denormalize(npcs[k, f][None])[0]
            centre = poses[k, :3, :3] @ centre + poses[k, :3, 3]
            shapes.append(Shape(ball.vertices + centre, ball.faces, FINGER_COLORS[f]))
    return shapes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("checkpoint")
    parser.add_argument("data")
    parser.add_argument("out")
    parser.add_argument("--samples", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    model, card = load_planner(args.checkpoint)
    data = load_training_data(args.data)
    row = int(data.test[0])
    instance = int(data.manifest["sequences"][row]["instance"])
    obj = generate(data.category, instance)
    batch = data.batch(np.array([row]))
    out = prior_samples(model, batch, args.samples, args.seed)
    goals = batch.goals[0, -1].numpy()
    camera = Camera(direction=(-0.6, 0.8, -0.9))
    truth = batch.targets[0, -1].numpy()
    images = [render(scene(obj, goals, truth[..., 0] > 0.5, truth[..., 1:4]), camera, (320, 320))]
    flags = (out.target_logits[:, -1] > 0).numpy()
    positions = out.target_positions[:, -1].numpy()
    for s in range(args.samples):
        images.append(render(scene(obj, goals, flags[s], positions[s]), camera, (320, 320)))
    write_png(args.out, contact_sheet(images, columns=len(images)))
    shown = f"the demonstration ({data.modes[row]}), then {args.samples} prior samples"
    print(f"{card['category']}: {shown}")


if __name__ == "__main__":
    main()
