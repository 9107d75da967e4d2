"""Our MANO layer against smplx's (an independent implementation) on MANO-format files.

The files are written here with random but well-formed arrays (the official model is
licensed): one plain pickle, one whose arrays carry chumpy and old scipy class paths like the
official Python-2 release.
"""

import pickle
import sys
import types

import numpy as np
import pytest
import scipy.sparse
import smplx
import torch
from test_io_unpickle import _nested_on_the_stack, _rename_numpy_modules, _shared_dict_bomb

from cams.errors import InvalidInputError, ModelFileError, ShapeError
from cams.hand import HandModel, create_hand_model, load_mano, read_mano_file

V, F, J = 778, 1538, 16
PARENTS = [2**32 - 1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14]


def mano_arrays(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    weights = rng.dirichlet(np.full(J, 0.3), size=V)
    regressor = np.zeros((J, V))
    for j in range(J):
        ids = rng.choice(V, size=20, replace=False)
        regressor[j, ids] = rng.dirichlet(np.ones(20))
    components, _ = np.linalg.qr(rng.normal(size=(45, 45)))
    return {
        "v_template": rng.normal(scale=0.04, size=(V, 3)),
        "f": rng.integers(0, V, size=(F, 3)).astype(np.uint32),
        "weights": weights,
        "J_regressor": scipy.sparse.csc_matrix(regressor),
        "kintree_table": np.array([PARENTS, list(range(J))], dtype=np.int64),
        "shapedirs": rng.normal(scale=0.01, size=(V, 3, 10)),
        "posedirs": rng.normal(scale=0.01, size=(V, 3, 135)),
        "hands_components": components,
        "hands_mean": rng.normal(scale=0.2, size=45),
        "hands_coeffs": rng.normal(size=(30, 45)),
        "J": rng.normal(size=(J, 3)),
        "bs_style": "lbs",
        "bs_type": "lrotmin",
    }


@pytest.fixture(scope="module")
def mano_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mano")
    for seed, side in enumerate(("RIGHT", "LEFT")):
        with open(folder / f"MANO_{side}.pkl", "wb") as f:
            pickle.dump(mano_arrays(seed), f, protocol=2)
    return folder


def _fake_module(monkeypatch, name: str, **classes):
    module = types.ModuleType(name)
    for cls_name, cls in classes.items():
        cls.__module__, cls.__qualname__ = name, cls_name
        setattr(module, cls_name, cls)
    monkeypatch.setitem(sys.modules, name, module)


def chumpy_classes(monkeypatch):
    """Fake chumpy Ch and Select and the old scipy csc_matrix, under the official modules."""

    class Ch:
        pass

    class Select:
        pass

    class csc_matrix:  # the class name the official file refers to
        pass

    _fake_module(monkeypatch, "chumpy")
    _fake_module(monkeypatch, "chumpy.ch", Ch=Ch)
    _fake_module(monkeypatch, "chumpy.reordering", Select=Select)
    _fake_module(monkeypatch, "scipy.sparse.csc", csc_matrix=csc_matrix)
    return Ch, Select, csc_matrix


def _with_state(cls, **state):
    obj = cls()
    obj.__dict__ = state
    return obj


def sparse_state(real) -> dict:
    return {
        "_shape": real.shape,
        "data": real.data,
        "indices": real.indices,
        "indptr": real.indptr,
        "format": "csc",
        "maxprint": 50,
    }


def official_layout(arrays, classes) -> dict:
    """The official layout: shapedirs a chumpy Select over a wider Ch, v_template a Ch,
    J_regressor a csc_matrix under the removed module path scipy.sparse.csc."""
    Ch, Select, csc_matrix = classes
    wide = np.concatenate([arrays["shapedirs"], np.ones((V, 3, 10))], axis=2)
    grid = np.arange(wide.size).reshape(wide.shape)[:, :, :10].ravel()
    select = _with_state(Select, a=_with_state(Ch, x=wide), idxs=grid, preferred_shape=(V, 3, 10))
    template = _with_state(Ch, x=arrays["v_template"])
    sparse = _with_state(csc_matrix, **sparse_state(arrays["J_regressor"]))
    return dict(arrays, shapedirs=select, v_template=template, J_regressor=sparse)


def write_chumpy_pickle(path, arrays, monkeypatch):
    with open(path, "wb") as f:
        pickle.dump(official_layout(arrays, chumpy_classes(monkeypatch)), f, protocol=2)


def smplx_mano(mano_dir, side, use_pca, ncomps, flat):
    return smplx.MANO(
        str(mano_dir),
        is_rhand=side == "right",
        use_pca=use_pca,
        num_pca_comps=ncomps,
        flat_hand_mean=flat,
        dtype=torch.float64,
    )


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("flat", [True, False])
@pytest.mark.parametrize(("use_pca", "ncomps"), [(False, 45), (True, 6), (True, 12)])
def test_vertices_and_joints_match_smplx(mano_dir, side, flat, use_pca, ncomps, capsys):
    theirs = smplx_mano(mano_dir, side, use_pca, ncomps, flat)
    ours = HandModel(
        load_mano(side, mano_dir, fix_left_shapedirs=False),
        flat_hand_mean=flat,
        use_pca=use_pca,
        num_pca_comps=ncomps,
        dtype=torch.float64,
    )
    rng = np.random.default_rng(42)
    batch = 5
    global_orient = torch.tensor(rng.normal(scale=1.0, size=(batch, 3)))
    hand = torch.tensor(rng.normal(scale=0.6, size=(batch, ncomps if use_pca else 45)))
    betas = torch.tensor(rng.normal(size=(batch, 10)))
    wrist = torch.tensor(rng.normal(scale=0.3, size=(batch, 3)))
    out = ours(torch.cat([global_orient, hand], dim=1), wrist, betas)
    # Ours places joint 0 at `wrist`; smplx adds `transl` to a joint 0 that sits at J0(betas).
    rest_root = torch.einsum(
        "v,bvd->bd",
        ours.J_regressor[0],
        ours.v_template + torch.einsum("bk,vdk->bvd", betas, ours.shapedirs),
    )
    ref = theirs(betas=betas, global_orient=global_orient, hand_pose=hand, transl=wrist - rest_root)
    torch.testing.assert_close(out.vertices, ref.vertices, atol=1e-6, rtol=0)
    torch.testing.assert_close(out.joints16, ref.joints[:, :16], atol=1e-6, rtol=0)
    torch.testing.assert_close(out.joints16[:, 0], wrist, atol=1e-12, rtol=0)
    tips = ref.vertices[:, ours.tip_vertex_ids]
    torch.testing.assert_close(out.joints[:, [4, 8, 12, 16, 20]], tips, atol=1e-6, rtol=0)


def test_the_chumpy_pickle_reads_like_the_plain_one(tmp_path, monkeypatch):
    arrays = mano_arrays(0)
    write_chumpy_pickle(tmp_path / "MANO_RIGHT.pkl", arrays, monkeypatch)
    monkeypatch.undo()  # the fake chumpy and scipy modules are gone while reading
    assert "chumpy" not in sys.modules
    got = read_mano_file(tmp_path / "MANO_RIGHT.pkl")
    np.testing.assert_array_equal(got.shapedirs, arrays["shapedirs"])
    np.testing.assert_array_equal(got.v_template, arrays["v_template"])
    np.testing.assert_array_equal(got.J_regressor, arrays["J_regressor"].toarray())
    assert got.parents[0] == -1 and list(got.parents[1:]) == PARENTS[1:]


def test_npz_export_reads_the_same(mano_dir, tmp_path):
    arrays = mano_arrays(0)
    dense = dict(arrays, J_regressor=arrays["J_regressor"].toarray())
    np.savez(
        tmp_path / "MANO_RIGHT.npz", **{k: v for k, v in dense.items() if not isinstance(v, str)}
    )
    a = load_mano("right", tmp_path)
    b = load_mano("right", mano_dir)
    for key in ("v_template", "shapedirs", "posedirs", "J_regressor", "weights"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))


