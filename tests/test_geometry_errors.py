"""Bad input: each case gets a typed error naming the problem; nothing panics or crashes."""

import numpy as np
import pytest
import trimesh

from cams import _geom
from cams.errors import CamsError, DTypeError, InvalidInputError, InvalidMeshError, ShapeError
from cams.geometry import Mesh, set_num_threads

TETRA_V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


@pytest.fixture(scope="module")
def tetra():
    return Mesh(TETRA_V, TETRA_F)


@pytest.mark.parametrize(
    ("vertices", "faces", "error", "match"),
    [
        (
            np.where(np.arange(12).reshape(4, 3) == 5, np.nan, TETRA_V),
            TETRA_F,
            InvalidMeshError,
            "vertex 1 has a non-finite",
        ),
        (
            np.where(np.arange(12).reshape(4, 3) == 0, np.inf, TETRA_V),
            TETRA_F,
            InvalidMeshError,
            "vertex 0",
        ),
        (TETRA_V, np.array([[0, 1, 4]]), InvalidMeshError, "face 0 refers to vertex 4"),
        (TETRA_V, np.array([[0, -1, 2]]), InvalidMeshError, "vertex -1"),
        (np.zeros((0, 3)), np.zeros((0, 3), dtype=int), InvalidMeshError, "empty"),
        (TETRA_V, np.zeros((0, 3), dtype=int), InvalidMeshError, "empty"),
        (np.zeros((3, 3)), np.array([[0, 1, 2]]), InvalidMeshError, "degenerate"),
        (TETRA_V[:, :2], TETRA_F, ShapeError, r"vertices must have shape \(V, 3\), got \(4, 2\)"),
        (TETRA_V, TETRA_F[:, :2], ShapeError, "faces must have shape"),
        (TETRA_V.astype(str), TETRA_F, DTypeError, "real numbers"),
        (TETRA_V.astype(complex), TETRA_F, DTypeError, "real numbers"),
        (TETRA_V, TETRA_F + 0.5, DTypeError, "integer indices"),
        (TETRA_V, TETRA_F.astype(bool), DTypeError, "integer indices"),
        ("not an array", TETRA_F, DTypeError, "real numbers"),
    ],
)
def test_bad_meshes_are_refused(vertices, faces, error, match):
    with pytest.raises(error, match=match) as info:
        Mesh(vertices, faces)
    assert isinstance(info.value, CamsError)
    assert isinstance(info.value, ValueError | TypeError)


def test_the_wrapper_accepts_any_real_layout_and_dtype(tetra):
    points = np.asfortranarray(np.random.default_rng(0).uniform(-1, 2, (50, 3)))
    expected = tetra.signed_distance(np.ascontiguousarray(points)).distance
    np.testing.assert_array_equal(tetra.signed_distance(points).distance, expected)
    np.testing.assert_array_equal(
        tetra.signed_distance(points[::1].astype(np.float32)).distance,
        tetra.signed_distance(points.astype(np.float32).astype(float)).distance,
    )
    np.testing.assert_array_equal(tetra.signed_distance(points.tolist()).distance, expected)
    ints = Mesh(TETRA_V.astype(np.int32), TETRA_F.astype(np.uint8))
    assert ints.is_closed
    float_faces = Mesh(TETRA_V, TETRA_F.astype(float))
    assert float_faces.is_closed


