"""The table as an obstacle of the fits: the surface every object of CAMS stands on (z = 0)."""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np

from cams.constants import FIT_PENETRATION_MARGIN

if TYPE_CHECKING:
    from cams.geometry import Mesh

__all__ = ["table_mesh"]


@functools.cache
def table_mesh() -> Mesh:
    """The table as an engine mesh: a 4 m x 4 m slab whose top lies the fitting's penetration
    margin below z = 0, so that a hand pushed out to the margin may rest on z = 0 (its pose in
    a fit is the identity)."""
    from cams.geometry import Mesh

    x = np.array([-2.0, 2.0])
    top = -FIT_PENETRATION_MARGIN
    corners = np.array([[a, b, c] for c in (top - 0.1, top) for b in x for a in x])
    # Corners k = 4 c + 2 b + a; outward triangles of the box.
    faces = np.array(
        [
            [0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6],
            [0, 1, 5], [0, 5, 4], [2, 6, 7], [2, 7, 3],
            [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5],
        ]
    )  # fmt: skip
    return Mesh(corners, faces)
