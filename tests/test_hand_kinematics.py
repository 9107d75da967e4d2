"""The hand's kinematics kernels and the model's lean pass from rotation matrices.

The kernels are checked against a naive reference written here (one 4 x 4 matrix product per
joint, one weighted sum per vertex), and ``HandModel.pose_rotations`` with a precomputed rest
shape and a vertex subset against the full ``HandModel.forward``.
"""

from dataclasses import replace

import numpy as np
import pytest
import torch

from cams.errors import InvalidInputError, ShapeError
from cams.hand import JOINT_NAMES_16, JOINT_NAMES_21, JOINT_ORDER_21, HandModel, create_hand_model
from cams.hand.builtin import builtin_hand_arrays
from cams.hand.kinematics import forward_kinematics, linear_blend_skinning, tree_levels
from cams.rotations import axis_angle_to_matrix

F64 = torch.float64


def rand(*shape: int, seed: int, scale: float = 1.0) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    return scale * torch.randn(*shape, generator=generator, dtype=F64)


def naive_chain(rotations, rest_joints, parents, root):
    """World 4 x 4 pose of every joint, one product per joint, parents before children."""
    batch, count = rotations.shape[:2]
    world = []
    for j in range(count):
        local = torch.eye(4, dtype=F64).repeat(batch, 1, 1)
        local[:, :3, :3] = rotations[:, j]
        if parents[j] < 0:
            local[:, :3, 3] = root
            world.append(local)
        else:
            local[:, :3, 3] = rest_joints[:, j] - rest_joints[:, parents[j]]
            world.append(world[parents[j]] @ local)
    return torch.stack(world, dim=1)


# A tree whose depths interleave with the joint order (not MANO's), to exercise the levels.
TREE = (-1, 0, 1, 0, 2, 3, 1, 4, 0)


@pytest.mark.parametrize("parents", [TREE, (-1, 0, 1, 2, 3), (-1,)], ids=["tree", "chain", "root"])
def test_forward_kinematics_matches_a_joint_by_joint_chain(parents):
    count = len(parents)
    rotations = axis_angle_to_matrix(rand(3, count, 3, seed=1))
    rest_joints = rand(3, count, 3, seed=2, scale=0.05)
    root = rand(3, 3, seed=3)
    expected = naive_chain(rotations, rest_joints, parents, root)
    world_r, world_t = forward_kinematics(rotations, rest_joints, parents, root)
    torch.testing.assert_close(world_r, expected[..., :3, :3], rtol=0, atol=1e-14)
    torch.testing.assert_close(world_t, expected[..., :3, 3], rtol=0, atol=1e-14)
    # Without a root position the root stays at its rest position; a shared rest skeleton
    # (J, 3) poses like the same skeleton given per item.
    _, at_rest = forward_kinematics(rotations, rest_joints[0], parents)
    _, per_item = forward_kinematics(rotations, rest_joints[0].expand(3, -1, -1), parents)
    torch.testing.assert_close(at_rest[:, 0], rest_joints[0, 0].expand(3, 3), rtol=0, atol=0)
    torch.testing.assert_close(at_rest, per_item, rtol=0, atol=0)


def test_tree_levels_group_the_joints_by_depth():
    levels, inverse = tree_levels(TREE)
    assert [level[0] for level in levels] == [(1, 3, 8), (2, 5, 6), (4,), (7,)]
    order = [0, *(j for level in levels for j in level[0])]
    assert [order[k] for k in inverse] == list(range(len(TREE)))
    for joints, above, slots in levels:  # each parent is found where the levels above put it
        assert [TREE[j] for j in joints] == list(above)
        assert [order[s] for s in slots] == list(above)


def test_linear_blend_skinning_is_the_weighted_sum_of_the_joint_transforms():
    vertices, joints, batch = 40, 5, 3
    rest = rand(vertices, 3, seed=4)
    weights = torch.softmax(rand(vertices, joints, seed=5), dim=1)
    rotations = axis_angle_to_matrix(rand(batch, joints, 3, seed=6))
    translations = rand(batch, joints, 3, seed=7)
    moved = torch.einsum("bjik,vk->bvji", rotations, rest) + translations[:, None]
    expected = (weights[None, :, :, None] * moved).sum(2)
    shared = linear_blend_skinning(rest, weights, rotations, translations)
    torch.testing.assert_close(shared, expected, rtol=0, atol=1e-14)
    per_item = linear_blend_skinning(rest.expand(batch, -1, -1), weights, rotations, translations)
    torch.testing.assert_close(per_item, expected, rtol=0, atol=1e-14)


def mano_like_model() -> HandModel:
    """The built-in hand's arrays with pose blend shapes and 3 shape directions (as MANO)."""
    arrays = builtin_hand_arrays("right")
    generator = np.random.default_rng(5)
    posedirs = 0.002 * generator.standard_normal(arrays.posedirs.shape)
    shapedirs = 0.005 * generator.standard_normal((*arrays.shapedirs.shape[:2], 3))
    mean = 0.2 * generator.standard_normal(45)
    changed = replace(arrays, posedirs=posedirs, shapedirs=shapedirs, hands_mean=mean)
    return HandModel(changed, flat_hand_mean=False, dtype=F64)


