"""The HOI4D importer on small folders written here in HOI4D's layout from a generated motion.

The fixture writes a built-in laptop motion (every other frame: HOI4D's 15 fps) as HOI4D
would hold it: part meshes in NOCS-like canonical frames (+y up, the lid's frame off its
hinge), each frame's part poses as intrinsic-XYZ Euler angles in a camera that moves (its
poses in ``3Dseg/output.log``), the hand as MANO-style pickles (``trans = wrist - J0`` in the
camera frame) and the hinge in ``mobility_v2.json`` in the CAD model's frame. The source motion
is the truth: hand joints relative to each part, joint values, contact flags.
"""

import json
import os
import pickle
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

import cams.hand
from cams.dataset.importers.common import BUILTIN_STAND_IN_SHAPE
from cams.dataset.importers.hoi4d import MAX_GAP_FRAMES, ROOT_UP, import_hoi4d
from cams.dataset.sequence import GeneratorSettings, SequenceSpec, generate_sequence
from cams.errors import InvalidInputError
from cams.hand import HandModel
from cams.hand.builtin import builtin_hand_arrays
from cams.motion import HandSpec, Motion, posed_hand
from cams.objects import ArticulatedObject, Part
from cams.objects.generators import generate
from cams.representation import represent_motion

QUICK = GeneratorSettings(
    keyframe_steps=40, approach_steps=10, manipulation_steps=20, tracking_steps=5, stride=3
)
KEY = ("ZY20210800001", "H1", "C3", "N11", "S100", "s01", "T2")
#: A part's CAMS frame (z up) into a NOCS-like canonical frame (y up): a turn about x.
NOCS = Rotation.from_euler("x", -90, degrees=True).as_matrix()


def _pose(rotation: np.ndarray, shift) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, shift
    return out


def _rot(axis: str, angle: float) -> np.ndarray:
    return Rotation.from_euler(axis, angle).as_matrix()


@pytest.fixture(scope="module")
def source() -> Motion:
    """The truth: a generated laptop motion with the hand at the importer's built-in shape, at
    the frames HOI4D would hold (every other frame, the last one included)."""
    spec = SequenceSpec("laptop", 11, "train", "thumb_under_edge", 3)
    motion = generate_sequence(spec, QUICK).motion
    assert (motion.frames - 1) % 2 == 0  # every other frame ends on the last frame
    return replace(motion, hand=HandSpec("builtin", "right", np.array(BUILTIN_STAND_IN_SHAPE)))


def _camera(t: int, moving: bool) -> np.ndarray:
    """The camera-to-world pose at HOI4D frame t: a head looking down at the table."""
    look = _rot("x", -2.2) if not moving else _rot("z", 0.05 * t) @ _rot("x", -2.2 + 0.01 * t)
    return _pose(look, [0.05 + (0.004 * t if moving else 0), -0.45, 0.55])


def _obj_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces.tolist()]
    return "\n".join(lines) + "\n"


