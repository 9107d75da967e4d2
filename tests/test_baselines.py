"""The paper's baselines and `cams benchmark`: the ManipNet-style sensors against a brute-force
computation, hand vectors, the reference parts, the GraspTTA-style grasps under test-time
adaptation, training and checkpoints, the "w/ opt" refine, and the benchmark's table, resume and
bad input."""

import json

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from cams.baselines import BaselineSettings
from cams.baselines.common import PointCloud, hand_vectors, reference_parts, unpack_hands
from cams.baselines.grasptta import (
    adapt_grasps,
    load_grasptta,
    sample_grasps,
    snapshot_motion,
    train_grasptta,
)
from cams.baselines.manipnet import _grid_centres, hand_sensors, load_manipnet, train_manipnet
from cams.baselines.run import object_cloud
from cams.dataset.sequence import GeneratorSettings, SequenceSpec, generate_sequence
from cams.errors import ModelFileError
from cams.fitting import shared_rig
from cams.motion import load_motion, save_motion
from cams.objects.examples import example_goal_document
from cams.objects.generators import generate
from cams.objects.goals import parse_goals
from cams.objects.trajectory import object_trajectory
from cams.planner import load_training_data
from cams.rotations import axis_angle_to_matrix
from cli.main import app

QUICK = GeneratorSettings(
    keyframe_steps=40, approach_steps=10, manipulation_steps=20, tracking_steps=5, stride=3
)
TINY = BaselineSettings(epochs=2, batch_size=8, learning_rate=1e-3, seed=0)


def _laptop():
    obj = generate("laptop", 392026)  # a test-split laptop of the default dataset
    trajectory = object_trajectory(obj, parse_goals(example_goal_document("laptop"), obj))
    return obj, trajectory


# -- the training file's whole motions ------------------------------------------------------


def test_the_training_file_keeps_every_frame_whose_first_is_the_start_hand(training_file):
    data = load_training_data(training_file)
    hands, parts = data.arrays["frame_hands"], data.arrays["frame_parts"]
    assert hands.shape[:2] == parts.shape[:2] and hands.shape[-1] == 54
    assert torch.allclose(hands[:, 0], data.arrays["start_hand"], atol=1e-5)
    # The goals are the parts at the stage transitions, in the same frame.
    bounds = np.concatenate([[0], np.cumsum(data.arrays["stage_frames"][0].numpy())]).astype(int)
    assert torch.allclose(parts[0, bounds], data.arrays["goals"][0], atol=1e-5)


# -- sensors, hand vectors, reference parts -------------------------------------------------


def test_the_sensors_match_a_brute_force_nearest_point_search():
    rng = np.random.default_rng(0)
    points = [rng.normal(size=(300, 3)) * 0.05, rng.normal(size=(200, 3)) * 0.05 + 0.1]
    normals = [p / np.linalg.norm(p, axis=1, keepdims=True) for p in points]
    cloud = PointCloud(tuple(points), tuple(normals))
    poses = np.tile(np.eye(4), (3, 2, 1, 1))
    poses[:, 1, :3, :3] = axis_angle_to_matrix(np.array([0.3, -0.2, 0.5]))
    poses[:, 1, :3, 3] = [0.02, -0.01, 0.03]
    query = rng.normal(size=(3, 85, 3)) * 0.1
    nearest, signed = cloud.nearest(query, poses)
    for b in range(3):
        world = [points[0], points[1] @ poses[b, 1, :3, :3].T + poses[b, 1, :3, 3]]
        world_normals = [normals[0], normals[1] @ poses[b, 1, :3, :3].T]
        every, every_n = np.concatenate(world), np.concatenate(world_normals)
        d = np.linalg.norm(query[b][:, None] - every[None], axis=-1)
        k = d.argmin(axis=1)
        np.testing.assert_allclose(nearest[b], every[k], atol=1e-12)
        side = np.sign(np.einsum("qi,qi->q", query[b] - every[k], every_n[k]))
        np.testing.assert_allclose(signed[b], np.where(side < 0, -1, 1) * d.min(axis=1))
    # The sensors' proximity and signed-distance slots are those answers, in the wrist frame.
    rig = shared_rig()
    rotation = axis_angle_to_matrix(rng.normal(size=(3, 3)) * 0.5)
    wrist = rng.normal(size=(3, 3)) * 0.05
    joints = query[:, :21]
    grid = _grid_centres(rig)
    unit = rng.random((3, 45))
    sensors = hand_sensors(cloud, poses, joints, rotation, wrist, rotation, wrist, unit, grid)
    vector = np.einsum("bji,bqj->bqi", rotation, nearest[:, :21] - joints)
    length = np.linalg.norm(vector, axis=-1, keepdims=True)
    expected = vector * np.minimum(1, 0.1 / length) / 0.1
    np.testing.assert_allclose(sensors[:, :63], expected.reshape(3, 63), atol=1e-5)
    np.testing.assert_allclose(
        sensors[:, 63:84], np.clip(signed[:, :21], -0.1, 0.1) / 0.1, atol=1e-5
    )
    np.testing.assert_allclose(sensors[:, -45:], unit, atol=1e-6)
    assert np.allclose(sensors[:, -54:-45], 0, atol=1e-6)  # no wrist step: no motion sensed


