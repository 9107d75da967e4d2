"""The released CAMS meta importer: a real ``torch.save`` file in the released layout imports
back to the motion it was made from, and hostile or broken files are refused.

Every file is written here: a built-in pliers motion is put into the released layout (its
parts as real ``trimesh.Trimesh`` objects in made-up canonical frames, part poses as
tensors, numpy arrays and lists of per-frame tensors in a made-up world frame) and saved with
the real ``torch.save``. The truth is the source motion: the import must reproduce its
world geometry up to one rigid move of the world (the table frame keeps up as up but not the
made-up heading), its stages and its joint.
"""

import dataclasses
import os
import pickle
import subprocess
import zipfile

import numpy as np
import pytest
import scipy.sparse
import torch
import trimesh
from PIL import Image

from cams.dataset.importers import BUILTIN_STAND_IN_SHAPE, Imported
from cams.dataset.importers.released import PART_NAMES, import_released, read_released_meta
from cams.dataset.sequence import GeneratorSettings, SequenceSpec, generate_sequence
from cams.errors import InvalidInputError, ModelFileError
from cams.io.unpickle import ARRAY_GLOBALS, StandIn, restricted_loads, stand_in_class
from cams.motion import HandSpec, Motion, posed_hand
from cams.objects.generators import generate
from cams.representation import represent_motion
from cams.rotations import axis_angle_to_matrix, matrix_to_axis_angle

QUICK = GeneratorSettings(
    keyframe_steps=40, approach_steps=10, manipulation_steps=20, tracking_steps=5, stride=3
)


def _pose(rotvec, translation):
    out = np.eye(4)
    out[:3, :3] = axis_angle_to_matrix(np.asarray(rotvec, dtype=np.float64))
    out[:3, 3] = translation
    return out


#: The file's world frame, relative to the source motion's.
WORLD = _pose([0.4, 1.1, -0.6], [0.3, -0.2, 0.9])
#: Each part's canonical frame, relative to the source part's frame. The root's turns the
#: source's up (+z) into +y, the importer's convention for the released (HOI4D) parts.
CANONICAL = (
    _pose([-np.pi / 2, 0.0, 0.0], [0.01, 0.02, -0.03]),
    _pose([0.3, -0.5, 0.7], [0.05, -0.02, 0.01]),
)
BETA = np.linspace(-0.5, 0.5, 10)


@pytest.fixture(scope="module")
def motion() -> Motion:
    spec = SequenceSpec("pliers", 11, "train", "power_squeeze", 3)
    return generate_sequence(spec, QUICK).motion


@pytest.fixture(scope="module")
def meshes(motion):
    out = []
    for part, canonical in zip(motion.object.parts, CANONICAL, strict=True):
        vertices = part.vertices @ canonical[:3, :3].T + canonical[:3, 3]
        mesh = trimesh.Trimesh(vertices, part.faces, process=False)
        _ = mesh.vertex_normals  # the released code reads them: the cache holds them
        out.append(mesh)
    # What else a pickled mesh may hold: a texture (PIL image), a cached kd-tree, and the
    # sparse vertex-face matrix trimesh 3 and 4 cache with the vertex normals.
    uv = np.random.default_rng(0).random((len(out[0].vertices), 2))
    image = Image.fromarray(np.full((4, 4, 3), 200, dtype=np.uint8))
    out[0].visual = trimesh.visual.TextureVisuals(uv=uv, image=image)
    _ = out[1].kdtree
    out[1]._cache.cache["faces_sparse"] = scipy.sparse.coo_matrix(np.eye(3))
    return out


