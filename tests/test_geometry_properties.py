"""Property tests: rigid invariance, analytic spheres and boxes."""

import numpy as np
import trimesh
from conftest import capsule_before_and_after_a_rigid_motion
from hypothesis import given, settings
from hypothesis import strategies as st

from cams.geometry import Mesh

seeds = st.integers(min_value=0, max_value=2**32 - 1)


@settings(max_examples=25, deadline=None)
@given(seed=seeds)
def test_distances_are_invariant_under_a_rigid_motion(seed):
    before, after, rotation = capsule_before_and_after_a_rigid_motion(seed)
    np.testing.assert_allclose(after.distance, before.distance, atol=1e-12, rtol=1e-9)
    np.testing.assert_allclose(after.normal, before.normal @ rotation.T, atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(seed=seeds, radius=st.floats(min_value=0.01, max_value=2.0))
def test_sphere_matches_its_analytic_distance_within_the_tessellation_error(seed, radius):
    tm = trimesh.creation.icosphere(subdivisions=4, radius=radius)
    # Vertices are on the sphere; faces are at most the sagitta of the longest edge inside it.
    edge = tm.edges_unique_length.max()
    sagitta = radius - np.sqrt(radius**2 - (edge / np.sqrt(3)) ** 2)
    rng = np.random.default_rng(seed)
    points = rng.uniform(-2 * radius, 2 * radius, size=(1000, 3))
    exact = np.linalg.norm(points, axis=1) - radius
    for sign in ("pseudonormal", "winding"):
        got = Mesh(tm.vertices, tm.faces).signed_distance(points, sign=sign).distance
        assert np.all(np.abs(got - exact) <= sagitta + 1e-12)
        assert np.all(got[exact < -sagitta] < 0) and np.all(got[exact > 0] > 0)


def _box_sdf(points, half):
    q = np.abs(points) - half
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)


@settings(max_examples=25, deadline=None)
@given(seed=seeds, half=st.tuples(*[st.floats(min_value=0.01, max_value=1.0)] * 3))
def test_box_matches_its_analytic_signed_distance(seed, half):
    half = np.array(half)
    tm = trimesh.creation.box(extents=2 * half)
    rng = np.random.default_rng(seed)
    points = rng.uniform(-2 * half.max(), 2 * half.max(), size=(1000, 3))
    got = Mesh(tm.vertices, tm.faces).signed_distance(points).distance
    np.testing.assert_allclose(got, _box_sdf(points, half), atol=1e-12)


@settings(max_examples=15, deadline=None)
@given(seed=seeds)
def test_stepping_along_the_gradient_outside_a_convex_mesh_adds_the_step(seed):
    """Outside a convex polyhedron, moving along (p - closest) / d adds exactly the step."""
    rng = np.random.default_rng(seed)
    tm = trimesh.creation.icosphere(subdivisions=2, radius=0.1)
    directions = rng.normal(size=(200, 3))
    points = (
        directions
        / np.linalg.norm(directions, axis=1, keepdims=True)
        * rng.uniform(0.11, 0.3, (200, 1))
    )
    sd = Mesh(tm.vertices, tm.faces).signed_distance(points)
    gradient = sd.gradient(points)
    np.testing.assert_allclose(np.linalg.norm(gradient, axis=1), 1.0, atol=1e-12)
    step = 1e-3
    further = Mesh(tm.vertices, tm.faces).signed_distance(points + step * gradient).distance
    np.testing.assert_allclose(further - sd.distance, step, atol=1e-9)
    # The feature's pseudo-normal is on the same side as the point.
    assert (np.einsum("ij,ij->i", points - sd.closest, sd.normal) > 0).all()
