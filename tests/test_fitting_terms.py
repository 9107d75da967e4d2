"""cams.fitting.terms: each loss term's value and float64 gradient, on small real inputs."""

import numpy as np
import pytest
import torch
import trimesh

from cams.constants import FIT_PENETRATION_MARGIN
from cams.fitting import HandRig, anatomical_rotations, terms
from cams.hand import create_hand_model
from cams.objects import Part
from cams.rotations import axis_angle_to_matrix, compose_pose

gradcheck = torch.autograd.gradcheck


def rand(*shape: int, seed: int = 0, scale: float = 1.0) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    return scale * torch.randn(*shape, generator=generator, dtype=torch.float64)


def test_point_loss_is_the_weighted_squared_distance():
    points, targets = rand(2, 5, 3, seed=1), rand(2, 5, 3, seed=2)
    weights = torch.rand(2, 5, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    weights[0, 1] = 0.0
    expected = sum(
        float(weights[b, f]) * float(((points[b, f] - targets[b, f]) ** 2).sum())
        for b in range(2)
        for f in range(5)
    )
    assert float(terms.point_loss(points, targets, weights)) == pytest.approx(expected)
    points.requires_grad_(True)
    assert gradcheck(lambda p: terms.point_loss(p, targets, weights), (points,))
    assert (
        torch.autograd.grad(terms.point_loss(points, targets, weights), points)[0][0, 1] == 0
    ).all()


def test_finger_directions_point_from_each_tip_to_its_joints_and_the_wrist():
    joints = rand(1, 21, 3, seed=4)
    directions = terms.finger_directions(joints)
    assert directions.shape == (1, 5, 4, 3)
    torch.testing.assert_close(directions.norm(dim=-1), torch.ones(1, 5, 4, dtype=torch.float64))
    index_tip, index_dip, wrist = joints[0, 8], joints[0, 7], joints[0, 0]  # JOINT_NAMES_21
    torch.testing.assert_close(
        directions[0, 1, 0], (index_dip - index_tip) / (index_dip - index_tip).norm()
    )
    torch.testing.assert_close(
        directions[0, 1, 3], (wrist - index_tip) / (wrist - index_tip).norm()
    )
    targets = terms.finger_directions(rand(2, 21, 3, seed=5))
    weights = torch.tensor([[1.0, 0.5, 0.0, 2.0, 1.0]] * 2, dtype=torch.float64)
    moving = rand(2, 21, 3, seed=6).requires_grad_(True)
    assert gradcheck(lambda j: terms.direction_loss(j, targets, weights), (moving,))
    assert float(terms.direction_loss(targets.new_zeros(0, 21, 3), targets[:0], weights[:0])) == 0


def test_normal_alignment_is_zero_facing_the_surface_and_two_facing_away():
    normal = torch.tensor([[[0.0, 0.0, 1.0]]], dtype=torch.float64)
    one = torch.ones(1, 1, dtype=torch.float64)
    assert float(terms.normal_alignment_loss(-normal, normal, one)) == 0.0
    assert float(terms.normal_alignment_loss(normal, normal, one)) == 2.0
    pads = rand(3, 5, 3, seed=7).requires_grad_(True)
    surface = rand(3, 5, 3, seed=8)
    weights = torch.rand(3, 5, generator=torch.Generator().manual_seed(9), dtype=torch.float64)
    assert gradcheck(lambda n: terms.normal_alignment_loss(n, surface, weights), (pads,))


def test_patch_attraction_pulls_the_closest_vertices_to_their_nearest_patch_points():
    # One finger, three vertices above a flat patch; the lowest (closest) counts most.
    vertices = torch.tensor(
        [[[[0.0, 0.0, 0.001], [0.01, 0.0, 0.004], [0.02, 0.0, 0.0015]]]], dtype=torch.float64
    )
    patch = torch.tensor([[[[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.02, 0.0, 0.0], [1.0, 0, 0]]]])
    valid = torch.tensor([[[True, True, True, False]]])
    normal = torch.tensor([[[0.0, 0.0, 1.0]]], dtype=torch.float64)
    mask = torch.ones(1, 3, dtype=torch.bool)
    one = torch.ones(1, 1, dtype=torch.float64)
    value = terms.patch_attraction_loss(vertices, mask, patch.double(), valid, one, normal)
    w = np.exp(-((np.array([0.0, 0.003, 0.0005]) / 0.002) ** 2))
    expected = (w * np.array([0.001, 0.004, 0.0015]) ** 2).sum()
    assert float(value) == pytest.approx(expected, rel=1e-12)
    # Padding vertices and fingers with weight 0 or no valid point contribute nothing.
    mask[0, 1] = False
    assert float(
        terms.patch_attraction_loss(vertices, mask, patch.double(), valid, one, normal)
    ) == pytest.approx(expected - w[1] * 0.004**2, rel=1e-12)
    assert float(terms.patch_attraction_loss(vertices, mask, patch.double(), valid, 0 * one)) == 0
    assert (
        float(terms.patch_attraction_loss(vertices, mask, patch.double(), ~valid & False, one)) == 0
    )
    moving = (rand(2, 3, 3, 3, seed=10, scale=0.01)).requires_grad_(True)
    points = rand(2, 3, 6, 3, seed=11, scale=0.01)
    ok = torch.rand(2, 3, 6, generator=torch.Generator().manual_seed(12)) > 0.3
    weights = torch.rand(2, 3, generator=torch.Generator().manual_seed(13), dtype=torch.float64)
    normals = rand(2, 3, 3, seed=14)
    normals = normals / normals.norm(dim=-1, keepdim=True)
    vmask = torch.ones(3, 3, dtype=torch.bool)
    vmask[2, 1] = False
    # The matches and the Gaussian weights are constants of a step (stop-gradient, as the
    # released code rebuilds them between rounds): check the gradient where they are flat.
    for n in (normals, None):
        assert gradcheck(
            lambda v, n=n: terms.patch_attraction_loss(v, vmask, points, ok, weights, n, 1e3),
            (moving,),
        )


@pytest.fixture(scope="module")
def box_part():
    box = trimesh.creation.box((0.1, 0.06, 0.04))
    return Part("box", np.asarray(box.vertices), np.asarray(box.faces))


def box_poses(frames: int) -> torch.Tensor:
    rotations = axis_angle_to_matrix(rand(frames, 3, seed=20, scale=0.5))
    return compose_pose(rotations, rand(frames, 3, seed=21, scale=0.1))[:, None]


def test_penetration_pushes_inside_vertices_out_and_ignores_outside_ones(box_part):
    mesh = box_part.engine_mesh()
    poses = box_poses(2)
    # In the part frame: 3 mm under the top face, 2 mm above it, far away.
    local = torch.tensor(
        [[0.01, 0.0, 0.017], [-0.02, 0.01, 0.022], [0.3, 0.0, 0.0]], dtype=torch.float64
    )
    world = (poses[:, 0, :3, :3] @ local.T).transpose(1, 2) + poses[:, 0, None, :3, 3]
    margin = 0.001
    value = terms.penetration_loss(world, [mesh], poses, margin)
    assert float(value) == pytest.approx(2 * (0.003 + margin) ** 2, rel=1e-9)
    outside = world[:, 1:]
    assert float(terms.penetration_loss(outside, [mesh], poses, margin)) == 0.0
    moving = world.clone().requires_grad_(True)
    grad = torch.autograd.grad(terms.penetration_loss(moving, [mesh], poses, margin), moving)[0]
    # Descent moves the inside vertex out through the top face (+z of the part), others stay.
    step = -(poses[:, 0, :3, :3].transpose(1, 2) @ grad[:, 0, :, None])[..., 0]
    assert (step[:, 2] > 0).all() and torch.allclose(step[:, :2], step.new_zeros(2, 2), atol=1e-12)
    assert (grad[:, 1:] == 0).all()
    assert gradcheck(lambda v: terms.penetration_loss(v, [mesh], poses, margin), (moving,))


def test_box_distances_bound_the_surface_distance_and_candidates_change_nothing(box_part):
    mesh = box_part.engine_mesh()
    poses = box_poses(3)
    points = rand(3, 200, 3, seed=22, scale=0.05) + poses[:, 0, None, :3, 3]
    box = terms.box_distances(points, [mesh], poses)
    assert box.shape == (1, 600)
    from cams.geometry import signed_distance_torch

    distance = signed_distance_torch(mesh, points, poses[:, 0]).flatten()
    assert (box[0] <= distance.abs() + 1e-12).all()
    assert ((box[0] == 0) == (distance <= 0)).all()  # a box's inside is the part's
    margin = FIT_PENETRATION_MARGIN
    everything = [torch.arange(600)]
    exact = float(terms.penetration_loss(points, [mesh], poses, margin))
    assert exact > 0  # some points are inside
    assert float(terms.penetration_loss(points, [mesh], poses, margin, everything)) == (
        pytest.approx(exact, rel=1e-12)  # the same terms, summed in another order
    )


def test_pose_prior_velocity_acceleration_and_anchor():
    angles, prior = rand(4, 15, 3, seed=30), rand(15, 3, seed=31)
    weights = torch.rand(15, 3, generator=torch.Generator().manual_seed(32), dtype=torch.float64)
    assert float(terms.pose_prior_loss(angles, prior)) == pytest.approx(
        float(((angles - prior) ** 2).sum())
    )
    track = rand(2, 6, 4, 3, seed=33)
    ramp = torch.arange(6, dtype=torch.float64)[None, :, None] * torch.ones(2, 6, 3)
    assert float(terms.acceleration_loss(ramp)) == pytest.approx(0.0, abs=1e-24)  # constant speed
    assert float(terms.velocity_loss(ramp)) == pytest.approx(2 * 5 * 3)
    wrist, reference = rand(6, 3, seed=34), rand(6, 3, seed=35)
    per_frame = torch.rand(6, generator=torch.Generator().manual_seed(36), dtype=torch.float64)
    for term, args in (
        (lambda a: terms.pose_prior_loss(a, prior, weights), angles),
        (lambda a: terms.pose_prior_loss(a, prior), angles),
        (terms.velocity_loss, track),
        (terms.acceleration_loss, track),
        (lambda w: terms.anchor_loss(w, reference), wrist),
        (lambda w: terms.anchor_loss(w, reference, per_frame), wrist),
    ):
        assert gradcheck(term, (args.clone().requires_grad_(True),))


def test_the_rigs_forward_pass_has_exact_gradients():
    hand = HandRig(create_hand_model(dtype=torch.float64))
    rest = hand.rest()
    ids = torch.cat([hand.pad_ids.flatten(), hand.segment_ids[1, :4]])

    def posed(rotation6d, angles, wrist):
        from cams.rotations import rotation_6d_to_matrix

        out = hand.pose(rest, rotation_6d_to_matrix(rotation6d), angles, wrist, ids)
        return out.vertices, out.joints, hand.pad_normals(out.rotations)

    inputs = (
        rand(2, 6, seed=40).requires_grad_(True),
        rand(2, 15, 3, seed=41, scale=0.3).requires_grad_(True),
        rand(2, 3, seed=42, scale=0.1).requires_grad_(True),
    )
    assert gradcheck(posed, inputs)
    frames = hand.frames
    assert gradcheck(
        lambda a: anatomical_rotations(a, frames, "left"),
        (rand(3, 15, 3, seed=43).requires_grad_(True),),
    )
