"""Flat parts from 2D shapes: implicit fields, marching squares, ear clipping, extrusion.

A flat part (a scissor half, a pliers half) is drawn as a 2D implicit field (negative inside),
contoured on a grid by marching squares, simplified, triangulated by ear clipping (holes joined
by bridges) and extruded along z. Only numpy: the result depends on nothing but the inputs.
"""

from __future__ import annotations

import numpy as np

from cams.errors import InvalidInputError
from cams.objects.model import ArticulatedObject, Joint, Part

__all__ = [
    "capsule",
    "circle",
    "contour",
    "extrude",
    "flat_part",
    "grid",
    "mirror_y",
    "smooth_max",
    "smooth_min",
    "triangulate",
]


# -- fields (negative inside; near the boundary about the distance) ------------------------
def circle(x: np.ndarray, y: np.ndarray, cx: float, cy: float, r: float) -> np.ndarray:
    """Signed distance to a disc."""
    return np.hypot(x - cx, y - cy) - r


def capsule(
    x: np.ndarray,
    y: np.ndarray,
    a: tuple[float, float],
    b: tuple[float, float],
    ra: float,
    rb: float,
) -> np.ndarray:
    """Approximate signed distance to a segment a-b swept by a radius going from ra to rb."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    return np.hypot(x - ax - t * dx, y - ay - t * dy) - (ra + t * (rb - ra))


def smooth_min(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Union with a fillet of about ``k`` (polynomial smooth minimum)."""
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def smooth_max(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Intersection with a rounding of about ``k``."""
    return -smooth_min(-a, -b, k)


# -- marching squares --------------------------------------------------------------------
# Segments per case (bit i set: corner i inside; corners 0..3 counter-clockwise from the lower
# left), as (from edge, to edge) with the inside on the left. Edges: 0 bottom, 1 right, 2 top,
# 3 left. The saddles 5 and 10 are listed for a centre inside (connected) and outside.
_CASES: dict[int, tuple[tuple[int, int], ...]] = {
    1: ((0, 3),),
    2: ((1, 0),),
    3: ((1, 3),),
    4: ((2, 1),),
    6: ((2, 0),),
    7: ((2, 3),),
    8: ((3, 2),),
    9: ((0, 2),),
    11: ((1, 2),),
    12: ((3, 1),),
    13: ((0, 1),),
    14: ((3, 0),),
}
_SADDLE_CONNECTED = {5: ((0, 1), (2, 3)), 10: ((3, 0), (1, 2))}
_SADDLE_SEPARATE = {5: ((0, 3), (2, 1)), 10: ((1, 0), (3, 2))}


def contour(
    field: np.ndarray, x0: float, y0: float, step: float, tolerance: float
) -> list[np.ndarray]:
    """The zero contour of ``field`` (ny, nx; negative inside) as closed loops.

    Each loop is (n, 2), inside on its left (outer boundaries counter-clockwise, holes
    clockwise), simplified by Douglas-Peucker to ``tolerance``. The field must be positive on
    the grid's border.
    """
    ny, nx = field.shape
    f = np.where(field == 0.0, 1e-12, field)  # no vertex exactly on the contour
    if (f[0] < 0).any() or (f[-1] < 0).any() or (f[:, 0] < 0).any() or (f[:, -1] < 0).any():
        raise InvalidInputError("the shape touches the border of its contouring grid")
    inside = f < 0
    # Crossing points: horizontal edges (j, i)-(j, i+1) get ids j * nx + i, vertical edges
    # (j, i)-(j+1, i) get nx * ny + j * nx + i.
    points = np.full((2 * nx * ny, 2), np.nan)
    hj, hi = np.nonzero(inside[:, :-1] != inside[:, 1:])
    t = f[hj, hi] / (f[hj, hi] - f[hj, hi + 1])
    points[hj * nx + hi] = np.stack([x0 + (hi + t) * step, y0 + hj * step], axis=1)
    vj, vi = np.nonzero(inside[:-1] != inside[1:])
    t = f[vj, vi] / (f[vj, vi] - f[vj + 1, vi])
    points[nx * ny + vj * nx + vi] = np.stack([x0 + vi * step, y0 + (vj + t) * step], axis=1)

    case = (
        inside[:-1, :-1].astype(np.int64)
        | (inside[:-1, 1:].astype(np.int64) << 1)
        | (inside[1:, 1:].astype(np.int64) << 2)
        | (inside[1:, :-1].astype(np.int64) << 3)
    )
    centre = (f[:-1, :-1] + f[:-1, 1:] + f[1:, 1:] + f[1:, :-1]) < 0
    successor: dict[int, int] = {}
    cj, ci = np.nonzero((case != 0) & (case != 15))
    cells = zip(
        cj.tolist(), ci.tolist(), case[cj, ci].tolist(), centre[cj, ci].tolist(), strict=True
    )
    for j, i, c, mid in cells:
        edge_ids = (
            j * nx + i,
            nx * ny + j * nx + i + 1,
            (j + 1) * nx + i,
            nx * ny + j * nx + i,
        )
        if c in _CASES:
            segments = _CASES[c]
        else:
            segments = (_SADDLE_CONNECTED if mid else _SADDLE_SEPARATE)[c]
        for a, b in segments:
            successor[edge_ids[a]] = edge_ids[b]

    loops = []
    while successor:
        start, nxt = successor.popitem()
        ids = [start]
        while nxt != start:
            ids.append(nxt)
            nxt = successor.pop(nxt)
        loop = points[np.asarray(ids)]
        if len(loop) >= 3:
            loops.append(_simplify_closed(loop, tolerance))
    # A canonical order, whatever order the dictionary gave: by the lowest-left vertex.
    loops.sort(key=lambda p: (round(float(p[:, 0].min()), 9), round(float(p[:, 1].min()), 9)))
    return [loop for loop in loops if len(loop) >= 3 and abs(_area(loop)) > 0]


def _area(loop: np.ndarray) -> float:
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _simplify_closed(loop: np.ndarray, tolerance: float) -> np.ndarray:
    """Douglas-Peucker on a closed loop, started from a canonical vertex (lowest, then left)."""
    start = int(np.lexsort((loop[:, 0], loop[:, 1]))[0])
    loop = np.roll(loop, -start, axis=0)
    far = int(np.argmax(np.linalg.norm(loop - loop[0], axis=1)))
    keep = np.zeros(len(loop) + 1, dtype=bool)
    closed = np.vstack([loop, loop[:1]])
    keep[[0, far, len(loop)]] = True
    stack = [(0, far), (far, len(loop))]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        seg = closed[b] - closed[a]
        rel = closed[a + 1 : b] - closed[a]
        length = np.hypot(*seg)
        if length > 0:
            dist = np.abs(seg[0] * rel[:, 1] - seg[1] * rel[:, 0]) / length
        else:
            dist = np.hypot(rel[:, 0], rel[:, 1])
        k = int(np.argmax(dist))
        if dist[k] > tolerance:
            m = a + 1 + k
            keep[m] = True
            stack.extend([(a, m), (m, b)])
    return loop[keep[:-1]]


# -- triangulation -----------------------------------------------------------------------
def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (
        b[..., 0] - o[..., 0]
    )


def _segments_cross(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether segment p-q properly crosses each segment a[i]-b[i] (touching does not count)."""
    d1 = _cross(p, q, a)
    d2 = _cross(p, q, b)
    d3 = _cross(a, b, p)
    d4 = _cross(a, b, q)
    return (d1 * d2 < 0) & (d3 * d4 < 0)


def _point_in_polygon(point: np.ndarray, polygon: np.ndarray) -> bool:
    x, y = point
    xa, ya = polygon[:, 0], polygon[:, 1]
    xb, yb = np.roll(xa, -1), np.roll(ya, -1)
    crosses = (ya > y) != (yb > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xs = xa + (y - ya) * (xb - xa) / (yb - ya)
    return bool(np.count_nonzero(crosses & (xs > x)) % 2)


def triangulate(outer: np.ndarray, holes: list[np.ndarray]) -> np.ndarray:
    """Triangles (T, 3) of the polygon ``outer`` (CCW) minus ``holes`` (CW).

    Indices refer to ``np.vstack([outer, *holes])``. Only the given vertices are used.
    """
    points = np.vstack([outer, *holes]) if holes else np.asarray(outer)
    offsets = np.cumsum([0, len(outer), *[len(h) for h in holes]])
    sequence = list(range(len(outer)))
    # Join holes to the outline by bridges, rightmost hole first.
    order = sorted(range(len(holes)), key=lambda k: -float(holes[k][:, 0].max()))
    pending = set(order)
    for k in order:
        pending.discard(k)
        hole_ids = np.arange(offsets[k + 1], offsets[k + 2])
        m = int(hole_ids[np.argmax(points[hole_ids, 0])])
        edges_a, edges_b = [], []
        seq = np.asarray(sequence)
        edges_a.append(seq)
        edges_b.append(np.roll(seq, -1))
        for other in [*pending, k]:
            ids = np.arange(offsets[other + 1], offsets[other + 2])
            edges_a.append(ids)
            edges_b.append(np.roll(ids, -1))
        ea, eb = np.concatenate(edges_a), np.concatenate(edges_b)
        counts = np.bincount(seq, minlength=len(points))
        candidates = np.unique(seq[counts[seq] == 1])
        dist = np.linalg.norm(points[candidates] - points[m], axis=1)
        bridge = -1
        for c in candidates[np.argsort(dist, kind="stable")]:
            touching = (ea == c) | (eb == c) | (ea == m) | (eb == m)
            hit = _segments_cross(points[m], points[c], points[ea], points[eb]) & ~touching
            if not hit.any():
                bridge = int(c)
                break
        if bridge < 0:
            raise InvalidInputError("cannot join a hole to its outline")
        pos = sequence.index(bridge)
        start = int(np.nonzero(hole_ids == m)[0][0])
        loop = np.roll(hole_ids, -start).tolist()
        sequence = sequence[: pos + 1] + loop + [m, bridge] + sequence[pos + 1 :]
    return _ear_clip(points, sequence)


def _ear_clip(points: np.ndarray, sequence: list[int]) -> np.ndarray:
    n = len(sequence)
    ids = np.asarray(sequence)
    xy = points[ids]
    prev = np.roll(np.arange(n), 1)
    nxt = np.roll(np.arange(n), -1)
    alive = np.ones(n, dtype=bool)
    scale = float(np.ptp(xy, axis=0).max()) or 1.0
    eps = 1e-14 * scale * scale

    def convex(i: int | np.integer) -> float:
        return float(_cross(xy[prev[i]], xy[i], xy[nxt[i]]))

    triangles: list[tuple[int, int, int]] = []
    remaining = n
    i = 0
    misses = 0
    while remaining > 3:
        a, c = prev[i], nxt[i]
        ear = convex(i) > eps
        if ear:
            live = np.flatnonzero(alive)
            others = live[(ids[live] != ids[a]) & (ids[live] != ids[i]) & (ids[live] != ids[c])]
            if len(others):
                p = xy[others]
                d1 = _cross(xy[a], xy[i], p)
                d2 = _cross(xy[i], xy[c], p)
                d3 = _cross(xy[c], xy[a], p)
                ear = not bool(((d1 >= -eps) & (d2 >= -eps) & (d3 >= -eps)).any())
        if ear or misses > remaining:
            if not ear:
                # No proper ear left (numerically degenerate outline): take the most convex.
                live = np.flatnonzero(alive)
                i = int(live[np.argmax([convex(j) for j in live])])
                a, c = prev[i], nxt[i]
            triangles.append((int(ids[a]), int(ids[i]), int(ids[c])))
            alive[i] = False
            nxt[a], prev[c] = c, a
            remaining -= 1
            misses = 0
            i = a
        else:
            misses += 1
            i = nxt[i]
    live = np.flatnonzero(alive)
    j = int(live[0])
    triangles.append((int(ids[prev[j]]), int(ids[j]), int(ids[nxt[j]])))
    return np.asarray(triangles, dtype=np.int64)


# -- extrusion ---------------------------------------------------------------------------
def extrude(loops: list[np.ndarray], z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed, outward-oriented prism from contour loops (inside on their left) and z0 < z1.

    Holes are matched to the outer loop that contains them.
    """
    outers = [loop for loop in loops if _area(loop) > 0]
    holes = [loop for loop in loops if _area(loop) < 0]
    groups: list[tuple[np.ndarray, list[np.ndarray]]] = [(o, []) for o in outers]
    for hole in holes:
        for outer, members in groups:
            if _point_in_polygon(hole[0], outer):
                members.append(hole)
                break
        else:
            raise InvalidInputError("a hole of the shape lies outside every outline")
    vertices, faces = [], []
    base = 0
    for outer, members in groups:
        ring = np.vstack([outer, *members]) if members else outer
        n = len(ring)
        tri = triangulate(outer, members)
        bottom = np.column_stack([ring, np.full(n, z0)])
        top = np.column_stack([ring, np.full(n, z1)])
        vertices += [bottom, top]
        faces += [base + tri[:, ::-1], base + n + tri]
        start = 0
        for loop in [outer, *members]:
            k = np.arange(len(loop)) + start
            k1 = np.roll(k, -1)
            b, b1, t, t1 = base + k, base + k1, base + n + k, base + n + k1
            faces += [np.stack([b, b1, t1], 1), np.stack([b, t1, t], 1)]
            start += len(loop)
        base += 2 * n
    return np.vstack(vertices), np.vstack(faces).astype(np.int64)


def grid(
    x_range: tuple[float, float], y_range: tuple[float, float], step: float
) -> tuple[np.ndarray, np.ndarray]:
    """Sample points (ny, nx) covering the ranges, a margin of two steps all round."""
    xs = np.arange(x_range[0] - 2 * step, x_range[1] + 2 * step, step)
    ys = np.arange(y_range[0] - 2 * step, y_range[1] + 2 * step, step)
    return np.meshgrid(xs, ys)


def flat_part(
    x: np.ndarray,
    y: np.ndarray,
    field: np.ndarray,
    thickness: float,
    tolerance: float = 4e-5,
) -> tuple[np.ndarray, np.ndarray]:
    """Extrude the zero contour of ``field`` (sampled at the ``grid`` points) from z 0 up."""
    step = float(x[0, 1] - x[0, 0])
    loops = contour(field, float(x[0, 0]), float(y[0, 0]), step, tolerance)
    return extrude(loops, 0.0, thickness)


def mirror_y(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mirror image (y -> -y) of a closed mesh, still outward-oriented."""
    return vertices * (1.0, -1.0, 1.0), faces[:, ::-1].copy()


def pivoting_halves(
    category: str,
    joint_name: str,
    x: np.ndarray,
    y: np.ndarray,
    field: np.ndarray,
    thickness: float,
    gap: float,
    open_limit: float,
    name: str = "",
) -> ArticulatedObject:
    """Two flat halves stacked on a vertical pivot (scissors, pliers): the lower half is the
    2D shape ``field < 0`` extruded by ``thickness``, the upper half its mirror image about the
    x axis, ``gap`` above it; the joint opens them from 0 (closed) to ``open_limit``."""
    lower = flat_part(x, y, field, thickness)
    upper = mirror_y(*lower)
    origin = np.eye(4)
    origin[2, 3] = thickness + gap
    joint = Joint(
        name=joint_name,
        kind="revolute",
        parent="lower",
        child="upper",
        origin=origin,
        axis=np.array([0.0, 0.0, 1.0]),
        lower=0.0,
        upper=open_limit,
    )
    return ArticulatedObject(
        category=category,
        parts=(Part("lower", *lower), Part("upper", *upper)),
        joints=(joint,),
        root_pose=np.eye(4),
        name=name,
    )