def _write_hoi4d(
    motion: Motion,
    sequence: Path,
    hand_root: Path,
    cad_root: Path,
    *,
    moving_camera: bool = True,
    log: bool = True,
    mobility: bool = True,
    padded: bool = False,
) -> None:
    """Write ``motion`` (every other frame) as one HOI4D sequence, its hand poses and its CAD."""
    frames = list(range(0, motion.frames, 2))
    obj = motion.object
    rigid = len(obj.parts) == 1
    # Each part's canonical (align) frame from its CAMS frame: the root's is turned y up, the
    # lid's is also off the hinge, so the importer has to find the pivot.
    align = [_pose(NOCS, [0, 0, 0])]
    if not rigid:
        align.append(_pose(NOCS @ _rot("z", 0.4), [0.03, -0.01, 0.05]))
    # CAD: part meshes in their align frames (and, articulated, in the object's frame at rest).
    rest = obj.part_poses({j.name: 0.0 for j in obj.revolute_joints})
    cad_from_object = _pose(NOCS, [0.01, 0.02, -0.03])
    if rigid:
        folder = cad_root / "rigid" / "Kettle"
        folder.mkdir(parents=True, exist_ok=True)
        part = obj.parts[0]
        vertices = part.vertices @ align[0][:3, :3].T + align[0][:3, 3]
        (folder / "011.obj").write_text(_obj_text(vertices, part.faces))
        labels = ["kettle"]
    else:
        folder = cad_root / "articulated" / "Laptop" / "011"
        (folder / "objs").mkdir(parents=True, exist_ok=True)
        stems = {"base": "new-1", "lid": "new-0"}  # not the parts' order: result.json says
        for k, part in enumerate(obj.parts):
            stem = stems[part.name]
            aligned = part.vertices @ align[k][:3, :3].T + align[k][:3, 3]
            whole = (cad_from_object @ rest[k])[:3]
            cad = part.vertices @ whole[:, :3].T + whole[:, 3]
            (folder / "objs" / f"{stem}_align.obj").write_text(_obj_text(aligned, part.faces))
            (folder / "objs" / f"{stem}.obj").write_text(_obj_text(cad, part.faces))
        tree = [
            {
                "id": 0,
                "name": "laptop",
                "text": "Laptop",
                "children": [
                    {"id": 1, "name": "screen", "text": "Screen", "objs": ["new-0"]},
                    {"id": 2, "name": "keyboard", "text": "Keyboard", "objs": ["new-1"]},
                ],
            }
        ]
        (folder / "result.json").write_text(json.dumps(tree))
        joint = obj.revolute_joints[0]
        at = cad_from_object @ rest[0] @ joint.origin
        hinge = {
            "id": 1,
            "parent": 0,
            "joint": "hinge",
            "name": "screen",
            "parts": [{"id": 1, "name": "screen", "children": []}],
            "jointData": {
                "axis": {
                    "origin": at[:3, 3].tolist(),
                    "direction": (at[:3, :3] @ joint.axis).tolist(),
                },
                "limit": {"a": 0.0, "b": float(np.degrees(joint.upper)), "noLimit": False},
            },
        }
        free = {"id": 0, "parent": -1, "joint": "free", "name": "keyboard", "jointData": {}}
        if mobility:
            (folder / "mobility_v2.json").write_text(json.dumps([free, hinge]))
        labels = ["laptop", "Laptopdisplay"]
    # Per frame: the poses in the camera frame (the lid listed first), the hand, the camera.
    (sequence / "objpose").mkdir(parents=True, exist_ok=True)
    (sequence / "3Dseg").mkdir(parents=True, exist_ok=True)
    hands = hand_root / Path(*KEY[:2], "C12" if rigid else "C3", *KEY[3:])
    hands.mkdir(parents=True, exist_ok=True)
    mano = motion.hand.model == "mano"
    rest_wrist = (
        cams.hand.create_hand_model(motion.hand.model, "right", dtype=torch.float64)
        .rest(torch.as_tensor(motion.hand.shape, dtype=torch.float64))
        .joints[0]
        .numpy()
    )
    log_lines = []
    for t, source_frame in enumerate(frames):
        camera = _camera(t, moving_camera)
        to_camera = np.linalg.inv(camera)
        entries = []
        for k in reversed(range(len(obj.parts))):
            pose = to_camera @ motion.part_poses[source_frame, k] @ np.linalg.inv(align[k])
            x, y, z = Rotation.from_matrix(pose[:3, :3]).as_euler("XYZ")
            cx, cy, cz = pose[:3, 3]
            entries.append(
                {
                    "id": k + 2,
                    "label": labels[k],
                    "center": {"x": cx, "y": cy, "z": cz},
                    "rotation": {"x": x, "y": y, "z": z},
                    "dimensions": {"length": 0.3, "width": 0.2, "height": 0.02},
                }
            )
        stem = f"{t:05d}" if padded else str(t)
        document = {"frameId": t, "isEffective": 1, "dataList": entries}
        (sequence / "objpose" / f"{stem}.json").write_text(json.dumps(document))
        hand_pose = motion.hand_pose[source_frame]
        turn = to_camera[:3, :3] @ Rotation.from_rotvec(hand_pose[:3]).as_matrix()
        wrist = to_camera[:3, :3] @ motion.wrist[source_frame] + to_camera[:3, 3]
        data = {
            "poseCoeff": np.concatenate([Rotation.from_matrix(turn).as_rotvec(), hand_pose[3:]]),
            "beta": motion.hand.shape if mano else np.zeros(10, dtype=np.float32),
            "trans": (wrist - rest_wrist).tolist(),
            "kps2D": np.zeros((21, 2), dtype=np.float32),
        }
        with open(hands / f"{stem}.pickle", "wb") as f:
            pickle.dump(data, f, protocol=2)
        log_lines.append(f"{t} {t} {t + 1}")
        log_lines += [" ".join(f"{v!r}" for v in row) for row in camera.tolist()]
    if log:
        (sequence / "3Dseg" / "output.log").write_text("\n".join(log_lines) + "\n")


