"""Buckets: a tapered body with a wire handle on two side lugs; the task lifts the handle.

The body is one closed surface: a revolved shell (floor, tapered wall, rolled bead at the
rim) with two lugs joined on, each a round boss carrying a pin with a head. The handle is a
wire: an eye wound round each pin, a straight leg up past the rim, and an arch over the top.
The eyes sit between the boss and the pin head with 1 mm to spare each side, the pins pass
through the eyes with 1 mm to spare, and the legs run outside the bead, so only the arch can
come near the body: the handle's resting angle is the largest angle at which the arch still
clears the body (its revolved outline) by 1.5 mm and the table by 2 mm.

Frames: the body frame has its origin at the middle of the underside, z up, the pivot axis
along x at height ``height - pivot_depth``. The handle frame sits on the pivot axis with the
handle upright. The joint ``handle_hinge`` lifts the handle about -x: 0 is resting against the
side (toward +y), the upper limit is upright.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cams.errors import InvalidInputError
from cams.objects.generators import _params
from cams.objects.generators._mesh import (
    Tube,
    _profile_distance,
    fillet,
    loft,
    resample,
    revolve,
    tube_rings,
)
from cams.objects.model import ArticulatedObject, Joint, Part
from cams.rotations import axis_angle_to_matrix, compose_pose

__all__ = ["JOINT", "Params", "build", "sample"]

#: The joint's name.
JOINT = "handle_hinge"
#: Clearance kept between the handle's arch and the body at rest (m).
ARCH_CLEARANCE = 0.0015
SIDES = 96


@dataclass(frozen=True)
class Params:
    """Shape of a bucket (metres, radians).

    ==================  ===============  ====  ==================================================
    parameter           range            unit  meaning
    ==================  ===============  ====  ==================================================
    ``height``          0.2 .. 0.35      m     floor to the top of the rim
    ``top_radius``      0.11 .. 0.17     m     outer radius of the wall at the rim
    ``bottom_radius``   0.075 .. 0.155   m     outer radius at the floor (0.68..0.9 x top)
    ``wall_thickness``  0.0015 .. 0.004  m     thickness of wall and floor
    ``bead``            0.001 .. 0.004   m     how far the rolled rim stands out of the wall
    ``pivot_depth``     0.025 .. 0.05    m     pivot axis below the top of the rim
    ``wire_radius``     0.002 .. 0.004   m     radius of the handle's wire
    ``handle_height``   1.1 .. 1.35      1     arch top above the pivot / pivot-to-rim distance
    ==================  ===============  ====  ==================================================
    """

    height: float = _params.param(0.20, 0.35, "m", "floor to the top of the rim")
    top_radius: float = _params.param(0.11, 0.17, "m", "outer radius of the wall at the rim")
    bottom_radius: float = _params.param(0.075, 0.155, "m", "outer radius at the floor")
    wall_thickness: float = _params.param(0.0015, 0.004, "m", "thickness of wall and floor")
    bead: float = _params.param(0.001, 0.004, "m", "how far the rolled rim stands out")
    pivot_depth: float = _params.param(0.025, 0.05, "m", "pivot axis below the top of the rim")
    wire_radius: float = _params.param(0.002, 0.004, "m", "radius of the handle's wire")
    handle_height: float = _params.param(1.10, 1.35, "1", "arch top above the pivot / to the rim")


def sample(rng: np.random.Generator) -> Params:
    """Draw a bucket's parameters (bottom radius follows the top radius)."""
    values = _params.uniform(rng, Params)
    values["bottom_radius"] = float(
        np.clip(values["top_radius"] * rng.uniform(0.68, 0.9), 0.075, 0.155)
    )
    return Params(**values)


