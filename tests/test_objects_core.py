"""Object model, URDF round trip, goal files and the eased object trajectory."""

import json

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from cams.errors import GoalError, InvalidInputError, ModelFileError
from cams.objects import (
    ArticulatedObject,
    Joint,
    Part,
    bezier_ease,
    load_goals,
    load_object,
    load_urdf,
    object_trajectory,
    parse_goals,
    write_goals,
    write_urdf,
)


def _pose(rotvec, xyz):
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    pose[:3, 3] = xyz
    return pose


@pytest.fixture(scope="module")
def three_part():
    """A base, a lid on a tilted hinge, and a flap on the lid: a chain of two revolute joints."""
    box = trimesh.creation.box
    base, lid, flap = box([0.3, 0.2, 0.02]), box([0.3, 0.2, 0.01]), box([0.1, 0.05, 0.01])
    hinge = Joint(
        "hinge",
        "revolute",
        "base",
        "lid",
        _pose([0.1, 0.2, 0.3], [0, 0.1, 0.01]),
        [1.0, 0.2, 0.0],
        -0.5,
        2.0,
    )
    flap_joint = Joint(
        "flap",
        "revolute",
        "lid",
        "flap",
        _pose([0.0, 0.0, 1.0], [0.05, 0, 0.01]),
        [0.0, 0.0, 1.0],
        0.0,
        1.0,
    )
    return ArticulatedObject(
        "laptop",
        (
            Part("base", base.vertices, base.faces),
            Part("lid", lid.vertices, lid.faces),
            Part("flap", flap.vertices, flap.faces),
        ),
        (hinge, flap_joint),
        root_pose=_pose([0.0, 0.0, 0.7], [0.5, -0.2, 0.01]),
        name="test_laptop",
    )


def test_urdf_round_trip_gives_the_same_part_poses(three_part, tmp_path):
    path = write_urdf(three_part, tmp_path / "out")
    loaded = load_urdf(path)
    assert loaded.category == "laptop" and loaded.part_names == three_part.part_names
    rng = np.random.default_rng(0)
    for _ in range(20):
        values = {"hinge": rng.uniform(-0.5, 2.0), "flap": rng.uniform(0, 1)}
        np.testing.assert_allclose(
            loaded.part_poses(values), three_part.part_poses(values), atol=1e-9
        )
    for a, b in zip(loaded.parts, three_part.parts, strict=True):
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.faces, b.faces)
    for a, b in zip(loaded.joints, three_part.joints, strict=True):
        assert (a.lower, a.upper) == (b.lower, b.upper)
    # And the STL form reloads too (float32 vertices, welded in their own order).
    stl = load_urdf(write_urdf(three_part, tmp_path / "stl", mesh_format="stl"))

    def rows(v):
        return v[np.lexsort(v.T)]

    np.testing.assert_allclose(
        rows(stl.parts[1].vertices), rows(three_part.parts[1].vertices), atol=1e-7
    )


def test_normalization_is_exactly_invertible(three_part):
    for part in three_part.parts:
        u = part.normalization.normalize(part.vertices)
        assert u.min() >= 0 and u.max() <= 1 and np.isclose(u.max(), 1)
        np.testing.assert_allclose(part.normalization.denormalize(u), part.vertices, atol=1e-15)


def test_a_single_mesh_file_is_a_resting_rigid_object(tmp_path):
    path = tmp_path / "thing.ply"
    trimesh.creation.icosphere(radius=0.05).export(path)
    obj = load_object(path, category="kettle")
    assert obj.category == "kettle" and len(obj.parts) == 1 and not obj.joints
    ((v, _),) = obj.world_meshes()
    assert v[:, 2].min() == pytest.approx(0, abs=1e-12)


