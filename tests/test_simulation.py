"""The MuJoCo replay (cams.simulation) on cases whose outcome physics decides: a box lifted by
two opposed fingertips follows, by one it stays; a lid pushed up from under its front edge
opens, pressed from above it does not; an object the hand never reaches stays put."""

import json
import sys
from typing import Any

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("coacd")

from typer.testing import CliRunner

from cams.errors import InvalidMeshError
from cams.objects.examples import example_goal_document
from cams.objects.generators import generate
from cams.objects.goals import parse_goals
from cams.objects.model import ArticulatedObject, Part
from cams.objects.trajectory import ObjectTrajectory, object_trajectory
from cams.simulation import (
    DrivenBodies,
    SimResult,
    SimSettings,
    SimulationUnavailableError,
    hand_bodies,
    simulate,
)
from cams.simulation.decompose import cache_folder, convex_pieces

BOX_FACES = np.array(
    [
        *([0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1]),
        *([2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]),
    ]
)


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CAMS_CACHE_DIR", str(tmp_path / "cache"))


def _box(half: list[float]) -> np.ndarray:
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return corners * np.asarray(half, dtype=np.float64)


def _at(position: list[float], rotation: np.ndarray | None = None) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = position
    if rotation is not None:
        pose[:3, :3] = rotation
    return pose


#: A 6 cm cube resting on the table, lifted 10 cm after 20 still frames.
FRAMES = 61
LIFT = np.concatenate([np.zeros(20), np.linspace(0.0, 0.1, FRAMES - 20)])
CUBE = ArticulatedObject("kettle", (Part("box", _box([0.03] * 3), BOX_FACES),))
STAGES = np.array([0, 20, FRAMES - 1])
TIP = _box([0.008] * 3)


def _lifted() -> np.ndarray:
    return np.stack([_at([0, 0, 0.03 + z]) for z in LIFT])[:, None]


def _fingertips(sides: tuple[int, ...], squeeze: float = 0.001) -> DrivenBodies:
    """Fingertip cubes on the cube's +-x faces, ``squeeze`` inside them, rising with the lift."""
    paths = [
        np.stack([_at([side * (0.03 + 0.008 - squeeze), 0, 0.03 + z]) for z in LIFT])
        for side in sides
    ]
    return DrivenBodies(tuple(TIP for _ in sides), np.stack(paths, axis=1))


def _cube_replay(driven: DrivenBodies, planned: np.ndarray) -> SimResult:
    return simulate(CUBE, planned, np.zeros((FRAMES, 0)), (), STAGES, driven, SimSettings())


def test_two_opposed_fingertips_lift_the_box_and_one_does_not():
    held = _cube_replay(_fingertips((-1, 1)), _lifted())
    assert held.success
    assert held.joint_errors == () and held.max_joint_error is None  # rigid: no joint
    assert held.part_poses[-1, 0, 2, 3] > 0.03 + 0.08  # it rose with the fingers
    alone = _cube_replay(_fingertips((1,)), _lifted())
    assert not alone.success
    assert alone.part_poses[-1, 0, 2, 3] < 0.04  # it stayed on the table (pushed aside)


def test_an_object_the_hand_never_reaches_stays_put():
    far = DrivenBodies((TIP,), np.tile(_at([1.0, 1.0, 1.0]), (FRAMES, 1, 1, 1)))
    resting = np.repeat(_lifted()[:1], FRAMES, axis=0)
    still = _cube_replay(far, resting)
    assert still.success  # a task that leaves the object where it is: done
    assert still.approach_displacement < 1e-3
    assert max(still.root_position_errors) < 1e-3
    moving = _cube_replay(far, _lifted())
    assert not moving.success  # a task that lifts it: not done by a hand far away
    assert moving.root_position_errors[-1] == pytest.approx(0.1, abs=2e-3)


