"""The CAMS representation and `cams preprocess`: invariants of the encoding, the decoder
against the posed hand, targets against trimesh, determinism, bad input."""

import dataclasses

import numpy as np
import pytest
import trimesh
from typer.testing import CliRunner

from cams.dataset.sequence import GeneratorSettings, SequenceSpec, generate_sequence
from cams.errors import InvalidInputError
from cams.hand import create_hand_model
from cams.hand.model import FINGERS
from cams.motion import HandSpec, load_motion, posed_hand, save_motion
from cams.objects.model import ArticulatedObject, Part
from cams.representation import (
    contact_targets,
    decode_fingers,
    finger_embeddings,
    represent_motion,
    surface_condition,
    tip_distances,
)
from cams.representation.preprocess import find_motions, preprocess, read_training_file
from cams.representation.stages import stages_from_motion
from cams.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from cli.main import app

#: Few fit steps: the representation only needs a hand that reaches and holds.
QUICK = GeneratorSettings(
    keyframe_steps=40, approach_steps=10, manipulation_steps=20, tracking_steps=5, stride=3
)


@pytest.fixture(scope="module")
def pliers():
    return generate_sequence(SequenceSpec("pliers", 11, "train", "power_squeeze", 3), QUICK).motion


@pytest.fixture(scope="module")
def kettle():
    return generate_sequence(SequenceSpec("kettle", 11, "train", "handle_wrap", 3), QUICK).motion


@pytest.fixture(scope="module")
def segments():
    hand = create_hand_model("builtin", "right")
    return [hand.tip_segment_vertices(f).numpy() for f in FINGERS]


def _grasp_targets(motion, segments):
    vertices, _ = posed_hand(motion)
    bounds = motion.stage_boundaries
    return contact_targets(
        motion.object, vertices[bounds], segments, motion.part_poses[bounds]
    ), bounds


def test_tips_rebuilt_from_embeddings_and_targets_are_the_fingertips(pliers, segments):
    targets, _ = _grasp_targets(pliers, segments)
    grasp = targets.flags[1]
    assert grasp.sum() >= 3  # fingers hold it
    _, joints = posed_hand(pliers)
    embeddings = finger_embeddings(joints, pliers.part_poses, targets.positions[1], grasp)
    for k in range(len(pliers.object.parts)):
        tips, directions = decode_fingers(
            embeddings[:, k], targets.positions[1, k][None], pliers.part_poses[:, k]
        )
        for f in np.flatnonzero(grasp[k]):
            np.testing.assert_allclose(tips[:, f], joints[:, 4 + 4 * f], atol=1e-6)
            for d, joint in enumerate((3 + 4 * f, 2 + 4 * f, 1 + 4 * f, 0)):
                ahead = joints[:, joint] - joints[:, 4 + 4 * f]
                expected = ahead / np.linalg.norm(ahead, axis=-1, keepdims=True)
                np.testing.assert_allclose(directions[:, f, d], expected, atol=1e-9)


def test_the_stored_samples_decode_to_the_hand_at_the_stage_ends(pliers, segments):
    rep = represent_motion(pliers, seed=0)
    # It skins only the tip segments: the same targets as from the whole posed hand.
    whole, _ = _grasp_targets(pliers, segments)
    np.testing.assert_array_equal(rep.targets.flags, whole.flags)
    np.testing.assert_allclose(rep.targets.positions, whole.positions, atol=1e-12)
    _, joints = posed_hand(pliers)
    bounds = pliers.stage_boundaries
    for s in range(len(bounds) - 1):
        for k in range(len(pliers.object.parts)):
            for which, samples, frame, j in (
                ("start", rep.even_start, bounds[s], s),
                ("end", rep.even_end, bounds[s + 1], s + 1),
            ):
                sample = samples[s, k, 0 if which == "start" else -1]
                tips, _ = decode_fingers(
                    sample, rep.targets.positions[j, k], pliers.part_poses[frame, k]
                )
                for f in np.flatnonzero(rep.targets.flags[j, k]):
                    np.testing.assert_allclose(tips[f], joints[frame, 4 + 4 * f], atol=1e-6)
    # No target, no embedding: zeros there (the planner masks them).
    assert not rep.targets.flags[0].any()
    assert not rep.even_start[0].any()


