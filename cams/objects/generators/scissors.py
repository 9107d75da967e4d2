"""Scissors: two flat halves about a pivot screw; the task opens the blades.

Each half is one flat plate: a tapering blade, a boss round the pivot, a shank and a finger
ring, drawn as a 2D field and extruded. The scissors lie flat on the table, pivot axis
vertical: the lower half sits on z = 0, the upper half on top of it with a 0.2 mm washer gap,
so the halves are apart along the pivot axis and can never interpenetrate at any angle.

Frames: each half's frame has its origin on the pivot axis at the half's underside, x toward
the blade tips, z up. The lower half (``lower``, the root) has its blade's back (spine) on -y
and its ring on +y; the upper half (``upper``) is its mirror image. The joint ``pivot`` turns
the upper half about +z by the opening angle: 0 is closed, the blades overlapping.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cams.objects.generators import _params
from cams.objects.generators import _shape2d as s2
from cams.objects.model import ArticulatedObject

__all__ = ["GAP", "JOINT", "Params", "build", "sample"]

#: The joint's name.
JOINT = "pivot"
#: Gap between the two halves along the pivot axis (m).
GAP = 0.0002
#: Contouring grid step (m).
STEP = 0.0005


@dataclass(frozen=True)
class Params:
    """Shape of a pair of scissors (metres, radians).

    ==================  ===============  ====  ==================================================
    parameter           range            unit  meaning
    ==================  ===============  ====  ==================================================
    ``length``          0.14 .. 0.25     m     blade tip to the far side of the rings
    ``blade_fraction``  0.5 .. 0.62      1     share of the length ahead of the pivot
    ``blade_width``     0.01 .. 0.02     m     width of one blade at the pivot
    ``blade_taper``     0.6 .. 1.3       1     exponent of the blade's narrowing (<1: blunt)
    ``ring_radius``     0.008 .. 0.013   m     radius of the finger hole
    ``ring_band``       0.003 .. 0.006   m     width of the band round the finger hole
    ``thickness``       0.002 .. 0.004   m     thickness of each half
    ``open_limit``      0.79 .. 1.05     rad   the pivot's upper limit (45..60 degrees)
    ==================  ===============  ====  ==================================================
    """

    length: float = _params.param(0.14, 0.25, "m", "blade tip to the far side of the rings")
    blade_fraction: float = _params.param(0.50, 0.62, "1", "share of the length ahead of pivot")
    blade_width: float = _params.param(0.010, 0.020, "m", "width of one blade at the pivot")
    blade_taper: float = _params.param(0.6, 1.3, "1", "exponent of the blade's narrowing")
    ring_radius: float = _params.param(0.008, 0.013, "m", "radius of the finger hole")
    ring_band: float = _params.param(0.003, 0.006, "m", "width of the band round the hole")
    thickness: float = _params.param(0.002, 0.004, "m", "thickness of each half")
    open_limit: float = _params.param(0.79, 1.05, "rad", "the pivot's upper limit")


def sample(rng: np.random.Generator) -> Params:
    """Draw a pair of scissors' parameters, each uniformly in its range."""
    return Params(**_params.uniform(rng, Params))


def _half(p: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid points and the field of the lower half (spine on -y, ring on +y) in its frame."""
    blade = p.blade_fraction * p.length
    w0 = p.blade_width
    outer = p.ring_radius + p.ring_band
    ring = np.array([-(p.length - blade - outer), outer + 0.0006])
    hub = 0.5 * w0 + 0.003
    x, y = s2.grid(
        (ring[0] - outer - 0.002, blade + 0.002),
        (-(max(w0, hub) + 0.003), ring[1] + outer + 0.002),
        STEP,
    )
    u = np.clip(x / blade, 0.0, 1.0)
    back = 0.8 * w0  # the blade's back end rounds off behind the pivot
    spine = np.where(
        x >= 0,
        -w0 * (1.0 - u) ** p.blade_taper,
        -w0 * np.sqrt(np.clip(1.0 - (x / back) ** 2, 0.0, 1.0)),
    )
    slope = np.minimum(w0 * p.blade_taper / blade * (1.0 - u + 1e-9) ** (p.blade_taper - 1), 4)
    edge = 0.12 * w0 * (1.0 - u)
    f_blade = np.maximum.reduce(
        [(spine - y) / np.sqrt(1 + slope**2), y - edge, x - blade, -x - back]
    )
    f_hub = s2.circle(x, y, 0.0, 0.0, hub)
    f_shank = s2.capsule(x, y, (0.0, 0.0), tuple(ring), 0.32 * w0 + 0.001, 0.22 * w0 + 0.001)
    f_ring = s2.circle(x, y, ring[0], ring[1], outer)
    k = 0.003
    field = s2.smooth_min(s2.smooth_min(f_blade, f_hub, k), s2.smooth_min(f_shank, f_ring, k), k)
    field = np.maximum(field, -s2.circle(x, y, ring[0], ring[1], p.ring_radius))
    return x, y, field


def build(p: Params, name: str = "") -> ArticulatedObject:
    """The scissors of parameters ``p``, closed, lying flat on z = 0."""
    _params.check(p)
    x, y, field = _half(p)
    return s2.pivoting_halves("scissors", JOINT, x, y, field, p.thickness, GAP, p.open_limit, name)