def _entry(motion, meshes):
    """``motion`` in the released layout, in WORLD, each array in a different container."""
    poses = [WORLD @ motion.part_poses[:, k] @ np.linalg.inv(c) for k, c in enumerate(CANONICAL)]
    theta = motion.hand_pose.copy()
    theta[:, :3] = matrix_to_axis_angle(WORLD[:3, :3] @ axis_angle_to_matrix(theta[:, :3]))
    wrist = motion.wrist @ WORLD[:3, :3].T + WORLD[:3, 3]
    parts = [
        {
            "obj_mesh": meshes[0],
            "obj_rot": [torch.tensor(r, dtype=torch.float32) for r in poses[0][:, :3, :3]],
            "obj_trans": torch.tensor(poses[0][:, :3, 3]),
        },
        {
            "obj_mesh": meshes[1],
            "obj_rot": poses[1][:, :3, :3].copy(),
            "obj_trans": [p[:3, 3].copy() for p in poses[1]],
        },
    ]
    bounds = [int(b) for b in motion.stage_boundaries]
    bounds[-1] += 1  # N, not N - 1: clipped on import
    return {
        "data": {
            "length": motion.frames,
            "hand_trans": torch.tensor(wrist, dtype=torch.float32),
            "hand_theta": torch.tensor(theta),
            "beta_mano": torch.tensor(BETA),
            "obj": parts,
            "global_trans": None,
            "global_rot": None,
        },
        "cams": {
            "stage_partition": torch.tensor(bounds),
            "obj": [
                {
                    "pts_range": np.stack([m.vertices.min(0), m.vertices.max(0)], 1),
                    "contact_ref": [[None, torch.zeros(6), None, None, None, None]],
                    "min_dist_seq": torch.ones(motion.frames, 5),
                }
                for m in meshes
            ],
        },
    }


def _bad_entries(motion, meshes):
    """Sequences that must be skipped or trimmed, each broken in one way."""
    frames = motion.frames
    entries = {}
    nan_middle = _entry(motion, meshes)
    nan_middle["data"]["hand_theta"][20, 5] = float("nan")
    entries["nan_middle"] = nan_middle
    tail = _entry(motion, meshes)
    tail["data"]["hand_trans"][-4:] = float("nan")
    tail["data"]["obj"][0]["obj_rot"] = tail["data"]["obj"][0]["obj_rot"][:-4]  # a short list
    tail["data"]["obj"][1]["obj_trans"][-2] = None
    entries["tail"] = tail
    flat = _entry(motion, meshes)
    flat["cams"]["stage_partition"] = [0, 29, 29, frames - 1]
    entries["flat_stages"] = flat
    still = _entry(motion, meshes)
    root = still["data"]["obj"][0]
    still["data"]["obj"][1]["obj_rot"] = torch.stack(root["obj_rot"]).double().numpy()
    still["data"]["obj"][1]["obj_trans"] = root["obj_trans"].clone()
    entries["still"] = still
    shape = _entry(motion, meshes)
    shape["data"]["hand_theta"] = shape["data"]["hand_theta"][:, :45]
    entries["bad_shape"] = shape
    long = _entry(motion, meshes)
    long["data"]["length"] = frames - 5
    entries["longer_than_length"] = long
    scaled = _entry(motion, meshes)
    scaled["data"]["obj"][1]["obj_rot"] = scaled["data"]["obj"][1]["obj_rot"] * 1.1
    entries["not_rotation"] = scaled
    empty = _entry(motion, meshes)
    empty["data"]["obj"][1]["obj_mesh"] = {"vertices": np.zeros((0, 3)), "faces": np.zeros((0, 3))}
    entries["empty_mesh"] = empty
    no_mesh = _entry(motion, meshes)
    no_mesh["data"]["obj"][0]["obj_mesh"] = "lower.obj"
    entries["no_mesh"] = no_mesh
    late = _entry(motion, meshes)
    late["cams"]["stage_partition"] = [5, 29, frames - 1]
    entries["late_start"] = late
    entries["no_data"] = {"cams": {}}
    return entries


@pytest.fixture(scope="module")
def released(tmp_path_factory, motion, meshes):
    path = tmp_path_factory.mktemp("released") / "pliers_meta.torch"
    torch.save({"a": _entry(motion, meshes), **_bad_entries(motion, meshes)}, path)
    return path


@pytest.fixture(scope="module")
def imported(released) -> Imported:
    return import_released(released, hand="builtin")


def _by_name(imported):
    return dict(imported.sequences)


def _reasons(imported):
    return {r["file"].split(":", 1)[1]: r["reason"] for r in imported.skipped}