def _laptop() -> tuple[ArticulatedObject, ObjectTrajectory]:
    """Laptop seed 4 (its lid overhangs the base by 5.8 mm) and its example opening."""
    obj = generate("laptop", 4)
    return obj, object_trajectory(obj, parse_goals(example_goal_document("laptop"), obj))


def _laptop_motion(pose: np.ndarray, wrist: np.ndarray, method: str = "unknown") -> Any:
    """The built-in hand along ``pose`` (T, 48) and ``wrist`` (T, 3), with :func:`_laptop`."""
    from cams.motion import HandSpec, Motion

    obj, trajectory = _laptop()
    return Motion(
        HandSpec("builtin", "right", np.zeros(1)),
        pose,
        wrist,
        obj,
        trajectory.part_poses,
        trajectory.joint_values,
        trajectory.joint_names,
        trajectory.stage_boundaries,
        trajectory.stage_names,
        method=method,
    )


def _laptop_replay(from_above: bool) -> tuple[SimResult, ObjectTrajectory]:
    """A fingertip cube riding with the lid's intended opening, under its front lip (pushing it
    up) or on top of its front (pressing it shut)."""
    obj, trajectory = _laptop()
    poses = trajectory.part_poses
    lid = obj.parts[obj.part_names.index("lid")]
    world = lid.vertices @ poses[0, 1, :3, :3].T + poses[0, 1, :3, 3]
    front = world[:, 1].min()
    lip = world[world[:, 1] < front + 0.003]
    half = 0.007
    if from_above:
        start = _at([0.0, front + 0.010, lip[:, 2].max() + half - 0.0005])
    else:  # under the overhang, 3 mm in from the lid's front, clear of the base's front face
        start = _at([0.0, front + 0.003 - half, lip[:, 2].min() - half + 0.0005])
    riding = poses[:, 1] @ np.linalg.inv(poses[0, 1]) @ start
    driven = DrivenBodies((_box([half] * 3),), riding[:, None])
    result = simulate(
        obj,
        poses,
        trajectory.joint_values,
        trajectory.joint_names,
        trajectory.stage_boundaries,
        driven,
        SimSettings(),
    )
    return result, trajectory


def test_a_lid_pushed_up_from_under_its_front_edge_opens():
    result, trajectory = _laptop_replay(from_above=False)
    assert result.success
    assert result.joint_values[-1, 0] > 0.9 * trajectory.joint_values[-1, 0]


def test_a_lid_pressed_from_above_stays_shut():
    result, _ = _laptop_replay(from_above=True)
    assert not result.success
    assert abs(result.joint_values[-1, 0]) < 0.05


def test_the_hand_segments_wrap_the_hand():
    """Each driven segment's hull, posed at the grasp frame, holds the vertices it was made of
    (within float error): the simulated hand is where the skinned one is."""
    import torch
    from scipy.spatial import Delaunay

    from cams.hand import create_hand_model
    from cams.motion import hand_segment_poses

    _, trajectory = _laptop()
    frames = trajectory.part_poses.shape[0]
    rng = np.random.default_rng(0)
    pose = np.zeros((frames, 48))
    pose[:, 3:] = rng.uniform(0.0, 0.3, size=(frames, 45))
    wrist = np.tile([0.0, -0.3, 0.3], (frames, 1))
    motion = _laptop_motion(pose, wrist)
    bodies = hand_bodies(motion)
    _, vertices = hand_segment_poses(motion)
    segment = create_hand_model(dtype=torch.float64).vertex_segment.numpy()
    grasp = int(motion.stage_boundaries[1])
    assert len(bodies.hulls) == 16
    for k, hull in enumerate(bodies.hulls):
        world = hull @ bodies.poses[grasp, k, :3, :3].T + bodies.poses[grasp, k, :3, 3]
        inside = Delaunay(world).find_simplex(vertices[grasp, segment == k], tol=1e-9)
        assert np.all(inside >= 0)


