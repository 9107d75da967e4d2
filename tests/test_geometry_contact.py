"""Contact projection and contact patches, against brute force and trimesh's graph tools."""

import numpy as np
import pytest
import trimesh
from conftest import ycb
from scipy.spatial import cKDTree

from cams.geometry import Mesh


@pytest.fixture(scope="module")
def mug():
    v, f = ycb("025_mug")
    return Mesh(v, f)


def _random_queries(mesh, n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = mesh.bounds
    positions = rng.uniform(lo - 0.02, hi + 0.02, size=(n, 3))
    normals = rng.normal(size=(n, 3))
    return positions, normals


def test_projection_matches_brute_force_over_faces_within_the_angle(mug):
    positions, normals = _random_queries(mug, 100, seed=0)
    got = mug.project_contact(positions, normals, max_angle=45.0)
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    triangles = mug.vertices[mug.faces]
    for i in range(len(positions)):
        ok = mug.face_normals @ unit[i] >= np.cos(np.radians(45.0))
        closest = trimesh.triangles.closest_point(
            triangles[ok], np.broadcast_to(positions[i], (ok.sum(), 3))
        )
        brute = np.linalg.norm(closest - positions[i], axis=1).min()
        assert got.distance[i] == pytest.approx(brute, rel=1e-9, abs=1e-12)
        assert got.normal[i] @ unit[i] >= np.cos(np.radians(45.0)) - 1e-12
    np.testing.assert_allclose(
        np.linalg.norm(got.point - positions, axis=1), got.distance, atol=1e-12
    )


def test_projection_reports_no_match_with_minus_one():
    box = trimesh.creation.box()
    mesh = Mesh(box.vertices, box.faces)
    got = mesh.project_contact([[0.0, 0.0, 0.0]], [[1.0, 1.0, 1.0]], max_angle=10.0)
    assert got.face[0] == -1 and np.isnan(got.point).all()


def test_patch_matches_the_released_codes_recipe_built_on_trimesh(mug):
    """Released CAMS: vertices with normal . n > cos, components over faces' edges, the one
    holding the nearest accepted vertex (trimesh.graph + a KD-tree)."""
    tm = mug.to_trimesh()
    np.testing.assert_allclose(mug.vertex_normals, tm.vertex_normals, atol=1e-9)
    positions, normals = _random_queries(mug, 30, seed=1)
    cos_max = np.cos(np.radians(45.0))
    for p, n in zip(positions, normals, strict=True):
        n = n / np.linalg.norm(n)
        accepted = tm.vertex_normals @ n >= cos_max
        edges = tm.edges_unique[accepted[tm.edges_unique].all(axis=1)]
        labels = trimesh.graph.connected_component_labels(edges, node_count=len(tm.vertices))
        ids = np.flatnonzero(accepted)
        nearest = ids[cKDTree(tm.vertices[ids]).query(p)[1]]
        expected = np.flatnonzero((labels == labels[nearest]) & accepted)
        patch = mug.contact_patch(p, n, max_angle=45.0)
        assert patch.nearest == nearest
        assert sorted(patch.vertices.tolist()) == expected.tolist()
        np.testing.assert_array_equal(patch.positions, mug.vertices[patch.vertices])


def test_patch_is_none_when_no_vertex_is_within_the_angle():
    box = trimesh.creation.box()
    mesh = Mesh(box.vertices, box.faces)
    # Box corners' normals point along the diagonals; a face direction is 54.7 degrees away.
    assert mesh.contact_patch([0, 0, 2.0], [0, 0, 1.0], max_angle=30.0) is None
    assert mesh.contact_patch([0, 0, 2.0], [0, 0, 1.0], max_angle=60.0) is not None
