"""The motion file format and ``cams score``: round trips, bad files, the JSON report."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from typer.testing import CliRunner

from cams.errors import MotionFileError
from cams.motion import HandSpec, Motion, load_motion, save_motion
from cams.objects import ArticulatedObject, Joint, Part
from cli.main import app

runner = CliRunner(env={"COLUMNS": "200"})  # the paper-style table is wide


def _laptop():
    base, lid = trimesh.creation.box([0.3, 0.24, 0.02]), trimesh.creation.box([0.3, 0.24, 0.01])
    origin = np.eye(4)
    origin[:3, 3] = [0.0, 0.12, 0.0105]
    joint = Joint("lid_hinge", "revolute", "base", "lid", origin, [-1.0, 0, 0], 0.0, 2.0)
    root = np.eye(4)
    root[2, 3] = 0.01
    lid_v = lid.vertices + np.array([0.0, -0.12, 0.005])
    return ArticulatedObject(
        "laptop",
        (Part("base", base.vertices, base.faces), Part("lid", lid_v, lid.faces)),
        (joint,),
        root_pose=root,
        name="box_laptop",
    )


def _motion(method="CAMS", frames=8, z=0.2, obj=None):
    obj = obj or _laptop()
    q = np.linspace(0.0, 0.6, frames)[:, None] if obj.joints else np.zeros((frames, 0))
    names = tuple(j.name for j in obj.revolute_joints)
    poses = np.stack([obj.part_poses(dict(zip(names, v, strict=True))) for v in q])
    wrist = np.tile([0.1, -0.05, z], (frames, 1))
    return Motion(
        hand=HandSpec("builtin", "right", np.zeros(1)),
        hand_pose=np.zeros((frames, 48)),
        wrist=wrist,
        object=obj,
        part_poses=poses,
        joint_values=q,
        joint_names=names,
        stage_boundaries=np.array([0, frames // 2, frames - 1]),
        stage_names=("approach", "open"),
        method=method,
        seed=0,
        cams_version="0.1.0",
    )


def test_a_motion_round_trips_exactly(tmp_path):
    motion = _motion()
    save_motion(motion, tmp_path / "m.npz")
    again = load_motion(tmp_path / "m.npz")
    for key in ("hand_pose", "wrist", "part_poses", "joint_values", "stage_boundaries"):
        np.testing.assert_array_equal(getattr(again, key), getattr(motion, key))
    assert again.joint_names == motion.joint_names and again.method == "CAMS"
    for a, b in zip(again.object.parts, motion.object.parts, strict=True):
        np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(
        again.object.part_poses({"lid_hinge": 0.3}), motion.object.part_poses({"lid_hinge": 0.3})
    )


def _rewrite(path, **changes):
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    for key, value in changes.items():
        if value is None:
            del arrays[key]
        else:
            arrays[key] = value
    np.savez(path, **arrays)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"version": np.array(9)}, "version 9; this CAMS reads version 1"),
        ({"format": np.array("something")}, "not a CAMS motion file"),
        ({"wrist": None}, r"lacks the arrays \['wrist'\]"),
        ({"wrist": np.zeros((5, 3))}, r"wrist has shape \(5, 3\), expected \(8, 3\)"),
        ({"hand_pose": np.full((8, 48), np.nan)}, "hand_pose holds NaN"),
        ({"hand_model": np.array("robot")}, "unknown hand"),
    ],
)
def test_bad_motion_files_get_one_clear_message(tmp_path, changes, match):
    path = tmp_path / "m.npz"
    save_motion(_motion(), path)
    _rewrite(path, **changes)
    with pytest.raises(MotionFileError, match=match):
        load_motion(path)


def test_garbage_is_not_a_motion(tmp_path):
    (tmp_path / "m.npz").write_bytes(b"not a zip")
    with pytest.raises(MotionFileError, match="not a readable"):
        load_motion(tmp_path / "m.npz")
    with pytest.raises(FileNotFoundError):
        load_motion(tmp_path / "none.npz")


def test_score_prints_the_table_and_writes_the_json(tmp_path):
    box = trimesh.creation.box([0.1, 0.1, 0.1])
    root = np.eye(4)
    root[2, 3] = 0.05
    kettle = ArticulatedObject("kettle", (Part("body", box.vertices, box.faces),), root_pose=root)
    for k, method in enumerate(("GT", "CAMS", "CAMS")):
        save_motion(_motion(method, z=0.02 + 0.01 * k), tmp_path / f"laptop_{k}.npz")
    save_motion(_motion("CAMS", obj=kettle), tmp_path / "kettle.npz")
    report_path = tmp_path / "out" / "scores.json"
    result = runner.invoke(
        app, ["score", str(tmp_path), "--json", str(report_path), "--workers", "1"]
    )
    assert result.exit_code == 0, result.output
    assert "laptop" in result.stdout and "kettle" in result.stdout and "Overall" in result.stdout
    report = json.loads(report_path.read_text())
    assert set(report) == {"overall", "per_category", "per_file", "errors"}
    assert set(report["overall"]) == {"CAMS", "GT"}
    assert report["overall"]["CAMS"]["sequences"] == 3
    assert set(report["overall"]["CAMS"]) == {"pen_percent", "mov", "art", "sequences"}
    assert report["per_category"]["kettle"]["CAMS"]["art"] is None  # rigid: N/A, not 1
    assert isinstance(report["per_category"]["laptop"]["CAMS"]["art"], float)
    row = report["per_file"][0]
    assert set(row) == {
        "file",
        "method",
        "category",
        "pen_percent",
        "mov",
        "art",
        "max_depth_mm",
        "contact_ratio",
    }
    assert report["errors"] == []
    # Same seed, same numbers; two worker processes give the same too.
    # More workers than cores or files: capped, with a note; the same numbers.
    again = tmp_path / "again.json"
    result = runner.invoke(app, ["score", str(tmp_path), "--json", str(again), "--workers", "64"])
    assert result.exit_code == 0, result.output
    assert "not 64: one per core at most" in result.stderr
    assert json.loads(again.read_text())["overall"] == report["overall"]


def test_a_bad_file_is_reported_and_the_others_still_scored(tmp_path):
    save_motion(_motion(), tmp_path / "good.npz")
    save_motion(_motion(), tmp_path / "bad.npz")
    _rewrite(tmp_path / "bad.npz", version=np.array(2))
    (tmp_path / "junk.npz").write_bytes(b"junk")
    result = runner.invoke(
        app, ["score", str(tmp_path), "--json", str(tmp_path / "r.json"), "--workers", "1"]
    )
    assert result.exit_code == 2
    report = json.loads((tmp_path / "r.json").read_text())
    assert len(report["per_file"]) == 1 and len(report["errors"]) == 2
    messages = " ".join(e["message"] for e in report["errors"])
    assert "version 2" in messages and "not a readable" in messages
    assert "Traceback" not in result.output


# --------------------------------------------------------------------------- hostile input
def _leftovers(folder):
    return [p.name for p in folder.rglob("*") if p.name.endswith(".tmp")]


def test_every_failing_file_is_reported_by_name_and_the_rest_scored(tmp_path):
    import zipfile

    save_motion(_motion(), tmp_path / "good.npz")
    hostile = {
        "string_version": {"version": np.array("1")},
        "array_version": {"version": np.array([1, 1])},
        "zero_d_pose": {"hand_pose": np.array(0.0)},
        "short_limits": {"object_joint_limits": np.zeros((1, 1))},
        "robot": {"object_category": np.array("robot")},
    }
    for name, changes in hostile.items():
        save_motion(_motion(), tmp_path / f"{name}.npz")
        _rewrite(tmp_path / f"{name}.npz", **changes)
    with zipfile.ZipFile(tmp_path / "raw_member.npz", "w") as archive:
        archive.writestr("format.npy", b"\x00" * 64)
    result = runner.invoke(
        app, ["score", str(tmp_path), "--json", str(tmp_path / "r.json"), "--workers", "1"]
    )
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output and "CAMS" in result.stdout
    report = json.loads((tmp_path / "r.json").read_text())
    assert [row["file"] for row in report["per_file"]] == [str(tmp_path / "good.npz")]
    failed = {Path(e["file"]).stem: e["message"] for e in report["errors"]}
    assert failed.keys() == {*hostile, "raw_member"}
    for stem, message in failed.items():
        assert str(tmp_path / f"{stem}.npz") in message, message  # every message names its file
        assert message in result.stderr


def test_nothing_to_score_is_an_error(tmp_path):
    (tmp_path / "empty").mkdir()
    result = runner.invoke(app, ["score", str(tmp_path / "empty")])
    assert result.exit_code == 2
    assert "holds no motion files" in result.stderr and "nothing to score" in result.stderr
    # An empty folder beside real files: the files are scored, the folder reported.
    save_motion(_motion(), tmp_path / "m.npz")
    result = runner.invoke(
        app, ["score", str(tmp_path / "empty"), str(tmp_path / "m.npz"), "--workers", "1"]
    )
    assert result.exit_code == 2 and "CAMS" in result.stdout
    assert "empty holds no motion files" in result.stderr


def test_a_file_named_twice_counts_once(tmp_path):
    folder = tmp_path / "motions"
    folder.mkdir()
    save_motion(_motion(), folder / "m.npz")
    (tmp_path / "link.npz").symlink_to(folder / "m.npz")
    spellings = [
        str(folder),
        str(folder / "m.npz"),
        f"{folder}/./m.npz",
        f"{folder}/../motions/m.npz",
        str(tmp_path / "link.npz"),
    ]
    report_path = tmp_path / "r.json"
    result = runner.invoke(app, ["score", *spellings, "--json", str(report_path), "--workers", "1"])
    assert result.exit_code == 0, result.output
    report = json.loads(report_path.read_text())
    assert report["overall"]["CAMS"]["sequences"] == 1
    assert [row["file"] for row in report["per_file"]] == [str(folder / "m.npz")]


def test_a_json_path_that_cannot_be_written_is_one_sentence(tmp_path):
    save_motion(_motion(), tmp_path / "m.npz")
    (tmp_path / "taken").mkdir()
    places = {
        tmp_path / "taken": "it is a folder",
        Path("/proc/cams-scores.json"): "cannot write",  # a read-only place, even for root
    }
    if os.geteuid() != 0:  # root writes through a read-only mode
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        places[locked / "r.json"] = "Permission denied"
    for place, reason in places.items():
        result = runner.invoke(
            app, ["score", str(tmp_path / "m.npz"), "--json", str(place), "--workers", "1"]
        )
        assert result.exit_code == 2, result.output
        assert "Traceback" not in result.output
        assert f"Error: cannot write {str(place)!r}" in result.stderr and reason in result.stderr
    assert _leftovers(tmp_path) == []


def test_a_full_disk_leaves_no_json_and_no_temp(tmp_path):
    # RLIMIT_FSIZE makes writes past 64 bytes fail with EFBIG, as a full disk fails with ENOSPC.
    save_motion(_motion(), tmp_path / "m.npz")
    target = tmp_path / "r.json"
    script = f"""
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (64, 64))
from cli.main import app
app(["score", {str(tmp_path / "m.npz")!r}, "--json", {str(target)!r}, "--workers", "1"])
"""
    run = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parents[1],
        env={**os.environ, "COLUMNS": "200"},
    )
    assert run.returncode == 2, run.stderr
    assert f"Error: cannot write {str(target)!r}" in run.stderr
    assert "Traceback" not in run.stderr
    assert not target.exists() and _leftovers(tmp_path) == []


def test_text_from_files_is_printed_literally(tmp_path):
    save_motion(_motion(method="[/b]GT[blink]"), tmp_path / "m.npz")
    result = runner.invoke(app, ["score", str(tmp_path / "m.npz"), "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert "[/b]GT[blink]" in result.stdout
