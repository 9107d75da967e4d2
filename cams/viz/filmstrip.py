"""Filmstrips: a few frames of a motion, hand and object, rendered headless (PNG)."""

from __future__ import annotations

import numpy as np

from cams.motion import Motion, hand_vertices
from cams.viz.render import PART_COLORS, Camera, Shape, contact_sheet, render

__all__ = ["HAND_COLOR", "VIEWS", "filmstrip", "filmstrip_frames", "scene_frames"]

#: The hand's colour in pictures (RGB in [0, 1]).
HAND_COLOR = (0.93, 0.76, 0.65)
#: Pixels per frame of a filmstrip.
_SIZE = 320
#: Where each category is seen from (the direction the camera looks, toward the scene): the
#: side its grasps are on (the laptop's front, the bail's side, the kettle's handle; scissors
#: and pliers from above).
VIEWS = {
    "laptop": (0.45, 1.0, -0.7),
    "bucket": (0.35, 1.0, -0.45),
    "kettle": (0.9, 0.75, -0.55),
    "scissors": (0.25, 0.45, -1.0),
    "pliers": (0.25, 0.45, -1.0),
}


def filmstrip_frames(motion: Motion, count: int = 6) -> np.ndarray:
    """``count`` frames of ``motion``: the start, into the reach, the grasp, then the stages."""
    boundaries = motion.stage_boundaries
    grasp = int(boundaries[1]) if len(boundaries) > 2 else motion.frames // 3
    last = motion.frames - 1
    before = np.linspace(0, grasp, 3)[:-1]
    after = np.linspace(grasp, last, count - 2)
    return np.unique(np.round(np.concatenate([before, after])).astype(np.int64))


def scene_frames(
    motion: Motion, frames: np.ndarray, camera: Camera | None = None, size: int = _SIZE
) -> list[np.ndarray]:
    """(size, size, 3) uint8 images of the hand and the object at ``frames``, with one
    framing (the object and the hand near it: the start hand may be far away) and the table
    under them."""
    frames = np.asarray(frames)
    hands = hand_vertices(motion)[frames]
    faces = _hand_faces(motion)
    obj = motion.object
    scenes = []
    for k, t in enumerate(frames):
        poses = motion.part_poses[t]
        parts = [
            Shape(p.vertices @ pose[:3, :3].T + pose[:3, 3], p.faces, PART_COLORS[i % 4])
            for i, (p, pose) in enumerate(zip(obj.parts, poses, strict=True))
        ]
        scenes.append([*parts, Shape(hands[k], faces, HAND_COLOR)])
    near = np.concatenate([s.vertices for scene in scenes for s in scene[:-1]])
    grasp = int(motion.stage_boundaries[1]) if len(motion.stage_boundaries) > 2 else 0
    held = [scene[-1].vertices for scene, t in zip(scenes, frames, strict=True) if t >= grasp]
    everything = np.concatenate([near, *held])
    lo, hi = everything.min(axis=0), everything.max(axis=0)
    pad = 0.15 * float((hi - lo)[:2].max())
    table = Shape(
        np.array([[lo[0] - pad, lo[1] - pad, 0.0], [hi[0] + pad, lo[1] - pad, 0.0],
                  [hi[0] + pad, hi[1] + pad, 0.0], [lo[0] - pad, hi[1] + pad, 0.0]]),
        np.array([[0, 1, 2], [0, 2, 3]]),
        (0.93, 0.93, 0.9),
    )  # fmt: skip
    view = camera or Camera(direction=VIEWS.get(obj.category, (-0.5, 1.0, -0.75)))
    return [render([table, *scene], view, (size, size), fit=everything) for scene in scenes]


def filmstrip(
    motion: Motion, frames: np.ndarray | None = None, camera: Camera | None = None
) -> np.ndarray:
    """(H, W, 3) uint8: the hand and the object at ``frames`` (default
    :func:`filmstrip_frames`), side by side (:func:`scene_frames`)."""
    frames = filmstrip_frames(motion) if frames is None else np.asarray(frames)
    images = scene_frames(motion, frames, camera)
    return contact_sheet(images, columns=len(images))


def _hand_faces(motion: Motion) -> np.ndarray:
    from cams.hand import create_hand_model

    return create_hand_model(motion.hand.model, motion.hand.side).faces.numpy()
