"""Seeded points on a mesh's surface and around it: the one sampler of CAMS (numpy only).

:func:`sample_surface` draws area-uniform surface points with their face normals and face
ids (the planner's per-part point clouds, the tests' surface probes); :func:`sample_query_points`
draws the signed-distance query points of ``cams geometry inspect`` and the engine's tests.
Both take ``(vertices, faces)`` arrays (a :class:`~cams.geometry.Mesh` gives its own as
``mesh.vertices, mesh.faces``) and need neither torch nor the Rust extension.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cams.checks import as_float_array, as_index_array
from cams.errors import InvalidInputError, InvalidMeshError

__all__ = [
    "QUERY_BOX_PADDING",
    "QUERY_MAX_OFFSET",
    "SurfaceSample",
    "sample_query_points",
    "sample_surface",
]

#: Query points in the box are drawn from the bounding box grown on every side by this share of
#: its longest side (dimensionless).
QUERY_BOX_PADDING = 0.2
#: Query points near the surface lie at most this far from their surface point (metres).
QUERY_MAX_OFFSET = 0.02

Seed = int | np.random.Generator


@dataclass(frozen=True)
class SurfaceSample:
    """Points drawn on a surface; row i describes point i.

    Attributes:
        points: (N, 3) float64, positions on the surface, the mesh's frame and units.
        normals: (N, 3) float64, the unit normal of each point's face (right-hand rule on the
            face's vertex order: outward for a counter-clockwise, outward-facing mesh).
        faces: (N,) int64, each point's face (index into the ``faces`` given).
    """

    points: np.ndarray
    normals: np.ndarray
    faces: np.ndarray


def _generator(seed: Seed) -> np.random.Generator:
    """A Generator from an int seed >= 0; a Generator is used as it is (its state advances)."""
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise InvalidInputError(
            f"seed must be a whole number >= 0 or a numpy Generator, got {seed!r}"
        )
    return np.random.default_rng(int(seed))


def _count(count: object, name: str) -> int:
    if isinstance(count, bool) or not isinstance(count, numbers.Integral) or count < 0:
        raise InvalidInputError(f"{name} must be a whole number >= 0, got {count!r}")
    return int(count)


def _triangles(vertices: npt.ArrayLike, faces: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Checked corners (F, 3, 3) and edge cross products (F, 3) of a mesh's faces."""
    v = as_float_array(vertices, ("V", 3), "vertices")
    f = as_index_array(faces, ("F", 3), "faces")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        bad = int(np.flatnonzero((f < 0).any(axis=1) | (f >= len(v)).any(axis=1))[0])
        raise InvalidMeshError(
            f"face {bad} refers to vertex {f[bad].tolist()}, but the mesh has only {len(v)} "
            f"vertices (valid indices are 0..{len(v)})"
        )
    corners = v[f]
    # Huge coordinates overflow to inf here; the caller refuses a non-finite total area.
    with np.errstate(over="ignore", invalid="ignore"):
        cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    return corners, cross


def sample_surface(
    vertices: npt.ArrayLike, faces: npt.ArrayLike, count: int, seed: Seed
) -> SurfaceSample:
    """``count`` points drawn uniformly by area on a triangle mesh, with their face normals.

    A face is picked with probability proportional to its area, then a point uniformly inside
    it (two uniform numbers, folded into the triangle). Zero-area faces are never picked, so
    any mesh with one proper triangle works, however few its vertices.

    Args:
        vertices: (V, 3) float, positions.
        faces: (F, 3) int, vertex indices per triangle.
        count: how many points, >= 0.
        seed: an int >= 0 (the same seed gives the same points) or a numpy Generator.

    Returns:
        :class:`SurfaceSample` with points (count, 3), normals (count, 3), faces (count,).

    Raises:
        InvalidMeshError: a face index out of range, or no face with a non-zero (finite) area.
        InvalidInputError: a bad count or seed, NaN or inf vertices.
        ShapeError, DTypeError: arrays of the wrong shape or type.
    """
    n = _count(count, "count")
    rng = _generator(seed)
    corners, cross = _triangles(vertices, faces)
    double_area = np.linalg.norm(cross, axis=1)
    total = float(double_area.sum())
    if not (np.isfinite(total) and total > 0):
        raise InvalidMeshError(
            "the mesh has no face with a non-zero, finite area to sample points on"
        )
    picked = rng.choice(len(corners), size=n, p=double_area / total)
    r = rng.random((n, 2))
    # (r1, r2) uniform in the unit square; folding the far half onto the near one makes it
    # uniform in the triangle r1 + r2 <= 1.
    far = r.sum(axis=1) > 1
    r[far] = 1 - r[far]
    t = corners[picked]
    points = t[:, 0] + r[:, :1] * (t[:, 1] - t[:, 0]) + r[:, 1:] * (t[:, 2] - t[:, 0])
    normals = cross[picked] / double_area[picked, None]
    return SurfaceSample(points=points, normals=normals, faces=picked.astype(np.int64))


def sample_query_points(
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    count: int,
    seed: Seed,
    box_padding: float = QUERY_BOX_PADDING,
    max_offset: float = QUERY_MAX_OFFSET,
) -> np.ndarray:
    """Signed-distance query points: half in the padded bounding box, half near the surface.

    ``count - count // 2`` points are uniform in the vertices' bounding box grown on every
    side by ``box_padding`` times its longest side; ``count // 2`` are area-uniform surface
    points moved in a uniformly random direction by a distance uniform in
    ``[0, max_offset]``, so they lie within ``max_offset`` of the surface.

    Args:
        vertices: (V, 3) float, positions (metres).
        faces: (F, 3) int, vertex indices per triangle.
        count: how many points, >= 0.
        seed: an int >= 0 or a numpy Generator.
        box_padding: dimensionless share of the box's longest side.
        max_offset: metres.

    Returns:
        (count, 3) float64, the box points first.

    Raises:
        As :func:`sample_surface`; InvalidInputError for a negative or non-finite padding or
        offset.
    """
    n = _count(count, "count")
    for name, value in (("box_padding", box_padding), ("max_offset", max_offset)):
        if not (np.isfinite(value) and value >= 0):
            raise InvalidInputError(f"{name} must be a finite number >= 0, got {value!r}")
    rng = _generator(seed)
    v = as_float_array(vertices, ("V", 3), "vertices")
    if len(v) == 0:
        raise InvalidMeshError("the mesh has no vertices to sample query points around")
    lo, hi = v.min(axis=0), v.max(axis=0)
    pad = box_padding * float((hi - lo).max())
    in_box = rng.uniform(lo - pad, hi + pad, size=(n - n // 2, 3))
    near = n // 2
    on_surface = sample_surface(v, faces, near, rng).points
    direction = rng.normal(size=(near, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    offset = direction * rng.uniform(0, max_offset, size=(near, 1))
    return np.concatenate([in_box, on_surface + offset])