def _object_world(m: Motion) -> np.ndarray:
    """(T, V, 3) the object's vertices in the world, all parts, from the motion's part poses."""
    return np.concatenate(
        [
            np.einsum("tij,vj->tvi", m.part_poses[:, k, :3, :3], p.vertices)
            + m.part_poses[:, k, None, :3, 3]
            for k, p in enumerate(m.object.parts)
        ],
        axis=1,
    )


def _rigid(source, target):
    """(R, t) with target ~ source @ R.T + t, least squares (Kabsch)."""
    cs, ct = source.mean(0), target.mean(0)
    u, _, vt = np.linalg.svd((source - cs).T @ (target - ct))
    mirror = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))])
    rotation = vt.T @ mirror @ u.T
    return rotation, ct - rotation @ cs


def _builtin_like(m: Motion, source: Motion) -> Motion:
    return dataclasses.replace(m, hand=HandSpec("builtin", "right", source.hand.shape))


# --------------------------------------------------------------------------- round trip
def test_import_reproduces_the_source_motion(motion, imported):
    got = _by_name(imported)["a"]
    assert got.object.category == "pliers" and got.object.part_names == ["lower", "upper"]
    assert got.hand == HandSpec("builtin", "right", np.array(BUILTIN_STAND_IN_SHAPE))
    np.testing.assert_array_equal(got.stage_boundaries, motion.stage_boundaries)
    assert got.stage_names == motion.stage_names == ("approach", "clamp")
    assert got.frames == motion.frames

    # One rigid move of the world relates the two, for every part and frame ...
    source, found = _object_world(motion), _object_world(got)
    rotation, shift = _rigid(source[0], found[0])
    np.testing.assert_allclose(source @ rotation.T + shift, found, atol=1e-6)
    # ... and it keeps up as up: the object rests on the table at frame 0, as it did.
    np.testing.assert_allclose(rotation[:, 2], [0, 0, 1], atol=1e-6)
    assert abs(found[0, :, 2].min()) < 1e-9
    assert abs(source[0, :, 2].min()) < 1e-9

    # The hand moved with it: its joints relative to the parts are the source's.
    _, joints_source = posed_hand(motion)
    _, joints_found = posed_hand(_builtin_like(got, motion))
    np.testing.assert_allclose(joints_source @ rotation.T + shift, joints_found, atol=1e-6)
    np.testing.assert_allclose(got.hand_pose[:, 3:], motion.hand_pose[:, 3:], atol=1e-12)


def test_the_fitted_joint_reproduces_the_child_poses(motion, imported):
    got = _by_name(imported)["a"]
    (joint,) = got.object.joints
    assert (joint.name, joint.parent, joint.child) == ("pivot", "lower", "upper")
    assert got.joint_names == ("pivot",)
    values = got.joint_values[:, 0]
    for t in range(got.frames):
        posed = got.object.part_poses({"pivot": values[t]}, root_pose=got.part_poses[t, 0])
        np.testing.assert_allclose(posed, got.part_poses[t], atol=1e-6)
    # The values are the source's, up to the direction the fit chose and its zero.
    source = motion.joint_values[:, 0]
    rising, falling = source - source.min(), source.max() - source
    assert min(np.abs(values - rising).max(), np.abs(values - falling).max()) < 1e-6
    assert joint.lower == 0.0 and joint.upper == pytest.approx(values.max())


def _world_targets(m: Motion, targets) -> np.ndarray:
    """(J, P, 5, 3) the contact targets in the world, from their parts' poses."""
    poses = m.part_poses[m.stage_boundaries]
    world = np.einsum("jpik,jpfk->jpfi", poses[..., :3, :3], targets.positions)
    return world + poses[:, :, None, :3, 3]


def test_the_representation_finds_the_same_contacts(motion, imported):
    got = _builtin_like(_by_name(imported)["a"], motion)
    expected, found = represent_motion(motion, 0).targets, represent_motion(got, 0).targets
    np.testing.assert_array_equal(found.flags, expected.flags)
    assert expected.flags.sum() >= 5
    rotation, shift = _rigid(_object_world(motion)[0], _object_world(got)[0])
    moved = _world_targets(motion, expected) @ rotation.T + shift
    np.testing.assert_allclose(
        _world_targets(got, found)[found.flags], moved[found.flags], atol=1e-6
    )