def test_targets_lie_on_the_surface_with_its_normal(pliers, segments):
    targets, _ = _grasp_targets(pliers, segments)
    for k, part in enumerate(pliers.object.parts):
        mesh = trimesh.Trimesh(part.vertices, part.faces, process=False)
        flagged = targets.flags[..., k, :]
        if not flagged.any():
            continue
        points = targets.positions[:, k][flagged]
        _, distance, face = trimesh.proximity.closest_point(mesh, points)
        np.testing.assert_allclose(distance, 0.0, atol=1e-7)
        np.testing.assert_allclose(np.linalg.norm(targets.normals[:, k][flagged], axis=1), 1.0)
        # On a face's interior the outward normal is the face's (edges blend their faces).
        agree = np.einsum("ij,ij->i", targets.normals[:, k][flagged], mesh.face_normals[face])
        assert np.median(agree) > 0.99
        np.testing.assert_allclose(
            part.normalization.denormalize(targets.npcs[:, k][flagged]), points, atol=1e-12
        )


def _moved(motion, rotation, shift):
    """The motion with object and hand moved together by x -> rotation x + shift."""
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rotation, shift
    hand_pose = motion.hand_pose.copy()
    hand_pose[:, :3] = matrix_to_axis_angle(rotation @ axis_angle_to_matrix(hand_pose[:, :3]))
    return dataclasses.replace(
        motion,
        part_poses=pose @ motion.part_poses,
        wrist=motion.wrist @ rotation.T + shift,
        hand_pose=hand_pose,
    )


def test_moving_object_and_hand_together_changes_nothing(pliers):
    rotation = axis_angle_to_matrix(np.array([0.3, -1.1, 0.7]))
    moved = _moved(pliers, rotation, np.array([0.4, -0.2, 0.9]))
    np.testing.assert_allclose(
        posed_hand(moved)[0], posed_hand(pliers)[0] @ rotation.T + [0.4, -0.2, 0.9], atol=1e-9
    )
    a, b = represent_motion(pliers, seed=5), represent_motion(moved, seed=5)
    np.testing.assert_array_equal(a.targets.flags, b.targets.flags)
    for field in dataclasses.fields(a):
        if field.name == "targets":
            for name in ("positions", "normals", "npcs"):
                np.testing.assert_allclose(
                    getattr(a.targets, name), getattr(b.targets, name), atol=1e-7
                )
        elif field.name == "stage_names":
            assert a.stage_names == b.stage_names
        else:
            np.testing.assert_allclose(
                getattr(a, field.name), getattr(b, field.name), atol=1e-7, err_msg=field.name
            )


def _scaled(obj, s):
    parts = tuple(Part(p.name, s * p.vertices, p.faces) for p in obj.parts)
    joints = []
    for j in obj.joints:
        origin = np.array(j.origin, dtype=float)
        origin[:3, 3] *= s
        joints.append(dataclasses.replace(j, origin=origin))
    return ArticulatedObject(obj.category, parts, tuple(joints))


@pytest.mark.parametrize("scale", [0.6, 1.7])
def test_canonical_positions_stay_in_the_unit_cube_when_the_scene_is_rescaled(
    pliers, segments, scale
):
    vertices, _ = posed_hand(pliers)
    bounds = pliers.stage_boundaries
    poses = pliers.part_poses[bounds].copy()
    poses[..., :3, 3] *= scale
    obj = _scaled(pliers.object, scale)
    found = contact_targets(obj, scale * vertices[bounds], segments, poses)
    assert found.flags.any()
    npcs = found.npcs[found.flags]
    assert npcs.min() >= -1e-9 and npcs.max() <= 1 + 1e-9
    for k, part in enumerate(obj.parts):
        mesh = trimesh.Trimesh(part.vertices, part.faces, process=False)
        points = found.positions[:, k][found.flags[:, k]]
        if not len(points):
            continue
        np.testing.assert_allclose(trimesh.proximity.closest_point(mesh, points)[1], 0, atol=1e-7)


