"""The one surface and query-point sampler, against trimesh's sampler and exact statistics."""

import numpy as np
import pytest
import trimesh
from scipy import stats

from cams.errors import DTypeError, InvalidInputError, InvalidMeshError, ShapeError
from cams.geometry import Mesh
from cams.geometry.sampling import (
    QUERY_BOX_PADDING,
    QUERY_MAX_OFFSET,
    sample_query_points,
    sample_surface,
)

#: A statistic this unlikely under the hypothesis fails the test (seeds are fixed: no flakes).
P_MIN = 1e-3
TRIANGLE_V = np.array([[0.0, 0.0, 0.0], [0.03, 0.0, 0.0], [0.01, 0.02, 0.0]])
TRIANGLE_F = np.array([[0, 1, 2]])


@pytest.fixture(scope="module")
def lumpy():
    """An icosphere with jittered vertices: 80 faces whose areas differ several-fold."""
    tm = trimesh.creation.icosphere(subdivisions=1, radius=0.05)
    rng = np.random.default_rng(3)
    v = tm.vertices * rng.uniform(0.6, 1.4, size=(len(tm.vertices), 1))
    return trimesh.Trimesh(v, tm.faces, process=False)


def test_points_lie_on_their_faces_with_the_face_normals(lumpy):
    s = sample_surface(lumpy.vertices, lumpy.faces, 5000, seed=0)
    assert s.points.shape == (5000, 3) and s.normals.shape == (5000, 3)
    assert s.faces.shape == (5000,) and s.faces.dtype == np.int64
    triangles = lumpy.triangles[s.faces]
    bary = trimesh.triangles.points_to_barycentric(triangles, s.points)
    assert bary.min() >= -1e-9
    np.testing.assert_allclose(bary.sum(axis=1), 1.0, atol=1e-12)
    rebuilt = np.einsum("nk,nkd->nd", bary, triangles)
    np.testing.assert_allclose(rebuilt, s.points, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(s.normals, lumpy.face_normals[s.faces], atol=1e-12)
    # Outward on this outward mesh: the normal points away from the centre.
    assert (np.einsum("nd,nd->n", s.normals, s.points) > 0).all()


def test_faces_are_picked_in_proportion_to_their_area(lumpy):
    count = 200_000
    ours = np.bincount(sample_surface(lumpy.vertices, lumpy.faces, count, 1).faces, minlength=80)
    share = lumpy.area_faces / lumpy.area
    assert share.max() / share.min() > 3  # unequal faces, or the test proves nothing
    assert stats.chisquare(ours, count * share).pvalue > P_MIN
    # And indistinguishable from trimesh's own area-weighted sampler.
    _, theirs = trimesh.sample.sample_surface(lumpy, count, seed=2)
    table = np.stack([ours, np.bincount(theirs, minlength=80)])
    assert stats.chi2_contingency(table).pvalue > P_MIN


def test_points_are_uniform_inside_a_face():
    # Uniform in a triangle, each barycentric coordinate follows Beta(1, 2): CDF 1 - (1 - x)^2.
    s = sample_surface(TRIANGLE_V, TRIANGLE_F, 20_000, seed=4)
    assert (s.faces == 0).all()
    tm = trimesh.Trimesh(TRIANGLE_V, TRIANGLE_F, process=False)
    bary = trimesh.triangles.points_to_barycentric(tm.triangles[s.faces], s.points)
    for k in range(3):
        assert stats.kstest(bary[:, k], lambda x: 1 - (1 - x) ** 2).pvalue > P_MIN
    theirs, _ = trimesh.sample.sample_surface(tm, 20_000, seed=5)
    for axis in (0, 1):
        assert stats.ks_2samp(s.points[:, axis], theirs[:, axis]).pvalue > P_MIN


def test_zero_area_faces_are_never_picked():
    v = np.vstack([TRIANGLE_V, [[0.06, 0.0, 0.0]]])
    # A repeated vertex, a collinear triple, and one proper triangle.
    f = np.array([[0, 0, 1], [0, 1, 3], [0, 1, 2]])
    s = sample_surface(v, f, 1000, seed=0)
    assert (s.faces == 2).all()
    np.testing.assert_allclose(s.normals, np.tile([0.0, 0.0, 1.0], (1000, 1)))


@pytest.mark.parametrize(
    ("v", "f"),
    [
        (TRIANGLE_V, TRIANGLE_F),
        (
            np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float),
            np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]),
        ),
    ],
)
def test_tiny_meshes_give_the_planners_2000_points(v, f):
    s = sample_surface(v, f, 2000, seed=9)
    assert s.points.shape == (2000, 3)
    assert np.isfinite(s.points).all() and len(np.unique(s.points, axis=0)) == 2000
    empty = sample_surface(v, f, 0, seed=9)
    assert empty.points.shape == (0, 3) and empty.faces.shape == (0,)


