"""The built-in CC0 hand, the anatomical parameterisation, and properties of the hand layer."""

from dataclasses import replace

import numpy as np
import pytest
import torch
import trimesh

from cams.errors import InvalidInputError, ModelFileError
from cams.geometry import Mesh
from cams.hand import FINGERS, JOINT_NAMES_21, builtin_hand_arrays, create_hand_model
from cams.hand.anatomy import (
    JOINT_LIMITS_DEG,
    BoundedHandPose,
    anatomical_frames,
    angles_to_axis_angle,
    fist_pose,
)
from cams.hand.model import FINGER_JOINTS


@pytest.fixture(scope="module", params=["right", "left"])
def hand(request):
    return create_hand_model(side=request.param, dtype=torch.float64)


def _pose(hand, fingers=None, global_orient=None):
    fingers = torch.zeros(1, 45, dtype=torch.float64) if fingers is None else fingers
    root = torch.zeros(1, 3, dtype=torch.float64) if global_orient is None else global_orient
    return torch.cat([root, fingers], dim=1)


def test_the_mesh_is_closed_and_outward(hand):
    mesh = Mesh(hand.v_template.numpy(), hand.faces.numpy())
    assert mesh.is_closed and mesh.is_oriented and mesh.volume > 0
    tm = trimesh.Trimesh(hand.v_template.numpy(), hand.faces.numpy(), process=False)
    assert tm.is_watertight and tm.is_winding_consistent and tm.volume > 0
    # A hand: wrist to middle fingertip 15-20 cm, fingers along -x (right) or +x (left).
    tip = hand.v_template[hand.tip_vertex_ids[2]]
    assert 0.15 < tip.norm() < 0.20
    assert (tip[0] < 0) == (hand.side == "right")


def test_weights_rows_sum_to_one_and_zero_pose_is_the_rest_mesh(hand):
    np.testing.assert_allclose(hand.weights.sum(dim=1).numpy(), 1.0, atol=1e-12)
    assert (hand.weights >= 0).all()
    out = hand(_pose(hand))
    torch.testing.assert_close(out.vertices[0], hand.v_template, atol=1e-12, rtol=0)


def test_the_joint_regressor_reproduces_the_rig():
    arrays = builtin_hand_arrays("right")
    with np.load("cams/data/hands/builtin_right_hand.npz") as asset:
        rig = asset["joints"]
    np.testing.assert_allclose(arrays.J_regressor @ arrays.v_template, rig, atol=1e-9)
    hand = create_hand_model(dtype=torch.float64)
    np.testing.assert_allclose(hand(_pose(hand)).joints16[0].numpy(), rig, atol=1e-9)


@pytest.mark.parametrize("finger", FINGERS)
def test_bending_one_finger_moves_only_that_finger(hand, finger):
    frames = anatomical_frames(hand)
    angles = torch.zeros(1, 15, 3, dtype=torch.float64)
    for joint in FINGER_JOINTS[finger]:
        angles[0, joint - 1, 2] = 0.8  # bend (flexion)
    out = hand(_pose(hand, angles_to_axis_angle(angles, frames, hand.side)))
    moved = (out.vertices[0] - hand.v_template).norm(dim=1)
    label = FINGERS.index(finger) + 1
    others = (hand.vertex_finger != label) & (hand.vertex_finger != 0)
    assert moved[others].max() < 1e-12  # round-off of the identity rotation only
    assert moved[hand.vertex_finger == label].max() > 0.02
    # Flexion: a fingertip moves toward the palm side (-y in MANO's frame, either hand); the
    # thumb opposes, toward the little finger's base.
    tip = hand.tip_vertex_ids[FINGERS.index(finger)]
    if finger == "thumb":
        base = hand(_pose(hand)).joints16[0, 7]
        before = (hand.v_template[tip] - base).norm()
        assert (out.vertices[0, tip] - base).norm() < before - 0.01
    else:
        assert out.vertices[0, tip, 1] < hand.v_template[tip, 1] - 0.01