def test_flags_come_from_the_tip_segments_distances(pliers, segments):
    vertices, _ = posed_hand(pliers)
    distances = tip_distances(pliers.object, vertices, segments, pliers.part_poses)
    frame, k, f = pliers.stage_boundaries[-1], 1, 1
    mesh = trimesh.Trimesh(pliers.object.parts[k].vertices, pliers.object.parts[k].faces)
    pose = pliers.part_poses[frame, k]
    local = (vertices[frame, segments[f]] - pose[:3, 3]) @ pose[:3, :3]
    inside = mesh.contains(local)
    unsigned = trimesh.proximity.closest_point(mesh, local)[1]
    expected = np.where(inside, -unsigned, unsigned).min()
    assert distances[frame, k, f] == pytest.approx(expected, abs=1e-6)
    rep = represent_motion(pliers, seed=0)
    assert np.all(rep.even_near[rep.even_contact])  # in contact is near


def test_surface_points_work_on_a_mesh_of_few_vertices():
    tetra = Part("body", np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]]),
                 np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))  # fmt: skip
    obj = ArticulatedObject("kettle", (tetra,))
    points = surface_condition(obj, seed=3, count=2000)
    assert points.shape == (1, 2000, 6)
    assert points[..., :3].min() >= 0 and points[..., :3].max() <= 1
    np.testing.assert_allclose(np.linalg.norm(points[..., 3:], axis=-1), 1.0)
    np.testing.assert_array_equal(points, surface_condition(obj, seed=3, count=2000))
    # Uniform by area: the slanted face (sqrt 3 times a right one's area) gets its share.
    slanted = np.isclose(np.abs(points[0, :, 3:]).sum(1), np.sqrt(3))
    assert 0.30 < slanted.mean() < 0.42  # sqrt(3) / (3 + sqrt(3)) = 0.366


# --------------------------------------------------------------------------- cams preprocess
runner = CliRunner()


@pytest.fixture(scope="module")
def folder(tmp_path_factory, pliers):
    root = tmp_path_factory.mktemp("motions")
    save_motion(pliers, root / "a.npz")
    save_motion(_moved(pliers, np.eye(3), np.array([0.1, 0.0, 0.0])), root / "b.npz")
    return root


def test_the_same_seed_gives_the_same_file(tmp_path, folder):
    for name, seed in (("one.npz", 0), ("two.npz", 0), ("three.npz", 1)):
        result = runner.invoke(
            app, ["preprocess", "--data", str(folder), "--out", str(tmp_path / name),
                  "--seed", str(seed), "--workers", "1"],
        )  # fmt: skip
        assert result.exit_code == 0, result.output
    assert (tmp_path / "one.npz").read_bytes() == (tmp_path / "two.npz").read_bytes()
    arrays, manifest = read_training_file(tmp_path / "one.npz")
    other, _ = read_training_file(tmp_path / "three.npz")
    assert not np.array_equal(arrays["random_times"], other["random_times"])
    assert manifest["category"] == "pliers" and len(manifest["sequences"]) == 2
    assert arrays["targets"].shape == (2, 3, 2, 5, 7)
    assert arrays["even_start"].shape == (2, 2, 2, 10, 5, 15)
    assert arrays["points"].shape == (1, 2, 2000, 6)  # one instance, its points once
    np.testing.assert_array_equal(arrays["instance"], [0, 0])


def test_preprocess_refuses_to_overwrite_and_describes(tmp_path, folder):
    out = tmp_path / "t.npz"
    out.write_bytes(b"keep")
    result = runner.invoke(app, ["preprocess", "--data", str(folder), "--out", str(out)])
    assert result.exit_code == 2 and "--force" in result.output
    assert out.read_bytes() == b"keep"
    result = runner.invoke(app, ["preprocess", "--data", str(folder), "--describe"])
    assert result.exit_code == 0 and "pliers" in result.output and "2" in result.output


