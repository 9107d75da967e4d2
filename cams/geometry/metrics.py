"""Result of the per-frame hand-object kernels (penetration, contact, torque)."""

from dataclasses import dataclass

import numpy as np

__all__ = ["HandPartFrames"]


@dataclass(frozen=True)
class HandPartFrames:
    """What the kernels found for a hand sequence (T frames, V vertices) against one part.

    Attributes:
        depth: (T, V) float64, metres each vertex is inside the part (0 outside).
        penetrating_share: (T,) float64, share of vertices deeper than the threshold.
        max_depth: (T,) float64, metres, the deepest vertex per frame (0 when none inside).
        contact: (T, V) bool, vertex inside or within the contact distance of the surface.
        contact_points: (T, V, 3) float64, world frame, closest surface point of each contact
            vertex (0 where ``contact`` is False).
        contact_normals: (T, V, 3) float64, world frame, outward unit normal there.
        torque: (T, V) float64 or None, torque about the axis of a unit push along the inward
            normal at each contact (None when no axis was given).
    """

    depth: np.ndarray
    penetrating_share: np.ndarray
    max_depth: np.ndarray
    contact: np.ndarray
    contact_points: np.ndarray
    contact_normals: np.ndarray
    torque: np.ndarray | None