def _released(base: Path, motion: Motion, **options) -> Path:
    """The released download's layout: annotations, hand poses and CAD side by side."""
    annotations = base / "HOI4D_annotations"
    hand_root = base / "HOI4D_Handpose" / "handpose" / "refinehandpose_right"
    _write_hoi4d(
        motion, annotations / Path(*KEY), hand_root, base / "HOI4D_CAD_Model_for_release", **options
    )
    return annotations


def _relative_joints(motion: Motion, frames, truth: Motion | None = None) -> np.ndarray:
    """(T, P, 21, 3) the hand's joints in each part's frame at ``frames``; with ``truth``, in
    the frames of the truth's parts (found from the parts' vertices, which match one to one)."""
    joints = posed_hand(motion)[1][frames]
    poses = motion.part_poses[frames]
    if truth is not None:  # truth's part frame k = this motion's frame k @ map k
        pairs = zip(truth.object.parts, motion.object.parts, strict=True)
        poses = poses @ np.stack([_rigid_map(t.vertices, p.vertices) for t, p in pairs])
    inverse = np.linalg.inv(poses)
    return np.einsum("tpij,tnj->tpni", inverse[..., :3, :3], joints) + inverse[:, :, None, :3, 3]


def _rigid_map(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(4, 4) the rigid map taking ``source`` (N, 3) onto ``target`` (N, 3), checked exact."""
    a, b = source.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((source - a).T @ (target - b))
    rotation = vt.T @ np.diag([1, 1, np.sign(np.linalg.det(vt.T @ u.T))]) @ u.T
    out = _pose(rotation, b - rotation @ a)
    np.testing.assert_allclose(source @ rotation.T + out[:3, 3], target, atol=1e-9)
    return out


def _rests_on_table(motion: Motion, up=ROOT_UP) -> None:
    """The object at frame 0 is the object at its first joint values, on z = 0, up on +z."""
    values = dict(zip(motion.joint_names, motion.joint_values[0], strict=True))
    np.testing.assert_allclose(motion.part_poses[0], motion.object.part_poses(values), atol=1e-9)
    meshes = motion.object.world_meshes(values)
    lowest = min(v[:, 2].min() for v, _ in meshes)
    assert abs(lowest) < 1e-9
    np.testing.assert_allclose(motion.part_poses[0, 0, :3, :3] @ np.array(up), [0, 0, 1], atol=1e-9)


@pytest.fixture(scope="module")
def clean(source, tmp_path_factory) -> tuple[Path, Motion]:
    base = tmp_path_factory.mktemp("released")
    root = _released(base, source)
    imported = import_hoi4d(root, hand="builtin")
    assert imported.skipped == ()
    [(name, motion)] = imported.sequences
    assert name == "-".join(KEY)
    return root, motion


# --------------------------------------------------------------------------- tests
def test_import_matches_the_source(source, clean):
    _, motion = clean
    assert motion.frames == source.frames  # 15 fps resampled to 30: the source's frames again
    assert motion.object.part_names == ["base", "lid"]
    assert motion.joint_names == ("lid_hinge",)
    assert motion.hand.model == "builtin" and motion.hand.shape.tolist() == list(
        BUILTIN_STAND_IN_SHAPE
    )
    assert motion.stage_names == ("approach",)
    assert motion.stage_boundaries.tolist() == [0, motion.frames - 1]
    even = np.arange(0, source.frames, 2)  # the frames HOI4D held
    np.testing.assert_allclose(
        _relative_joints(motion, even, source), _relative_joints(source, even), atol=1e-5
    )
    # The joint from mobility_v2.json: the same values, the same limits.
    np.testing.assert_allclose(motion.joint_values[even], source.joint_values[even], atol=1e-7)
    assert motion.object.joints[0].upper == pytest.approx(source.object.joints[0].upper)
    # In between, interpolated: close to the source.
    odd = np.arange(1, source.frames, 2)
    error = np.abs(_relative_joints(motion, odd, source) - _relative_joints(source, odd)).max()
    assert error < 0.01
    _rests_on_table(motion)


def test_a_single_sequence_folder_finds_hands_and_cad_beside_it(clean):
    root, motion = clean
    imported = import_hoi4d(root / Path(*KEY), hand="builtin")
    assert imported.skipped == ()
    [(_, again)] = imported.sequences
    np.testing.assert_allclose(again.part_poses, motion.part_poses, atol=1e-12)
    np.testing.assert_allclose(again.hand_pose, motion.hand_pose, atol=1e-12)


def test_the_stages_come_from_the_motion_with_the_same_final_contacts(source, clean):
    _, motion = clean
    found = represent_motion(motion, 0, stages="motion")
    truth = represent_motion(source, 0, stages="labels")
    assert len(found.stage_names) >= 2  # an approach and the movement, found from the lid
    assert found.targets.flags[-1].sum() == truth.targets.flags[-1].sum() > 0
    np.testing.assert_array_equal(found.targets.flags[-1], truth.targets.flags[-1])


def test_without_a_joint_file_or_camera_log_the_joint_is_fitted(source, tmp_path):
    root = _released(tmp_path, source, mobility=False, log=False, moving_camera=False)
    imported = import_hoi4d(root, hand="builtin")
    [(_, motion)] = imported.sequences
    reasons = {r["file"]: r["reason"] for r in imported.skipped}
    assert len(reasons) == 2
    assert "fixed" in reasons["/".join(KEY) + "/3Dseg/output.log"]
    assert "fitted" in reasons["/".join(KEY)] and "no mobility_v2.json" in reasons["/".join(KEY)]
    even = np.arange(0, source.frames, 2)
    values, truth = motion.joint_values[even, 0], source.joint_values[even, 0]
    np.testing.assert_allclose(values - values[0], truth - truth[0], atol=1e-6)
    np.testing.assert_allclose(
        _relative_joints(motion, even, source), _relative_joints(source, even), atol=1e-5
    )
    _rests_on_table(motion)


class _RunsCode:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_missing_and_hostile_frames_are_filled_dropped_and_reported(source, tmp_path):
    # All under one root, with zero-padded frame numbers.
    sequence = tmp_path / Path(*KEY)
    hands = tmp_path / "handpose" / "refinehandpose_right" / Path(*KEY)
    cad = tmp_path / "HOI4D_CAD_Model_for_release"
    _write_hoi4d(source, sequence, hands.parents[6], cad, padded=True)
    poses = sequence / "objpose"
    # Frame 3 as a Python literal (HOI4D's reader evals its files): read, not reported.
    literal = repr(json.loads((poses / "00003.json").read_text()))
    (poses / "00003.json").write_text(literal)
    (hands / "00005.pickle").unlink()
    (hands / "00009.pickle").write_bytes(b"\x80\x04\x95garbage")
    with open(hands / "00014.pickle", "wb") as f:
        pickle.dump({"poseCoeff": np.zeros(1), "beta": np.zeros(10), "trans": np.zeros(3)}, f)
    (poses / "00020.json").unlink()
    (poses / "00025.json").write_text("{'dataList': __import__('os').system('true')}")
    marker = tmp_path / "ran"
    with open(hands / "00030.pickle", "wb") as f:
        pickle.dump(_RunsCode(marker), f)
    long_gap = range(38, 38 + MAX_GAP_FRAMES + 2)
    for t in long_gap:
        (poses / f"{t:05d}.json").unlink()

    imported = import_hoi4d(tmp_path, hand="builtin")
    assert not marker.exists()  # the pickle's code never ran
    [(_, motion)] = imported.sequences
    where = "/".join(KEY)
    reasons = {r["file"]: r["reason"] for r in imported.skipped}
    for frame, words in [
        (5, "pickle is missing"),
        (9, "refused"),
        (14, "poseCoeff holds 1 values, not 48"),
        (20, "object pose file is missing"),
        (25, "neither JSON nor a Python literal"),
        (30, "refusing to load posix.system"),
    ]:
        reason = reasons.pop(f"{where}:{frame}")
        assert words in reason and reason.endswith("filled by interpolation"), reason
    gap = reasons.pop(f"{where}:{long_gap[0]}-{long_gap[-1]}")
    assert "missing" in gap and gap.endswith("dropped")
    cut = reasons.pop(f"{where}:{long_gap[-1] + 1}-{(source.frames - 1) // 2}")
    assert "cut to frames 0-37" in cut
    assert reasons == {}
    # Cut after HOI4D frame 37: source frames 0..74; the good frames still match exactly.
    assert motion.frames == 2 * 37 + 1
    filled = {5, 9, 14, 20, 25, 30}
    good = np.array([2 * t for t in range(38) if t not in filled])
    np.testing.assert_allclose(
        _relative_joints(motion, good, source), _relative_joints(source, good), atol=1e-5
    )
    np.testing.assert_allclose(motion.joint_values[good], source.joint_values[good], atol=1e-7)
    bridged = np.array([2 * t for t in sorted(filled)])
    error = np.abs(
        _relative_joints(motion, bridged, source) - _relative_joints(source, bridged)
    ).max()
    assert error < 0.02


def test_a_mano_hand_keeps_its_betas_and_turns_about_joint_0(source, tmp_path, monkeypatch):
    # MANO is licensed and absent here: a stand-in with MANO's name and 10 betas that move
    # joint 0, so that the wrist is only right if it is J0(beta) + trans.
    rng = np.random.default_rng(0)
    arrays = builtin_hand_arrays("right")
    fake = replace(
        arrays, name="mano", shapedirs=0.01 * rng.normal(size=(len(arrays.v_template), 3, 10))
    )
    original = cams.hand.create_hand_model

    def create(kind="builtin", side="right", mano_dir=None, **options):
        if kind != "mano":
            return original(kind, side, mano_dir, **options)
        return HandModel(fake, dtype=options.get("dtype", torch.float32))

    monkeypatch.setattr(cams.hand, "create_hand_model", create)
    beta = rng.normal(size=10)
    motion = replace(source, hand=HandSpec("mano", "right", beta))
    root = _released(tmp_path, motion)
    imported = import_hoi4d(root, hand="mano")
    assert imported.skipped == ()
    [(_, got)] = imported.sequences
    assert got.hand.model == "mano"
    np.testing.assert_allclose(got.hand.shape, beta)
    even = np.arange(0, source.frames, 2)
    np.testing.assert_allclose(
        _relative_joints(got, even, motion), _relative_joints(motion, even), atol=1e-5
    )


def test_a_rigid_kettle(source, tmp_path):
    built = generate("kettle", 0).parts[0]
    # Its mesh has vertices no face uses, which an OBJ reader drops: leave them out here.
    used, faces = np.unique(built.faces, return_inverse=True)
    kettle = ArticulatedObject(
        "kettle", (Part("kettle", built.vertices[used], faces.reshape(-1, 3)),)
    )
    base = source.part_poses[:, 0]  # carried as the laptop's base is: still, on the table
    lift = base.copy()
    lift[:, 2, 3] += np.linspace(0.0, 0.1, source.frames)  # and lifted, so that it moves
    rigid = {"joint_values": np.zeros((source.frames, 0)), "joint_names": ()}
    motion = replace(source, object=kettle, part_poses=lift[:, None], **rigid)
    sequence = tmp_path / Path(*KEY[:2], "C12", *KEY[3:])
    hands = tmp_path / "handpose" / "refinehandpose_right"
    _write_hoi4d(motion, sequence, hands, tmp_path / "HOI4D_CAD_Model_for_release")
    imported = import_hoi4d(tmp_path, hand="builtin", category="kettle")
    assert imported.skipped == ()
    [(name, got)] = imported.sequences
    assert "C12" in name and got.object.part_names == ["kettle"] and got.joint_names == ()
    even = np.arange(0, source.frames, 2)
    np.testing.assert_allclose(
        _relative_joints(got, even, motion), _relative_joints(motion, even), atol=1e-5
    )
    _rests_on_table(got)


def test_bad_sequences_are_skipped_with_a_reason(source, clean, tmp_path):
    root, _ = clean
    shutil.copytree(root.parent, tmp_path, dirs_exist_ok=True)
    annotations = tmp_path / "HOI4D_annotations"
    hands = tmp_path / "HOI4D_Handpose" / "handpose" / "refinehandpose_right"
    frame = next((annotations / Path(*KEY) / "objpose").iterdir())
    pickled = next((hands / Path(*KEY)).iterdir())

    def sequence(key, with_hands=True):
        folder = annotations / Path(*key) / "objpose"
        folder.mkdir(parents=True)
        shutil.copy(frame, folder)
        if with_hands:
            (hands / Path(*key)).mkdir(parents=True)
            shutil.copy(pickled, hands / Path(*key))
        return "/".join(key)

    toy = sequence((*KEY[:2], "C1", *KEY[3:]))
    no_cad = sequence((*KEY[:3], "N99", *KEY[4:]))
    no_hands = sequence((*KEY[:4], "S7", *KEY[5:]), with_hands=False)
    short = sequence((*KEY[:6], "T9"))
    (annotations / "odd" / "objpose").mkdir(parents=True)
    imported = import_hoi4d(annotations, hand="builtin")
    assert [name for name, _ in imported.sequences] == ["-".join(KEY)]
    reasons = {r["file"]: r["reason"] for r in imported.skipped}
    assert "C1 (ToyCar) is not one of CAMS's" in reasons.pop(toy)
    assert "no CAD model articulated/Laptop/099/" in reasons.pop(no_cad)
    assert "no right-hand poses" in reasons.pop(no_hands)
    assert "fewer than the 10 a motion needs" in reasons.pop(short)
    assert "not named like HOI4D's" in reasons.pop("odd")
    assert reasons == {}
    with pytest.raises(InvalidInputError, match="no kettle sequence"):
        import_hoi4d(annotations, hand="builtin", category="kettle")


def test_an_empty_root_raises(tmp_path):
    with pytest.raises(InvalidInputError, match="holds no HOI4D sequence"):
        import_hoi4d(tmp_path, hand="builtin")
    (tmp_path / "notes.txt").write_text("nothing here")
    with pytest.raises(InvalidInputError, match="no 'objpose' folder"):
        import_hoi4d(tmp_path, hand="builtin")
    with pytest.raises(InvalidInputError, match="not a folder"):
        import_hoi4d(tmp_path / "absent", hand="builtin")


def test_cams_preprocess_imports_a_hoi4d_folder(clean, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from cams.representation.preprocess import read_training_file
    from cli.main import app

    root, _ = clean
    runner = CliRunner()
    result = runner.invoke(
        app, ["preprocess", "--data", str(root), "--describe", "--hand", "builtin"]
    )
    assert result.exit_code == 0, result.output
    assert "1 imported" in result.output
    out = tmp_path / "train.npz"
    args = ["preprocess", "--data", str(root), "--out", str(out), "--hand", "builtin"]
    result = runner.invoke(app, [*args, "--stages", "motion"])
    assert result.exit_code == 0, result.output
    arrays, manifest = read_training_file(out)
    assert manifest["category"] == "laptop" and manifest["parameters"]["stages"] == "motion"
    assert [s["file"] for s in manifest["sequences"]] == ["-".join(KEY)]
    assert arrays["stage_frames"].shape[1] >= 2  # the approach and the opening, found
    monkeypatch.setenv("CAMS_MANO_DIR", str(tmp_path / "no-mano"))
    again = tmp_path / "mano.npz"
    result = runner.invoke(app, ["preprocess", "--data", str(root), "--out", str(again)])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert not again.exists()
