"""Reading hand model files: MANO's .pkl (without chumpy) and .npz, into :class:`HandArrays`.

A pickle is code. The official ``MANO_RIGHT.pkl`` / ``MANO_LEFT.pkl`` are Python-2 pickles whose
``shapedirs`` (and, in some releases, other arrays) are chumpy objects, and whose
``J_regressor`` is a scipy sparse matrix under a module path that newer scipy removed. They go
through :class:`_MANOUnpickler`, which builds only numpy arrays, plain containers and inert
stand-ins for the chumpy and scipy classes, and refuses every other class.
"""

from __future__ import annotations

import importlib
import io
import os
import pickle
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from cams.errors import ModelFileError

__all__ = [
    "MANO_ENV_VAR",
    "HandArrays",
    "find_mano_file",
    "read_mano_file",
    "with_fixed_left_shapedirs",
]

#: Environment variable naming the folder that holds MANO_RIGHT.pkl / MANO_LEFT.pkl.
MANO_ENV_VAR = "CAMS_MANO_DIR"

_MANO_HELP = (
    "MANO is licensed by the Max Planck Institute: register and download it at "
    "https://mano.is.tue.mpg.de, then pass its folder with --mano-dir or set "
    f"{MANO_ENV_VAR}. CAMS's built-in hand works without it."
)

#: MANO's fingertip vertices (manopth/manotorch), thumb, index, middle, ring, little.
MANO_TIPS = {"right": (745, 317, 444, 556, 673), "left": (745, 317, 445, 556, 673)}


#: Mirroring x maps a rotation R to M R M (M = diag(-1, 1, 1)): entry (i, j) of R - I changes
#: sign by m_i m_j. Pose blend shapes are linear in those 9 entries per joint (15 joints).
_MIRROR_ROTATION_SIGNS = np.tile(np.outer([-1.0, 1.0, 1.0], [-1.0, 1.0, 1.0]).ravel(), 15)


@dataclass(frozen=True)
class HandArrays:
    """Everything a skinned hand needs, in MANO's layout (numpy, float64).

    Attributes:
        name: which model ("MANO", "built-in").
        side: "right" or "left".
        v_template: (V, 3) rest vertices, metres, flat hand.
        faces: (F, 3) int64 triangles, counter-clockwise seen from outside.
        weights: (V, J) skinning weights, rows sum to 1.
        J_regressor: (J, V) dense joint regressor.
        parents: (J,) int64 parent of each joint, -1 for the root.
        shapedirs: (V, 3, S) shape blend shapes.
        posedirs: (V, 3, 9 (J - 1)) pose blend shapes.
        hands_components: (45, 45) PCA basis of the finger pose, one component per row.
        hands_mean: (45,) mean finger pose (axis-angle).
        tip_vertex_ids: (5,) int64 fingertip vertices, thumb, index, middle, ring, little.
        vertex_finger: (V,) int64 finger label (0 palm, 1 thumb .. 5 little), or None to
            derive it from the skinning weights.
    """

    name: str
    side: str
    v_template: np.ndarray
    faces: np.ndarray
    weights: np.ndarray
    J_regressor: np.ndarray
    parents: np.ndarray
    shapedirs: np.ndarray
    posedirs: np.ndarray
    hands_components: np.ndarray
    hands_mean: np.ndarray
    tip_vertex_ids: np.ndarray
    vertex_finger: np.ndarray | None = None

    def __post_init__(self) -> None:
        _check_consistent(self)

    def mirrored(self) -> HandArrays:
        """The other hand: x -> -x, faces re-wound; the same joints, weights and tips."""
        flip = np.array([-1.0, 1.0, 1.0])
        return replace(
            self,
            side="left" if self.side == "right" else "right",
            v_template=self.v_template * flip,
            faces=self.faces[:, ::-1].copy(),
            shapedirs=self.shapedirs * flip[None, :, None],
            posedirs=self.posedirs * flip[None, :, None] * _MIRROR_ROTATION_SIGNS[None, None],
            # Mirroring a rotation negates the y and z components of its axis-angle.
            hands_components=self.hands_components * np.tile([1.0, -1.0, -1.0], 15)[None],
            hands_mean=self.hands_mean * np.tile([1.0, -1.0, -1.0], 15),
        )


def with_fixed_left_shapedirs(left: HandArrays, right: HandArrays) -> HandArrays:
    """Fix the released left MANO model, whose shapedirs are the right model's (smplx #48).

    When the x components agree (sum of absolute differences < 1), they are negated, so that
    equal betas give mirrored hands. A left model that is already fixed is returned as is.
    """
    if left.shapedirs.shape != right.shapedirs.shape:
        return left
    if np.abs(left.shapedirs[:, 0, :] - right.shapedirs[:, 0, :]).sum() >= 1.0:
        return left
    shapedirs = left.shapedirs.copy()
    shapedirs[:, 0, :] *= -1.0
    return replace(left, shapedirs=shapedirs)