def test_a_fist_has_no_finger_through_the_palm(hand):
    out = hand(fist_pose(hand)).vertices[0].numpy()
    # The palm does not move in a fist (its vertices follow the wrist), and in the flat hand
    # nothing is in front of it: so the flat hand's solid is the palm's, and a curled finger
    # inside it has passed into the palm. 4 mm allows for skin pressed against skin.
    palm = Mesh(hand.v_template.numpy(), hand.faces.numpy())
    for finger in ("index", "middle", "ring", "little", "thumb"):
        label = FINGERS.index(finger) + 1
        # The middle and distal phalanges; for the thumb the distal one only (its proximal
        # phalanx rests on the thenar eminence, which linear blend skinning does not bulge).
        segments = FINGER_JOINTS[finger][2 if finger == "thumb" else 1 :]
        outer = np.isin(hand.vertex_segment.numpy(), segments)
        ids = np.flatnonzero(outer & (hand.vertex_finger.numpy() == label))
        depth = -palm.signed_distance(out[ids]).distance
        assert depth.max() < 0.004, f"{finger} is {1e3 * depth.max():.1f} mm inside the palm"
    # And the fingers did close: every fingertip is within 4 cm of the palm.
    tips = out[hand.tip_vertex_ids.numpy()[1:]]
    assert (palm.signed_distance(tips).distance < 0.04).all()


def test_the_left_hand_is_the_mirror_of_the_right():
    right = create_hand_model("builtin", "right", dtype=torch.float64)
    left = create_hand_model("builtin", "left", dtype=torch.float64)
    rng = np.random.default_rng(0)
    pose = torch.tensor(rng.normal(scale=0.4, size=(4, 48)))
    mirrored = pose.reshape(4, 16, 3) * torch.tensor([1.0, -1.0, -1.0], dtype=torch.float64)
    wrist = torch.tensor(rng.normal(size=(4, 3)), dtype=torch.float64)
    flip = torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64)
    a = right(pose, wrist).vertices
    b = left(mirrored.reshape(4, 48), wrist * flip).vertices
    torch.testing.assert_close(b, a * flip, atol=1e-12, rtol=0)


def test_outputs_shapes_wrist_and_tips(hand):
    batch = 3
    gen = torch.Generator().manual_seed(0)
    pose = torch.randn(batch, 48, generator=gen, dtype=torch.float64) * 0.3
    wrist = torch.randn(batch, 3, generator=gen, dtype=torch.float64)
    out = hand(pose, wrist, torch.ones(batch, 1, dtype=torch.float64))
    assert out.vertices.shape == (batch, hand.num_vertices, 3)
    assert out.joints.shape == (batch, 21, 3) and len(JOINT_NAMES_21) == 21
    torch.testing.assert_close(out.joints[:, 0], wrist, atol=1e-12, rtol=0)
    torch.testing.assert_close(out.joints[:, 4], out.vertices[:, hand.tip_vertex_ids[0]])
    # Shape 1 scales the hand by 1.1 about the wrist.
    big = hand(_pose(hand), shape=torch.ones(1, 1, dtype=torch.float64)).vertices[0]
    rest_root = hand.J_regressor[0] @ hand.v_template
    torch.testing.assert_close(big - rest_root, 1.1 * (hand.v_template - rest_root))


def test_labels_and_tip_segments(hand):
    counts = np.bincount(hand.vertex_finger.numpy(), minlength=6)
    assert (counts > 100).all()
    for k, finger in enumerate(FINGERS, start=1):
        ids = hand.tip_segment_vertices(finger)
        assert len(ids) > 20
        assert (hand.vertex_finger[ids] == k).float().mean() > 0.95
        assert hand.tip_vertex_ids[k - 1] in ids
    with pytest.raises(InvalidInputError):
        hand.tip_segment_vertices("toe")


def test_forward_is_differentiable(hand):
    pose = (torch.randn(2, 48, dtype=torch.float64) * 0.3).requires_grad_()

    def joints(p):
        return hand(p).joints

    assert torch.autograd.gradcheck(joints, (pose,), eps=1e-6, atol=1e-6)