def test_the_left_shapedirs_fix(tmp_path):
    right = mano_arrays(0)
    left = dict(mano_arrays(1), shapedirs=right["shapedirs"].copy())  # the released bug
    for side, arrays in (("RIGHT", right), ("LEFT", left)):
        with open(tmp_path / f"MANO_{side}.pkl", "wb") as f:
            pickle.dump(arrays, f, protocol=2)
    fixed = load_mano("left", tmp_path)
    np.testing.assert_array_equal(fixed.shapedirs[:, 0], -right["shapedirs"][:, 0])
    np.testing.assert_array_equal(fixed.shapedirs[:, 1:], right["shapedirs"][:, 1:])
    unfixed = load_mano("left", tmp_path, fix_left_shapedirs=False)
    np.testing.assert_array_equal(unfixed.shapedirs, right["shapedirs"])


class _Evil:
    def __reduce__(self):
        return (print, ("this must never run",))


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"", "cannot read"),
        (b"\x80\x02not a pickle at all", "cannot read"),
        (pickle.dumps([1, 2, 3], protocol=2), "not a MANO model"),
        (pickle.dumps({"v_template": np.zeros((3, 3))}, protocol=2), "lacks the MANO arrays"),
        (
            pickle.dumps({"x": _Evil()}, protocol=2),
            r"refusing to load (__builtin__|builtins)\.print",
        ),
    ],
    ids=["empty", "garbage", "a-list", "missing-keys", "code"],
)
def test_bad_model_files_are_refused(tmp_path, content, match, capsys):
    path = tmp_path / "MANO_RIGHT.pkl"
    path.write_bytes(content)
    with pytest.raises(ModelFileError, match=match):
        read_mano_file(path)
    assert "must never run" not in capsys.readouterr().out