@pytest.mark.parametrize(
    ("urdf", "error", "match"),
    [
        ("<robot", ModelFileError, "not a valid URDF"),
        (
            '<robot name="r"><cams category="laptop"/><link name="a"/></robot>',
            ModelFileError,
            "no mesh geometry",
        ),
        (
            '<robot name="r"><cams category="laptop"/><link name="a"><visual><geometry>'
            '<mesh filename="http://example.com/a.obj"/></geometry></visual></link></robot>',
            ModelFileError,
            "URL",
        ),
        (
            '<robot name="r"><cams category="laptop"/><link name="a"><visual><geometry>'
            '<mesh filename="../../etc/a.obj"/></geometry></visual></link></robot>',
            ModelFileError,
            "outside the URDF's folder",
        ),
        (
            '<robot name="r"><cams category="laptop"/><link name="a"><visual><geometry>'
            '<mesh filename="missing.obj"/></geometry></visual></link></robot>',
            FileNotFoundError,
            "no mesh file",
        ),
        (
            '<robot name="r"><cams category="toaster"/><link name="a"><visual><geometry>'
            '<mesh filename="a.obj"/></geometry></visual></link></robot>',
            InvalidInputError,
            "unknown category",
        ),
    ],
)
def test_bad_urdfs(tmp_path, urdf, error, match):
    trimesh.creation.box().export(tmp_path / "a.obj")
    (tmp_path / "bad.urdf").write_text(urdf)
    with pytest.raises(error, match=match):
        load_urdf(tmp_path / "bad.urdf")


def _goals(**changes):
    data = {
        "format": "cams-goals",
        "version": 1,
        "category": "laptop",
        "start": {"joints": {"hinge": 0.0, "flap": 0.0}},
        "stages": [
            {"name": "approach", "frames": 10, "end": {}},
            {
                "name": "open",
                "frames": 20,
                "end": {
                    "joints": {"hinge": 1.5},
                    "root_pose": {"position": [0.6, 0, 0.01], "axis_angle": [0, 0, 1.2]},
                },
            },
            {"name": "flip", "frames": 15, "end": {"joints": {"flap": 0.8}}},
        ],
    }
    data.update(changes)
    return data


def test_a_goal_file_round_trips(three_part, tmp_path):
    goals = parse_goals(_goals(), three_part)
    assert goals.total_frames == 46 and list(goals.stage_boundaries) == [0, 10, 30, 45]
    assert goals.stages[2].end.joints == {"hinge": 1.5, "flap": 0.8}  # inherited + set
    write_goals(goals, tmp_path / "g.json")
    again = load_goals(tmp_path / "g.json", three_part)
    for a, b in zip(again.stages, goals.stages, strict=True):
        assert a.name == b.name and a.frames == b.frames and a.end.joints == b.end.joints
        np.testing.assert_allclose(a.end.root_pose, b.end.root_pose, atol=1e-12)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (
            {"stages": [{"name": "x", "frames": 5, "end": {"joints": {"lid": 1.0}}}]},
            "unknown joint 'lid'",
        ),
        (
            {"stages": [{"name": "x", "frames": 5, "end": {"joints": {"hinge": 3.0}}}]},
            r"'hinge' = 3.0 is outside its limits \[-0.5, 2\]",
        ),
        ({"stages": [{"name": "x", "frames": 0}]}, "frames must be a positive integer"),
        ({"stages": [{"name": "x", "frames": -3}]}, "frames must be a positive integer"),
        ({"stages": [{"name": "x", "frames": 2.5}]}, "frames must be a positive integer"),
        ({"stages": []}, "stages must be a non-empty list"),
        ({"category": "bucket"}, "the goals are for a bucket, but the object is a laptop"),
        ({"version": 7}, "version 7 is not supported"),
        ({"part_poses": [[[0] * 6] * 2] * 4}, r"has 2 parts per transition, but the object has 3"),
    ],
)
def test_bad_goals_get_one_clear_message_each(three_part, change, match):
    with pytest.raises(GoalError, match=match):
        parse_goals(_goals(**change), three_part)


def test_every_problem_is_reported_at_once(three_part):
    bad = _goals(stages=[{"name": "a", "frames": 0, "end": {"joints": {"nope": 1, "hinge": 9}}}])
    with pytest.raises(GoalError) as info:
        parse_goals(bad, three_part)
    assert len(info.value.problems) == 3


