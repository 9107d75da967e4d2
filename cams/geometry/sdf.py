"""Signed distance results (numpy only; the torch version is :mod:`cams.geometry.autograd`).

Sign convention: **negative inside**, positive outside.
"""

from dataclasses import dataclass

import numpy as np

from cams.constants import ON_SURFACE_DISTANCE

__all__ = ["SignedDistance"]


@dataclass(frozen=True)
class SignedDistance:
    """Signed distances of N points; row i answers point i.

    Attributes:
        distance: (N,) float64, metres, **negative inside**; ``±inf`` beyond ``max_distance``.
        closest: (N, 3) float64, the closest surface point (NaN beyond ``max_distance``).
        face: (N,) int64, its face (index into ``Mesh.faces``), -1 beyond ``max_distance``.
        normal: (N, 3) float64, unit outward pseudo-normal of the closest feature (face, edge
            or vertex normal).
    """

    distance: np.ndarray
    closest: np.ndarray
    face: np.ndarray
    normal: np.ndarray

    def gradient(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) gradient of the signed distance at ``points`` (the points queried).

        ``(p - closest) / distance``: a unit vector pointing away from the inside; the normal
        where the point lies on the surface.
        """
        diff = points - self.closest
        d = self.distance[:, None]
        on_surface = np.abs(d) <= ON_SURFACE_DISTANCE
        with np.errstate(invalid="ignore", divide="ignore"):
            grad = np.where(on_surface, self.normal, diff / np.where(on_surface, 1.0, d))
        return grad
