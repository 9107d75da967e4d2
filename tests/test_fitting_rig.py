"""cams.fitting's hand rig and the inverse of the bounded pose: against the hand model itself."""

from dataclasses import replace
from functools import cache

import numpy as np
import pytest
import torch

from cams.errors import InvalidInputError, ShapeError
from cams.fitting import (
    FitVariables,
    HandRig,
    angles_to_raw,
    axis_angle_to_angles,
    initial_variables,
    relaxed_angles,
    variables_to_pose,
)
from cams.hand import FINGERS, HandModel, create_hand_model
from cams.hand.anatomy import BoundedHandPose, angles_to_axis_angle
from cams.hand.builtin import builtin_hand_arrays
from cams.rotations import axis_angle_to_matrix, matrix_to_rotation_6d


@cache
def rig(side: str = "right") -> HandRig:
    return HandRig(create_hand_model(side=side, dtype=torch.float64))


def random_raw(count: int, seed: int) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    return 1.5 * torch.randn(count, 15, 3, generator=generator, dtype=torch.float64)


@pytest.mark.parametrize("side", ["right", "left"])
def test_rig_poses_the_hand_exactly_as_the_model_does(side):
    hand = rig(side)
    model, bounded = hand.model, BoundedHandPose(hand.model)
    raw = random_raw(6, 1)
    generator = torch.Generator().manual_seed(2)
    rotation = torch.randn(6, 3, generator=generator, dtype=torch.float64)
    wrist = 0.1 * torch.randn(6, 3, generator=generator, dtype=torch.float64)
    shape = torch.randn(model.num_betas, generator=generator, dtype=torch.float64)
    expected = model(
        torch.cat([rotation, bounded(raw)], 1), wrist, shape.expand(6, -1).contiguous()
    )
    out = hand.pose(hand.rest(shape), axis_angle_to_matrix(rotation), bounded.angles(raw), wrist)
    torch.testing.assert_close(out.vertices, expected.vertices, rtol=0, atol=1e-12)
    torch.testing.assert_close(out.joints, expected.joints, rtol=0, atol=1e-12)
    torch.testing.assert_close(out.rotations, expected.transforms[..., :3, :3], rtol=0, atol=1e-12)
    ids = torch.tensor([3, 500, model.num_vertices - 1])
    subset = hand.pose(
        hand.rest(shape), axis_angle_to_matrix(rotation), bounded.angles(raw), wrist, ids
    )
    torch.testing.assert_close(subset.vertices, expected.vertices[:, ids], rtol=0, atol=1e-12)
    torch.testing.assert_close(subset.joints, expected.joints, rtol=0, atol=1e-12)


def test_rig_handles_pose_blend_shapes_and_per_frame_shapes_like_the_model():
    # The built-in hand has no pose blend shapes; MANO does. Give the built-in arrays some
    # (random, small) and shape coefficients per frame, the two paths MANO takes.
    arrays = builtin_hand_arrays("right")
    generator = np.random.default_rng(5)
    posedirs = 0.002 * generator.standard_normal(arrays.posedirs.shape)
    shapedirs = 0.005 * generator.standard_normal((*arrays.shapedirs.shape[:2], 3))
    model = HandModel(replace(arrays, posedirs=posedirs, shapedirs=shapedirs), dtype=torch.float64)
    hand, bounded = HandRig(model), BoundedHandPose(model)
    raw = random_raw(4, 6)
    rotation = rand_rotation(4, 7)
    wrist = torch.zeros(4, 3, dtype=torch.float64)
    shape = torch.from_numpy(generator.standard_normal((4, 3)))
    expected = model(torch.cat([rotation, bounded(raw)], 1), wrist, shape)
    out = hand.pose(hand.rest(shape), axis_angle_to_matrix(rotation), bounded.angles(raw), wrist)
    torch.testing.assert_close(out.vertices, expected.vertices, rtol=0, atol=1e-12)
    torch.testing.assert_close(out.joints, expected.joints, rtol=0, atol=1e-12)
    ids = hand.pad_ids.flatten()
    subset = hand.pose(
        hand.rest(shape), axis_angle_to_matrix(rotation), bounded.angles(raw), wrist, ids
    )
    torch.testing.assert_close(subset.vertices, expected.vertices[:, ids], rtol=0, atol=1e-12)


def rand_rotation(count: int, seed: int) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    return torch.randn(count, 3, generator=generator, dtype=torch.float64)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    corners = vertices[faces]
    face_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(normals, faces[:, k], face_normals)
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


@pytest.mark.parametrize("side", ["right", "left"])
def test_pads_sit_on_the_palmar_side_of_the_distal_segments(side):
    hand = rig(side)
    model = hand.model
    rest = model(torch.zeros(1, 48, dtype=torch.float64))
    normals = vertex_normals(rest.vertices[0].numpy(), model.faces.numpy())
    for k, finger in enumerate(FINGERS):
        ids = hand.pad_ids[k]
        assert set(ids.tolist()) <= set(model.tip_segment_vertices(finger).tolist())
        mean = normals[ids.numpy()].mean(0)
        mean /= np.linalg.norm(mean)
        angle = np.degrees(np.arccos(mean @ hand.pad_rest_normals[k].numpy()))
        assert angle < 20.0, (finger, angle)  # the pad faces where the skin there faces
        # Below the tip: nearer the tip than the distal joint, yet not the tip itself.
        assert int(model.tip_vertex_ids[k]) not in ids.tolist()
    # Bending the fingers turns the pad normals with the distal segments, toward the palm.
    fist = torch.zeros(1, 15, 3, dtype=torch.float64)
    fist[..., 2] = hand.upper[..., 2] * 0.9
    out = hand.pose(hand.rest(), torch.eye(3, dtype=torch.float64)[None], fist, torch.zeros(1, 3))
    turned = hand.pad_normals(out.rotations)[0]
    assert ((turned * hand.pad_rest_normals).sum(-1)[1:] < 0.3).all()  # fingers: > 70 degrees