def test_truncated_and_inconsistent_files(tmp_path):
    good = pickle.dumps(mano_arrays(0), protocol=2)
    (tmp_path / "MANO_RIGHT.pkl").write_bytes(good[: len(good) // 2])
    with pytest.raises(ModelFileError, match="cannot read"):
        read_mano_file(tmp_path / "MANO_RIGHT.pkl")
    bad = dict(mano_arrays(0), weights=np.ones((V, 15)))
    (tmp_path / "MANO_RIGHT.pkl").write_bytes(pickle.dumps(bad, protocol=2))
    with pytest.raises(ModelFileError, match="weights"):
        read_mano_file(tmp_path / "MANO_RIGHT.pkl")


def test_a_missing_model_says_where_to_get_mano(tmp_path, monkeypatch):
    monkeypatch.delenv("CAMS_MANO_DIR", raising=False)
    with pytest.raises(FileNotFoundError, match=r"mano\.is\.tue\.mpg\.de.*CAMS_MANO_DIR.*built-in"):
        create_hand_model("mano")
    with pytest.raises(FileNotFoundError, match=r"no MANO_RIGHT\.pkl or MANO_RIGHT\.npz"):
        load_mano("right", tmp_path)
    monkeypatch.setenv("CAMS_MANO_DIR", str(tmp_path))
    with pytest.raises(FileNotFoundError, match=str(tmp_path)):
        load_mano("right")


def test_bad_poses_are_refused(mano_dir):
    hand = create_hand_model("mano", mano_dir=mano_dir, dtype=torch.float64)
    with pytest.raises(ShapeError, match=r"pose must have shape \(B, 48\)"):
        hand(torch.zeros(2, 45))
    with pytest.raises(InvalidInputError, match="NaN"):
        hand(torch.full((1, 48), float("nan")))
    with pytest.raises(ShapeError, match="wrist"):
        hand(torch.zeros(2, 48), torch.zeros(3, 3))
    with pytest.raises(ShapeError, match="shape"):
        hand(torch.zeros(2, 48), torch.zeros(2, 3), torch.zeros(2, 4))
    with pytest.raises(InvalidInputError, match=r"torch\.Tensor"):
        hand(np.zeros((1, 48)))
    with pytest.raises(InvalidInputError, match="num_pca_comps"):
        create_hand_model("mano", mano_dir=mano_dir, use_pca=True, num_pca_comps=0)


def test_the_model_is_named_by_its_identifier(mano_dir):
    arrays = read_mano_file(mano_dir / "MANO_RIGHT.pkl")
    assert (arrays.name, arrays.label) == ("mano", "MANO")
    hand = create_hand_model("mano", mano_dir=mano_dir)
    assert (hand.name, hand.label) == ("mano", "MANO")


@pytest.mark.parametrize("numpy_1", [False, True], ids=["numpy-2", "numpy-1"])
@pytest.mark.parametrize("protocol", [2, 5])
def test_chumpy_free_pickles_of_numpy_1_and_2_are_read(tmp_path, protocol, numpy_1):
    """numpy 2 writes protocol 5 with numpy._core.numeric._frombuffer (refused before), numpy 1
    the same under numpy.core; a scipy matrix's arrays go the same way."""
    arrays = mano_arrays(0)
    data = pickle.dumps(arrays, protocol=protocol)
    if numpy_1:
        data = _rename_numpy_modules(data)
    (tmp_path / "MANO_RIGHT.pkl").write_bytes(data)
    got = read_mano_file(tmp_path / "MANO_RIGHT.pkl")
    np.testing.assert_array_equal(got.J_regressor, arrays["J_regressor"].toarray())
    for key in ("v_template", "weights", "shapedirs", "posedirs", "hands_mean"):
        np.testing.assert_array_equal(getattr(got, key), arrays[key])


def _official_with(monkeypatch, tmp_path, change):
    """An official-layout pickle after ``change(layout, classes)``; the path it was written to."""
    classes = chumpy_classes(monkeypatch)
    layout = official_layout(mano_arrays(0), classes)
    change(layout, classes)
    path = tmp_path / "MANO_RIGHT.pkl"
    path.write_bytes(pickle.dumps(layout, protocol=2))
    monkeypatch.undo()
    return path


def _sparse(**changes):
    def change(layout, classes):
        state = dict(sparse_state(mano_arrays(0)["J_regressor"]), **changes)
        layout["J_regressor"] = _with_state(classes[2], **state)

    return change


def _select_state(**state):
    def change(layout, classes):
        layout["shapedirs"] = _with_state(classes[1], **state)

    return change


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (_select_state(), r"'shapedirs' is a chumpy\.reordering\.Select without \['a', 'idxs'"),
        (
            _select_state(a=np.zeros(5), idxs=np.array([0, 9]), preferred_shape=(2,)),
            "selects outside its 5 source values",
        ),
        (
            _select_state(a=np.zeros(5), idxs=np.array([0.5]), preferred_shape=(1,)),
            "other than a list of indices",
        ),
        (
            _select_state(a=np.zeros(5), idxs=np.array([0, 1]), preferred_shape=(3,)),
            r"selects 2 values into the shape \(3,\)",
        ),
        (
            lambda layout, classes: layout.update(v_template=classes[0]()),
            r"'v_template' is a chumpy\.ch\.Ch without \['x'\]",
        ),
        (
            lambda layout, classes: layout.update(J_regressor=classes[2]()),
            "'J_regressor' is a scipy.sparse.csc_matrix without",
        ),
        (_sparse(indices=np.full(J * 20, J)), f"index outside its {J} rows"),
        (_sparse(_shape=(10**7, 10**7)), "would hold 100,000,000,000,000 values once dense"),
        (_sparse(_shape=(J, V, 1)), r"no \(rows, columns\) shape"),
        (_sparse(indptr=np.arange(V + 1)[::-1].copy()), "inconsistent data, indices and pointers"),
        (_sparse(indptr=np.zeros(3, dtype=np.int64)), "inconsistent data, indices and pointers"),
        (
            lambda layout, classes: layout.update(
                J_regressor=_with_state(
                    classes[2], **sparse_state(scipy.sparse.csc_matrix(np.ones((J, V - 1))))
                )
            ),
            r"'J_regressor' has shape \(16, 777\), expected \(16, 778\)",
        ),
    ],
    ids=[
        "select-without-state",
        "select-out-of-range",
        "select-float-indices",
        "select-wrong-shape",
        "ch-without-state",
        "sparse-without-state",
        "sparse-index-out-of-range",
        "sparse-huge-shape",
        "sparse-3d-shape",
        "sparse-decreasing-pointers",
        "sparse-short-pointers",
        "sparse-wrong-columns",
    ],
)
def test_broken_chumpy_and_sparse_objects_are_one_sentence(tmp_path, monkeypatch, change, match):
    path = _official_with(monkeypatch, tmp_path, change)
    with pytest.raises(ModelFileError, match=match) as caught:
        read_mano_file(path)
    assert str(path) in str(caught.value) and "\n" not in str(caught.value)