def _profiles(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """The shell's (r, z) profile, and the filled outline (where the outside begins).

    The outer wall has rows every 4 mm round the pivot height (where the lugs join), the
    rest of the profile is coarse: straight lines need no more.
    """
    t, h = p.wall_thickness, p.height
    pivot_z = h - p.pivot_depth
    band = 0.03
    rb, rt = p.bottom_radius, p.top_radius
    r_bead = 0.5 * (t + p.bead)
    centre = np.array([rt - t + r_bead, h - r_bead])

    def wall(z: np.ndarray | float) -> np.ndarray | float:
        return rb + (rt - rb) * np.asarray(z) / h

    # Where the outer wall runs into the bead (the lower crossing of line and circle).
    zs = np.linspace(h - 3 * r_bead, h - r_bead, 4001)
    gap = np.hypot(wall(zs) - centre[0], zs - centre[1]) - r_bead
    z_meet = float(zs[np.argmax(gap < 0)])
    a0 = np.arctan2(z_meet - centre[1], float(wall(z_meet)) - centre[0])
    arc = a0 + (np.pi - a0) * np.linspace(0.0, 1.0, 17)
    bead = centre + r_bead * np.stack([np.cos(arc), np.sin(arc)], 1)
    floor = 1.5 * t
    lo, hi = pivot_z - band, min(pivot_z + band, z_meet - 0.002)
    corners = np.array(
        [
            [0.0, 0.0],
            [rb, 0.0],
            [float(wall(lo)), lo],
            [float(wall(hi)), hi],
            [float(wall(z_meet)), z_meet],
        ]
    )
    outer = resample(
        fillet(corners, [0.008, 0.0, 0.0], per_arc=6),
        lambda mid: 0.004 if lo - 1e-9 <= mid[1] <= hi + 1e-9 else 0.05,
    )
    inner = fillet(
        np.array([bead[-1], [rb - t, floor], [0.0, floor]]), [max(0.008 - t, 0.003)], per_arc=6
    )
    shell = np.vstack([outer[:-1], bead, resample(inner, 0.05)[1:]])
    top = centre + np.array([0.0, r_bead])
    filled = np.vstack([outer[:-1], bead[arc < np.pi / 2], top, [0.0, top[1]]])
    return shell, filled


def _layout(p: Params) -> dict[str, float]:
    """Where the handle's parts sit along the pivot axis (x) and about it."""
    w = p.wire_radius
    legs = p.top_radius + p.bead + w + 0.003
    eye = w + 0.002  # eye radius (wire centre line) about the pivot axis
    pitch = 2 * w + 0.001
    return {
        "legs": legs,
        "eye": eye,
        "pitch": pitch,
        "boss_end": legs - w - 0.001,
        "head_start": legs + pitch + w + 0.001,
        "boss_radius": eye + w + 0.0015,
        "pin_radius": eye - w - 0.001,
        "head_radius": eye + w,
        "leg_length": p.pivot_depth + w + 0.003,
    }


def _lug_tubes(p: Params, pivot_z: float) -> list[Tube]:
    lay = _layout(p)
    rb, rt, h = p.bottom_radius, p.top_radius, p.height
    wall_at = rb + (rt - rb) * (pivot_z + lay["boss_radius"]) / h
    xs = [
        rb + (rt - rb) * pivot_z / h - 0.008,
        wall_at + 0.0005,
        lay["boss_end"],
        lay["boss_end"],
        lay["head_start"],
        lay["head_start"],
        lay["head_start"] + 0.0015,
    ]
    radii = [lay["boss_radius"]] * 3 + [lay["pin_radius"]] * 2 + [lay["head_radius"]] * 2
    tubes = []
    for side in (1.0, -1.0):
        centres = np.array([[side * x, 0.0, pivot_z] for x in xs])
        rings = tube_rings(centres, np.array(radii), 20, normal=np.array([0.0, 0.0, 1.0]))
        tubes.append(Tube(rings, start="port", end="cap"))
    return tubes


def _handle_path(p: Params) -> np.ndarray:
    """The wire's centre line in the handle frame (pivot axis = x axis), upright."""
    lay = _layout(p)
    xp, eye, pitch, leg = lay["legs"], lay["eye"], lay["pitch"], lay["leg_length"]
    psi = np.linspace(-1.8 * np.pi, 0.0, 28)
    helix = np.stack([xp + pitch * (-psi / (2 * np.pi)), eye * np.cos(psi), eye * np.sin(psi)], 1)
    heights = np.linspace(0.0, leg, 8)[1:]
    up = np.stack([np.full_like(heights, xp), np.full_like(heights, eye), heights], 1)
    t = np.linspace(0.0, np.pi, 49)[1:-1]
    rise = p.handle_height * np.hypot(p.top_radius, p.pivot_depth) - leg
    arch = np.stack([xp * np.cos(t), np.full_like(t, eye), leg + rise * np.sin(t)], 1)
    right = np.vstack([helix, up])
    left = (right * (-1.0, 1.0, 1.0))[::-1]
    return np.vstack([right, arch, left])


def _rest_angle(p: Params, filled: np.ndarray, pivot_z: float) -> float:
    """The largest tilt (about +x, top toward -y) at which the arch still clears the body."""
    path = _handle_path(p)
    lay = _layout(p)
    arch = path[(np.abs(path[:, 0]) < lay["legs"] - 1e-9) | (path[:, 2] > lay["leg_length"])]
    angles = np.radians(np.arange(1.0, 175.0, 1.0))
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    # Rotation about +x: (y, z) -> (y c - z s, y s + z c).
    y = arch[None, :, 1] * c - arch[None, :, 2] * s
    z = arch[None, :, 1] * s + arch[None, :, 2] * c + pivot_z
    rz = np.stack([np.hypot(np.broadcast_to(arch[:, 0], y.shape), y), z], -1)
    clear = _profile_distance(filled, rz.reshape(-1, 2)).reshape(y.shape).min(1)
    ok = (clear - p.wire_radius >= ARCH_CLEARANCE) & ((z - p.wire_radius).min(1) >= 0.002)
    blocked = np.flatnonzero(~ok)
    first = int(blocked[0]) if len(blocked) else len(angles)
    return float(angles[first - 1]) if first > 0 else 0.0


def build(p: Params, name: str = "") -> ArticulatedObject:
    """The bucket of parameters ``p``, handle resting against the side, standing on z = 0."""
    _params.check(p)
    pivot_z = p.height - p.pivot_depth
    shell, filled = _profiles(p)
    body = revolve(shell, SIDES, tuple(_lug_tubes(p, pivot_z)), outside=filled)
    path = _handle_path(p)
    rings = tube_rings(path, p.wire_radius, 12, normal=np.array([1.0, 0.0, 0.0]))
    handle = loft(rings)
    rest = _rest_angle(p, filled, pivot_z)
    if rest < np.pi / 2:
        raise InvalidInputError(f"the handle of {p} cannot swing down past horizontal")
    origin = compose_pose(axis_angle_to_matrix(np.array([rest, 0.0, 0.0])), (0.0, 0.0, pivot_z))
    joint = Joint(
        name=JOINT,
        kind="revolute",
        parent="body",
        child="handle",
        origin=origin,
        axis=np.array([-1.0, 0.0, 0.0]),
        lower=0.0,
        upper=rest,
    )
    return ArticulatedObject(
        category="bucket",
        parts=(Part("body", *body), Part("handle", *handle)),
        joints=(joint,),
        root_pose=np.eye(4),
        name=name,
    )