def test_the_mano_hand_keeps_the_data_betas(released):
    out = import_released(released)  # MANO is named, not loaded: the import needs no MANO file
    got = dict(out.sequences)["a"]
    assert got.hand.model == "mano"
    np.testing.assert_allclose(got.hand.shape, BETA)


def _names(value) -> set[str]:
    """The class names of the stand-ins reachable from ``value`` (each visited once)."""
    seen, queue, names = set(), [value], set()
    while queue:
        item = queue.pop()
        if id(item) in seen:
            continue
        seen.add(id(item))
        if isinstance(item, StandIn):
            names.add(item.qualified_name.rsplit(".", 1)[1])
            queue += [item.state, item.args]
        elif isinstance(item, dict):
            queue += list(item.values())
        elif isinstance(item, list | tuple):
            queue += list(item)
    return names


def test_the_reader_gives_tensors_and_meshes_exactly(released, motion, meshes):
    meta = read_released_meta(released)
    data = meta["a"]["data"]
    mesh = data["obj"][0]["obj_mesh"]
    assert isinstance(mesh, StandIn) and mesh.qualified_name == "trimesh.base.Trimesh"
    assert data["global_rot"] is None and data["length"] == motion.frames
    rot = data["obj"][0]["obj_rot"]
    assert isinstance(rot, list) and rot[0].dtype == np.float32 and rot[0].shape == (3, 3)
    assert data["hand_theta"].dtype == np.float64
    np.testing.assert_array_equal(data["beta_mano"], BETA)
    # The stand-ins a real mesh's pickle holds, cycles included (the visuals name the mesh).
    assert {"DataStore", "Cache", "getattr", "TextureVisuals", "Image"} <= _names(mesh)
    assert {"cKDTree", "coo_matrix"} <= {n for m in data["obj"] for n in _names(m["obj_mesh"])}
    got = import_released(released, hand="builtin")
    part = dict(got.sequences)["a"].object.parts[0]
    np.testing.assert_array_equal(part.vertices, meshes[0].vertices)  # the root is not moved
    np.testing.assert_array_equal(part.faces, meshes[0].faces)


def test_strided_and_offset_tensors_read_as_torch_wrote_them(tmp_path):
    base = torch.arange(60.0).reshape(3, 4, 5)
    values = {
        "transposed": base.transpose(0, 2),
        "sliced": base[1:, ::2, 3],
        "offset": base.reshape(-1)[7:19],
        "empty": torch.zeros(0, 3),
        "long": torch.tensor([3, -(2**40)]),
        "bool": torch.tensor([True, False]),
        "half": torch.tensor([0.5, 2.0], dtype=torch.float16),
    }
    path = tmp_path / "x.torch"
    torch.save(values, path)
    got = read_released_meta(path)
    for key, tensor in values.items():
        np.testing.assert_array_equal(got[key], tensor.numpy())
        assert got[key].dtype == tensor.numpy().dtype


def test_part_names_are_the_built_in_objects():
    for category, names in PART_NAMES.items():
        assert tuple(generate(category, 0).part_names) == names


# --------------------------------------------------------------------------- bad sequences
def test_bad_sequences_are_skipped_with_a_reason(motion, imported):
    names = _by_name(imported)
    reasons = _reasons(imported)
    assert set(names) == {"a", "tail", "late_start"}
    assert "hand_theta" in reasons["nan_middle"] and "frame 20" in reasons["nan_middle"]
    assert "rise" in reasons["flat_stages"]
    assert "never turns" in reasons["still"]
    assert "hand_theta" in reasons["bad_shape"] and "(65, 45)" in reasons["bad_shape"]
    assert "length is 60" in reasons["longer_than_length"]
    assert "not a rotation" in reasons["not_rotation"]
    assert "'data'" in reasons["no_data"]
    assert "'upper'" in reasons["empty_mesh"] and "V > 0" in reasons["empty_mesh"]
    assert "obj[0].obj_mesh holds no mesh" in reasons["no_mesh"]
    for record in imported.skipped:
        assert record["file"].startswith("pliers_meta.torch:")
        assert "\n" not in record["reason"]