def test_hand_vectors_round_trip_inside_the_limits():
    rig = shared_rig()
    g = torch.Generator().manual_seed(0)
    angles = rig.lower + torch.rand(4, 15, 3, generator=g) * (rig.upper - rig.lower)
    rotation = torch.as_tensor(axis_angle_to_matrix(np.random.default_rng(1).normal(size=(4, 3))))
    wrist = torch.randn(4, 3, generator=g)
    back = unpack_hands(rig, hand_vectors(rig, rotation.float(), wrist, angles))
    torch.testing.assert_close(back[0], rotation.float(), atol=1e-5, rtol=0)
    torch.testing.assert_close(back[1], wrist)
    torch.testing.assert_close(back[2], angles, atol=1e-5, rtol=0)
    wild = unpack_hands(rig, torch.randn(2, 54, generator=g) * 10)[2]
    assert (wild >= rig.lower - 1e-6).all() and (wild <= rig.upper + 1e-6).all()


def test_the_hand_rides_with_the_part_that_moves():
    obj, trajectory = _laptop()
    refs = reference_parts(trajectory.part_poses, trajectory.stage_boundaries)
    lid = obj.part_names.index("lid")
    assert refs.tolist() == [lid] * len(refs)  # the approach takes the opening's part
    poses, bounds = trajectory.part_poses, trajectory.stage_boundaries
    grasp = (np.eye(3), poses[bounds[1], lid, :3, 3] + [0, 0, 0.05], np.zeros((15, 3)))
    snapshots = tuple(np.stack([x, _rides(x, poses, bounds, lid)]) for x in grasp)
    rotation, wrist, _ = snapshot_motion(grasp, snapshots, poses, bounds, refs)
    for f in range(int(bounds[1]), len(poses)):  # after the grasp: fixed in the lid's frame
        inverse = np.linalg.inv(poses[f, lid])
        np.testing.assert_allclose(
            inverse[:3, :3] @ wrist[f] + inverse[:3, 3],
            np.linalg.inv(poses[bounds[1], lid])[:3, :3] @ grasp[1]
            + np.linalg.inv(poses[bounds[1], lid])[:3, 3],
            atol=1e-9,
        )
        np.testing.assert_allclose(
            inverse[:3, :3] @ rotation[f], poses[bounds[1], lid, :3, :3].T, atol=1e-9
        )


def _rides(x, poses, bounds, lid):
    """``x`` (a rotation or a wrist at the grasp) carried by the lid to the last transition."""
    turn = poses[bounds[-1], lid] @ np.linalg.inv(poses[bounds[1], lid])
    if x.shape == (3, 3):
        return turn[:3, :3] @ x
    if x.shape == (3,):
        return turn[:3, :3] @ x + turn[:3, 3]
    return x


# -- GraspTTA-style -------------------------------------------------------------------------