def _check_consistent(a: HandArrays) -> None:
    v, j = len(a.v_template), len(a.parents)
    expected = {
        "v_template": (a.v_template, (v, 3)),
        "weights": (a.weights, (v, j)),
        "J_regressor": (a.J_regressor, (j, v)),
        "posedirs": (a.posedirs, (v, 3, 9 * (j - 1))),
        "hands_components": (a.hands_components, (45, 45)),
        "hands_mean": (a.hands_mean, (45,)),
        "tip_vertex_ids": (a.tip_vertex_ids, (5,)),
    }
    for key, (array, shape) in expected.items():
        if array.shape != shape:
            raise ModelFileError(
                f"{a.name} array {key!r} has shape {array.shape}, expected {shape}"
            )
    if a.shapedirs.ndim != 3 or a.shapedirs.shape[:2] != (v, 3):
        raise ModelFileError(
            f"{a.name} shapedirs has shape {a.shapedirs.shape}, expected ({v}, 3, S)"
        )
    if a.faces.ndim != 2 or a.faces.shape[1] != 3 or a.faces.min() < 0 or a.faces.max() >= v:
        raise ModelFileError(f"{a.name} faces must be (F, 3) indices into its {v} vertices")
    if a.parents[0] != -1 or any(not 0 <= p < i for i, p in enumerate(a.parents[1:], start=1)):
        raise ModelFileError(f"{a.name} kinematic tree is not a tree rooted at joint 0")
    if a.tip_vertex_ids.min() < 0 or a.tip_vertex_ids.max() >= v:
        raise ModelFileError(f"{a.name} fingertip vertex ids are outside its {v} vertices")
    arrays = [a.v_template, a.weights, a.J_regressor, a.shapedirs, a.posedirs]
    if not all(np.isfinite(x).all() for x in arrays):
        raise ModelFileError(f"{a.name} holds NaN or inf values")


# --------------------------------------------------------------------------- locating
def find_mano_file(side: str, mano_dir: str | os.PathLike[str] | None = None) -> Path:
    """The MANO model file for a side, from ``mano_dir`` or ``$CAMS_MANO_DIR``.

    ``mano_dir`` may be the folder (holding ``MANO_RIGHT.pkl`` / ``.npz``) or the file itself.

    Raises:
        FileNotFoundError: with where to get MANO and how to point CAMS at it.
    """
    location = mano_dir if mano_dir is not None else os.environ.get(MANO_ENV_VAR)
    if not location:
        raise FileNotFoundError(f"no MANO model given. {_MANO_HELP}")
    path = Path(location)
    if path.is_file():
        return path
    stem = f"MANO_{side.upper()}"
    for candidate in (path / f"{stem}.pkl", path / f"{stem}.npz"):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"no {stem}.pkl or {stem}.npz in {os.fspath(path)!r}. {_MANO_HELP}")


# --------------------------------------------------------------------------- unpickling
class _Stub:
    """Inert stand-in for a chumpy or scipy object: it only keeps its pickled state."""

    kind = ""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args = args
        self.state: Any = None

    def __setstate__(self, state: Any) -> None:
        self.state = state


def _stub_class(kind: str) -> type[_Stub]:
    return type(f"_Stub_{kind.replace('.', '_')}", (_Stub,), {"kind": kind})


def _numpy_multiarray() -> Any:
    try:
        return importlib.import_module("numpy._core.multiarray")
    except ImportError:  # numpy < 2
        return importlib.import_module("numpy.core.multiarray")


class _MANOUnpickler(pickle.Unpickler):
    """Builds numpy arrays, plain containers and stubs; refuses every other class."""

    _SPARSE = frozenset({"csc_matrix", "csr_matrix"})

    def find_class(self, module: str, name: str) -> Any:
        if module.startswith("chumpy"):
            return _stub_class(f"chumpy.{name}")
        if module.startswith("scipy.sparse") and name in self._SPARSE:
            return _stub_class(f"sparse.{name}")
        if module in {"numpy.core.multiarray", "numpy._core.multiarray"} and name in {
            "_reconstruct",
            "scalar",
        }:
            return getattr(_numpy_multiarray(), name)
        if module == "numpy" and name in {"ndarray", "dtype"}:
            return getattr(np, name)
        if module in {"copyreg", "copy_reg"} and name == "_reconstructor":
            import copyreg

            return copyreg._reconstructor  # type: ignore[attr-defined]
        if module in {"builtins", "__builtin__"} and name == "object":
            return object
        if module == "_codecs" and name == "encode":  # how protocol-2 pickles store bytes
            import codecs

            return codecs.encode
        raise pickle.UnpicklingError(f"refusing to load {module}.{name}")


