"""The winding-number sign on open, many-shell real meshes (against libigl's exact winding
number), and the winding-number tree built lazily: identical answers, no cost until needed."""

import pickle
import threading
from pathlib import Path

import igl
import numpy as np
import pytest
import trimesh
from conftest import laptop_part, torus, ycb

from cams.geometry import Mesh
from cams.geometry.sampling import sample_query_points

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "objects"

#: Points whose exact winding number is within this of 1/2 sit on an open sheet's rim or
#: surface; any approximation may put them on either side, so the sign is not compared there.
AMBIGUOUS_BAND = 0.02
#: Largest |fast - exact| winding number allowed (measured at most 0.005 on these meshes).
WINDING_TOLERANCE = 0.008


def _fixture_part(relative: str) -> tuple[np.ndarray, np.ndarray]:
    mesh = trimesh.load(FIXTURES / relative, force="mesh", process=False)
    mesh.merge_vertices()
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def _open_boxes(count: int = 150) -> tuple[np.ndarray, np.ndarray]:
    """A slab of ``count`` separate boxes, each without its top (two triangles)."""
    rng = np.random.default_rng(7)
    box = trimesh.creation.box()
    keep = np.asarray(box.face_normals)[:, 2] < 0.5
    vs, fs = [], []
    for i in range(count):
        size = rng.uniform(0.01, 0.03, 3)
        vs.append(np.asarray(box.vertices) * size + [(i % 15) * 0.04, (i // 15) * 0.04, 0.0])
        fs.append(np.asarray(box.faces)[keep] + 8 * i)
    return np.concatenate(vs), np.concatenate(fs).astype(np.int64)


def _ycb_scene() -> tuple[np.ndarray, np.ndarray]:
    """Three YCB scans side by side, their bottom tenth cut away: open, separate shells."""
    vs, fs, offset, x = [], [], 0, 0.0
    for name in ("025_mug", "024_bowl", "065-a_cups"):
        v, f = ycb(name)
        z = v[:, 2]
        f = f[(v[f][:, :, 2] > z.min() + 0.1 * np.ptp(z)).any(axis=1)]
        v = v - [v[:, 0].min() - x, v[:, 1].mean(), 0.0]
        x += np.ptp(v[:, 0]) + 0.02
        vs.append(v)
        fs.append(f + offset)
        offset += len(v)
    return np.concatenate(vs), np.concatenate(fs)


OPEN_MESHES = {
    "sh3d_scissors_lower": lambda: _fixture_part("sh3d_scissors/meshes/lower_half.obj"),
    "sh3d_scissors_upper": lambda: _fixture_part("sh3d_scissors/meshes/upper_half.obj"),
    "metaworld_laptop_base": lambda: _fixture_part("metaworld_laptop/meshes/base.obj"),
    "gr_kettle": lambda: _fixture_part("gr_kettle/meshes/body.obj"),
    "laptop_keys": lambda: laptop_part("keys"),
    "laptop_top": lambda: laptop_part("top"),
    "laptop_screen": lambda: laptop_part("screen"),
    "open_boxes": _open_boxes,
    "ycb_scene_cut_open": _ycb_scene,
}


@pytest.mark.parametrize("name", sorted(OPEN_MESHES))
def test_winding_sign_on_open_many_shell_meshes_agrees_with_libigl_exact(name):
    v, f = OPEN_MESHES[name]()
    mesh = Mesh(v, f)
    assert not mesh.is_closed, name
    points = sample_query_points(v, f, 4000, seed=11)
    exact = igl.winding_number(v, f, points)
    fast = mesh.winding_number(points)
    worst = float(np.abs(fast - exact).max())
    assert worst < WINDING_TOLERANCE, f"{name}: fast winding number off by {worst}"
    clear = np.abs(exact - 0.5) > AMBIGUOUS_BAND
    assert clear.sum() > 3000, name
    inside = mesh.signed_distance(points, sign="winding").distance < 0
    wrong = np.count_nonzero(inside[clear] != (exact[clear] > 0.5))
    assert wrong == 0, f"{name}: {wrong} winding signs differ from libigl's exact ones"


def test_the_winding_tree_is_built_by_the_first_winding_query_only():
    v, f = torus()
    mesh = Mesh(v, f)
    points = sample_query_points(v, f, 2000, seed=1)
    mesh.signed_distance(points)  # pseudo-normal: needs no tree
    mesh.project_contact(points, np.tile([0.0, 0.0, 1.0], (len(points), 1)))
    before = mesh.build_stats
    assert before.winding_seconds is None and before.winding_bytes == 0
    assert before.seconds > 0 and before.bytes > 0
    mesh.winding_number(points[:1])
    after = mesh.build_stats
    assert after.winding_seconds is not None and after.winding_seconds > 0
    assert after.winding_bytes > 0
    assert (after.seconds, after.bytes) == (before.seconds, before.bytes)


def test_a_lazy_tree_answers_exactly_as_a_prepared_one_and_survives_pickling():
    v, f = ycb("025_mug")
    lazy, prepared = Mesh(v, f), Mesh(v, f)
    seconds = prepared.prepare_winding()
    assert seconds == prepared.build_stats.winding_seconds
    assert prepared.prepare_winding() == seconds  # built once
    points = sample_query_points(v, f, 5000, seed=2)
    a = lazy.signed_distance(points, sign="winding")
    b = prepared.signed_distance(points, sign="winding")
    np.testing.assert_array_equal(a.distance, b.distance)
    np.testing.assert_array_equal(a.face, b.face)
    np.testing.assert_array_equal(lazy.winding_number(points), prepared.winding_number(points))
    copy = pickle.loads(pickle.dumps(prepared))
    assert copy.build_stats.winding_seconds is None  # rebuilt from the input, lazily again
    np.testing.assert_array_equal(copy.winding_number(points), prepared.winding_number(points))


def test_threads_racing_to_the_first_winding_query_agree():
    v, f = torus(nu=200, nv=100)  # 40,000 triangles: the parallel build paths
    points = sample_query_points(v, f, 3000, seed=3)
    expected = Mesh(v, f).winding_number(points)
    mesh = Mesh(v, f)
    results: list[np.ndarray] = []
    barrier = threading.Barrier(4)

    def query() -> None:
        barrier.wait()
        results.append(mesh.winding_number(points))

    threads = [threading.Thread(target=query) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 4
    for r in results:
        np.testing.assert_array_equal(r, expected)


def test_the_pseudonormal_mode_holds_under_200_bytes_per_triangle():
    v, f = torus(nu=400, nv=200)  # 160,000 triangles, 80,000 vertices
    stats = Mesh(v, f).build_stats
    assert stats.bytes / len(f) <= 200, stats