def test_pieces_are_cached_by_mesh(monkeypatch):
    import coacd

    first = convex_pieces(_box([0.02, 0.03, 0.04]), BOX_FACES)
    (entry,) = cache_folder().glob("*.npz")

    def no_second_run(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("the cached decomposition was computed again")

    with monkeypatch.context() as patch:
        patch.setattr(coacd, "run_coacd", no_second_run)
        again = convex_pieces(_box([0.02, 0.03, 0.04]), BOX_FACES)
    assert len(again) == len(first)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
    corners = np.concatenate(first)
    np.testing.assert_allclose(corners.min(axis=0), [-0.02, -0.03, -0.04], atol=2e-3)
    np.testing.assert_allclose(corners.max(axis=0), [0.02, 0.03, 0.04], atol=2e-3)
    entry.write_bytes(b"not a zip file")  # a damaged entry is made again, not a crash
    remade = convex_pieces(_box([0.02, 0.03, 0.04]), BOX_FACES)
    assert len(remade) == len(first)


def test_a_flat_part_cannot_be_decomposed():
    flat = _box([0.05, 0.05, 0.0])
    with pytest.raises(InvalidMeshError, match="cannot be decomposed into convex pieces"):
        convex_pieces(flat, BOX_FACES, "part 'sheet'")


def test_a_missing_simulator_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco then fails
    with pytest.raises(SimulationUnavailableError, match=r"pip install 'cams\[sim\]'"):
        _cube_replay(_fingertips((-1, 1)), _lifted())


def _away_motion() -> tuple[Any, ObjectTrajectory]:
    """A laptop's opening with the hand 40 cm off: the lid cannot follow."""

    _, trajectory = _laptop()
    frames = trajectory.part_poses.shape[0]
    wrist = np.tile([0.0, -0.4, 0.4], (frames, 1))
    return _laptop_motion(np.zeros((frames, 48)), wrist, "away"), trajectory


def test_score_sim_adds_the_replay_to_the_table_and_json(tmp_path, monkeypatch):
    from cams.motion import save_motion
    from cli.main import app

    motion, trajectory = _away_motion()
    save_motion(motion, tmp_path / "away.npz")
    runner = CliRunner()
    out = tmp_path / "scores.json"
    result = runner.invoke(app, ["score", "--sim", str(tmp_path / "away.npz"), "--json", str(out)])
    assert result.exit_code == 0, result.output
    assert "Sim" in result.output
    report = json.loads(out.read_text())
    assert report["overall"]["away"]["sim_success"] == 0.0
    replay = report["per_file"][0]["sim"]
    assert replay["success"] is False
    assert replay["joint_errors"][-1] == pytest.approx(trajectory.joint_values[-1, 0], abs=0.05)
    monkeypatch.setitem(sys.modules, "mujoco", None)
    missing = runner.invoke(app, ["score", "--sim", str(tmp_path / "away.npz")])
    assert missing.exit_code == 2
    assert "pip install 'cams[sim]'" in missing.output
    assert "Traceback" not in missing.output


def test_cams_sim_writes_the_replay_with_the_object_as_simulated(tmp_path):
    from cams.motion import load_motion, save_motion
    from cli.main import app

    motion, _ = _away_motion()
    save_motion(motion, tmp_path / "away.npz")
    runner = CliRunner()
    out, video = tmp_path / "replay.npz", tmp_path / "replay.gif"
    result = runner.invoke(
        app, ["sim", str(tmp_path / "away.npz"), "--out", str(out), "--video", str(video)]
    )
    assert result.exit_code == 0, result.output
    assert "failure" in result.output and "open" in result.output
    replay = load_motion(out)
    assert replay.method == "away+sim"
    np.testing.assert_array_equal(replay.hand_pose, motion.hand_pose)
    assert np.abs(replay.joint_values).max() < 0.05  # the lid stayed shut
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert video.read_bytes()[:6] == b"GIF89a"
    wrong = runner.invoke(
        app, ["sim", str(tmp_path / "away.npz"), "--video", str(tmp_path / "a.mp4")]
    )
    assert wrong.exit_code == 2
    assert "must end in .gif" in wrong.output