def test_the_shipped_grasps_improve_under_test_time_adaptation():
    obj, trajectory = _laptop()
    poses, bounds = trajectory.part_poses, trajectory.stage_boundaries
    rig = shared_rig()
    model, card = load_grasptta("laptop")
    assert card["method"] == "grasptta" and card["category"] == "laptop"
    refs = reference_parts(poses, bounds)
    rotation, wrist, angles = sample_grasps(
        model, rig, object_cloud(obj, 0), poses[bounds], refs, samples=6, seed=0
    )
    before, after = [], []
    for b in range(6):
        adapted = adapt_grasps(rig, obj, poses[bounds[1:]], rotation[b], wrist[b], angles[b])
        assert adapted.contact_after < adapted.contact_before  # contact consistency improves
        before.append(adapted.penetration_before)
        after.append(adapted.penetration_after)
    # Penetration falls overall (drawing a hovering grasp into contact may sink it a hair).
    assert np.mean(after) < 0.5 * np.mean(before)
    again = sample_grasps(model, rig, object_cloud(obj, 0), poses[bounds], refs, 6, seed=0)
    np.testing.assert_array_equal(again[1], wrist)  # same seed, same grasps


def test_the_baselines_train_reload_and_refuse_another_category(training_file, tmp_path):
    data = load_training_data(training_file)
    for train, load in ((train_grasptta, load_grasptta), (train_manipnet, load_manipnet)):
        card = train(data, tmp_path, TINY)
        assert np.isfinite(card["validation"]["loss"])
        assert card["data"]["sha256"] == data.digest
        path = tmp_path / f"pliers-{card['method']}.json"
        _, again = load("pliers", path)
        assert again["validation"] == card["validation"]
        with pytest.raises(ModelFileError, match="laptop"):
            load("laptop", path)
        twin = train(data, tmp_path / "twin", TINY)
        assert twin["validation"] == card["validation"]  # same seed, same weights
    log = (tmp_path / "pliers-grasptta.csv").read_text().splitlines()
    assert len(log) == 1 + TINY.epochs


def test_the_shipped_baselines_are_small_and_say_what_they_are():
    from cams.baselines import pretrained_baselines

    cards = sorted(pretrained_baselines().glob("*.json"))
    names = {p.stem for p in cards}
    for category in ("laptop", "bucket", "scissors", "pliers", "kettle"):
        assert {f"{category}-grasptta", f"{category}-manipnet"} <= names
    for card in cards:
        assert card.with_suffix(".pt").stat().st_size <= 10 * 2**20
        document = json.loads(card.read_text())
        assert document["format"] == "cams-baseline" and document["hand"] == "builtin right"


# -- the synthesizer's baseline methods -----------------------------------------------------


def test_the_opt_variant_lowers_penetration_and_keeps_the_joints_in_range():
    from cams.metrics import score_sequence
    from cams.motion import hand_vertices
    from cams.synthesis import synthesize_methods
    from cams.synthesis.optimize import SynthesisSettings

    obj, _ = _laptop()
    goals = parse_goals(example_goal_document("laptop"), obj)
    quick = SynthesisSettings().scaled(0.3)
    found = synthesize_methods(
        obj, goals, methods=("grasptta", "grasptta-opt"), samples=2, seed=0, settings=quick
    )
    pen = {}
    for method, results in found.items():
        assert len(results) == 2
        for r in results:
            m = r.motion
            assert np.isfinite(m.hand_pose).all() and m.method == method
            s = score_sequence(
                m.object, hand_vertices(m), m.part_poses, m.joint_values, m.joint_names
            )
            pen.setdefault(method, []).append(s.pen_percent)
    assert np.mean(pen["grasptta-opt"]) <= np.mean(pen["grasptta"]) + 1e-9


# -- cams benchmark ---------------------------------------------------------------------------


