"""The synthesizer: targets from the planner's samples, the two fits, determinism, H0.

Planner samples come from the shipped laptop checkpoint on a test-split laptop; the fits run a
tenth of their default steps (enough for the properties checked, fast enough for a test).
"""

import functools
import json

import numpy as np
import pytest
import trimesh

from cams.errors import InvalidInputError, ModelFileError
from cams.objects.examples import example_goal_document
from cams.objects.generators import generate
from cams.objects.goals import parse_goals
from cams.objects.trajectory import object_trajectory
from cams.synthesis import (
    StartHand,
    SynthesisSettings,
    default_start_hand,
    load_start_hand,
    sample_plans,
    synthesize,
)
from cams.synthesis.optimize import contact_targets, finger_targets
from cams.synthesis.plan import PATCH_RADIUS, Plan, frame_stages

#: A test-split laptop of the built-in dataset (never seen by the shipped planner).
LAPTOP = 392026
QUICK = SynthesisSettings().scaled(0.1)


@functools.cache
def _laptop():
    obj = generate("laptop", LAPTOP)
    goals = parse_goals(example_goal_document("laptop"), obj)
    return obj, goals, object_trajectory(obj, goals)


@functools.cache
def _plans(count: int = 3, seed: int = 0) -> list[Plan]:
    from cams.planner import load_planner

    obj, _, trajectory = _laptop()
    start = default_start_hand(obj, trajectory.part_poses[0])
    model, _ = load_planner(category="laptop")
    return sample_plans(
        model,
        obj,
        trajectory.part_poses,
        trajectory.stage_boundaries,
        start.pose,
        start.wrist,
        count,
        seed,
    )


@functools.cache
def _quick(seed: int = 0, method: str = "cams"):
    obj, goals, _ = _laptop()
    return synthesize(obj, goals, samples=1, seed=seed, method=method, settings=QUICK)[0]


def test_frame_stages_cut_frames_at_the_boundaries():
    stage, tau = frame_stages(np.array([0, 3, 7]))
    assert stage.tolist() == [0, 0, 0, 1, 1, 1, 1, 1]
    np.testing.assert_allclose(tau, [0, 1 / 3, 2 / 3, 0, 0.25, 0.5, 0.75, 1.0])


def _plan(frames: int = 5) -> Plan:
    """A hand-made plan: one stage, one part, only the index finger, targets at both ends."""
    flags = np.zeros((2, 1, 5), dtype=bool)
    flags[:, 0, 1] = True
    points = np.zeros((2, 1, 5, 3))
    points[0, 0, 1] = [0.1, 0.0, 0.0]
    points[1, 0, 1] = [0.0, 0.2, 0.0]
    normals = np.zeros((2, 1, 5, 3))
    normals[..., 2] = 1.0
    start = np.zeros((frames, 1, 5, 15))
    end = np.zeros((frames, 1, 5, 15))
    start[..., :12] = np.tile([1.0, 0, 0], 4)
    end[..., :12] = np.tile([0, 1.0, 0], 4)
    start[..., 12:] = [0.0, 0.0, 0.01]  # 1 cm above the start target
    end[..., 12:] = [0.0, 0.0, 0.02]
    stage, tau = frame_stages(np.array([0, frames - 1]))
    near = np.ones((frames, 1, 5))
    near[0] = 0.1  # frame 0: far, gated off
    contact = np.full((frames, 1, 5), 0.9)
    patch = np.zeros((2, 1, 5, 4, 3))
    patch[0, 0, 1] = points[0, 0, 1]
    patch[1, 0, 1] = points[1, 0, 1]
    return Plan(
        flags=flags,
        points=points,
        normals=normals,
        patch_points=patch,
        patch_valid=np.ones((2, 1, 5, 4), dtype=bool),
        start=start,
        end=end,
        contact=contact,
        near=near,
        stage=stage,
        tau=tau,
        latent=np.zeros(4),
    )


def test_stage1_targets_blend_start_and_end_by_time_and_gate_by_near():
    plan = _plan()
    turn = trimesh.transformations.rotation_matrix(0.5, [0, 0, 1])
    turn[:3, 3] = [0.3, -0.1, 0.05]
    poses = np.broadcast_to(turn, (5, 1, 4, 4))
    tips, directions, weights = finger_targets(plan, poses)
    assert weights[0].tolist() == [0] * 5  # f_n below the gate
    assert weights[1:, 1].tolist() == [1.0] * 4 and (weights[:, [0, 2, 3, 4]] == 0).all()
    rotation, shift = turn[:3, :3], turn[:3, 3]
    for i in range(1, 5):
        tau = i / 4
        local = (1 - tau) * np.array([0.1, 0, 0.01]) + tau * np.array([0, 0.2, 0.02])
        np.testing.assert_allclose(tips[i, 1], rotation @ local + shift, atol=1e-12)
        blended = (1 - tau) * np.array([1.0, 0, 0]) + tau * np.array([0, 1.0, 0])
        expected = rotation @ (blended / np.linalg.norm(blended))
        np.testing.assert_allclose(directions[i, 1], np.tile(expected, (4, 1)), atol=1e-12)