def _fails(args, tmp_path):
    out = tmp_path / "out.npz"
    result = runner.invoke(app, ["preprocess", "--data", *args, "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert not out.exists() and not list(tmp_path.glob("*.tmp*"))
    return result.output


def test_an_empty_folder_is_refused(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "no motion files" in _fails([str(empty)], tmp_path)


def test_motions_of_mixed_categories_are_refused(tmp_path, folder, kettle):
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    save_motion(kettle, mixed / "k.npz")
    output = _fails([str(folder / "a.npz"), "--data", str(mixed / "k.npz")], tmp_path)
    assert "mix categories" in output
    out = tmp_path / "k.npz"
    args = ["preprocess", "--data", str(folder), "--data", str(mixed), "--out", str(out)]
    result = runner.invoke(app, [*args, "--category", "kettle"])
    assert result.exit_code == 0, result.output
    assert read_training_file(out)[1]["sequences"] == [{"file": "k.npz"}]
    # The progress is planned for the files of the category only, and each one reports.
    planned, done = [], []
    preprocess(find_motions([folder, mixed]), tmp_path / "k2.npz", workers=1, category="kettle",
               planned=planned.append, progress=done.append)  # fmt: skip
    assert planned == [1] and done == ["k.npz"]
    assert "no laptop motion" in _fails([str(mixed), "--category", "laptop"], tmp_path)


def test_a_motion_whose_hand_model_is_missing_is_refused(tmp_path, monkeypatch, pliers):
    monkeypatch.setenv("CAMS_MANO_DIR", str(tmp_path))  # holds no MANO file
    mano = dataclasses.replace(pliers, hand=HandSpec("mano", "right", np.zeros(10)))
    save_motion(mano, tmp_path / "m.npz")
    assert "mano hand, which is not available" in _fails([str(tmp_path / "m.npz")], tmp_path)


def test_an_unreadable_file_is_skipped_and_recorded(tmp_path, folder):
    data = tmp_path / "data"
    data.mkdir()
    (data / "a.npz").write_bytes((folder / "a.npz").read_bytes())
    (data / "broken.npz").write_bytes(b"not a zip")
    out = tmp_path / "t.npz"
    result = runner.invoke(app, ["preprocess", "--data", str(data), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "skipped broken.npz" in result.output
    _, manifest = read_training_file(out)
    assert [s["file"] for s in manifest["skipped"]] == ["broken.npz"]
    assert load_motion(data / "a.npz").frames > 0


# --------------------------------------------------------------------------- stages from motion
def test_stages_found_from_the_motion_are_the_labelled_ones(pliers, kettle, segments):
    for motion in (pliers, kettle):
        vertices, _ = posed_hand(motion)
        distances = tip_distances(motion.object, vertices, segments, motion.part_poses)
        found = stages_from_motion(motion.object, motion.part_poses, distances)
        labelled = motion.stage_boundaries
        assert len(found) == len(labelled), (found, labelled)
        # The grasp: contact starts a few frames before the object moves.
        assert labelled[1] - 6 <= found[1] <= labelled[1] + 1
        np.testing.assert_allclose(found[2:], labelled[2:], atol=1)


def test_stages_cut_two_movements_in_the_rest_between_them():
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    obj = ArticulatedObject("kettle", (Part("body", box.vertices, box.faces),))
    x = np.concatenate([np.zeros(10), np.linspace(0, 0.2, 20), np.full(11, 0.2),
                        np.linspace(0.2, 0.5, 20), np.full(5, 0.5)])  # fmt: skip
    poses = np.tile(np.eye(4), (len(x), 1, 1, 1))
    poses[:, 0, 0, 3] = x
    distances = np.full((len(x), 1, 5), 0.05)
    distances[7:, 0, 1] = 0.0  # the index touches from frame 7 on
    found = stages_from_motion(obj, poses, distances)
    np.testing.assert_array_equal(found, [0, 7, 35, len(x) - 1])  # rest: frames 29 to 41
    with pytest.raises(InvalidInputError, match="never moves"):
        stages_from_motion(obj, np.tile(np.eye(4), (20, 1, 1, 1)), distances[:20])


def test_preprocess_can_find_the_stages_itself(tmp_path, folder):
    out = tmp_path / "s.npz"
    args = ["preprocess", "--data", str(folder), "--out", str(out), "--stages", "motion"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    arrays, manifest = read_training_file(out)
    assert manifest["stages"] == ["approach", "movement 1"]
    assert manifest["parameters"]["stages"] == "motion"
    assert arrays["targets"].shape[1] == 3