def test_frames_missing_at_the_end_are_trimmed(motion, imported):
    tail = _by_name(imported)["tail"]
    assert "trimmed" in _reasons(imported)["tail"] and "61..64" in _reasons(imported)["tail"]
    kept = motion.frames - 4
    assert tail.frames == kept
    np.testing.assert_array_equal(tail.stage_boundaries, [0, 29, kept - 1])
    full = _by_name(imported)["a"]
    np.testing.assert_allclose(tail.part_poses, full.part_poses[:kept], atol=1e-7)
    np.testing.assert_allclose(tail.wrist, full.wrist[:kept], atol=1e-9)


def test_frames_before_the_first_stage_are_left_out(motion, imported):
    late = _by_name(imported)["late_start"]
    assert "frames 0..4 come before its first stage" in _reasons(imported)["late_start"]
    assert late.frames == motion.frames - 5
    np.testing.assert_array_equal(late.stage_boundaries, [0, 24, motion.frames - 6])
    np.testing.assert_allclose(late.hand_pose[:, 3:], motion.hand_pose[5:, 3:], atol=1e-12)


# --------------------------------------------------------------------------- hostile files
def test_cycles_are_read_only_through_stand_ins():
    looped: list = []
    looped.append(looped)
    with pytest.raises(ModelFileError, match="contains itself"):
        restricted_loads(pickle.dumps(looped, protocol=2), ARRAY_GLOBALS, stand_in_cycles=True)
    # A stand-in whose state names it: refused unless asked for, then read with the cycle.
    pickled = b"\x80\x02cm\nC\n)\x81q\x00}q\x01X\x04\x00\x00\x00selfh\x00sb."
    allowed = {**ARRAY_GLOBALS, ("m", "C"): stand_in_class("m.C")}
    with pytest.raises(ModelFileError, match="contains itself"):
        restricted_loads(pickled, allowed)
    got = restricted_loads(pickled, allowed, stand_in_cycles=True)
    assert got.state["self"] is got


def _torch_like_zip(path, pickled: bytes) -> None:
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("archive/data.pkl", pickled)
        archive.writestr("archive/version", "3\n")
        archive.writestr("archive/byteorder", "little")


def _assert_one_sentence(err, name):
    message = str(err.value)
    assert name in message and "\n" not in message
    assert ". " not in message.rstrip(".")


class _Calls:
    def __init__(self, function, *args):
        self.function, self.args = function, args

    def __reduce__(self):
        return self.function, self.args


@pytest.mark.parametrize("how", ["os.system", "builtins.eval", "subprocess"])
def test_a_pickle_that_runs_code_is_refused_and_nothing_runs(tmp_path, how):
    marker = tmp_path / "ran"
    payload = {
        "os.system": _Calls(os.system, f"touch {marker}"),
        "builtins.eval": _Calls(eval, f"open({str(marker)!r}, 'w')"),
        "subprocess": _Calls(subprocess.call, ["touch", str(marker)]),
    }[how]
    path = tmp_path / "pliers_meta.torch"
    _torch_like_zip(path, pickle.dumps({"seq": {"data": payload}}, protocol=2))
    with pytest.raises(ModelFileError, match="refusing to load") as err:
        import_released(path)
    _assert_one_sentence(err, "pliers_meta.torch")
    assert not marker.exists()


