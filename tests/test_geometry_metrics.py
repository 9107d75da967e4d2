"""Per-frame penetration, contact and torque kernels against a libigl reference."""

import igl
import numpy as np
import pytest
import trimesh
from conftest import laptop_part, ycb
from scipy.spatial.transform import Rotation

from cams.geometry import Mesh


def _poses(frames, seed):
    rng = np.random.default_rng(seed)
    m = np.tile(np.eye(4), (frames, 1, 1))
    m[:, :3, :3] = Rotation.random(frames, random_state=seed).as_matrix()
    m[:, :3, 3] = rng.uniform(-0.3, 0.3, size=(frames, 3))
    return m


@pytest.mark.parametrize("name", ["ycb_mug", "laptop_base"])
def test_kernels_match_a_reference_built_on_libigl(name):
    v, f = ycb("025_mug") if name == "ycb_mug" else laptop_part("base")
    mesh = Mesh(v, f)
    rng = np.random.default_rng(0)
    frames, count = 6, 400
    # "Hand" points scattered around the surface, in the part frame, then posed into the world.
    local = v[rng.integers(len(v), size=(frames, count))] + rng.normal(
        scale=0.006, size=(frames, count, 3)
    )
    poses = _poses(frames, 1)
    world = np.einsum("tij,tnj->tni", poses[:, :3, :3], local) + poses[:, None, :3, 3]
    axis = (np.array([0.0, 0.0, 0.01]), np.array([1.0, 0.0, 0.0]))
    out = mesh.hand_part_frames(world, poses, axis=axis)

    sd, _, closest, _ = igl.signed_distance(
        local.reshape(-1, 3), v, f, sign_type=igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL
    )
    sd = sd.reshape(frames, count)
    contact = sd <= 0.002
    depth = np.where(contact, np.maximum(-sd, 0), 0.0)
    np.testing.assert_array_equal(out.contact, contact)
    np.testing.assert_allclose(out.depth, depth, atol=1e-12)
    np.testing.assert_allclose(out.penetrating_share, (depth > 0.005).mean(axis=1))
    np.testing.assert_allclose(out.max_depth, depth.max(axis=1), atol=1e-12)
    # Contact points back in the world frame; torque from the reference closest points.
    closest = closest.reshape(frames, count, 3)
    world_closest = np.einsum("tij,tnj->tni", poses[:, :3, :3], closest) + poses[:, None, :3, 3]
    np.testing.assert_allclose(out.contact_points[contact], world_closest[contact], atol=1e-12)
    local_normals = np.einsum("tji,tnj->tni", poses[:, :3, :3], out.contact_normals)
    torque = np.einsum("tnk,k->tn", np.cross(closest - axis[0], -local_normals), axis[1])
    np.testing.assert_allclose(out.torque[contact], torque[contact], atol=1e-12)
    assert (out.torque[~contact] == 0).all()


def test_a_hand_sunk_one_centimetre_into_a_box():
    """Points on a grid 1 cm below a box's top: all deeper than 5 mm; half of them above."""
    box = trimesh.creation.box(extents=[0.2, 0.2, 0.2])
    mesh = Mesh(box.vertices, box.faces)
    xy = np.stack(
        np.meshgrid(np.linspace(-0.05, 0.05, 10), np.linspace(-0.05, 0.05, 10)), -1
    ).reshape(-1, 2)
    sunk = np.column_stack([xy, np.full(100, 0.09)])
    above = np.column_stack([xy, np.full(100, 0.11)])
    out = mesh.hand_part_frames(np.concatenate([sunk, above])[None])
    assert out.penetrating_share[0] == pytest.approx(0.5)
    assert out.max_depth[0] == pytest.approx(0.01, abs=1e-12)
    assert out.contact[0, :100].all() and not out.contact[0, 100:].any()
    np.testing.assert_allclose(out.contact_normals[0, :100], [[0, 0, 1]] * 100, atol=1e-12)
    assert out.torque is None