def test_stage2_patches_are_the_start_target_first_then_the_end_target():
    plan = _plan()
    poses = np.broadcast_to(np.eye(4), (5, 1, 4, 4))
    points, _, _, weights = contact_targets(plan, poses)
    assert weights[:, 1].tolist() == [1.0] * 5 and (weights[:, [0, 2, 3, 4]] == 0).all()
    for i, tau in enumerate(plan.tau):
        expected = [0.1, 0, 0] if tau < 0.5 else [0, 0.2, 0]
        np.testing.assert_allclose(points[i, 1, 0], expected)
    low = Plan(**{**plan.__dict__, "contact": np.full((5, 1, 5), 0.5)})
    assert (contact_targets(low, poses)[3] == 0).all()  # f_c below 0.8: not drawn


def test_matched_targets_lie_on_the_surface_and_patches_around_them():
    obj, _, _ = _laptop()
    for plan in _plans():
        assert plan.flags.any()
        for k, part in enumerate(obj.parts):
            rows = np.argwhere(plan.flags[:, k])
            if len(rows) == 0:
                continue
            mesh = trimesh.Trimesh(part.vertices, part.faces, process=False)
            points = plan.points[rows[:, 0], k, rows[:, 1]]
            _, distance, _ = trimesh.proximity.closest_point(mesh, points)
            assert distance.max() < 1e-6
            normals = plan.normals[rows[:, 0], k, rows[:, 1]]
            np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)
            patch = plan.patch_points[rows[:, 0], k, rows[:, 1]]
            valid = plan.patch_valid[rows[:, 0], k, rows[:, 1]]
            gap = np.linalg.norm(patch - points[:, None], axis=-1)
            assert (gap[valid] < PATCH_RADIUS + 1e-9).all() and valid[:, 0].all()


def test_plans_are_a_function_of_the_seed():
    a, b = _plans(3, 0), _plans(3, 1)
    again = _plans.__wrapped__(3, 0)
    for x, y in zip(a, again, strict=True):
        np.testing.assert_array_equal(x.latent, y.latent)
        np.testing.assert_array_equal(x.points, y.points)
    assert not np.array_equal(a[0].latent, b[0].latent)


def test_a_planner_for_another_task_is_refused():
    from cams.planner import load_planner

    obj, _, trajectory = _laptop()
    model, _ = load_planner(category="pliers")
    with pytest.raises(InvalidInputError, match="stages"):
        bounds = np.array([0, 30, 60, 90])  # three stages: not the pliers' two
        sample_plans(model, obj, trajectory.part_poses, bounds, np.zeros(48), np.zeros(3), 1, 0)
    with pytest.raises(ModelFileError, match="pliers"):
        synthesize(obj, _laptop()[1], planner=_pretrained("pliers"), settings=QUICK)


def _pretrained(category: str):
    from cams.planner.checkpoint import pretrained_dir

    return pretrained_dir() / f"{category}.json"


def test_synthesis_keeps_h0_and_is_the_same_for_the_same_seed():
    obj, _, trajectory = _laptop()
    result = _quick()
    motion = result.motion
    start = default_start_hand(obj, trajectory.part_poses[0])
    np.testing.assert_allclose(motion.wrist[0], start.wrist, atol=1e-6)
    np.testing.assert_allclose(motion.hand_pose[0, :3], start.pose[:3], atol=1e-5)
    assert motion.frames == trajectory.frames and motion.method == "cams"
    again = synthesize(obj, _laptop()[1], samples=1, seed=0, settings=QUICK)[0].motion
    np.testing.assert_array_equal(motion.hand_pose, again.hand_pose)
    np.testing.assert_array_equal(motion.wrist, again.wrist)
    other = _quick(seed=1).motion
    assert not np.allclose(other.wrist, motion.wrist)


def test_stage1_brings_the_tips_to_their_targets():
    """With stage 1's default steps (and no stage 2), the decoded tip targets of the near
    fingers are met within a centimetre on average."""
    obj, goals, _ = _laptop()
    stage1 = SynthesisSettings(stage2_rounds=())
    result = synthesize(obj, goals, samples=1, seed=0, settings=stage1)[0]
    # The tip term sums w |tip - target|^2 over frames and fingers.
    _, _, weights = finger_targets(result.plan, result.motion.part_poses)
    count = float(weights.sum())
    assert count > 0
    assert result.losses["stage1"]["tip"] / count < 1e-4  # under 1 cm RMS