def test_a_plain_pickle_is_not_unpickled(tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / "pliers_meta.torch"
    path.write_bytes(pickle.dumps(_Calls(os.system, f"touch {marker}"), protocol=2))
    with pytest.raises(ModelFileError, match="legacy") as err:
        import_released(path)
    _assert_one_sentence(err, "pliers_meta.torch")
    assert not marker.exists()


def test_getattr_is_only_read_on_stand_ins(tmp_path):
    # getattr("", "join") would hand the pickle a real function.
    pickled = b"\x80\x02c__builtin__\ngetattr\nX\x00\x00\x00\x00X\x04\x00\x00\x00join\x86R."
    path = tmp_path / "pliers_meta.torch"
    _torch_like_zip(path, pickled)
    with pytest.raises(ModelFileError, match="getattr") as err:
        read_released_meta(path)
    _assert_one_sentence(err, "pliers_meta.torch")


def _rewrite(source, target, change):
    """Copy the zip ``source`` to ``target`` with ``change(name, data)`` applied to members."""
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for info in old.infolist():
            new.writestr(info.filename, change(info.filename, old.read(info)))


def _broken_files(released, tmp_path):
    raw = released.read_bytes()
    files = {}
    files["truncated zip"] = raw[: len(raw) // 2]
    files["empty"] = b""
    path = tmp_path / "t.torch"
    _rewrite(released, path, lambda n, d: d[: len(d) // 3] if n.endswith("data.pkl") else d)
    files["truncated pickle"] = path.read_bytes()
    _rewrite(released, path, lambda n, d: d[:-4] if n.endswith("/data/0") else d)
    files["short storage"] = path.read_bytes()
    with zipfile.ZipFile(released) as archive:
        info = archive.getinfo(next(n for n in archive.namelist() if n.endswith("/data/0")))
    header = info.header_offset  # the local header: 30 bytes, then its name and extra field
    lengths = np.frombuffer(raw[header + 26 : header + 30], dtype="<u2")
    start = header + 30 + int(lengths.sum())
    flipped = bytearray(raw)
    flipped[start] ^= 0xFF
    files["bad crc"] = bytes(flipped)
    directory = int.from_bytes(raw[-6:-2], "little")  # the end record's directory offset
    files["bad directory"] = raw[:directory] + b"\0\0\0\0" + raw[directory + 4 :]
    torch.save({"a": torch.zeros(3)}, path, _use_new_zipfile_serialization=False)
    files["legacy"] = path.read_bytes()
    torch.save([torch.zeros(3)], path)
    files["not a dict"] = path.read_bytes()
    return files


def test_broken_files_are_refused_with_one_sentence(released, tmp_path):
    expected = {
        "truncated zip": "not a zip archive",
        "empty": "not a zip archive",
        "truncated pickle": "not a valid pickle",
        "short storage": "bytes",
        "bad crc": "damaged",
        "bad directory": "damaged",
        "legacy": "legacy",
        "not a dict": "not a dict of sequences",
    }
    for case, content in _broken_files(released, tmp_path).items():
        path = tmp_path / "pliers_meta.torch"
        path.write_bytes(content)
        with pytest.raises(ModelFileError, match=expected[case]) as err:
            import_released(path)
        _assert_one_sentence(err, "pliers_meta.torch")


def test_a_missing_file_and_an_unknown_category(tmp_path, released):
    with pytest.raises(ModelFileError, match=r"'pliers_meta_missing\.torch'"):
        import_released(tmp_path / "pliers_meta_missing.torch")
    with pytest.raises(InvalidInputError, match="category"):
        import_released(tmp_path / "mug_meta.torch")
    with pytest.raises(InvalidInputError, match="category"):
        import_released(released, category="mug")
    with pytest.raises(InvalidInputError, match="hand"):
        import_released(released, hand="smplx")


def test_cams_preprocess_imports_a_released_meta_file(released, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from cams.representation.preprocess import read_training_file
    from cli.main import app

    runner = CliRunner()
    out = tmp_path / "train.npz"
    args = ["preprocess", "--data", str(released), "--out", str(out), "--hand", "builtin"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    arrays, manifest = read_training_file(out)
    assert manifest["category"] == "pliers" and manifest["hand"] == "builtin right"
    used = [s["file"] for s in manifest["sequences"]]
    assert used == [name for name, _ in import_released(released, hand="builtin").sequences]
    assert any("pliers_meta.torch" in s["file"] for s in manifest["skipped"])
    assert arrays["targets"].shape[0] == len(used)
    # The licensed MANO is not here: one sentence, exit 2, nothing written.
    monkeypatch.setenv("CAMS_MANO_DIR", str(tmp_path / "no-mano"))
    again = tmp_path / "mano.npz"
    result = runner.invoke(app, ["preprocess", "--data", str(released), "--out", str(again)])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert not again.exists()