def test_cams_benchmark_writes_the_table_and_resumes(tmp_path):
    runner = CliRunner()
    args = ["benchmark", "--categories", "pliers", "--instances", "1", "--samples", "1",
            "--methods", "cams-,grasptta", "--out", str(tmp_path), "--workers", "1"]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    table = json.loads((tmp_path / "table.json").read_text())["table"]
    assert set(table) == {"cams-", "grasptta"}
    assert table["grasptta"]["overall"]["sequences"] == 1
    markdown = (tmp_path / "table.md").read_text()
    assert "GraspTTA (ours)" in markdown and "CAMS (paper, HOI4D)" in markdown
    assert (tmp_path / "contact_sheet.png").stat().st_size > 1000
    case = next((tmp_path / "cases").glob("*.json"))
    before = case.stat().st_mtime_ns
    again = runner.invoke(app, args)
    assert again.exit_code == 0 and case.stat().st_mtime_ns == before  # nothing redone
    assert json.loads((tmp_path / "table.json").read_text())["table"] == table


def test_cams_benchmark_refuses_bad_input_in_one_sentence(tmp_path, monkeypatch):
    runner = CliRunner()
    base = ["benchmark", "--out", str(tmp_path / "out")]
    for extra, words in (
        (["--methods", "graspnet"], "unknown method"),
        (["--categories", "teapot"], "unknown category"),
        (["--data", str(tmp_path / "none")], "does not exist"),
    ):
        result = runner.invoke(app, [*base, *extra])
        assert result.exit_code == 2, result.output
        assert words in result.output and "Traceback" not in result.output
    from cams.dataset import storage

    train_only = tmp_path / "train-only"
    train_only.mkdir()
    manifest = {"format": storage.DATASET_FORMAT, "version": storage.DATASET_VERSION,
                "generator": {}, "sequences": [{"file": "a.npz", "split": "train",
                                                "category": "pliers", "instance": 3}]}  # fmt: skip
    (train_only / "manifest.json").write_text(json.dumps(manifest))
    result = runner.invoke(app, [*base, "--categories", "pliers", "--data", str(train_only)])
    assert result.exit_code == 2 and "no test-split sequence" in result.output
    empty = tmp_path / "no-baselines"
    empty.mkdir()
    monkeypatch.setattr("cams.baselines.train.pretrained_baselines", lambda: empty)
    result = runner.invoke(app, [*base, "--categories", "kettle", "--methods", "grasptta"])
    assert result.exit_code == 2 and "no grasptta baseline for 'kettle'" in result.output
    assert not (tmp_path / "out" / "table.md").exists()


def test_cams_train_refuses_an_unknown_method(training_file, tmp_path):
    result = CliRunner().invoke(
        app, ["train", "--method", "graspnet", "--category", "pliers", "--data",
              str(training_file), "--out", str(tmp_path)],
    )  # fmt: skip
    assert result.exit_code == 2 and "unknown method" in result.output
    assert not list(tmp_path.iterdir())


def test_cams_benchmark_takes_the_test_sequences_of_motion_files(tmp_path):
    """Motion files (here the built-in generator's; HOI4D's import the same way): each test
    sequence is a task (its object, goals and start hand) and the GT."""
    folder = tmp_path / "motions"
    folder.mkdir()
    records = []
    for instance, split in ((11, "train"), (13, "test")):
        spec = SequenceSpec("pliers", instance, split, "precision_pinch", 1)
        name = f"pliers-{instance}.npz"
        save_motion(generate_sequence(spec, QUICK).motion, folder / name)
        records.append({"file": name, "split": split, "mode": "precision_pinch", "instance": 0})
    (folder / "manifest.json").write_text(json.dumps({"sequences": records}))
    out = tmp_path / "out"
    result = CliRunner().invoke(
        app, ["benchmark", "--data", str(folder), "--categories", "pliers", "--samples", "1",
              "--methods", "cams-", "--out", str(out), "--workers", "1"],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    record = json.loads((out / "cases" / "pliers-13.json").read_text())
    assert {r["method"] for r in record["rows"]} == {"cams-", "gt"}
    motion = load_motion(out / "motions" / "pliers-13-cams--s0.npz")
    given = load_motion(folder / "pliers-13.npz")
    np.testing.assert_allclose(motion.joint_values, given.joint_values, atol=1e-9)  # its goals
    np.testing.assert_allclose(motion.wrist[0], given.wrist[0], atol=1e-9)  # its start hand
