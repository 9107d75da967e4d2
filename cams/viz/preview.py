"""A motion's previews: the animated GLB, the PNG filmstrip and an animated GIF."""

from __future__ import annotations

import io
import os

import numpy as np

from cams.constants import MOTION_FPS
from cams.motion import Motion, hand_vertices
from cams.viz.filmstrip import HAND_COLOR, VIEWS, filmstrip, scene_frames
from cams.viz.gltf import glb_bytes
from cams.viz.render import PART_COLORS, Camera, png_bytes

__all__ = ["GIF_FRAMES", "gif_bytes", "motion_glb", "preview_files"]

#: Frames of a GIF preview, spread over the motion, and its side in pixels.
GIF_FRAMES, GIF_SIZE = 24, 240


def motion_glb(motion: Motion, mano_dir: str | os.PathLike[str] | None = None) -> bytes:
    """The GLB of ``motion`` (:mod:`cams.viz.gltf`), playing at the motion format's rate."""
    from cams.hand import create_hand_model

    faces = create_hand_model(motion.hand.model, motion.hand.side, mano_dir).faces.numpy()
    parts = [(p.name, p.vertices, p.faces) for p in motion.object.parts]
    return glb_bytes(
        hand_vertices(motion, mano_dir),
        faces,
        parts,
        motion.part_poses,
        MOTION_FPS,
        HAND_COLOR,
        PART_COLORS,
    )


def gif_bytes(motion: Motion, frames: int = GIF_FRAMES) -> bytes:
    """An animated GIF of ``frames`` frames spread over ``motion``, looping, as file bytes."""
    from PIL import Image

    ids = np.unique(np.round(np.linspace(0, motion.frames - 1, frames)).astype(np.int64))
    view = Camera(direction=VIEWS.get(motion.object.category, (-0.5, 1.0, -0.75)))
    images = scene_frames(motion, ids, view, GIF_SIZE)
    pictures = [Image.fromarray(image) for image in images]
    buffer = io.BytesIO()
    duration = round(1000 * (ids[-1] / MOTION_FPS) / max(len(ids) - 1, 1))
    pictures[0].save(
        buffer, format="GIF", save_all=True, append_images=pictures[1:], duration=duration, loop=0
    )
    return buffer.getvalue()


def preview_files(motion: Motion, glb: bool = True, gif: bool = True) -> dict[str, bytes]:
    """The previews of ``motion`` by file suffix: ``.png`` (the filmstrip) and, as asked,
    ``.glb`` and ``.gif``."""
    files = {".png": png_bytes(filmstrip(motion))}
    if glb:
        files[".glb"] = motion_glb(motion)
    if gif:
        files[".gif"] = gif_bytes(motion)
    return files