def test_bounded_pose_stays_within_the_limits(hand):
    bounded = BoundedHandPose(hand)
    raw = torch.randn(64, 15, 3, dtype=torch.float64) * 5
    angles = bounded.angles(raw)
    limits = torch.tensor(JOINT_LIMITS_DEG, dtype=torch.float64).deg2rad()
    assert (angles >= limits[..., 0] - 1e-12).all() and (angles <= limits[..., 1] + 1e-12).all()
    # Composing and decomposing agree: a pure bend is a rotation about the bend axis.
    frames = bounded.frames
    single = torch.zeros(1, 15, 3, dtype=torch.float64)
    single[0, 4, 2] = 0.7
    axis_angle = angles_to_axis_angle(single, frames, hand.side).reshape(15, 3)
    torch.testing.assert_close(axis_angle[4], 0.7 * frames[4, :, 2], atol=1e-12, rtol=0)
    raw.requires_grad_()
    bounded(raw).sum().backward()
    assert torch.isfinite(raw.grad).all() and raw.grad.abs().sum() > 0


def test_anatomical_frames_are_rotations(hand):
    frames = anatomical_frames(hand)
    eye = torch.eye(3, dtype=torch.float64).expand(15, 3, 3)
    torch.testing.assert_close(frames.transpose(1, 2) @ frames, eye, atol=1e-12, rtol=0)
    torch.testing.assert_close(torch.linalg.det(frames), torch.ones(15, dtype=torch.float64))


def test_bad_arguments():
    with pytest.raises(InvalidInputError, match="side"):
        create_hand_model(side="middle")
    with pytest.raises(InvalidInputError, match="kind"):
        create_hand_model("robot")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_matches_cpu():
    cpu = create_hand_model(dtype=torch.float64)
    gpu = create_hand_model(dtype=torch.float64).to("cuda")
    pose = torch.randn(8, 48, dtype=torch.float64) * 0.3
    wrist = torch.randn(8, 3, dtype=torch.float64)
    a = cpu(pose, wrist).vertices
    b = gpu(pose.cuda(), wrist.cuda()).vertices
    torch.testing.assert_close(b.cpu(), a, atol=1e-10, rtol=0)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_the_anatomy_is_built_on_the_models_device():
    # anatomical_frames and fist_pose used to pose the model with CPU tensors.
    cpu = create_hand_model(dtype=torch.float64)
    gpu = create_hand_model(dtype=torch.float64).to("cuda")
    frames = anatomical_frames(gpu)
    assert frames.device.type == "cuda"
    torch.testing.assert_close(frames.cpu(), anatomical_frames(cpu), atol=1e-12, rtol=0)
    fist = fist_pose(gpu)
    assert fist.device.type == "cuda"
    torch.testing.assert_close(fist.cpu(), fist_pose(cpu), atol=1e-12, rtol=0)
    raw = torch.randn(4, 15, 3, dtype=torch.float64)
    on_gpu = BoundedHandPose(gpu)(raw.cuda())
    torch.testing.assert_close(on_gpu.cpu(), BoundedHandPose(cpu)(raw), atol=1e-10, rtol=0)


def test_the_builtin_hand_is_named_by_its_identifier():
    for side in ("right", "left"):
        arrays = builtin_hand_arrays(side)
        assert (arrays.name, arrays.label) == ("builtin", "built-in")
    hand = create_hand_model()
    assert (hand.name, hand.label) == ("builtin", "built-in")


def test_hand_arrays_refuse_nan_and_name_the_array():
    arrays = builtin_hand_arrays("right")
    with pytest.raises(ModelFileError, match="built-in array 'hands_mean' holds NaN"):
        replace(arrays, hands_mean=np.full(45, np.nan))
    with pytest.raises(ModelFileError, match="built-in array 'vertex_finger' has shape"):
        replace(arrays, vertex_finger=arrays.vertex_finger[:-1])
    with pytest.raises(ModelFileError, match="side must be 'right' or 'left'"):
        replace(arrays, side="up")