@pytest.mark.parametrize("kind", ["builtin", "mano-like"])
def test_the_rest_shape_and_subset_path_equals_the_full_forward(kind):
    model = create_hand_model(dtype=F64) if kind == "builtin" else mano_like_model()
    batch = 4
    pose = rand(batch, 48, seed=8, scale=0.6)
    wrist = rand(batch, 3, seed=9, scale=0.1)
    shape = rand(model.num_betas, seed=10)
    rotations = axis_angle_to_matrix(model.finger_pose(pose).reshape(batch, 16, 3))
    ids = torch.tensor([0, 7, 400, model.num_vertices - 1])
    for rest, per_frame in (
        (model.rest(shape), shape.expand(batch, -1)),  # one shape for every frame
        (model.rest(shape.expand(batch, -1)), shape.expand(batch, -1)),  # one per frame
        (model.rest(), None),  # the mean shape
    ):
        for root in (wrist, None):
            full = model(pose, root, per_frame)
            lean = model.pose_rotations(rotations, root, rest)
            subset = model.pose_rotations(rotations, root, rest, ids)
            for name in ("vertices", "joints", "joints16", "transforms"):
                torch.testing.assert_close(
                    getattr(lean, name), getattr(full, name), rtol=0, atol=1e-13
                )
            torch.testing.assert_close(subset.vertices, full.vertices[:, ids], rtol=0, atol=1e-13)
            for name in ("joints", "joints16", "transforms"):
                torch.testing.assert_close(
                    getattr(subset, name), getattr(full, name), rtol=0, atol=1e-13
                )
    assert full.vertices.is_contiguous()  # as forward's have always been
    assert full.rotations.shape == (batch, 16, 3, 3)
    assert (full.rotations == full.transforms[..., :3, :3]).all()
    assert (full.transforms[..., 3, :] == torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=F64)).all()
    # The default rest shape is the mean one.
    default = model.pose_rotations(rotations, wrist)
    torch.testing.assert_close(default.vertices, model(pose, wrist).vertices, rtol=0, atol=1e-13)


def test_the_lean_path_has_exact_gradients():
    model = mano_like_model()
    rest = model.rest(rand(model.num_betas, seed=11))
    ids = torch.tensor([3, 90, 1000])

    def posed(axis_angle, wrist):
        out = model.pose_rotations(axis_angle_to_matrix(axis_angle), wrist, rest, ids)
        return out.vertices, out.joints, out.rotations

    inputs = (
        rand(2, 16, 3, seed=12, scale=0.4).requires_grad_(True),
        rand(2, 3, seed=13, scale=0.1).requires_grad_(True),
    )
    assert torch.autograd.gradcheck(posed, inputs, eps=1e-6, atol=1e-6)


def test_the_21_joint_order_names_its_sources():
    tips = ("thumb", "index", "middle", "ring", "little")
    sources = [*JOINT_NAMES_16, *(f"{finger}_tip" for finger in tips)]
    assert [sources[k] for k in JOINT_ORDER_21] == list(JOINT_NAMES_21)


def test_bad_inputs_to_the_lean_path_are_one_sentence():
    model = create_hand_model(dtype=F64)
    eye = torch.eye(3, dtype=F64).expand(2, 16, 3, 3)
    with pytest.raises(ShapeError, match=r"rotations must have shape \(B, 16, 3, 3\)"):
        model.pose_rotations(eye[:, :15])
    with pytest.raises(ShapeError, match=r"wrist must have shape \(2, 3\)"):
        model.pose_rotations(eye, torch.zeros(3, 3))
    with pytest.raises(ShapeError, match="rest holds 3 shapes for 2 sets of rotations"):
        model.pose_rotations(eye, None, model.rest(torch.zeros(3, model.num_betas)))
    with pytest.raises(InvalidInputError, match=r"vertex_ids must lie in 0\.\.1629"):
        model.pose_rotations(eye, vertex_ids=torch.tensor([0, model.num_vertices]))
    with pytest.raises(InvalidInputError, match="vertex_ids must lie in"):
        model.pose_rotations(eye, vertex_ids=torch.tensor([-1]))
    with pytest.raises(InvalidInputError, match="1-D integer tensor"):
        model.pose_rotations(eye, vertex_ids=torch.tensor([0.0, 1.0]))
    with pytest.raises(ShapeError, match=r"shape must have shape \(1\), got \(2,\)"):
        model.rest(torch.zeros(2))
    with pytest.raises(ShapeError, match=r"shape must have shape \(B, 1\)"):
        model.rest(torch.zeros(2, 2, 1))
    with pytest.raises(InvalidInputError, match="NaN"):
        model.rest(torch.full((1,), torch.nan))
    with pytest.raises(InvalidInputError, match=r"torch\.Tensor"):
        model.rest(np.zeros(1))