@pytest.mark.parametrize("side", ["right", "left"])
def test_the_inverse_of_the_bounded_mapping_round_trips_inside_the_limits(side):
    hand = rig(side)
    bounded = BoundedHandPose(hand.model)
    raw = random_raw(50, 3).clamp(-3.5, 3.5)  # inside the 2 % inset: logit(0.02) = -3.9
    angles = bounded.angles(raw)
    finger_pose = angles_to_axis_angle(angles, hand.frames, side)
    recovered = axis_angle_to_angles(finger_pose, hand.frames, side)
    torch.testing.assert_close(recovered, angles, rtol=0, atol=1e-9)
    back = angles_to_raw(recovered, hand.lower, hand.upper)
    free = hand.upper > hand.lower
    torch.testing.assert_close(back[:, free], raw[:, free], rtol=0, atol=1e-6)
    assert (back[:, ~free] == 0).all()
    torch.testing.assert_close(bounded(back), finger_pose, rtol=0, atol=1e-9)


def test_poses_outside_the_limits_start_inside_them():
    hand = rig()
    generator = torch.Generator().manual_seed(4)
    pose = 1.5 * torch.randn(2, 5, 48, generator=generator, dtype=torch.float64)  # anything
    start = initial_variables(hand, pose, torch.zeros(2, 5, 3, dtype=torch.float64))
    assert torch.isfinite(start.raw).all()
    angles = hand.lower + (hand.upper - hand.lower) * torch.sigmoid(start.raw)
    width = hand.upper - hand.lower
    assert (angles >= hand.lower + 0.0199 * width).all()
    assert (angles <= hand.upper - 0.0199 * width).all()
    # The global rotation and the wrist are taken as they are.
    out_pose, out_wrist = variables_to_pose(hand, start)
    torch.testing.assert_close(
        axis_angle_to_matrix(out_pose[..., :3]), axis_angle_to_matrix(pose[..., :3])
    )
    assert (out_wrist == 0).all()


def test_a_pose_inside_the_limits_survives_initial_variables():
    hand = rig()
    angles = relaxed_angles(torch.float64).expand(1, 3, 15, 3)
    fingers = angles_to_axis_angle(angles.reshape(3, 15, 3), hand.frames, "right")
    rotation = torch.tensor([[0.3, -1.0, 2.0]], dtype=torch.float64).expand(3, 3)
    pose = torch.cat([rotation, fingers], 1)[None]
    wrist = torch.tensor([0.1, 0.2, 0.3], dtype=torch.float64).expand(1, 3, 3)
    start = initial_variables(hand, pose, wrist)
    torch.testing.assert_close(
        start.rotation, matrix_to_rotation_6d(axis_angle_to_matrix(pose[..., :3]))
    )
    out_pose, _ = variables_to_pose(hand, start)
    expected = hand.model(pose[0]).vertices
    torch.testing.assert_close(hand.model(out_pose[0]).vertices, expected, rtol=0, atol=1e-9)


def test_bad_inputs_are_refused_with_one_sentence():
    hand = rig()
    with pytest.raises(ShapeError, match="pose must have shape"):
        initial_variables(hand, torch.zeros(4, 48), torch.zeros(4, 3))
    with pytest.raises(InvalidInputError, match="NaN"):
        initial_variables(hand, torch.full((1, 2, 48), torch.nan), torch.zeros(1, 2, 3))
    with pytest.raises(InvalidInputError, match="inset"):
        angles_to_raw(torch.zeros(15, 3), hand.lower, hand.upper, inset=0.5)
    with pytest.raises(InvalidInputError, match="flat_hand_mean"):
        HandRig(create_hand_model(use_pca=True, num_pca_comps=6))
    variables = FitVariables(torch.zeros(1, 2, 6), torch.zeros(1, 2, 3), torch.zeros(1, 2, 15, 3))
    assert variables.sequences == 1 and variables.frames == 2


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_a_rig_of_a_cuda_model_matches_the_cpu_rig():
    cpu = rig()
    gpu = HandRig(create_hand_model(dtype=torch.float64).to("cuda"))
    for name in ("frames", "lower", "upper", "tip_ids", "pad_ids", "segment_ids", "segment_mask"):
        assert getattr(gpu, name).device.type == "cuda", name
        torch.testing.assert_close(getattr(gpu, name).cpu(), getattr(cpu, name), rtol=0, atol=1e-12)
    angles, rotation = random_raw(3, 8).sigmoid(), axis_angle_to_matrix(rand_rotation(3, 9))
    wrist = torch.zeros(3, 3, dtype=torch.float64)
    expected = cpu.pose(cpu.rest(), rotation, angles, wrist, cpu.pad_ids.flatten())
    got = gpu.pose(gpu.rest(), rotation.cuda(), angles.cuda(), wrist.cuda(), gpu.pad_ids.flatten())
    torch.testing.assert_close(got.vertices.cpu(), expected.vertices, rtol=0, atol=1e-10)
    torch.testing.assert_close(got.joints.cpu(), expected.joints, rtol=0, atol=1e-10)