def test_the_seed_decides_everything(lumpy):
    a = sample_surface(lumpy.vertices, lumpy.faces, 300, seed=7)
    b = sample_surface(lumpy.vertices, lumpy.faces, 300, seed=7)
    c = sample_surface(lumpy.vertices, lumpy.faces, 300, seed=8)
    for x, y in zip((a.points, a.normals, a.faces), (b.points, b.normals, b.faces), strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a.points, c.points)
    # A Generator is used as it is: the same draws as its seed, and its state advances.
    rng = np.random.default_rng(7)
    np.testing.assert_array_equal(
        sample_surface(lumpy.vertices, lumpy.faces, 300, rng).points, a.points
    )
    assert not np.array_equal(
        sample_surface(lumpy.vertices, lumpy.faces, 300, rng).points, a.points
    )
    q = sample_query_points(lumpy.vertices, lumpy.faces, 301, seed=7)
    np.testing.assert_array_equal(q, sample_query_points(lumpy.vertices, lumpy.faces, 301, 7))


def test_a_mesh_gives_its_own_arrays(lumpy):
    mesh = Mesh(lumpy.vertices, lumpy.faces)
    s = sample_surface(mesh.vertices, mesh.faces, 100, seed=0)
    np.testing.assert_allclose(s.normals, mesh.face_normals[s.faces], atol=1e-12)


@pytest.mark.parametrize(
    ("v", "f", "count", "seed", "error", "match"),
    [
        (TRIANGLE_V, [[0, 1, 3]], 5, 0, InvalidMeshError, "refers to vertex"),
        (TRIANGLE_V, [[0, 1, -1]], 5, 0, InvalidMeshError, "refers to vertex"),
        (TRIANGLE_V, [[0, 0, 1]], 5, 0, InvalidMeshError, "non-zero, finite area"),
        (TRIANGLE_V * 1e200, TRIANGLE_F, 5, 0, InvalidMeshError, "non-zero, finite area"),
        (TRIANGLE_V, np.zeros((0, 3), dtype=int), 5, 0, InvalidMeshError, "non-zero"),
        ([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]], TRIANGLE_F, 5, 0, InvalidInputError, "finite"),
        (TRIANGLE_V, TRIANGLE_F, -1, 0, InvalidInputError, "count must be"),
        (TRIANGLE_V, TRIANGLE_F, 1.5, 0, InvalidInputError, "count must be"),
        (TRIANGLE_V, TRIANGLE_F, True, 0, InvalidInputError, "count must be"),
        (TRIANGLE_V, TRIANGLE_F, 5, -1, InvalidInputError, "seed must be"),
        (TRIANGLE_V, TRIANGLE_F, 5, "a", InvalidInputError, "seed must be"),
        (TRIANGLE_V[:, :2], TRIANGLE_F, 5, 0, ShapeError, r"\(V, 3\)"),
        (TRIANGLE_V, [[0.5, 1, 2]], 5, 0, DTypeError, "integer indices"),
    ],
)
def test_bad_input_is_one_typed_sentence(v, f, count, seed, error, match):
    with pytest.raises(error, match=match):
        sample_surface(v, f, count, seed)


def test_query_points_half_in_the_box_half_near_the_surface(lumpy):
    count = 10_001
    q = sample_query_points(lumpy.vertices, lumpy.faces, count, seed=3)
    assert q.shape == (count, 3)
    in_box, near = q[: count - count // 2], q[count - count // 2 :]
    lo, hi = lumpy.bounds
    pad = QUERY_BOX_PADDING * (hi - lo).max()
    assert (in_box >= lo - pad).all() and (in_box <= hi + pad).all()
    assert (in_box < lo).any() and (in_box > hi).any()  # the padding is used
    distance = np.abs(Mesh(lumpy.vertices, lumpy.faces).signed_distance(near).distance)
    assert distance.max() <= QUERY_MAX_OFFSET + 1e-12
    # Spread over that band, not stuck to the surface.
    assert distance.max() > QUERY_MAX_OFFSET / 2 and np.median(distance) > QUERY_MAX_OFFSET / 10


def test_query_points_refuse_bad_settings():
    with pytest.raises(InvalidInputError, match="box_padding"):
        sample_query_points(TRIANGLE_V, TRIANGLE_F, 4, 0, box_padding=np.nan)
    with pytest.raises(InvalidInputError, match="max_offset"):
        sample_query_points(TRIANGLE_V, TRIANGLE_F, 4, 0, max_offset=-1.0)
    with pytest.raises(InvalidMeshError, match="no vertices"):
        sample_query_points(np.zeros((0, 3)), TRIANGLE_F, 4, 0)