def test_the_extension_itself_names_dtype_layout_and_shape_problems():
    with pytest.raises(DTypeError, match="vertices must have dtype float64, got int32"):
        _geom.Mesh(TETRA_V.astype(np.int32), TETRA_F)
    with pytest.raises(DTypeError, match="faces must have dtype int64"):
        _geom.Mesh(TETRA_V, TETRA_F.astype(np.int32))
    with pytest.raises(DTypeError, match="C-contiguous"):
        _geom.Mesh(np.asfortranarray(TETRA_V), TETRA_F)
    with pytest.raises(DTypeError, match="must be a numpy array"):
        _geom.Mesh([[0.0, 0.0, 0.0]], TETRA_F)
    with pytest.raises(ShapeError, match=r"\(N, 3\)"):
        _geom.Mesh(TETRA_V, TETRA_F).signed_distance(np.zeros((3, 4)), "pseudonormal", np.inf)
    with pytest.raises(DTypeError, match="C-contiguous"):
        _geom.Mesh(TETRA_V, TETRA_F).signed_distance(
            np.zeros((3, 6))[:, ::2], "pseudonormal", np.inf
        )


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda m: m.signed_distance([[0, 0, np.nan]]), InvalidInputError, "not finite"),
        (lambda m: m.signed_distance([[0, 0, np.inf]]), InvalidInputError, "not finite"),
        (lambda m: m.signed_distance(np.zeros((2, 2))), ShapeError, r"\(N, 3\)"),
        (lambda m: m.signed_distance(np.zeros(3)), ShapeError, r"\(N, 3\)"),
        (
            lambda m: m.signed_distance(np.zeros((2, 3)), sign="ray"),
            InvalidInputError,
            "sign must be one of",
        ),
        (
            lambda m: m.signed_distance(np.zeros((2, 3)), max_distance=0),
            InvalidInputError,
            "max_distance must be a positive",
        ),
        (
            lambda m: m.signed_distance(np.zeros((2, 3)), max_distance=np.nan),
            InvalidInputError,
            "max_distance",
        ),
        (lambda m: m.winding_number([["a", "b", "c"]]), DTypeError, "real numbers"),
        (
            lambda m: m.project_contact(np.zeros((2, 3)), np.zeros((2, 3))),
            InvalidInputError,
            "normals.0. has zero length",
        ),
        (
            lambda m: m.project_contact(np.zeros((2, 3)), np.ones((3, 3))),
            ShapeError,
            r"normals must have shape \(2, 3\)",
        ),
        (
            lambda m: m.project_contact(np.zeros((1, 3)), np.ones((1, 3)), max_angle=200),
            InvalidInputError,
            "between 0 and 180",
        ),
        (lambda m: m.contact_patch([0, 0, 0], [0, 0, 0]), InvalidInputError, "zero length"),
        (lambda m: m.contact_patch([0, 0], [0, 0, 1]), ShapeError, "position"),
        (
            lambda m: m.hand_part_frames(np.zeros((2, 5, 3)), np.tile(np.eye(4), (3, 1, 1))),
            ShapeError,
            r"poses must have shape \(2, 4, 4\)",
        ),
        (
            lambda m: m.hand_part_frames(np.zeros((1, 5, 3)), 2 * np.eye(4)[None]),
            InvalidInputError,
            r"poses\[0\] is not a rigid",
        ),
        (
            lambda m: m.hand_part_frames(np.zeros((1, 5, 3)), np.diag([1.0, 1, -1, 1])[None]),
            InvalidInputError,
            "rigid",
        ),
        (
            lambda m: m.hand_part_frames(np.zeros((1, 5, 3)), axis=([0, 0, 0], [0, 0, 0])),
            InvalidInputError,
            "zero length",
        ),
        (
            lambda m: m.hand_part_frames(np.zeros((1, 5, 3)), contact_distance=-1),
            InvalidInputError,
            "contact_distance",
        ),
        (lambda m: m.hand_part_frames(np.full((1, 5, 3), np.nan)), InvalidInputError, "not finite"),
    ],
)
def test_bad_queries_are_refused(tetra, call, error, match):
    with pytest.raises(error, match=match):
        call(tetra)


def test_set_num_threads_refuses_nonsense():
    with pytest.raises(InvalidInputError):
        set_num_threads(-1)
    with pytest.raises(InvalidInputError):
        set_num_threads(1.5)


def test_missing_and_unreadable_mesh_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="no mesh file"):
        Mesh.load(tmp_path / "nope.stl")
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(b"\x00\x01 not an stl")
    with pytest.raises(InvalidMeshError):
        Mesh.load(garbage)
    good = tmp_path / "box.obj"
    trimesh.creation.box().export(good)
    assert Mesh.load(good).is_closed


def test_a_non_finite_value_is_named_by_plain_indices(tetra):
    # numpy 2 printed the index as [np.int64(1), np.int64(2)], which is no sentence for a user.
    points = np.zeros((3, 3))
    points[1, 2] = np.nan
    with pytest.raises(InvalidInputError) as info:
        tetra.signed_distance(points)
    assert "[1, 2] is not finite (NaN or inf)" in str(info.value)
    assert "np." not in str(info.value)


def test_an_invalid_mesh_file_is_named_in_the_error(tmp_path):
    # `cams geometry inspect a.obj b.obj` said "vertex 0 has a non-finite coordinate" without
    # saying which of the files holds it.
    bad = tmp_path / "bad.obj"
    bad.write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n")
    with pytest.raises(InvalidMeshError, match="non-finite") as info:
        Mesh.load(bad)
    assert str(bad) in str(info.value)
