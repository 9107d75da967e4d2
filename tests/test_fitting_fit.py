"""cams.fitting.fit: real fits of the built-in hand, with the real engine, checked by measuring."""

from dataclasses import replace
from functools import cache

import numpy as np
import pytest
import torch
import trimesh

from cams.constants import PENETRATION_DEPTH
from cams.errors import InvalidInputError, ShapeError
from cams.fitting import (
    FitTargets,
    FitVariables,
    FitWeights,
    HandRig,
    axis_angle_to_angles,
    fit,
    initial_variables,
    relaxed_angles,
    terms,
    variables_to_pose,
)
from cams.geometry import signed_distance_torch
from cams.hand import create_hand_model
from cams.hand.anatomy import angles_to_axis_angle
from cams.objects import Part, object_trajectory
from cams.objects.examples import example_goals
from cams.objects.generators import generate
from cams.rotations import axis_angle_to_matrix, matrix_to_rotation_6d

TIPS = [4, 8, 12, 16, 20]  # the fingertips in the 21-joint order


@pytest.fixture(autouse=True, scope="module")
def one_torch_thread():
    """Fits are many small steps: torch's intra-op threads only contend (6x slower on 2 busy
    cores), so the tests run them as the workers do, on one thread."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@cache
def rig() -> HandRig:
    return HandRig(create_hand_model(dtype=torch.float64))


def posed(variables: FitVariables):
    """(S * T) posed hands of fit variables, through the hand model itself."""
    pose, wrist = variables_to_pose(rig(), variables)
    return rig().model(pose.reshape(-1, 48), wrist.reshape(-1, 3))


def random_truth(s: int, t: int, seed: int) -> FitVariables:
    """A known random hand per frame: bounded finger parameters, any rotation, a wrist."""
    generator = torch.Generator().manual_seed(seed)
    raw = torch.randn(s, t, 15, 3, generator=generator, dtype=torch.float64).clamp(-2.5, 2.5)
    rotation = 0.5 * torch.randn(s, t, 3, generator=generator, dtype=torch.float64)
    wrist = 0.05 * torch.randn(s, t, 3, generator=generator, dtype=torch.float64)
    return FitVariables(matrix_to_rotation_6d(axis_angle_to_matrix(rotation)), wrist, raw)


def relaxed_start(truth: FitVariables, rotation_offset: float, wrist_offset: float):
    """Relaxed fingers, the true rotation turned a little, the true wrist moved a little."""
    s, t = truth.sequences, truth.frames
    pose = torch.zeros(s, t, 48, dtype=torch.float64)
    pose[..., 3:] = angles_to_axis_angle(
        relaxed_angles(torch.float64).expand(s * t, 15, 3), rig().frames, "right"
    ).reshape(s, t, 45)
    true_pose, true_wrist = variables_to_pose(rig(), truth)
    turn = axis_angle_to_matrix(torch.tensor([rotation_offset, 0.0, 0.0], dtype=torch.float64))
    from cams.rotations import matrix_to_axis_angle

    pose[..., :3] = matrix_to_axis_angle(turn @ axis_angle_to_matrix(true_pose[..., :3]))
    return initial_variables(rig(), pose, true_wrist + wrist_offset)


def assert_inside_limits(pose: torch.Tensor) -> None:
    angles = axis_angle_to_angles(pose[..., 3:], rig().frames, "right")
    assert (angles >= rig().lower - 1e-9).all() and (angles <= rig().upper + 1e-9).all()


def test_fingertips_reach_targets_the_hand_can_reach():
    truth = random_truth(2, 3, seed=1)
    tips = posed(truth).joints[:, TIPS].reshape(2, 3, 5, 3)
    start = relaxed_start(truth, 0.2, 0.02)
    result = fit(rig(), start, FitTargets(tips=tips), FitWeights(tip=50.0), steps=300, lr=0.05,
                 wrist_lr=0.005)  # fmt: skip
    reached = posed(result.variables).joints[:, TIPS].reshape(2, 3, 5, 3)
    error = (reached - tips).norm(dim=-1)
    assert float(error.max()) < 0.003, f"worst tip {1000 * float(error.max()):.2f} mm"
    assert_inside_limits(result.pose)
    assert set(result.losses) == {"tip"}
    assert result.losses["tip"] == pytest.approx(float(error.square().sum()), rel=1e-6)
    assert result.total == pytest.approx(50.0 * result.losses["tip"])
    # The result's pose and wrist are what the model poses.
    reposed = rig().model(result.pose.reshape(-1, 48), result.wrist.reshape(-1, 3))
    torch.testing.assert_close(reposed.joints[:, TIPS].reshape(2, 3, 5, 3), reached)


def test_a_shaped_hand_is_fitted_with_its_shape():
    model = rig().model
    truth = random_truth(1, 2, seed=12)
    pose, wrist = variables_to_pose(rig(), truth)
    shape = torch.full((model.num_betas,), 1.5, dtype=torch.float64)
    shaped = model(pose[0], wrist[0], shape.expand(2, -1))
    tips = shaped.joints[:, TIPS][None]
    assert float((shaped.joints - posed(truth).joints).norm(dim=-1).max()) > 0.005  # it matters
    start = relaxed_start(truth, 0.1, 0.01)
    result = fit(rig(), start, FitTargets(tips=tips), FitWeights(tip=50.0), steps=300, lr=0.05,
                 wrist_lr=0.005, shape=shape)  # fmt: skip
    reached = model(result.pose[0], result.wrist[0], shape.expand(2, -1)).joints[:, TIPS]
    assert float((reached - tips[0]).norm(dim=-1).max()) < 0.003
    per_frame = shape.expand(1, 2, -1)
    again = fit(rig(), start, FitTargets(tips=tips), FitWeights(tip=50.0), steps=300, lr=0.05,
                wrist_lr=0.005, shape=per_frame)  # fmt: skip
    torch.testing.assert_close(again.pose, result.pose, rtol=0, atol=1e-6)  # another sum order
    with pytest.raises(InvalidInputError, match="shape must have shape"):
        fit(rig(), start, FitTargets(tips=tips), FitWeights(tip=50.0), shape=torch.zeros(7))


def test_direction_targets_orient_the_fingers():
    truth = random_truth(1, 4, seed=2)
    joints = posed(truth).joints
    targets = FitTargets(
        tips=joints[:, TIPS].reshape(1, 4, 5, 3),
        directions=terms.finger_directions(joints).reshape(1, 4, 5, 4, 3),
    )
    start = relaxed_start(truth, 0.2, 0.02)
    weights = FitWeights(tip=50.0, direction=1.0)  # the released stage 1, without smoothness
    result = fit(rig(), start, targets, weights, steps=300, lr=0.05, wrist_lr=0.005)
    reached = posed(result.variables).joints
    error = (terms.finger_directions(reached) - terms.finger_directions(joints)).norm(dim=-1)
    assert float(error.max()) < 0.05  # radians, about 3 degrees
    assert float((reached[:, TIPS] - joints[:, TIPS]).norm(dim=-1).max()) < 0.003
    assert_inside_limits(result.pose)


@cache
def box_mesh():
    box = trimesh.creation.box((0.12, 0.12, 0.04))  # its top face at z = 0.02
    return Part("box", np.asarray(box.vertices), np.asarray(box.faces)).engine_mesh()


def palm_down_start(s: int, t: int, wrist: torch.Tensor) -> FitVariables:
    """Relaxed fingers, palm facing -z, fingers along -x from the wrist."""
    pose = torch.zeros(s, t, 48, dtype=torch.float64)
    pose[..., 0] = np.pi / 2
    pose[..., 3:] = angles_to_axis_angle(
        relaxed_angles(torch.float64)[None], rig().frames, "right"
    )[0]
    return initial_variables(rig(), pose, wrist.expand(s, t, 3))


def depths(vertices: torch.Tensor, mesh, poses: torch.Tensor | None = None) -> torch.Tensor:
    """(B, V) penetration depth (positive inside) of every vertex, by the engine."""
    return -signed_distance_torch(mesh, vertices, poses)


def test_penetration_is_pushed_out_and_the_hand_moves_little():
    wrist = torch.tensor([0.05, 0.0, 0.043], dtype=torch.float64)
    start = palm_down_start(1, 3, wrist)
    before = posed(start)
    assert float(depths(before.vertices, box_mesh()).max()) > 2 * PENETRATION_DEPTH
    poses = np.broadcast_to(np.eye(4), (1, 3, 1, 4, 4))
    start_angles = rig().lower + (rig().upper - rig().lower) * torch.sigmoid(start.raw)
    targets = FitTargets(
        meshes=[box_mesh()], part_poses=poses, wrist_reference=start.wrist,
        prior_angles=start_angles,
    )  # fmt: skip
    weights = FitWeights(penetration=1000.0, wrist_anchor=1000.0, pose_prior=1.0)
    result = fit(rig(), start, targets, weights, steps=150, lr=0.003, wrist_lr=0.0003)
    after = posed(result.variables)
    assert float(depths(after.vertices, box_mesh()).max()) < PENETRATION_DEPTH / 5
    moved = (after.vertices - before.vertices).norm(dim=-1)
    deepest = float(depths(before.vertices, box_mesh()).max())
    assert float(moved.max()) < 2.5 * deepest  # out by about the depth, not thrown away
    assert float((result.wrist - start.wrist).norm(dim=-1).max()) < 0.005
    assert_inside_limits(result.pose)


def test_the_cached_broad_phase_and_partial_skinning_are_exact():
    """Step by step (moves below and past the broad phase's slack), the fit's penetration term
    and its gradient equal the plain term over every vertex of every frame."""
    from cams.constants import FIT_BROAD_PHASE_SLACK, FIT_PENETRATION_MARGIN
    from cams.fitting.solver import _Problem
    from cams.rotations import rotation_6d_to_matrix

    hand = rig()
    start = palm_down_start(1, 3, torch.tensor([0.05, 0.0, 0.043], dtype=torch.float64))
    poses = np.broadcast_to(np.eye(4), (1, 3, 1, 4, 4))
    targets = FitTargets(meshes=[box_mesh()], part_poses=poses)
    problem = _Problem(hand, targets, FitWeights(penetration=1.0), 1, 3)
    rest = hand.rest()
    # Down into the box by steps of a third of the slack, then one jump of twice the slack.
    drops = [0.0, FIT_BROAD_PHASE_SLACK / 3, FIT_BROAD_PHASE_SLACK / 3, 2 * FIT_BROAD_PHASE_SLACK]
    wrist = start.wrist.clone()
    for drop in drops:
        wrist = wrist - torch.tensor([0.0, 0.0, drop], dtype=torch.float64)
        mine = wrist.clone().requires_grad_(True)
        cached = problem.losses(start.rotation, mine, start.raw, rest)["penetration"]
        (cached_grad,) = torch.autograd.grad(cached, mine)
        plain_wrist = wrist.clone().requires_grad_(True)
        rotation = rotation_6d_to_matrix(start.rotation.reshape(3, 6))
        angles = hand.lower + (hand.upper - hand.lower) * torch.sigmoid(start.raw.reshape(3, 15, 3))
        vertices = hand.pose(rest, rotation, angles, plain_wrist.reshape(3, 3)).vertices
        plain = terms.penetration_loss(
            vertices, [box_mesh()], torch.as_tensor(np.array(poses[0])), FIT_PENETRATION_MARGIN
        )
        (plain_grad,) = torch.autograd.grad(plain, plain_wrist)
        assert float(plain.detach()) > 0.0
        torch.testing.assert_close(cached, plain, rtol=1e-9, atol=0.0)
        torch.testing.assert_close(cached_grad, plain_grad, rtol=1e-9, atol=1e-15)


def test_pads_touch_their_targets_facing_the_surface_without_penetrating():
    s, t = 1, 2
    start = palm_down_start(s, t, torch.tensor([0.12, 0.0, 0.06], dtype=torch.float64))
    pads = torch.zeros(s, t, 5, 3, dtype=torch.float64)
    pads[..., 1, :] = torch.tensor([-0.02, -0.01, 0.02])  # index and middle on the top face
    pads[..., 2, :] = torch.tensor([-0.02, 0.01, 0.02])
    weights_per_finger = torch.zeros(s, t, 5, dtype=torch.float64)
    weights_per_finger[..., 1:3] = 1.0
    up = torch.zeros(s, t, 5, 3, dtype=torch.float64)
    up[..., 2] = 1.0  # the top face's outward normal
    targets = FitTargets(
        pads=pads, pad_weights=weights_per_finger, pad_normals=up, meshes=[box_mesh()],
        part_poses=np.broadcast_to(np.eye(4), (s, t, 1, 4, 4)),
    )  # fmt: skip
    weights = FitWeights(pad=1000.0, pad_normal=1.0, penetration=1000.0, pose_prior=0.1)
    result = fit(rig(), start, targets, weights, steps=200, lr=0.02, wrist_lr=0.002)
    hand = rig()
    out = posed(result.variables)
    reached = out.vertices[:, hand.pad_ids].mean(-2).reshape(s, t, 5, 3)
    assert float((reached - pads)[..., 1:3, :].norm(dim=-1).max()) < 0.004
    normals = hand.pad_normals(out.transforms[..., :3, :3]).reshape(s, t, 5, 3)
    facing = torch.rad2deg(torch.arccos((-normals[..., 1:3, 2]).clamp(-1, 1)))
    assert float(facing.max()) < 30.0  # pad normal within 30 degrees of the inward normal
    assert float(depths(out.vertices, box_mesh()).max()) < PENETRATION_DEPTH


def test_stage2_attracts_a_tip_segment_onto_its_patch():
    s, t = 1, 2
    start = palm_down_start(s, t, torch.tensor([0.12, 0.0, 0.06], dtype=torch.float64))
    side = torch.linspace(-0.01, 0.01, 5, dtype=torch.float64)
    grid = torch.stack(torch.meshgrid(side, side, indexing="ij"), -1).reshape(-1, 2)
    patch = torch.cat([grid + torch.tensor([-0.03, 0.0]), torch.full((25, 1), 0.02)], 1)
    index = torch.zeros(s, t, 5, dtype=torch.float64)
    index[..., 1] = 1.0  # only the index finger is in contact
    up = torch.zeros(s, t, 5, 3, dtype=torch.float64)
    up[..., 2] = 1.0
    targets = FitTargets(
        patch_points=patch.expand(s, t, 5, 25, 3), patch_normals=up, patch_weights=index,
        meshes=[box_mesh()], part_poses=np.broadcast_to(np.eye(4), (s, t, 1, 4, 4)),
        wrist_reference=start.wrist,
    )  # fmt: skip
    segment = rig().segment_ids[1][rig().segment_mask[1]]

    def gap(variables: FitVariables) -> torch.Tensor:
        vertices = posed(variables).vertices[:, segment]
        return torch.cdist(vertices, patch.expand(s * t, -1, -1)).amin((-1, -2))

    assert float(gap(start).min()) > 0.01
    weights = replace(FitWeights.stage2(1.0), penetration=1000.0)
    result = fit(rig(), start, targets, weights, steps=300, lr=0.01, wrist_lr=0.001)
    assert float(gap(result.variables).max()) < 0.0025
    assert float(depths(posed(result.variables).vertices, box_mesh()).max()) < PENETRATION_DEPTH


def test_a_hand_riding_a_moving_lid_ends_outside_both_parts():
    laptop = generate("laptop", 3)
    trajectory = object_trajectory(laptop, example_goals(laptop))
    frames = np.linspace(0, trajectory.frames - 1, 6).round().astype(int)
    poses = torch.from_numpy(trajectory.part_poses[frames])  # (6, 2, 4, 4)
    lid = laptop.part("lid")
    centre = lid.vertices.mean(0)
    # Palm down on the lid's top, 8 mm into it, riding with the lid.
    wrist_on_lid = torch.tensor(centre + np.array([0.08, 0.0, 0.035]), dtype=torch.float64)
    lid_rotation, lid_origin = poses[:, 1, :3, :3], poses[:, 1, :3, 3]
    wrist = (lid_rotation @ wrist_on_lid + lid_origin)[None]
    pose = torch.zeros(1, 6, 48, dtype=torch.float64)
    from cams.rotations import matrix_to_axis_angle

    turn = axis_angle_to_matrix(torch.tensor([np.pi / 2, 0.0, 0.0], dtype=torch.float64))
    pose[0, :, :3] = matrix_to_axis_angle(lid_rotation @ turn)
    start = initial_variables(rig(), pose, wrist)
    meshes = laptop.engine_meshes()

    def deepest(variables: FitVariables) -> float:
        vertices = posed(variables).vertices
        return max(float(depths(vertices, mesh, poses[:, k]).max()) for k, mesh in
                   enumerate(meshes))  # fmt: skip

    assert deepest(start) > PENETRATION_DEPTH
    targets = FitTargets(meshes=meshes, part_poses=poses[None], wrist_reference=wrist)
    weights = FitWeights(
        penetration=1000.0, wrist_anchor=1000.0, pose_prior=1.0, joint_velocity=5.0,
        joint_acceleration=20.0,
    )  # fmt: skip
    result = fit(rig(), start, targets, weights, steps=150, lr=0.003, wrist_lr=0.0003)
    assert deepest(result.variables) < PENETRATION_DEPTH
    assert_inside_limits(result.pose)


def test_smoothness_removes_jitter_and_keeps_the_hand_on_its_targets():
    t = 24
    generator = torch.Generator().manual_seed(5)
    phase = torch.linspace(0, 1, t, dtype=torch.float64)
    raw = torch.zeros(1, t, 15, 3, dtype=torch.float64)
    raw[..., 2] = -1.0 + 2.0 * phase[None, :, None]  # the fingers close smoothly
    wrist = torch.stack([0.1 * phase, 0.02 * phase, 0.0 * phase], -1)[None]
    rotation = matrix_to_rotation_6d(torch.eye(3, dtype=torch.float64)).expand(1, t, 6)
    smooth = FitVariables(rotation, wrist, raw)
    jitter = 0.002 * torch.randn(1, t, 5, 3, generator=generator, dtype=torch.float64)
    clean_tips = posed(smooth).joints[:, TIPS].reshape(1, t, 5, 3)
    targets = FitTargets(tips=clean_tips + jitter)
    noisy_raw = raw + 0.3 * torch.randn(raw.shape, generator=generator, dtype=torch.float64)
    start = FitVariables(rotation, wrist, noisy_raw)

    def acceleration(variables: FitVariables) -> float:
        joints = posed(variables).joints.reshape(1, t, 21, 3)
        return float(terms.acceleration_loss(joints))

    plain = fit(rig(), start, targets, FitWeights(tip=50.0), steps=200, lr=0.05, wrist_lr=0.002)
    smoothed = fit(
        rig(), start, targets, FitWeights(tip=50.0, joint_velocity=5.0, joint_acceleration=200.0),
        steps=200, lr=0.05, wrist_lr=0.002,
    )  # fmt: skip
    assert acceleration(smoothed.variables) < 0.3 * acceleration(plain.variables)
    assert acceleration(smoothed.variables) < 0.3 * acceleration(start)
    tips = posed(smoothed.variables).joints[:, TIPS].reshape(1, t, 5, 3)
    assert float((tips - clean_tips).norm(dim=-1).mean()) < 0.004


def counting(monkeypatch) -> dict[str, int]:
    calls: dict[str, int] = {}
    for name in terms.__all__:
        original = getattr(terms, name)

        def spy(*args, _name=name, _original=original, **kwargs):
            calls[_name] = calls.get(_name, 0) + 1
            return _original(*args, **kwargs)

        monkeypatch.setattr(terms, name, spy)
    return calls


def full_targets(s: int, t: int) -> FitTargets:
    """Every target field filled in, so only the weights decide what is computed."""
    truth = random_truth(s, t, seed=6)
    joints = posed(truth).joints
    tips = joints[:, TIPS].reshape(s, t, 5, 3)
    return FitTargets(
        tips=tips, directions=terms.finger_directions(joints).reshape(s, t, 5, 4, 3),
        pads=tips, pad_normals=torch.ones(s, t, 5, 3), patch_points=tips[..., None, :],
        meshes=[box_mesh()], part_poses=np.broadcast_to(np.eye(4), (s, t, 1, 4, 4)),
        wrist_reference=truth.wrist,
    )  # fmt: skip


def test_terms_with_zero_weight_are_not_computed(monkeypatch):
    start = relaxed_start(random_truth(1, 3, seed=6), 0.1, 0.01)
    targets = full_targets(1, 3)
    calls = counting(monkeypatch)
    engine_calls = []
    import cams.geometry.autograd as autograd

    original = autograd._SignedDistanceFunction.apply
    monkeypatch.setattr(
        autograd._SignedDistanceFunction,
        "apply",
        lambda *a: engine_calls.append(1) or original(*a),
    )
    result = fit(rig(), start, targets, FitWeights(tip=50.0, wrist_velocity=1.0), steps=5)
    assert set(result.losses) == {"tip", "wrist_velocity"}
    assert calls == {"point_loss": 6, "velocity_loss": 6}  # 5 steps + the final evaluation
    assert not engine_calls
    calls.clear()
    fit(rig(), start, targets, FitWeights(penetration=1.0), steps=2)
    assert set(calls) == {"penetration_loss", "distance_bounds", "box_distances"} and engine_calls


def test_the_same_inputs_and_seed_give_the_same_bits():
    start = relaxed_start(random_truth(1, 3, seed=7), 0.1, 0.01)
    targets = full_targets(1, 3)
    weights = FitWeights(tip=50.0, direction=1.0, penetration=100.0, joint_acceleration=20.0)

    def run(seed: int):
        return fit(rig(), start, targets, weights, steps=20, seed=seed, init_noise=0.3)

    first, again, other = run(3), run(3), run(4)
    for a, b in ((first.pose, again.pose), (first.wrist, again.wrist),
                 (first.variables.raw, again.variables.raw)):  # fmt: skip
        assert torch.equal(a, b)
    assert first.losses == again.losses
    assert not torch.equal(first.pose, other.pose)


def test_sequences_fitted_together_equal_sequences_fitted_apart():
    s, t = 2, 4
    truth = random_truth(s, t, seed=8)
    start = relaxed_start(truth, 0.15, 0.01)
    targets = full_targets(s, t)
    weights = FitWeights(tip=50.0, penetration=1000.0, joint_velocity=5.0, joint_acceleration=20.0)
    together = fit(rig(), start, targets, weights, steps=40, lr=0.02)
    for k in range(s):
        alone_start = FitVariables(
            *(v[k : k + 1] for v in (start.rotation, start.wrist, start.raw))
        )
        alone_targets = replace(
            targets,
            **{
                name: getattr(targets, name)[k : k + 1]
                for name in ("tips", "directions", "pads", "pad_normals", "patch_points",
                             "part_poses", "wrist_reference")
            },
        )  # fmt: skip
        alone = fit(rig(), alone_start, alone_targets, weights, steps=40, lr=0.02)
        torch.testing.assert_close(alone.pose[0], together.pose[k], rtol=0, atol=1e-9)
        torch.testing.assert_close(alone.wrist[0], together.wrist[k], rtol=0, atol=1e-9)


def test_fixed_frames_keep_their_start_and_progress_is_reported():
    truth = random_truth(1, 3, seed=9)
    start = relaxed_start(truth, 0.2, 0.02)
    fixed = torch.tensor([[True, False, False]])
    seen: list[tuple[int, int]] = []
    result = fit(
        rig(), start, replace(full_targets(1, 3), fixed_frames=fixed), FitWeights(tip=50.0),
        steps=7, lr=0.05, progress=lambda done, total: seen.append((done, total)),
    )  # fmt: skip
    assert seen == [(k, 7) for k in range(1, 8)]
    assert torch.equal(result.variables.raw[:, 0], start.raw[:, 0])
    assert torch.equal(result.variables.wrist[:, 0], start.wrist[:, 0])
    assert not torch.equal(result.variables.raw[:, 1], start.raw[:, 1])


def test_bad_inputs_are_refused_with_one_sentence():
    start = relaxed_start(random_truth(1, 2, seed=10), 0.0, 0.0)
    targets = full_targets(1, 2)
    with pytest.raises(InvalidInputError, match=r"tip term has weight 50\.0 but targets\.tips"):
        fit(rig(), start, FitTargets(), FitWeights(tip=50.0))
    with pytest.raises(InvalidInputError, match=r"penetration term needs targets\.meshes"):
        fit(rig(), start, replace(targets, meshes=None), FitWeights(penetration=1.0))
    with pytest.raises(ShapeError, match=r"targets.tips must have shape \(1, 2, 5, 3\)"):
        fit(rig(), start, replace(targets, tips=torch.zeros(1, 2, 4, 3)), FitWeights(tip=1.0))
    with pytest.raises(InvalidInputError, match=r"targets\.pads holds NaN"):
        fit(rig(), start, replace(targets, pads=torch.full((1, 2, 5, 3), np.nan)),
            FitWeights(pad=1.0))  # fmt: skip
    with pytest.raises(InvalidInputError, match=r"targets\.tip_weights holds negative weights"):
        fit(rig(), start, replace(targets, tip_weights=-torch.ones(1, 2, 5)), FitWeights(tip=1.0))
    with pytest.raises(InvalidInputError, match="weight tip must be a finite number"):
        FitWeights(tip=-1.0)
    with pytest.raises(InvalidInputError, match="weight pad must be a finite number"):
        FitWeights(pad=float("nan"))
    with pytest.raises(InvalidInputError, match="steps must be >= 0"):
        fit(rig(), start, targets, FitWeights(tip=1.0), steps=-1)
    with pytest.raises(InvalidInputError, match="final_lr"):
        fit(rig(), start, targets, FitWeights(tip=1.0), final_lr=0.0)


def test_released_presets():
    assert FitWeights.stage1().active() == {
        "tip": 50.0, "direction": 1.0, "pose_velocity": 0.05, "wrist_velocity": 1000.0,
    }  # fmt: skip
    assert FitWeights.stage2(10.0).active() == {
        "segment": 80.0, "wrist_anchor": 1.0, "joint_velocity": 50.0, "joint_acceleration": 200.0,
    }  # fmt: skip


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_a_fit_runs_on_cuda_tensors():
    model = create_hand_model(dtype=torch.float32).to("cuda")
    hand = HandRig(model)
    truth = random_truth(1, 2, seed=11)
    cpu_targets = full_targets(1, 2)
    start = initial_variables(hand, *variables_to_pose(rig(), truth))
    assert start.raw.device.type == "cuda"
    weights = FitWeights(tip=50.0, penetration=100.0, segment=1.0, pad_normal=1.0)
    result = fit(hand, start, cpu_targets, weights, steps=3)
    assert result.pose.device.type == "cuda" and np.isfinite(result.total)
