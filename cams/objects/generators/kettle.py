"""Kettles: one rigid part (body, lid and knob, spout, handle); the task picks and places it.

The whole kettle is a single closed surface: a revolved profile (floor, belly, shoulder, a lid
flange, a domed lid, a knob on a neck) with the spout and the handle joined on as tubes (see
:func:`cams.objects.generators._mesh.revolve`). The spout leaves the belly at its widest on +x
and rises, tapering, to a tip near the rim's height; the handle is a D-shaped loop on -x from
just under the shoulder down to the lower belly.

Frame: origin at the middle of the underside, z up, spout toward +x, handle toward -x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cams.errors import InvalidInputError
from cams.objects.generators import _params
from cams.objects.generators._mesh import (
    Tube,
    _profile_distance,
    fillet,
    port_depths,
    revolve,
    tube_rings,
)
from cams.objects.model import ArticulatedObject, Part

__all__ = ["Params", "build", "sample"]

SIDES = 64
#: Clearance the spout and the handle keep from the body away from their ports (m).
CLEARANCE = 0.001


@dataclass(frozen=True)
class Params:
    """Shape of a kettle (metres, radians; ratios are unitless).

    ===================  ===============  ====  =================================================
    parameter            range            unit  meaning
    ===================  ===============  ====  =================================================
    ``height``           0.14 .. 0.24     m     floor to the rim of the opening (lid not counted)
    ``belly_radius``     0.07 .. 0.11     m     radius at the widest
    ``bottom_ratio``     0.75 .. 0.95     1     floor radius / belly radius
    ``belly_height``     0.3 .. 0.55      1     height of the widest point / height
    ``top_ratio``        0.45 .. 0.7      1     opening radius / belly radius
    ``spout_radius``     0.012 .. 0.02    m     outer radius of the spout at its base (tip: half)
    ``spout_height``     0.85 .. 1.05     1     height of the spout's tip / height
    ``spout_angle``      0.7 .. 1.05      rad   elevation of the line from spout base to tip
    ``handle_radius``    0.008 .. 0.013   m     radius of the handle's bar
    ``handle_reach``     0.035 .. 0.06    m     handle's centre line beyond the widest belly
    ``handle_low``       0.22 .. 0.45     1     height of the handle's lower end / height
    ``knob_radius``      0.008 .. 0.016   m     radius of the lid's knob
    ===================  ===============  ====  =================================================
    """

    height: float = _params.param(0.14, 0.24, "m", "floor to the rim of the opening")
    belly_radius: float = _params.param(0.07, 0.11, "m", "radius at the widest")
    bottom_ratio: float = _params.param(0.75, 0.95, "1", "floor radius / belly radius")
    belly_height: float = _params.param(0.30, 0.55, "1", "height of the widest point / height")
    top_ratio: float = _params.param(0.45, 0.70, "1", "opening radius / belly radius")
    spout_radius: float = _params.param(0.012, 0.020, "m", "spout's outer radius at its base")
    spout_height: float = _params.param(0.85, 1.05, "1", "height of the spout's tip / height")
    spout_angle: float = _params.param(0.70, 1.05, "rad", "elevation of the spout's line")
    handle_radius: float = _params.param(0.008, 0.013, "m", "radius of the handle's bar")
    handle_reach: float = _params.param(0.035, 0.06, "m", "handle beyond the widest belly")
    handle_low: float = _params.param(0.22, 0.45, "1", "height of the handle's lower end")
    knob_radius: float = _params.param(0.008, 0.016, "m", "radius of the lid's knob")


def sample(rng: np.random.Generator) -> Params:
    """Draw a kettle's parameters, each uniformly in its range."""
    return Params(**_params.uniform(rng, Params))


def _hermite(
    z: np.ndarray, z0: float, z1: float, r0: float, r1: float, s0: float, s1: float
) -> np.ndarray:
    """Cubic Hermite r(z) between (z0, r0, slope s0) and (z1, r1, slope s1)."""
    h = z1 - z0
    t = (z - z0) / h
    return (
        (2 * t**3 - 3 * t**2 + 1) * r0
        + (t**3 - 2 * t**2 + t) * h * s0
        + (-2 * t**3 + 3 * t**2) * r1
        + (t**3 - t**2) * h * s1
    )


def _radius(p: Params, z: npt.ArrayLike) -> np.ndarray:
    """The body's outer radius at heights 0 <= z <= height."""
    z = np.asarray(z, dtype=np.float64)
    rb, rm, ro = p.bottom_ratio * p.belly_radius, p.belly_radius, p.top_ratio * p.belly_radius
    zm, h = p.belly_height * p.height, p.height
    low = _hermite(z, 0.0, zm, rb, rm, 1.5 * (rm - rb) / zm, 0.0)
    high = _hermite(z, zm, h, rm, ro, 0.0, -1.5 * (rm - ro) / (h - zm))
    return np.where(z <= zm, low, high)