@pytest.mark.parametrize(
    "key",
    [
        "hands_mean",
        "v_template",
        "shapedirs",
        "posedirs",
        "J_regressor",
        "weights",
        "hands_components",
    ],
)
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nan_or_inf_in_any_array_the_model_uses_is_refused(tmp_path, key, bad):
    arrays = mano_arrays(0)
    if key == "J_regressor":
        arrays[key] = arrays[key].toarray()
    arrays[key] = arrays[key].copy()
    arrays[key].reshape(-1)[3] = bad
    path = tmp_path / "MANO_RIGHT.pkl"
    path.write_bytes(pickle.dumps(arrays, protocol=2))
    with pytest.raises(ModelFileError, match=f"array '{key}' holds NaN or inf"):
        read_mano_file(path)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        (
            {"kintree_table": np.zeros((3, J), dtype=np.int64)},
            r"'kintree_table' has shape \(3, 16\)",
        ),
        (
            {"kintree_table": np.zeros((2, J))},
            "'kintree_table' must hold integers, not dtype float64",
        ),
        ({"f": np.zeros((F, 3))}, "'f' must hold integers"),
        ({"f": np.full((F, 3), V, dtype=np.uint32)}, f"faces must be .* into its {V} vertices"),
        ({"f": np.zeros((0, 3), dtype=np.uint32)}, "faces must be"),
        ({"J_regressor": np.ones((J, V - 1))}, r"'J_regressor' has shape \(16, 777\)"),
        ({"weights": np.ones((V, J + 1))}, "'weights' has shape"),
        ({"posedirs": np.ones((V, 3, 134))}, "'posedirs' has shape"),
        ({"hands_components": np.ones((44, 45))}, "'hands_components' has shape"),
        ({"shapedirs": np.ones((V, 10))}, "'shapedirs' has shape"),
        ({"v_template": np.zeros(3)}, r"'v_template' has shape \(3,\), expected \(V, 3\)"),
        ({"v_template": np.array(["x"] * 3)}, "'v_template' must hold real numbers, not dtype <U1"),
        ({"hands_mean": "flat"}, "'hands_mean' must hold real numbers, not str"),
        (
            {
                "kintree_table": np.array([[2**32 - 1, 0, 1], [0, 1, 2]], dtype=np.int64),
                "weights": np.full((V, 3), 1 / 3),
                "J_regressor": np.full((3, V), 1 / V),
                "posedirs": np.zeros((V, 3, 18)),
            },
            "has 3 joints; the hand layer needs MANO's 16",
        ),
    ],
    ids=[
        "kintree-3-rows",
        "kintree-floats",
        "float-faces",
        "faces-out-of-range",
        "no-faces",
        "regressor-columns",
        "weights-columns",
        "posedirs",
        "components",
        "shapedirs-2d",
        "1d-template",
        "text-template",
        "text-mean",
        "3-joints",
    ],
)
def test_every_field_is_checked_for_type_and_shape(tmp_path, changes, match):
    path = tmp_path / "MANO_RIGHT.pkl"
    path.write_bytes(pickle.dumps(dict(mano_arrays(0), **changes), protocol=2))
    with pytest.raises(ModelFileError, match=match):
        read_mano_file(path)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (_nested_on_the_stack(5000), "nest more than 100 deep"),
        (_shared_dict_bomb(25), "expands to more than 1,000,000 objects"),
    ],
    ids=["dicts-5000-deep", "shared-dicts-303-bytes"],
)
def test_pickle_bombs_are_refused_before_anything_is_built(tmp_path, content, match):
    path = tmp_path / "MANO_RIGHT.pkl"
    path.write_bytes(content)
    with pytest.raises(ModelFileError, match=match):
        read_mano_file(path)


