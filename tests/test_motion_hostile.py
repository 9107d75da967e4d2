"""Motion files written by someone else: every wrong field is one sentence naming the file,
nothing large is inflated before it is checked, and the motion format needs no torch."""

import os
import tracemalloc
import zipfile

import numpy as np
import pytest
from test_motion_score_cli import _motion, _rewrite

import cams
import cams.motion.format as motion_format
from cams.errors import MotionFileError
from cams.motion import HandSpec, Motion, hand_vertices, load_motion, save_motion


@pytest.fixture
def saved(tmp_path):
    path = tmp_path / "m.npz"
    save_motion(_motion(), path)
    return path


def _refused(path, match):
    with pytest.raises(MotionFileError, match=match) as info:
        load_motion(path)
    message = str(info.value)
    assert os.fspath(path) in message, message  # every sentence names the file
    assert "pickle" not in message and "\n" not in message
    return message


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"version": np.array("1")}, "version must hold whole numbers, got text"),
        ({"version": np.array([1, 1])}, r"version has shape \(2,\), expected \(\)"),
        ({"version": np.array(1.9)}, "version must hold whole numbers, got floats"),
        ({"format": np.array(["cams-motion"])}, r"format has shape \(1,\)"),
        ({"hand_pose": np.array(0.0)}, r"hand_pose has shape \(\), expected \(T, 48\)"),
        ({"hand_pose": np.zeros((8, 48), dtype=bool)}, "hand_pose must hold real numbers"),
        ({"hand_pose": np.zeros((8, 48), dtype=complex)}, "got complex numbers"),
        ({"hand_shape": np.array([np.inf])}, "hand_shape holds NaN or inf"),
        (
            {"object_joint_limits": np.zeros((1, 1))},
            r"limits has shape \(1, 1\), expected \(1, 2\)",
        ),
        ({"object_joint_limits": None}, r"lacks the arrays \['object_joint_limits'\]"),
        ({"object_joint_kinds": np.array(["prismatic"])}, "kind must be 'revolute' or 'fixed'"),
        ({"object_joint_limits": np.array([[1.0, 0.0]])}, "lower limit 1.0 > upper 0.0"),
        ({"object_category": np.array("robot")}, "unknown category 'robot'; CAMS knows"),
        ({"object_part0_vertices": np.full((8, 3), np.nan)}, "object_part0_vertices holds NaN"),
        ({"object_part1_faces": np.array([[0, 1, 99]])}, "faces refers to vertices outside"),
        ({"object_part1_faces": None}, "lacks the array 'object_part1_faces'"),
        ({"part_poses": np.zeros((8, 3, 4, 4))}, r"part_poses has shape \(8, 3, 4, 4\)"),
        ({"stage_boundaries": np.array([0.0, 4.0, 7.0])}, "stage_boundaries must hold whole"),
        ({"stage_boundaries": np.array([0, 9, 7])}, "must rise from 0 to the last frame 7"),
        ({"joint_names": np.array(["no_such_joint"])}, "are not revolute joints of the object"),
        ({"hand_model": np.array("built-in")}, r"unknown hand 'built-in'.*\['builtin', 'mano'\]"),
        ({"seed": np.array("zero")}, "seed must hold whole numbers"),
        ({"joint_names": np.array([b"lid_hinge"])}, "joint_names must hold text, got bytes"),
        ({"joint_values": np.full((8, 1), 100.0)}, r"'lid_hinge' is 100 rad at frame 0, outside"),
        (
            {"joint_names": np.array(["lid_hinge"] * 2), "joint_values": np.zeros((8, 2))},
            r"names \['lid_hinge'\] more than once",
        ),
    ],
)
def test_every_wrong_field_is_one_sentence(saved, changes, match):
    _rewrite(saved, **changes)
    _refused(saved, match)


def test_an_object_array_is_refused_without_unsafe_advice(saved):
    _rewrite(saved, method=np.array([{"a": 1}], dtype=object))  # np.savez pickles it
    message = _refused(saved, "method must hold text, got Python objects, which CAMS never loads")
    assert "allow_pickle" not in message


def test_random_bytes_are_not_a_motion_and_get_no_unsafe_advice(tmp_path):
    path = tmp_path / "m.npz"
    path.write_bytes(np.random.default_rng(0).bytes(4096))
    _refused(path, "is not a readable .npz motion file")


def _replace_member(path, name, data, drop=()):
    """Rewrite the archive with member ``name`` holding raw ``data`` (and ``drop`` removed)."""
    with zipfile.ZipFile(path) as old:
        members = {i.filename: old.read(i) for i in old.infolist()}
    for gone in drop:
        del members[gone]
    members[name] = data
    with zipfile.ZipFile(path, "w") as new:
        for member, content in members.items():
            new.writestr(member, content)