def test_part_poses_form(three_part):
    def six_d(values, root=None):
        poses = three_part.part_poses(values, root)
        return [[*Rotation.from_matrix(p[:3, :3]).as_rotvec(), *p[:3, 3]] for p in poses]

    transitions = [six_d({"hinge": 0.0}), six_d({"hinge": 1.2, "flap": 0.3})]
    goals = parse_goals(
        {"stages": [{"name": "open", "frames": 5}], "part_poses": transitions}, three_part
    )
    assert goals.stages[0].end.joints["hinge"] == pytest.approx(1.2, abs=1e-9)
    assert goals.stages[0].end.joints["flap"] == pytest.approx(0.3, abs=1e-9)
    broken = [row[:] for row in transitions[1]]
    broken[1][3] += 0.01  # the lid moved off its hinge by 1 cm
    with pytest.raises(GoalError, match="breaks joint 'hinge'"):
        parse_goals(
            {"stages": [{"name": "open", "frames": 5}], "part_poses": [transitions[0], broken]},
            three_part,
        )


def test_malformed_goal_files(three_part, tmp_path):
    (tmp_path / "g.json").write_text("{not json")
    with pytest.raises(GoalError, match="not valid JSON"):
        load_goals(tmp_path / "g.json", three_part)
    with pytest.raises(FileNotFoundError):
        load_goals(tmp_path / "none.json", three_part)


def test_the_ease_curve():
    t = np.linspace(0, 1, 2001)
    y = bezier_ease(t)
    assert y[0] == 0 and y[-1] == pytest.approx(1, abs=1e-12)
    assert np.all(np.diff(y) >= 0)
    np.testing.assert_allclose(bezier_ease(0.5), 0.5, atol=1e-12)  # symmetric control points
    h = 1e-6
    assert bezier_ease(h) / h < 1e-3 and (1 - bezier_ease(1 - h)) / h < 1e-3  # zero velocity


def test_the_trajectory_hits_every_goal_and_eases(three_part):
    goals = parse_goals(_goals(), three_part)
    traj = object_trajectory(three_part, goals)
    assert traj.frames == goals.total_frames and traj.part_poses.shape == (46, 3, 4, 4)
    states = [goals.start, *(s.end for s in goals.stages)]
    for frame, state in zip(goals.stage_boundaries, states, strict=True):
        np.testing.assert_array_equal(
            traj.part_poses[frame], three_part.part_poses(state.joints, state.root_pose)
        )
    for k in range(len(goals.stages)):
        lo, hi = goals.stage_boundaries[k], goals.stage_boundaries[k + 1]
        for j in range(traj.joint_values.shape[1]):
            segment = traj.joint_values[lo : hi + 1, j]
            steps = np.diff(segment)
            assert np.all(steps >= -1e-12) or np.all(steps <= 1e-12)  # monotone within a stage
            if abs(segment[-1] - segment[0]) > 0:
                # Velocity at the stage's ends is far below the mean velocity.
                mean = abs(segment[-1] - segment[0]) / (hi - lo)
                assert abs(steps[0]) < 0.2 * mean and abs(steps[-1]) < 0.2 * mean
    rotations = traj.part_poses[..., :3, :3]
    eye = np.broadcast_to(np.eye(3), rotations.shape)
    np.testing.assert_allclose(np.swapaxes(rotations, -1, -2) @ rotations, eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0, atol=1e-12)
    # The root's rotation follows the geodesic: its angle to the start grows monotonically.
    lo, hi = goals.stage_boundaries[1], goals.stage_boundaries[2]
    r0 = traj.root_poses[lo, :3, :3]
    angles = [
        np.linalg.norm(Rotation.from_matrix(r0.T @ r[:3, :3]).as_rotvec())
        for r in traj.root_poses[lo : hi + 1]
    ]
    assert np.all(np.diff(angles) >= -1e-12)


def test_goal_json_is_human_writable(three_part, tmp_path):
    text = json.dumps({"stages": [{"name": "open", "frames": 3, "end": {"joints": {"hinge": 1}}}]})
    (tmp_path / "g.json").write_text(text)
    goals = load_goals(tmp_path / "g.json", three_part)
    assert goals.start.joints["hinge"] == 0 and goals.stages[0].end.joints["hinge"] == 1