def test_bad_npz_files_are_refused_without_unsafe_advice(tmp_path):
    path = tmp_path / "MANO_RIGHT.npz"
    path.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(ModelFileError, match="not an npz archive"):
        read_mano_file(path)
    arrays = dict(mano_arrays(0), J_regressor=mano_arrays(0)["J_regressor"].toarray())
    arrays["hands_mean"] = np.array([None] * 45, dtype=object)
    np.savez(path, **{k: v for k, v in arrays.items() if not isinstance(v, str)})
    with pytest.raises(ModelFileError, match="holds Python objects") as caught:
        read_mano_file(path)
    assert "allow_pickle" not in str(caught.value)


def test_a_side_that_is_not_a_side_is_refused(mano_dir):
    with pytest.raises(InvalidInputError, match="side must be 'right' or 'left'"):
        read_mano_file(mano_dir / "MANO_RIGHT.pkl", side="up")


def test_npz_members_are_bounded_before_they_are_inflated(tmp_path, monkeypatch):
    arrays = dict(mano_arrays(0), J_regressor=mano_arrays(0)["J_regressor"].toarray())
    numeric = {k: v for k, v in arrays.items() if not isinstance(v, str)}
    path = tmp_path / "MANO_RIGHT.npz"
    # A member the model does not use is never read (here it could not be: Python objects).
    np.savez(path, **numeric, extra=np.array([None], dtype=object))
    np.testing.assert_array_equal(read_mano_file(path).posedirs, arrays["posedirs"])
    # Zero pose blend shapes: small on disk, 2.5 MB once inflated.
    np.savez_compressed(path, **dict(numeric, posedirs=np.zeros((V, 3, 135))))
    assert path.stat().st_size < 1_000_000
    monkeypatch.setattr("cams.hand.model_file.MAX_MODEL_FILE_BYTES", 1_000_000)
    with pytest.raises(
        ModelFileError, match=r"would inflate to [\d,]+ bytes, more than the 1,000,000"
    ):
        read_mano_file(path)
