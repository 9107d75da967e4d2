"""Pliers: two flat halves about a pivot; the task clamps (closes the open jaws).

Each half is one plate: a jaw tapering to the nose, a boss round the pivot and a slightly bent
handle crossing over to the other side, drawn as a 2D field and extruded. The pliers lie flat,
pivot axis vertical: the lower half sits on z = 0 and the upper half on top of it with a 0.2 mm
gap, so the halves are apart along the pivot axis at every angle. Closed (joint value 0), the
two gripping faces meet along the long axis with a 0.8 mm gap seen from above.

Frames: each half's frame has its origin on the pivot axis at the half's underside, x toward
the nose, z up. The lower half (``lower``, the root) has its jaw on -y and its handle on +y;
the upper half (``upper``) is its mirror image. The joint ``pivot`` turns the upper half about
+z by the opening angle: 0 is closed, the upper limit is fully open.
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
#: Half the gap between the closed gripping faces, seen from above (m).
FACE_GAP = 0.0004
#: Contouring grid step (m).
STEP = 0.0005


@dataclass(frozen=True)
class Params:
    """Shape of a pair of pliers (metres, radians).

    ==================  ===============  ====  ==================================================
    parameter           range            unit  meaning
    ==================  ===============  ====  ==================================================
    ``length``          0.14 .. 0.24     m     nose to handle ends
    ``jaw_fraction``    0.22 .. 0.36     1     share of the length ahead of the pivot
    ``jaw_width``       0.007 .. 0.012   m     width of one jaw at the pivot
    ``jaw_tip_width``   0.002 .. 0.005   m     width of one jaw at the nose
    ``handle_width``    0.011 .. 0.018   m     width of a handle
    ``handle_spread``   0.1 .. 0.2       rad   angle of each handle off the long axis, closed
    ``thickness``       0.004 .. 0.007   m     thickness of each half
    ``open_limit``      0.35 .. 0.61     rad   the pivot's upper limit (20..35 degrees)
    ==================  ===============  ====  ==================================================
    """

    length: float = _params.param(0.14, 0.24, "m", "nose to handle ends")
    jaw_fraction: float = _params.param(0.22, 0.36, "1", "share of the length ahead of pivot")
    jaw_width: float = _params.param(0.007, 0.012, "m", "width of one jaw at the pivot")
    jaw_tip_width: float = _params.param(0.002, 0.005, "m", "width of one jaw at the nose")
    handle_width: float = _params.param(0.011, 0.018, "m", "width of a handle")
    handle_spread: float = _params.param(0.10, 0.20, "rad", "handle angle off the axis, closed")
    thickness: float = _params.param(0.004, 0.007, "m", "thickness of each half")
    open_limit: float = _params.param(0.35, 0.61, "rad", "the pivot's upper limit")


def sample(rng: np.random.Generator) -> Params:
    """Draw a pair of pliers' parameters, each uniformly in its range."""
    return Params(**_params.uniform(rng, Params))


def _half(p: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid points and the field of the lower half (jaw on -y, handle on +y) in its frame."""
    jaw = p.jaw_fraction * p.length
    handle = p.length - jaw
    boss = max(p.jaw_width, 0.5 * p.handle_width) + 0.002
    # The handle: out from the pivot at 1.3x the spread, then bending back to 0.6x.
    g1, g2 = 1.3 * p.handle_spread, 0.6 * p.handle_spread
    bend = 0.45 * (handle - 0.5 * p.handle_width) * np.array([-np.cos(g1), np.sin(g1)])
    end = bend + 0.55 * (handle - 0.5 * p.handle_width) * np.array([-np.cos(g2), np.sin(g2)])
    x, y = s2.grid(
        (end[0] - p.handle_width, jaw + 0.002),
        (-(max(boss, FACE_GAP + p.jaw_width) + 0.003), end[1] + p.handle_width),
        STEP,
    )
    u = np.clip(x / jaw, 0.0, 1.0)
    width = p.jaw_width + (p.jaw_tip_width - p.jaw_width) * u**1.5
    k = 0.0012
    f_jaw = s2.smooth_max(
        s2.smooth_max(y + FACE_GAP, -FACE_GAP - width - y, k), s2.smooth_max(x - jaw, -x, k), k
    )
    f_boss = s2.circle(x, y, 0.0, 0.0, boss)
    w = p.handle_width / 2
    f_handle = np.minimum(
        s2.capsule(x, y, (0.0, 0.0), tuple(bend), 0.8 * w, w),
        s2.capsule(x, y, tuple(bend), tuple(end), w, 0.9 * w),
    )
    field = s2.smooth_min(s2.smooth_min(f_jaw, f_boss, 0.003), f_handle, 0.004)
    return x, y, field


def build(p: Params, name: str = "") -> ArticulatedObject:
    """The pliers of parameters ``p``, closed, lying flat on z = 0."""
    _params.check(p)
    x, y, field = _half(p)
    return s2.pivoting_halves("pliers", JOINT, x, y, field, p.thickness, GAP, p.open_limit, name)
