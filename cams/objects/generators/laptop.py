"""Laptops: a base and a lid on a hinge along the back edge; the task opens the lid.

The base is a slab with rounded corners lying on the table. The lid is a slab whose back edge
is a half cylinder about the hinge axis and whose front edge is rounded; closed (joint value 0)
it rests 0.5 mm above the base, its front reaching a few millimetres past the base's (the lip a
thumb or fingertip lifts it by: a lid flush with the base cannot be got under). Because the
hinge axis runs through the middle of the lid's thickness and the lid's back is round about it,
no lid point ever comes below the lid's closed underside for any opening angle in [0, pi]: the
lid cannot touch the base.

Frames: the base frame has its origin at the middle of the base's underside, x along the
width, y from the front (-) to the back (+), z up. The lid frame sits on the hinge axis; the
closed lid extends toward -y. The joint ``lid_hinge`` turns the lid about -x, so positive
values lift the front edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cams.objects.generators import _params
from cams.objects.generators._mesh import loft
from cams.objects.model import ArticulatedObject, Joint, Part
from cams.rotations import compose_pose

__all__ = ["JOINT", "LID_GAP", "Params", "build", "sample"]

#: The hinge's joint name.
JOINT = "lid_hinge"
#: Gap between the closed lid and the base (m).
LID_GAP = 0.0005


@dataclass(frozen=True)
class Params:
    """Shape of a laptop (metres, radians).

    ==================  ===============  ====  ==================================================
    parameter           range            unit  meaning
    ==================  ===============  ====  ==================================================
    ``width``           0.25 .. 0.40     m     side to side
    ``depth``           0.16 .. 0.29     m     front to back (sampled as 0.62..0.74 x width)
    ``base_thickness``  0.012 .. 0.025   m     height of the base
    ``lid_thickness``   0.004 .. 0.01    m     thickness of the lid
    ``corner_radius``   0.004 .. 0.015   m     rounding of the corners seen from above
    ``hinge_inset``     0 .. 0.006       m     how far the lid's back sits in from the base's
    ``open_limit``      2.27 .. 2.62     rad   the hinge's upper limit (130..150 degrees)
    ``overhang``        0.002 .. 0.006   m     how far the closed lid's front reaches past the
                                               base's
    ==================  ===============  ====  ==================================================
    """

    width: float = _params.param(0.25, 0.40, "m", "side to side")
    depth: float = _params.param(0.16, 0.29, "m", "front to back")
    base_thickness: float = _params.param(0.012, 0.025, "m", "height of the base")
    lid_thickness: float = _params.param(0.004, 0.010, "m", "thickness of the lid")
    corner_radius: float = _params.param(0.004, 0.015, "m", "corner rounding seen from above")
    hinge_inset: float = _params.param(0.0, 0.006, "m", "lid back's inset from the base's back")
    open_limit: float = _params.param(2.27, 2.62, "rad", "the hinge's upper limit")
    overhang: float = _params.param(0.002, 0.006, "m", "the closed lid's front past the base's")


def sample(rng: np.random.Generator) -> Params:
    """Draw a laptop's parameters (depth follows width, the rest independently)."""
    values = _params.uniform(rng, Params)
    values["depth"] = float(np.clip(values["width"] * rng.uniform(0.62, 0.74), 0.16, 0.29))
    return Params(**values)


def _rounded_rectangle(width: float, depth: float, radius: float, per_corner: int) -> np.ndarray:
    """(n, 2) counter-clockwise outline centred on the origin."""
    half = np.array([width / 2 - radius, depth / 2 - radius])
    points = []
    for k, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
        phi = np.pi / 2 * k + np.linspace(0, np.pi / 2, per_corner + 1)
        centre = half * (sx, sy)
        points.append(centre + radius * np.stack([np.cos(phi), np.sin(phi)], 1))
    return np.vstack(points)


def _base(p: Params) -> tuple[np.ndarray, np.ndarray]:
    outline = _rounded_rectangle(p.width, p.depth, p.corner_radius, 8)
    rings = [np.column_stack([outline, np.full(len(outline), z)]) for z in (0.0, p.base_thickness)]
    return loft(np.stack(rings))


def _lid(p: Params, length: float) -> tuple[np.ndarray, np.ndarray]:
    """The lid in its frame: hinge axis = x axis, extending to y = -length (front edge)."""
    h = p.lid_thickness / 2
    back = np.linspace(-np.pi / 2, np.pi / 2, 13)
    front = np.linspace(np.pi / 2, 3 * np.pi / 2, 9)
    rc = p.corner_radius
    # Stations along x: the straight middle and the rounded corners (plan view).
    phi = np.linspace(0.0, np.pi / 2, 7)
    right = p.width / 2 - rc + rc * np.sin(phi)
    setback = rc - rc * np.cos(phi)
    xs = np.concatenate([-right[::-1], right])
    back_of_front = np.concatenate([setback[::-1], setback])
    rings = []
    for x, s in zip(xs, back_of_front, strict=True):
        front_centre = -length + s + h
        yz = np.vstack(
            [
                np.stack([h * np.cos(back), h * np.sin(back)], 1),
                np.stack([front_centre + h * np.cos(front), h * np.sin(front)], 1),
            ]
        )
        rings.append(np.column_stack([np.full(len(yz), x), yz]))
    return loft(np.stack(rings))


def build(p: Params, name: str = "") -> ArticulatedObject:
    """The laptop of parameters ``p``, closed, resting on z = 0."""
    _params.check(p)
    h = p.lid_thickness / 2
    hinge_y = p.depth / 2 - p.hinge_inset - h
    hinge_z = p.base_thickness + LID_GAP + h
    length = hinge_y + p.depth / 2 + p.overhang
    base_v, base_f = _base(p)
    lid_v, lid_f = _lid(p, length)
    joint = Joint(
        name=JOINT,
        kind="revolute",
        parent="base",
        child="lid",
        origin=compose_pose(np.eye(3), (0.0, hinge_y, hinge_z)),
        axis=np.array([-1.0, 0.0, 0.0]),
        lower=0.0,
        upper=p.open_limit,
    )
    return ArticulatedObject(
        category="laptop",
        parts=(Part("base", base_v, base_f), Part("lid", lid_v, lid_f)),
        joints=(joint,),
        root_pose=np.eye(4),
        name=name,
    )
