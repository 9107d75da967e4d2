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


def write_chumpy_pickle(path, arrays, monkeypatch):
    """The official layout: shapedirs a chumpy Select over a wider Ch, v_template a Ch,
    J_regressor a csc_matrix under the removed module path scipy.sparse.csc."""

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
    wide = np.concatenate([arrays["shapedirs"], np.ones((V, 3, 10))], axis=2)
    source = Ch()
    source.__dict__ = {"x": wide}
    select = Select()
    grid = np.arange(wide.size).reshape(wide.shape)[:, :, :10].ravel()
    select.__dict__ = {"a": source, "idxs": grid, "preferred_shape": (V, 3, 10)}
    template = Ch()
    template.__dict__ = {"x": arrays["v_template"]}
    real = arrays["J_regressor"]
    sparse = csc_matrix()
    sparse.__dict__ = {
        "_shape": real.shape,
        "data": real.data,
        "indices": real.indices,
        "indptr": real.indptr,
        "format": "csc",
        "maxprint": 50,
    }
    official = dict(arrays, shapedirs=select, v_template=template, J_regressor=sparse)
    with open(path, "wb") as f:
        pickle.dump(official, f, protocol=2)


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