def test_stage2_pushes_the_hand_out_of_the_object():
    from cams.metrics import score_sequence
    from cams.motion import hand_vertices

    motion = _quick().motion
    score = score_sequence(
        motion.object, hand_vertices(motion), motion.part_poses, motion.joint_values,
        motion.joint_names,
    )  # fmt: skip
    assert score.pen_percent < 1.0 and score.max_depth_mm < 10.0


def test_cams_minus_stops_after_stage_1():
    minus = _quick(method="cams-")
    assert minus.losses["stage2"] == {} and minus.motion.method == "cams-"
    full = _quick().losses["stage2"]
    assert "segment" in full and "penetration" in full


def test_settings_are_checked():
    with pytest.raises(InvalidInputError):
        SynthesisSettings(stage1_steps=-1)
    with pytest.raises(InvalidInputError):
        SynthesisSettings().scaled(0)
    obj, goals, _ = _laptop()
    with pytest.raises(InvalidInputError, match="method"):
        synthesize(obj, goals, method="graspnet")
    with pytest.raises(InvalidInputError, match="samples"):
        synthesize(obj, goals, samples=0)


# -- the start hand ------------------------------------------------------------------------


def test_the_default_start_hand_is_away_above_and_facing_the_object():
    from cams.dataset.grasp_modes import instantiate, load_grasp_modes
    from cams.rotations import axis_angle_to_matrix

    obj, _, trajectory = _laptop()
    poses = trajectory.part_poses[0]
    start = default_start_hand(obj, poses)
    contacts, _ = instantiate(load_grasp_modes("laptop")[0], obj).world(poses)
    centre = contacts.mean(axis=0)
    assert 0.2 < np.linalg.norm(start.wrist - centre) < 0.4
    assert start.wrist[2] > centre[2] + 0.05
    palm = axis_angle_to_matrix(start.pose[:3]) @ np.array([0.0, -1.0, 0.0])
    toward = (centre - start.wrist) / np.linalg.norm(centre - start.wrist)
    assert palm @ toward > 0.3


def test_start_hand_files(tmp_path):
    obj, _, trajectory = _laptop()
    start = default_start_hand(obj, trajectory.part_poses[0])
    good = tmp_path / "h0.json"
    good.write_text(json.dumps({"pose": start.pose.tolist(), "wrist": start.wrist.tolist()}))
    read = load_start_hand(good)
    np.testing.assert_array_equal(read.pose, start.pose)
    bad_cases = {
        "nan": {"pose": [float("nan")] * 48, "wrist": [0, 0, 0]},
        "short": {"pose": [0.0] * 40, "wrist": [0, 0, 0]},
        "extra": {"pose": [0.0] * 48, "wrist": [0, 0, 0], "beta": []},
    }
    bent_back = start.pose.copy()
    bent_back[3:6] = [0.0, 0.0, -1.5]  # index MCP bent 86 degrees backwards
    bad_cases["limits"] = {"pose": bent_back.tolist(), "wrist": [0, 0, 0]}
    for name, document in bad_cases.items():
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(document))
        with pytest.raises(InvalidInputError):
            load_start_hand(path)
    assert isinstance(read, StartHand)


def test_aligned_part_frames_move_the_object_the_same():
    from pathlib import Path

    from cams.objects.resolve import resolve_object

    fixture = Path(__file__).parent / "fixtures/objects/metaworld_laptop/metaworld_laptop.urdf"
    urdf = resolve_object(fixture)
    aligned = urdf.aligned_to_rest(generate("laptop", 0))
    rest = aligned.part_poses({"lid_hinge": 0.0})
    # The lid's frame stands 89.95 degrees up in the URDF: turned by the right angle, it lies
    # flat as the built-in laptops' lids do (to the 0.05 degrees that are its shape).
    np.testing.assert_allclose(rest[:, :3, :3], np.broadcast_to(np.eye(3), (2, 3, 3)), atol=2e-3)
    for value in np.random.default_rng(0).uniform(0.0, 1.57, 5):
        for (a, _), (b, _) in zip(
            urdf.world_meshes({"lid_hinge": value}),
            aligned.world_meshes({"lid_hinge": value}),
            strict=True,
        ):
            np.testing.assert_allclose(a, b, atol=1e-12)
    # Every procedural instance is already in its category's frames (a bucket's handle frame
    # is turned at rest: aligned to the root's axes it would not be).
    for category in ("laptop", "bucket", "scissors", "pliers", "kettle"):
        procedural = generate(category, 7)
        assert procedural.aligned_to_rest(generate(category, 0)) is procedural
    assert generate("bucket", 7).aligned_to_rest() is not generate("bucket", 7)