@pytest.mark.parametrize("name", ["hand_pose.npy", "hand_pose"])
def test_a_raw_zip_member_is_refused(saved, name):
    # np.load hands back the bytes of a member that is not .npy: the old reader then crashed.
    _replace_member(saved, name, b"\x00" * 3072, drop=["hand_pose.npy"])
    _refused(saved, "hand_pose is not a .npy array")


def test_a_damaged_member_is_one_sentence(saved):
    with zipfile.ZipFile(saved) as archive:
        data = archive.read("wrist.npy")
    _replace_member(saved, "wrist.npy", data[:-40])  # the header promises more than is there
    _refused(saved, "wrist is truncated")
    _replace_member(saved, "wrist.npy", b"\x93NUMPY\x01\x00\x10\x00{'descr': 1}")
    _refused(saved, "wrist has a damaged .npy header")


def test_an_extra_member_is_never_inflated(saved):
    # 256 MiB of zeros, deflated to a few hundred kB: the old reader inflated every member.
    with zipfile.ZipFile(saved, "a", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        with z.open("padding.npy", "w", force_zip64=True) as member:
            block = bytes(2**24)
            for _ in range(16):
                member.write(block)
    tracemalloc.start()
    try:
        motion = load_motion(saved)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert motion.frames == 8
    assert peak < 32 * 2**20, f"{peak / 2**20:.0f} MiB allocated to read an 8-frame motion"


def test_a_member_declaring_more_than_the_cap_is_refused_before_it_is_read(saved, monkeypatch):
    with zipfile.ZipFile(saved) as archive:
        declared = archive.getinfo("hand_pose.npy").file_size
    monkeypatch.setattr(motion_format, "MAX_MOTION_ARRAY_BYTES", declared - 1)
    _refused(saved, "hand_pose declares .* uncompressed, more than the .* a motion array may hold")
    monkeypatch.setattr(motion_format, "MAX_MOTION_ARRAY_BYTES", declared)
    monkeypatch.setattr(motion_format, "MAX_MOTION_FILE_BYTES", declared)
    _refused(saved, "its arrays declare more than")


def test_a_consistent_200000_frame_motion_is_refused_before_its_frames_are_read(tmp_path):
    frames = 200_000
    motion = _motion(frames=8)
    arrays = {
        "hand_pose": np.zeros((frames, 48)),
        "wrist": np.zeros((frames, 3)),
        "part_poses": np.tile(motion.part_poses[:1], (frames, 1, 1, 1)),
        "joint_values": np.zeros((frames, 1)),
        "stage_boundaries": np.array([0, frames // 2, frames - 1]),
    }
    path = tmp_path / "long.npz"
    save_motion(motion, path)
    with np.load(path) as data:
        stored = {k: data[k] for k in data.files}
    np.savez_compressed(path, **{**stored, **arrays})  # 130 MB of frames, a small file
    tracemalloc.start()
    try:
        message = _refused(path, "has 200000 frames: too long for CAMS")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert "MAX_MOTION_FRAMES" in message and "split it into shorter motions" in message
    assert peak < 16 * 2**20
    with pytest.raises(MotionFileError, match="too long"):  # nor can one be built in memory
        Motion(**{**motion.__dict__, **arrays})


def test_a_missing_or_unreadable_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_motion(tmp_path / "none.npz")
    with pytest.raises(FileNotFoundError):
        load_motion(tmp_path)  # a folder is no motion file


def test_cams_version_is_the_package_version_by_default(tmp_path):
    fields = {k: v for k, v in _motion().__dict__.items() if k != "cams_version"}
    motion = Motion(**fields)
    assert motion.cams_version == cams.__version__
    save_motion(motion, tmp_path / "m.npz")
    assert load_motion(tmp_path / "m.npz").cams_version == cams.__version__
    # An older file's version is kept; a motion that has none is stamped when saved.
    save_motion(Motion(**{**fields, "cams_version": ""}), tmp_path / "blank.npz")
    assert load_motion(tmp_path / "blank.npz").cams_version == cams.__version__


def test_a_motion_built_in_memory_is_checked_too():
    fields = _motion().__dict__
    with pytest.raises(MotionFileError, match="hand_pose has shape"):
        Motion(**{**fields, "hand_pose": np.zeros(48)})
    with pytest.raises(MotionFileError, match="unknown hand 'MANO'"):
        Motion(**{**fields, "hand": HandSpec("MANO")})
    # Lists are accepted and stored as float64 arrays.
    again = Motion(**{**fields, "wrist": fields["wrist"].tolist()})
    assert again.wrist.dtype == np.float64


def test_hand_shape_mismatch_names_the_hand_by_its_identifier():
    motion = _motion()
    wrong = Motion(**{**motion.__dict__, "hand": HandSpec("builtin", "right", np.zeros(3))})
    with pytest.raises(MotionFileError, match="the 'builtin' hand takes 1"):
        hand_vertices(wrong)
