"""Signed distance against independent implementations (libigl, trimesh) on real meshes."""

import igl
import numpy as np
import trimesh

from cams.geometry import Mesh
from cams.geometry.sampling import sample_query_points


def test_unsigned_distance_matches_libigl(named_mesh):
    name, v, f, _ = named_mesh
    points = sample_query_points(v, f, 10_000, seed=1)
    mesh = Mesh(v, f)
    ours = mesh.signed_distance(points)
    ref, _, _, _ = igl.signed_distance(points, v, f, sign_type=igl.SIGNED_DISTANCE_TYPE_UNSIGNED)
    np.testing.assert_allclose(np.abs(ours.distance), ref, rtol=1e-6, atol=1e-12, err_msg=name)
    # The closest point is at that distance, on the face reported.
    np.testing.assert_allclose(
        np.linalg.norm(points - ours.closest, axis=1), np.abs(ours.distance), rtol=1e-9, atol=1e-12
    )
    tri = mesh.vertices[mesh.faces[ours.face]]
    on_face = trimesh.triangles.closest_point(tri, points)
    np.testing.assert_allclose(
        np.linalg.norm(on_face - points, axis=1), np.abs(ours.distance), rtol=1e-6, atol=1e-12
    )


def test_unsigned_distance_matches_brute_force_with_trimesh_kernel(named_mesh):
    """Every triangle tried with trimesh's own point-triangle kernel (trimesh's
    ``proximity.closest_point`` prunes candidates heuristically and can miss the closest)."""
    name, v, f, _ = named_mesh
    points = sample_query_points(v, f, 200, seed=2)
    triangles = v[f]
    ref = np.empty(len(points))
    for i, p in enumerate(points):
        closest = trimesh.triangles.closest_point(triangles, np.broadcast_to(p, (len(f), 3)))
        ref[i] = np.linalg.norm(closest - p, axis=1).min()
    ours = Mesh(v, f).signed_distance(points, sign="winding")
    np.testing.assert_allclose(np.abs(ours.distance), ref, rtol=1e-6, atol=1e-12, err_msg=name)


def test_sign_agrees_with_libigl_winding_number_on_watertight_meshes(named_mesh):
    name, v, f, watertight = named_mesh
    if not watertight:
        return  # the sign of an open mesh has no single right answer; see the robustness tests
    points = sample_query_points(v, f, 10_000, seed=3)
    mesh = Mesh(v, f)
    inside_ref = igl.winding_number(v, f, points) > 0.5
    for sign in ("pseudonormal", "winding"):
        sd = mesh.signed_distance(points, sign=sign).distance
        far = np.abs(sd) > 1e-4
        assert far.sum() > 9_000
        agree = (sd[far] < 0) == inside_ref[far]
        assert agree.all(), f"{name} {sign}: {np.count_nonzero(~agree)} sign errors"


def test_sign_convention_is_opposite_to_trimesh(named_mesh):
    """trimesh's signed_distance is positive inside; ours is negative inside."""
    name, v, f, watertight = named_mesh
    if not watertight:
        return
    points = sample_query_points(v, f, 300, seed=4)
    tm = trimesh.Trimesh(v, f, process=False)
    theirs = trimesh.proximity.signed_distance(tm, points)
    ours = Mesh(v, f).signed_distance(points).distance
    far = np.abs(ours) > 1e-4
    # Only the sign is compared: trimesh prunes closest-point candidates heuristically, so
    # its magnitudes are sometimes those of a farther triangle.
    assert (np.sign(ours[far]) == -np.sign(theirs[far])).all(), name


def test_winding_numbers_match_libigl(named_mesh):
    name, v, f, _ = named_mesh
    points = sample_query_points(v, f, 3_000, seed=5)
    ours = Mesh(v, f).winding_number(points)
    ref = igl.winding_number(v, f, points)
    assert np.abs(ours - ref).max() < 0.01, name


def test_mesh_flags_match_trimesh(named_mesh):
    name, v, f, watertight = named_mesh
    mesh = Mesh(v, f)
    tm = trimesh.Trimesh(v, f, process=False)
    assert mesh.is_closed == tm.is_watertight == watertight, name
    assert mesh.is_oriented == tm.is_winding_consistent, name
    np.testing.assert_allclose(mesh.area, tm.area, rtol=1e-12)
    if watertight:  # an open mesh's "volume" depends on the reference point each tool uses
        np.testing.assert_allclose(mesh.volume, tm.volume, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(mesh.face_normals, tm.face_normals, atol=1e-9)
