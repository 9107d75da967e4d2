"""Results of contact matching (position-plus-normal projection onto a surface)."""

from dataclasses import dataclass

import numpy as np

__all__ = ["ContactPatch", "ContactProjection"]


@dataclass(frozen=True)
class ContactProjection:
    """Predicted contacts matched onto the surface; row i answers query i.

    Rows with ``face == -1`` had no face within the angle (their other fields are NaN).

    Attributes:
        point: (N, 3) float64, the matched surface points, mesh frame.
        normal: (N, 3) float64, unit normals of their faces.
        face: (N,) int64, their faces (indices into ``Mesh.faces``), -1 when unmatched.
        distance: (N,) float64, metres from the query position to the matched point.
    """

    point: np.ndarray
    normal: np.ndarray
    face: np.ndarray
    distance: np.ndarray


@dataclass(frozen=True)
class ContactPatch:
    """An edge-connected patch of vertices whose normals agree with a predicted normal.

    Attributes:
        vertices: (K,) int64, patch vertices (indices into ``Mesh.vertices``), breadth-first
            from ``nearest``.
        nearest: the accepted vertex nearest the predicted position.
        positions: (K, 3) float64, their positions.
        normals: (K, 3) float64, their unit angle-weighted normals.
    """

    vertices: np.ndarray
    nearest: int
    positions: np.ndarray
    normals: np.ndarray
