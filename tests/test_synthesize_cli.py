"""`cams synthesize`: its outputs (motion file, GLB, PNG, GIF) and its answers to bad input.

The GLB is read back with pygltflib (an independent glTF reader) and trimesh; its animation
must have one key per frame and the parts' keys must be their poses.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cams.motion import load_motion
from cli.main import app

ROOT = Path(__file__).resolve().parents[1]


def _cams(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def synthesized(tmp_path_factory):
    out = tmp_path_factory.mktemp("synthesized")
    result = _cams("synthesize", "--effort", "0.05", "--out", out, "--score")
    assert result.exit_code == 0, result.output
    return out, result.output


def test_the_default_run_writes_every_output_and_scores_it(synthesized):
    out, printed = synthesized
    names = sorted(p.name for p in out.iterdir())
    stem = "laptop-392026-cams-s0"
    assert names == [f"{stem}.{ext}" for ext in ("gif", "glb", "npz", "png")]
    assert "Pen" in printed and "Art" in printed
    motion = load_motion(out / f"{stem}.npz")
    assert motion.method == "cams" and motion.object.category == "laptop"
    from PIL import Image

    with Image.open(out / f"{stem}.gif") as gif:
        assert gif.n_frames > 10
    with Image.open(out / f"{stem}.png") as png:
        assert png.width > 5 * png.height


def test_the_glb_plays_the_motion(synthesized):
    import pygltflib
    import trimesh
    from scipy.spatial.transform import Rotation

    out, _ = synthesized
    motion = load_motion(out / "laptop-392026-cams-s0.npz")
    gltf = pygltflib.GLTF2().load(str(out / "laptop-392026-cams-s0.glb"))
    (animation,) = gltf.animations
    times = gltf.accessors[animation.samplers[0].input]
    assert times.count == motion.frames
    assert times.max[0] == pytest.approx((motion.frames - 1) / 30.0)
    hand = gltf.meshes[0]
    assert len(hand.primitives[0].targets) == motion.frames
    blob = gltf.binary_blob()

    def read(index, width):
        accessor = gltf.accessors[index]
        view = gltf.bufferViews[accessor.bufferView]
        data = np.frombuffer(blob, np.float32, accessor.count * width, view.byteOffset)
        return data.reshape(accessor.count, width)

    names = [gltf.nodes[c.target.node].name for c in animation.channels]
    for k, part in enumerate(motion.object.parts):
        channels = [c for c in animation.channels if gltf.nodes[c.target.node].name == part.name]
        assert {c.target.path for c in channels} == {"translation", "rotation"}, names
        for channel in channels:
            values = read(animation.samplers[channel.sampler].output, 4 if channel.target.path ==
                          "rotation" else 3)  # fmt: skip
            if channel.target.path == "translation":
                np.testing.assert_allclose(values, motion.part_poses[:, k, :3, 3], atol=1e-5)
            else:
                matrices = Rotation.from_quat(values).as_matrix()
                np.testing.assert_allclose(matrices, motion.part_poses[:, k, :3, :3], atol=1e-5)
    scene = trimesh.load(out / "laptop-392026-cams-s0.glb")
    assert len(scene.geometry) == 1 + len(motion.object.parts)


def test_the_same_seed_gives_the_same_motion(synthesized, tmp_path):
    out, _ = synthesized
    result = _cams("synthesize", "--effort", "0.05", "--out", tmp_path, "--no-preview")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["laptop-392026-cams-s0.npz"]
    a = load_motion(out / "laptop-392026-cams-s0.npz")
    b = load_motion(tmp_path / "laptop-392026-cams-s0.npz")
    np.testing.assert_array_equal(a.hand_pose, b.hand_pose)


def _urdf_without_its_mesh(tmp_path):
    urdf = tmp_path / "broken.urdf"
    urdf.write_text(
        '<robot name="laptop"><link name="base"><visual><geometry>'
        '<mesh filename="missing.stl"/></geometry></visual></link></robot>'
    )
    return urdf


def _bad_cases(tmp_path):
    outside = tmp_path / "outside.json"
    goals = json.loads((ROOT / "cams" / "data" / "goals" / "laptop.json").read_text())
    goals["stages"][1]["end"] = {"joints": {"lid_hinge": 7.0}}
    outside.write_text(json.dumps(goals))
    nan_hand = tmp_path / "nan.json"
    nan_hand.write_text(json.dumps({"pose": [float("nan")] * 48, "wrist": [0, 0, 0]}))
    bent = tmp_path / "bent.json"
    pose = [0.0] * 48
    pose[3:6] = [0.0, 0.0, -1.5]
    bent.write_text(json.dumps({"pose": pose, "wrist": [0, 0, 0.3]}))
    blocked = tmp_path / "blocked"
    blocked.write_text("a file where --out wants a folder")
    from cams.planner.checkpoint import pretrained_dir

    return {
        "missing mesh": ([_urdf_without_its_mesh(tmp_path), "--category", "laptop"], "missing"),
        "goal outside the limits": (["laptop:392026", "--goals", outside], "lid_hinge"),
        "another category's planner": (
            ["laptop:392026", "--checkpoint", pretrained_dir() / "pliers.json"],
            "pliers",
        ),
        "NaN start hand": (["--start-hand", nan_hand], "NaN"),
        "start hand outside the limits": (["--start-hand", bent], "limits"),
        "unwritable out": (["--out", blocked / "inside"], "cannot write"),
        "unknown method": (["--method", "graspnet"], "method"),
    }


@pytest.mark.parametrize(
    "case",
    [
        "missing mesh",
        "goal outside the limits",
        "another category's planner",
        "NaN start hand",
        "start hand outside the limits",
        "unwritable out",
        "unknown method",
    ],
)
def test_bad_input_is_one_sentence_and_exit_2(tmp_path, case):
    args, word = _bad_cases(tmp_path)[case]
    out = tmp_path / "out"
    if "--out" not in args:
        args = [*args, "--out", out]
    result = _cams("synthesize", *args, "--effort", "0.01")
    assert result.exit_code == 2, result.output
    assert word.lower() in result.output.lower()
    assert "Traceback" not in result.output
    if out.exists():
        assert not any(out.iterdir())  # nothing half-written


@pytest.mark.parametrize(
    ("document", "word"),
    [
        ("{}", "non-empty list"),
        ("[]", "non-empty list"),
        ('[{"goals": "g.json"}]', "'object'"),
        ('[{"object": "laptop", "sample": 2}]', "unknown keys"),
        ('[{"object": "laptop", "samples": 0}]', "samples"),
        ('[{"object": "laptop", "seed": "one"}]', "seed"),
        ('[{"object": 3}]', "text"),
        ("[{", "not JSON"),
    ],
)
def test_bad_batch_files_are_one_sentence(tmp_path, document, word):
    batch = tmp_path / "batch.json"
    batch.write_text(document)
    result = _cams("synthesize", "--batch", batch, "--out", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert word in result.output and "Traceback" not in result.output


def test_batch_paths_are_read_from_the_batch_files_folder(tmp_path):
    from cams.synthesis.requests import read_batch

    (tmp_path / "goals.json").write_text("{}")
    (tmp_path / "batch.json").write_text(
        json.dumps([{"object": "laptop:3", "goals": "goals.json", "samples": 2}])
    )
    (request,) = read_batch(tmp_path / "batch.json")
    assert request.goals == str(tmp_path / "goals.json") and request.samples == 2
    assert request.stem == "laptop-3"


def test_mano_without_a_mano_planner_is_refused(tmp_path):
    result = _cams("synthesize", "--hand", "mano", "--out", tmp_path, "--effort", "0.01")
    assert result.exit_code == 2, result.output
    assert "builtin" in result.output