def _evaluate(value: Any) -> Any:
    """Turns stubs into arrays (chumpy's own arithmetic for the classes MANO uses)."""
    if isinstance(value, _Stub):
        state = value.state if isinstance(value.state, dict) else {}
        if value.kind == "chumpy.Ch":
            return np.asarray(_evaluate(state.get("x")))
        if value.kind == "chumpy.Select":
            source = np.asarray(_evaluate(state["a"]))
            picked = source.ravel()[np.asarray(state["idxs"])]
            return picked.reshape(state["preferred_shape"])
        if value.kind.startswith("sparse."):
            return _dense_from_sparse_state(value.kind, state)
        raise ModelFileError(f"the model file holds an unsupported {value.kind} object")
    if isinstance(value, dict):
        return {k: _evaluate(v) for k, v in value.items()}
    return value


def _dense_from_sparse_state(kind: str, state: dict[str, Any]) -> np.ndarray:
    shape = tuple(state.get("_shape", state.get("shape", ())))
    data, indices, indptr = (np.asarray(state[k]) for k in ("data", "indices", "indptr"))
    dense = np.zeros(shape)
    major = 1 if kind == "sparse.csc_matrix" else 0
    for m in range(shape[major]):
        rows = slice(indptr[m], indptr[m + 1])
        if major:
            dense[indices[rows], m] = data[rows]
        else:
            dense[m, indices[rows]] = data[rows]
    return dense


def _read_pickle(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as f:
            raw = _MANOUnpickler(io.BytesIO(f.read()), encoding="latin1").load()
    except ModelFileError:
        raise
    except Exception as err:  # truncated, not a pickle, refused class, ...
        raise ModelFileError(f"cannot read MANO model {os.fspath(path)!r}: {err}") from None
    if not isinstance(raw, dict):
        raise ModelFileError(f"{os.fspath(path)!r} is not a MANO model (no dict inside)")
    return _evaluate(raw)


def _read_npz(path: Path) -> dict[str, Any]:
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except Exception as err:
        raise ModelFileError(f"cannot read MANO model {os.fspath(path)!r}: {err}") from None


_REQUIRED = (
    "v_template",
    "f",
    "weights",
    "J_regressor",
    "kintree_table",
    "shapedirs",
    "posedirs",
    "hands_components",
    "hands_mean",
)


def read_mano_file(path: str | os.PathLike[str], side: str | None = None) -> HandArrays:
    """Read an official MANO ``.pkl`` (no chumpy needed) or a chumpy-free ``.npz``.

    Args:
        path: the model file.
        side: "right" or "left"; guessed from the file name (``MANO_LEFT``) when None.

    Raises:
        FileNotFoundError: no file there.
        ModelFileError: unreadable, corrupted, missing keys or inconsistent shapes.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no MANO model file at {os.fspath(path)!r}. {_MANO_HELP}")
    raw = _read_npz(path) if path.suffix == ".npz" else _read_pickle(path)
    missing = [k for k in _REQUIRED if k not in raw]
    if missing:
        raise ModelFileError(f"{os.fspath(path)!r} lacks the MANO arrays {missing}")
    side = side or ("left" if "LEFT" in path.name.upper() else "right")
    try:
        parents = np.asarray(raw["kintree_table"], dtype=np.int64)[0].copy()
        parents[0] = -1  # the root holds a sentinel (often 2^32 - 1)
        posedirs = np.asarray(raw["posedirs"], dtype=np.float64)
        return HandArrays(
            name="MANO",
            side=side,
            v_template=np.asarray(raw["v_template"], dtype=np.float64),
            faces=np.asarray(raw["f"]).astype(np.int64),
            weights=np.asarray(raw["weights"], dtype=np.float64),
            J_regressor=_dense(raw["J_regressor"]),
            parents=parents,
            shapedirs=np.asarray(raw["shapedirs"], dtype=np.float64),
            posedirs=posedirs,
            hands_components=np.asarray(raw["hands_components"], dtype=np.float64),
            hands_mean=np.asarray(raw["hands_mean"], dtype=np.float64).reshape(-1),
            tip_vertex_ids=np.asarray(MANO_TIPS[side], dtype=np.int64),
        )
    except (ValueError, TypeError, IndexError, KeyError) as err:
        raise ModelFileError(f"{os.fspath(path)!r} is not a consistent MANO model: {err}") from None


def _dense(matrix: Any) -> np.ndarray:
    if hasattr(matrix, "toarray"):  # a real scipy matrix, from an .npz writer that kept one
        return np.asarray(matrix.toarray(), dtype=np.float64)
    return np.asarray(matrix, dtype=np.float64)