def _profile(p: Params) -> np.ndarray:
    """(r, z) from the bottom pole over the lid and the knob to the top pole."""
    h = p.height
    z_floor = 0.012
    rows = max(int(np.ceil((h - z_floor) / 0.004)), 8)
    z = np.linspace(z_floor, h, rows + 1)
    body = np.stack([_radius(p, z), z], 1)
    corner = np.array([[0.0, 0.0], [float(_radius(p, 0.0)), 0.0], body[0]])
    floor = fillet(corner, [0.008])
    ro = float(_radius(p, h))
    lid_r = ro + 0.002
    flange = np.array([[lid_r, h], [lid_r, h + 0.004]])
    neck = 0.45 * p.knob_radius
    dome_h = 0.22 * ro
    s = np.linspace(0.0, 1.0, 12)[1:]
    r_dome = lid_r + (neck - lid_r) * s
    z_dome = h + 0.004 + dome_h * np.sin(0.5 * np.pi * s)
    dome = np.stack([r_dome, z_dome], 1)
    z_neck = z_dome[-1] + 0.6 * p.knob_radius
    centre = z_neck + np.sqrt(p.knob_radius**2 - neck**2)
    a0 = np.arctan2(z_neck - centre, neck)
    a = a0 + (np.pi / 2 - a0) * np.linspace(0.0, 1.0, 10)
    ball = np.stack([p.knob_radius * np.cos(a), centre + p.knob_radius * np.sin(a)], 1)
    ball[-1, 0] = 0.0
    return np.vstack([floor[:-1], body, flange, dome, ball])


def _bezier(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, p3: np.ndarray, n: int) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t**2 * p2 + t**3 * p3


def _surface_point(p: Params, z: float, side: float) -> tuple[np.ndarray, np.ndarray]:
    """A point on the body at height z on the +x (side 1) or -x (side -1) meridian, and the
    outward normal there."""
    dz = 1e-5
    slope = (_radius(p, z + dz) - _radius(p, z - dz)) / (2 * dz)
    point = np.array([side * float(_radius(p, z)), 0.0, z])
    normal = np.array([side, 0.0, -float(slope)])
    return point, normal / np.linalg.norm(normal)


def _spout(p: Params, profile: np.ndarray) -> Tube:
    z0 = p.belly_height * p.height
    base, normal = _surface_point(p, z0, 1.0)
    out = normal + np.array([0.0, 0.0, 0.35])
    out /= np.linalg.norm(out)
    a, b = port_depths(profile, base, out, p.spout_radius)
    start = base + b * out
    rise = p.spout_height * p.height - start[2]
    tip = start + np.array([rise / np.tan(p.spout_angle), 0.0, rise])
    length = float(np.linalg.norm(tip - start))
    tip_dir = np.array([np.cos(p.spout_angle - 0.25), 0.0, np.sin(p.spout_angle - 0.25)])
    curve = _bezier(start, start + 0.35 * length * out, tip - 0.35 * length * tip_dir, tip, 24)
    centres = np.vstack([base - a * out, curve])
    s = np.concatenate([[0.0], np.linspace(0.0, 1.0, len(curve))])
    radii = p.spout_radius * (1.0 - 0.5 * s)
    rings = tube_rings(centres, radii, 20, normal=np.array([0.0, 1.0, 0.0]))
    _check_clear(profile, rings[2:], "spout")
    return Tube(rings, "port", "cap")


def _handle(p: Params, profile: np.ndarray) -> Tube:
    r = p.handle_radius
    top_z = p.height - 0.008 - 1.6 * r
    low_z = p.handle_low * p.height
    c_top, d_top = _surface_point(p, top_z, -1.0)
    c_low, d_low = _surface_point(p, low_z, -1.0)
    a_top, b_top = port_depths(profile, c_top, d_top, r)
    a_low, b_low = port_depths(profile, c_low, d_low, r)
    p_top, p_low = c_top + b_top * d_top, c_low + b_low * d_low
    span = top_z - low_z
    outer = np.array([-(p.belly_radius + p.handle_reach), 0.0, low_z + 0.55 * span])
    k_top = 0.55 * (p_top[0] - outer[0]) / max(-d_top[0], 0.3)
    k_low = 0.55 * (p_low[0] - outer[0]) / max(-d_low[0], 0.3)
    down = np.array([0.0, 0.0, -1.0])
    upper = _bezier(p_top, p_top + k_top * d_top, outer - 0.5 * span * down, outer, 20)
    lower = _bezier(outer, outer + 0.45 * span * down, p_low + k_low * d_low, p_low, 20)
    curve = np.vstack([upper, lower[1:]])
    centres = np.vstack([c_top - a_top * d_top, curve, c_low - a_low * d_low])
    rings = tube_rings(centres, r, 16, normal=np.array([0.0, 1.0, 0.0]))
    _check_clear(profile, rings[2:-2], "handle")
    return Tube(rings, "port", "port")


def _check_clear(profile: np.ndarray, rings: np.ndarray, what: str) -> None:
    """Raise unless every ring point (beyond the ports) stands off the body."""
    pts = rings.reshape(-1, 3)
    rz = np.stack([np.hypot(pts[:, 0], pts[:, 1]), pts[:, 2]], 1)
    if (_profile_distance(profile, rz) < CLEARANCE).any():
        raise InvalidInputError(f"the kettle's {what} runs into its body")


def build(p: Params, name: str = "") -> ArticulatedObject:
    """The kettle of parameters ``p``, standing on z = 0."""
    _params.check(p)
    profile = _profile(p)
    vertices, faces = revolve(profile, SIDES, (_spout(p, profile), _handle(p, profile)))
    return ArticulatedObject(
        category="kettle",
        parts=(Part("kettle", vertices, faces),),
        joints=(),
        root_pose=np.eye(4),
        name=name,
    )
