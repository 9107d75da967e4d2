"""Closed meshes from rings: lofts, tubes along paths, and revolved bodies with tubes joined on.

Everything here is numpy only and deterministic. Orientation conventions:

- a ring has its points counter-clockwise about the direction its loft or tube advances, so
  the strips between consecutive rings face outward;
- a revolved profile is (r, z) pairs from the bottom pole (r = 0) round the outside to the top
  pole (r = 0), counter-clockwise in the (r, z) plane.

:func:`revolve` can join tubes onto the body as one closed surface: the tube's end crosses the
body's surface, the crossing loop is found per tube generator, a small patch of the body's
(theta, profile) grid around it is cut out, and the gap is stitched by triangles.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cams.errors import InvalidInputError

__all__ = [
    "Tube",
    "fillet",
    "frames_along",
    "loft",
    "port_depths",
    "resample",
    "revolve",
    "tube_rings",
]


class _Builder:
    """Collects vertices and faces."""

    def __init__(self) -> None:
        self.vertices: list[np.ndarray] = []
        self.faces: list[np.ndarray] = []
        self.count = 0

    def add(self, points: npt.ArrayLike) -> np.ndarray:
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        ids = np.arange(self.count, self.count + len(points))
        self.vertices.append(points)
        self.count += len(points)
        return ids

    def triangles(self, tri: np.ndarray) -> None:
        self.faces.append(np.asarray(tri, dtype=np.int64).reshape(-1, 3))

    def strip(self, a: np.ndarray, b: np.ndarray) -> None:
        """Quads between two closed rings of vertex ids (a advances to b)."""
        a1, b1 = np.roll(a, -1), np.roll(b, -1)
        self.triangles(np.stack([a, a1, b1], 1))
        self.triangles(np.stack([a, b1, b], 1))

    def fan(self, centre: int, ring: np.ndarray, reverse: bool) -> None:
        r1 = np.roll(ring, -1)
        c = np.full(len(ring), centre)
        self.triangles(np.stack([c, r1, ring] if reverse else [c, ring, r1], 1))

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        return np.vstack(self.vertices), np.vstack(self.faces)


def frames_along(centres: np.ndarray, normal: np.ndarray | None = None) -> np.ndarray:
    """(P, 3, 3) rotation-minimising frames (rows: normal, binormal, tangent) along a path.

    Repeated consecutive points share the tangent of their neighbours.
    """
    centres = np.asarray(centres, dtype=np.float64)
    seg = np.diff(centres, axis=0)
    length = np.linalg.norm(seg, axis=1)
    unit = np.zeros_like(seg)
    good = length > 1e-12
    unit[good] = seg[good] / length[good, None]
    # Fill zero-length segments with the nearest previous (else next) good direction.
    last = None
    for k in range(len(unit)):
        if good[k]:
            last = unit[k]
        elif last is not None:
            unit[k] = last
    last = None
    for k in range(len(unit) - 1, -1, -1):
        if np.linalg.norm(unit[k]) > 0:
            last = unit[k]
        elif last is not None:
            unit[k] = last
    tangents = np.empty_like(centres)
    tangents[0], tangents[-1] = unit[0], unit[-1]
    mid = unit[:-1] + unit[1:]
    mid_len = np.linalg.norm(mid, axis=1)
    mid[mid_len > 1e-12] /= mid_len[mid_len > 1e-12, None]
    mid[mid_len <= 1e-12] = unit[1:][mid_len <= 1e-12]
    tangents[1:-1] = mid
    if normal is None:
        pick = np.eye(3)[int(np.argmin(np.abs(tangents[0])))]
        normal = pick
    n = np.asarray(normal, dtype=np.float64) - np.dot(normal, tangents[0]) * tangents[0]
    n /= np.linalg.norm(n)
    frames = np.empty((len(centres), 3, 3))
    for k, t in enumerate(tangents):
        n = n - np.dot(n, t) * t
        n /= np.linalg.norm(n)
        frames[k] = (n, np.cross(t, n), t)
    return frames


def tube_rings(
    centres: np.ndarray,
    radii: np.ndarray | float,
    sides: int,
    normal: np.ndarray | None = None,
    frames: np.ndarray | None = None,
) -> np.ndarray:
    """(P, sides, 3) circles of ``radii`` about a path, counter-clockwise about its direction."""
    centres = np.asarray(centres, dtype=np.float64)
    if frames is None:
        frames = frames_along(centres, normal)
    radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(centres),))
    phi = 2 * np.pi * np.arange(sides) / sides
    circle = np.stack([np.cos(phi), np.sin(phi)], 1)  # (K, 2)
    offsets = np.einsum("kc,pcd->pkd", circle, frames[:, :2, :])
    return centres[:, None, :] + radii[:, None, None] * offsets


def loft(rings: np.ndarray, cap_start: bool = True, cap_end: bool = True) -> tuple:
    """A closed mesh through rings (P, K, 3), end rings capped by fans about their centroid."""
    builder = _Builder()
    ids = [builder.add(ring) for ring in rings]
    for a, b in itertools.pairwise(ids):
        builder.strip(a, b)
    if cap_start:
        builder.fan(int(builder.add(rings[0].mean(0))[0]), ids[0], reverse=True)
    if cap_end:
        builder.fan(int(builder.add(rings[-1].mean(0))[0]), ids[-1], reverse=False)
    return builder.mesh()


@dataclass(frozen=True)
class Tube:
    """Rings (P, K, 3) of a tube; each end is "cap" (flat) or "port" (joined to the body).

    At a port end the last ring (or first, at the start) lies inside the body and the one next
    to it outside; the tube is cut where its generators cross the body's surface.
    """

    rings: np.ndarray
    start: str = "cap"
    end: str = "cap"


def _profile_distance(profile: np.ndarray, rz: np.ndarray) -> np.ndarray:
    """Signed distance in the (r, z) half plane to the revolved solid (negative inside)."""
    ar, az = profile[:-1, 0], profile[:-1, 1]
    dr, dz = profile[1:, 0] - ar, profile[1:, 1] - az
    inv = 1.0 / np.maximum(dr * dr + dz * dz, 1e-30)
    pr, pz = rz[:, :1] - ar, rz[:, 1:] - az  # (N, S)
    t = np.clip((pr * dr + pz * dz) * inv, 0.0, 1.0)
    pr -= t * dr
    pz -= t * dz
    dist = np.sqrt((pr * pr + pz * pz).min(1))
    # Inside: crossing count against the profile closed along the axis.
    xa, ya = profile[:, 0], profile[:, 1]
    xb, yb = np.roll(xa, -1), np.roll(ya, -1)
    y = rz[:, 1:2]
    crosses = (ya > y) != (yb > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xs = xa + (y - ya) * (xb - xa) / (yb - ya)
    inside = (np.count_nonzero(crosses & (xs > rz[:, :1]), axis=1) % 2) == 1
    return np.where(inside, -dist, dist)


def _to_rz(points: np.ndarray) -> np.ndarray:
    return np.stack([np.hypot(points[:, 0], points[:, 1]), points[:, 2]], 1)


def _crossing(profile: np.ndarray, inner: np.ndarray, outer: np.ndarray) -> np.ndarray:
    """Where each segment inner[k] -> outer[k] crosses the body surface (bisection)."""
    if (_profile_distance(profile, _to_rz(inner)) >= 0).any():
        raise InvalidInputError("a tube's port ring does not start inside the body")
    if (_profile_distance(profile, _to_rz(outer)) <= 0).any():
        raise InvalidInputError("a tube's ring next to a port is not outside the body")
    lo, hi = np.zeros(len(inner)), np.ones(len(inner))
    for _ in range(36):
        mid = 0.5 * (lo + hi)
        p = inner + mid[:, None] * (outer - inner)
        out = _profile_distance(profile, _to_rz(p)) > 0
        hi = np.where(out, mid, hi)
        lo = np.where(out, lo, mid)
    t = 0.5 * (lo + hi)
    return inner + t[:, None] * (outer - inner)


def _profile_index(profile: np.ndarray, rz: np.ndarray) -> np.ndarray:
    """Fractional profile-vertex index of the closest point of the profile to each (r, z)."""
    a, b = profile[:-1], profile[1:]
    d = b - a
    rel = rz[:, None, :] - a[None]
    t = np.clip((rel * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-30), 0.0, 1.0)
    dist = np.linalg.norm(rel - t[..., None] * d, axis=-1)
    seg = dist.argmin(1)
    return seg + t[np.arange(len(rz)), seg]


def revolve(
    profile: np.ndarray,
    sides: int,
    tubes: tuple[Tube, ...] = (),
    outside: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """A closed, outward surface of revolution about z, with ``tubes`` joined on.

    Args:
        profile: (M, 2) (r, z) from the bottom pole round the outside to the top pole; the
            first and last r are 0, the others positive.
        sides: points per ring.
        tubes: tubes to join; each port must lie well inside the profile's ring rows.
        outside: the (r, z) profile whose solid decides where a port's tube leaves the body
            (default ``profile``); for a hollow body, its filled outer shape.
    """
    profile = np.asarray(profile, dtype=np.float64)
    m = len(profile)
    if profile[0, 0] != 0 or profile[-1, 0] != 0 or (profile[1:-1, 0] <= 0).any():
        raise InvalidInputError("a revolved profile must run from pole to pole with r > 0 between")
    x, z = profile[:, 0], profile[:, 1]
    if np.dot(x, np.roll(z, -1)) - np.dot(np.roll(x, -1), z) <= 0:
        raise InvalidInputError("a revolved profile must be counter-clockwise in (r, z)")
    theta = 2 * np.pi * np.arange(sides) / sides
    builder = _Builder()
    pole0 = int(builder.add([0.0, 0.0, z[0]])[0])
    rows = profile[1:-1]
    ring_pts = np.stack(
        [
            rows[:, None, 0] * np.cos(theta)[None],
            rows[:, None, 0] * np.sin(theta)[None],
            np.broadcast_to(rows[:, None, 1], (len(rows), sides)),
        ],
        -1,
    )
    grid = builder.add(ring_pts.reshape(-1, 3)).reshape(len(rows), sides)
    pole1 = int(builder.add([0.0, 0.0, z[-1]])[0])

    def vid(i: int, j: int) -> int:  # j: profile index 1..m-2
        return int(grid[j - 1, i % sides])

    removed = np.zeros((m, sides), dtype=bool)  # quad (j, i): rows j..j+1, columns i..i+1
    stitches = []
    tube_meshes = []
    for tube in tubes:
        rings = np.asarray(tube.rings, dtype=np.float64)
        ids: list[np.ndarray | None] = [None] * len(rings)
        loops = {}
        for end in ("start", "end"):
            if getattr(tube, end) != "port":
                continue
            inner, outer = (rings[0], rings[1]) if end == "start" else (rings[-1], rings[-2])
            loops[end] = _crossing(profile if outside is None else outside, inner, outer)
        for end, loop in loops.items():
            loop_ids = builder.add(loop)
            if end == "start":
                ids[0] = loop_ids
            else:
                ids[-1] = loop_ids
            # Index space: column = theta / step (unwrapped about the loop), row = profile index.
            ang = np.arctan2(loop[:, 1], loop[:, 0])
            centre = np.arctan2(np.sin(ang).mean(), np.cos(ang).mean())
            ang = centre + (ang - centre + np.pi) % (2 * np.pi) - np.pi
            fi = ang / (2 * np.pi / sides)
            fj = _profile_index(profile, _to_rz(loop))
            i0, i1 = int(np.floor(fi.min())) - 1, int(np.ceil(fi.max())) + 1
            j0, j1 = int(np.floor(fj.min())) - 1, int(np.ceil(fj.max())) + 1
            if j0 < 1 or j1 > m - 2 or i1 - i0 >= sides - 2:
                raise InvalidInputError("a tube's port does not fit on the body's grid")
            cols = np.arange(i0, i1) % sides
            near = removed[max(j0 - 1, 0) : j1 + 1][:, np.arange(i0 - 1, i1 + 1) % sides]
            if near.any():
                raise InvalidInputError("two tube ports on the body are too close")
            removed[np.ix_(np.arange(j0, j1), cols)] = True
            stitches.append((loop_ids, fi, fj, (i0, i1, j0, j1)))
        tube_meshes.append((rings, ids, tube))

    # Body quads and pole fans.
    for j in range(1, m - 2):
        keep = np.flatnonzero(~removed[j])
        if len(keep) == 0:
            continue
        a = grid[j - 1, keep]
        b = grid[j - 1, (keep + 1) % sides]
        c = grid[j, (keep + 1) % sides]
        d = grid[j, keep]
        builder.triangles(np.stack([a, b, c], 1))
        builder.triangles(np.stack([a, c, d], 1))
    builder.fan(pole0, grid[0], reverse=True)
    builder.fan(pole1, grid[-1], reverse=False)

    for loop_ids, fi, fj, (i0, i1, j0, j1) in stitches:
        builder.triangles(_stitch(loop_ids, fi, fj, i0, i1, j0, j1, vid))

    for rings, ids, tube in tube_meshes:
        first = 1 if tube.start == "port" else 0
        last = len(rings) - 1 if tube.end == "port" else len(rings)
        for k in range(first, last):
            ids[k] = builder.add(rings[k])
        done = [k for k in ids if k is not None]
        for a, b in itertools.pairwise(done):
            builder.strip(a, b)
        if tube.start == "cap":
            builder.fan(int(builder.add(rings[0].mean(0))[0]), done[0], reverse=True)
        if tube.end == "cap":
            builder.fan(int(builder.add(rings[-1].mean(0))[0]), done[-1], reverse=False)
    return builder.mesh()


def _stitch(
    loop_ids: np.ndarray,
    fi: np.ndarray,
    fj: np.ndarray,
    i0: int,
    i1: int,
    j0: int,
    j1: int,
    vid: Callable[[int, int], int],
) -> np.ndarray:
    """Triangles between a rectangle of grid vertices and a loop inside it (index space)."""
    outer = (
        [(i, j0) for i in range(i0, i1)]
        + [(i1, j) for j in range(j0, j1)]
        + [(i, j1) for i in range(i1, i0, -1)]
        + [(i0, j) for j in range(j1, j0, -1)]
    )
    o_xy = np.asarray(outer, dtype=np.float64)
    o_ids = np.asarray([vid(i, j) for i, j in outer])
    i_xy = np.stack([fi, fj], 1)
    i_ids = np.asarray(loop_ids)
    area = np.dot(i_xy[:, 0], np.roll(i_xy[:, 1], -1)) - np.dot(np.roll(i_xy[:, 0], -1), i_xy[:, 1])
    if area < 0:
        i_xy, i_ids = i_xy[::-1], i_ids[::-1]
    centre = i_xy.mean(0)

    def angles(xy: np.ndarray) -> np.ndarray:
        a = np.unwrap(np.arctan2(xy[:, 1] - centre[1], xy[:, 0] - centre[0]))
        if np.any(np.diff(a) <= 0) or a[-1] - a[0] >= 2 * np.pi:
            raise InvalidInputError("a tube's port loop is not star-shaped about its centre")
        return a

    ai = angles(i_xy)
    raw = np.arctan2(o_xy[:, 1] - centre[1], o_xy[:, 0] - centre[0])
    start = int(np.argmin(np.abs((raw - ai[0] + np.pi) % (2 * np.pi) - np.pi)))
    o_xy, o_ids = np.roll(o_xy, -start, 0), np.roll(o_ids, -start)
    ao = angles(o_xy)
    ao += ai[0] - ao[0] + ((ao[0] - ai[0] + np.pi) % (2 * np.pi) - np.pi)
    ai = np.append(ai, ai[0] + 2 * np.pi)
    ao = np.append(ao, ao[0] + 2 * np.pi)
    ii = np.append(i_ids, i_ids[0])
    oo = np.append(o_ids, o_ids[0])
    ixy = np.vstack([i_xy, i_xy[:1]])
    oxy = np.vstack([o_xy, o_xy[:1]])
    n, m = len(i_ids), len(o_ids)
    tris, pts = [], []
    p = q = 0
    while p < n or q < m:
        if q < m and (p == n or ao[q + 1] <= ai[p + 1]):
            tris.append((oo[q], oo[q + 1], ii[p]))
            pts.append((oxy[q], oxy[q + 1], ixy[p]))
            q += 1
        else:
            tris.append((oo[q], ii[p + 1], ii[p]))
            pts.append((oxy[q], ixy[p + 1], ixy[p]))
            p += 1
    corners = np.asarray(pts)
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    if (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] <= 0).any():
        raise InvalidInputError("a tube's port cannot be stitched to the body")
    return np.asarray(tris, dtype=np.int64)


def fillet(points: np.ndarray, radii: list[float], per_arc: int = 6) -> np.ndarray:
    """Round the interior corners of a 2D polyline: corner k + 1 by ``radii[k]`` (0: keep)."""
    points = np.asarray(points, dtype=np.float64)
    out = [points[0]]
    for k in range(1, len(points) - 1):
        r = radii[k - 1]
        a, b, c = points[k - 1], points[k], points[k + 1]
        u, v = a - b, c - b
        lu, lv = np.linalg.norm(u), np.linalg.norm(v)
        u, v = u / lu, v / lv
        half = 0.5 * np.arccos(np.clip(np.dot(u, v), -1.0, 1.0))
        if r <= 0 or half > np.pi / 2 - 1e-6:
            out.append(b)
            continue
        cut = min(r / np.tan(half), 0.45 * lu, 0.45 * lv)
        r = cut * np.tan(half)
        p, q = b + u * cut, b + v * cut
        bis = u + v
        centre = b + bis / np.linalg.norm(bis) * (r / np.sin(half))
        a0 = np.arctan2(*(p - centre)[::-1])
        a1 = np.arctan2(*(q - centre)[::-1])
        sweep = (a1 - a0 + np.pi) % (2 * np.pi) - np.pi
        t = a0 + sweep * np.linspace(0.0, 1.0, per_arc + 1)
        out.extend(centre + r * np.stack([np.cos(t), np.sin(t)], 1))
    out.append(points[-1])
    return np.asarray(out)


def resample(points: np.ndarray, spacing: float | Callable[[np.ndarray], float]) -> np.ndarray:
    """Split every segment of a polyline into pieces no longer than ``spacing``.

    ``spacing`` may be a function of the segment's midpoint.
    """
    points = np.asarray(points, dtype=np.float64)
    out = [points[:1]]
    for a, b in itertools.pairwise(points):
        step = spacing(0.5 * (a + b)) if callable(spacing) else spacing
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    return np.vstack(out)


def port_depths(
    outside: np.ndarray,
    centre: np.ndarray,
    direction: np.ndarray,
    radius: float,
    margin: float = 0.002,
) -> tuple[float, float]:
    """How far to start a tube of ``radius`` inside the body and end its straight part outside.

    The tube's axis passes through ``centre`` (on the body's surface) along ``direction``
    (unit, pointing out of the body); returns (a, b) such that the circle at ``centre -
    a * direction`` lies inside the solid of ``outside`` and every circle from ``centre + b *
    direction`` on lies outside, each with ``margin`` to spare.
    """
    centre = np.asarray(centre, dtype=np.float64)
    direction = np.asarray(direction, dtype=np.float64)
    frame = frames_along(np.stack([centre, centre + direction]))[0]
    phi = 2 * np.pi * np.arange(48) / 48
    circle = radius * (np.cos(phi)[:, None] * frame[0] + np.sin(phi)[:, None] * frame[1])
    inner = centre - 0.06 * direction + circle
    outer = centre + 0.1 * direction + circle
    crossing = _crossing(outside, inner, outer)  # each generator's crossing point
    t = (crossing - centre - circle) @ direction
    return float(margin - t.min()), float(t.max() + margin)
