"""The rasteriser: triangles filled all at once give the picture of filling them one by one."""

import numpy as np
import trimesh

from cams.viz import render
from cams.viz.render import Camera, Shape, _fill_triangle


def _one_by_one(shapes, camera, size):
    """The rasteriser as it was: every triangle through the per-triangle fill."""
    import importlib

    module = importlib.import_module("cams.viz.render")  # the module, not the function
    saved = module._SMALL_TRIANGLE
    module._SMALL_TRIANGLE = 0  # every triangle counts as large
    try:
        return render(shapes, camera, size)
    finally:
        module._SMALL_TRIANGLE = saved


def test_small_triangles_filled_at_once_match_the_one_by_one_fill():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
    box = trimesh.creation.box((0.3, 0.2, 0.05))
    shapes = [
        Shape(np.asarray(box.vertices) - [0, 0, 0.1], np.asarray(box.faces), (0.5, 0.6, 0.7)),
        Shape(np.asarray(sphere.vertices), np.asarray(sphere.faces), (0.9, 0.7, 0.6)),
    ]
    camera = Camera(direction=(-0.4, 1.0, -0.6))
    at_once = render(shapes, camera, (160, 120))
    single = _one_by_one(shapes, camera, (160, 120))
    assert at_once.shape == (120, 160, 3)
    # Pixels differ only where two fragments tie in depth (an edge shared by two faces).
    differ = np.any(at_once != single, axis=-1)
    assert differ.mean() < 0.002
    assert (at_once != 255).any(axis=-1).mean() > 0.2  # something was drawn
    assert callable(_fill_triangle)
