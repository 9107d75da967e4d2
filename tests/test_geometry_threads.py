"""Threads and processes: same answers for any thread count; meshes pickle and share."""

import pickle
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from conftest import torus

from cams.geometry import Mesh, num_threads, set_num_threads
from cams.geometry.sampling import sample_query_points


@pytest.fixture(scope="module")
def ring():
    v, f = torus()
    return Mesh(v, f), sample_query_points(v, f, 20_000, seed=0)


def test_results_do_not_depend_on_the_thread_count(ring):
    mesh, points = ring
    results = {}
    try:
        for threads in (1, 2, 3):
            set_num_threads(threads)
            assert num_threads() == threads
            for sign in ("pseudonormal", "winding"):
                sd = mesh.signed_distance(points, sign=sign)
                results.setdefault(sign, sd)
                np.testing.assert_array_equal(sd.distance, results[sign].distance)
                np.testing.assert_array_equal(sd.face, results[sign].face)
    finally:
        set_num_threads(0)


def test_a_mesh_is_shared_by_python_threads(ring):
    mesh, points = ring
    expected = mesh.signed_distance(points).distance
    with ThreadPoolExecutor(4) as pool:
        for got in pool.map(lambda _: mesh.signed_distance(points).distance, range(8)):
            np.testing.assert_array_equal(got, expected)


def test_pickling_keeps_every_id(ring):
    mesh, points = ring
    copy = pickle.loads(pickle.dumps(mesh))
    a, b = mesh.signed_distance(points[:500]), copy.signed_distance(points[:500])
    np.testing.assert_array_equal(a.face, b.face)
    np.testing.assert_array_equal(a.distance, b.distance)
