"""Reading hand model files: MANO's .pkl (without chumpy) and .npz, into :class:`HandArrays`.

A pickle is code. The official ``MANO_RIGHT.pkl`` / ``MANO_LEFT.pkl`` are Python-2 pickles whose
``shapedirs`` (and, in some releases, other arrays) are chumpy objects, and whose
``J_regressor`` is a scipy sparse matrix under a module path that newer scipy removed. They go
through :func:`cams.io.unpickle.read_pickle_file`, which builds only numpy arrays, plain
containers and the inert stand-ins for chumpy's ``Ch`` and ``Select`` and scipy's CSC / CSR
matrices listed here, and refuses every other class. The stand-ins are then evaluated (checked
first: a sparse matrix's declared size is bounded before it is expanded), and every array the
hand layer uses is checked for shape and finiteness.
"""

from __future__ import annotations

import math
import os
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from cams.constants import MAX_MODEL_ARRAY_ELEMENTS, MAX_MODEL_FILE_BYTES
from cams.errors import InvalidInputError, ModelFileError
from cams.io.unpickle import ARRAY_GLOBALS, StandIn, read_pickle_file, stand_in_class

__all__ = [
    "HAND_MODEL_LABELS",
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

#: Human-readable name of each hand model identifier ("builtin", "mano": motion files, the
#: CLI's ``--model`` and :attr:`HandArrays.name` all use the identifiers).
HAND_MODEL_LABELS = {"builtin": "built-in", "mano": "MANO"}

#: MANO's fingertip vertices (manopth/manotorch), thumb, index, middle, ring, little.
MANO_TIPS = {"right": (745, 317, 444, 556, 673), "left": (745, 317, 445, 556, 673)}


#: Mirroring x maps a rotation R to M R M (M = diag(-1, 1, 1)): entry (i, j) of R - I changes
#: sign by m_i m_j. Pose blend shapes are linear in those 9 entries per joint (15 joints).
_MIRROR_ROTATION_SIGNS = np.tile(np.outer([-1.0, 1.0, 1.0], [-1.0, 1.0, 1.0]).ravel(), 15)


@dataclass(frozen=True)
class HandArrays:
    """Everything a skinned hand needs, in MANO's layout (numpy, float64).

    Attributes:
        name: which model, an identifier: "mano" or "builtin" (see :attr:`label`).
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

    @property
    def label(self) -> str:
        """The model's name for people: "MANO", "built-in" (the identifier if unknown)."""
        return HAND_MODEL_LABELS.get(self.name, self.name)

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


#: The arrays of :class:`HandArrays` holding real numbers, and those holding indices.
_REAL_FIELDS = (
    "v_template",
    "weights",
    "J_regressor",
    "shapedirs",
    "posedirs",
    "hands_components",
    "hands_mean",
)
_INDEX_FIELDS = ("faces", "parents", "tip_vertex_ids")


def _check_consistent(a: HandArrays) -> None:
    label = a.label
    if a.side not in ("right", "left"):
        raise ModelFileError(f"{label} hand side must be 'right' or 'left', got {a.side!r}")
    finger = () if a.vertex_finger is None else ("vertex_finger",)
    for key in (*_REAL_FIELDS, *_INDEX_FIELDS, *finger):
        array = getattr(a, key)
        kinds = "biuf" if key in _REAL_FIELDS else "iu"
        if not isinstance(array, np.ndarray) or array.dtype.kind not in kinds:
            what = f"dtype {array.dtype}" if isinstance(array, np.ndarray) else type(array).__name__
            number = "real numbers" if key in _REAL_FIELDS else "integers"
            raise ModelFileError(f"{label} array {key!r} must hold {number}, not {what}")
    if a.parents.shape != (16,):
        raise ModelFileError(
            f"{label} has {a.parents.size} joints; the hand layer needs MANO's 16 "
            "(3 + 15 x 3 pose values)"
        )
    if a.v_template.ndim != 2 or a.v_template.shape[1] != 3:
        raise ModelFileError(
            f"{label} array 'v_template' has shape {a.v_template.shape}, expected (V, 3)"
        )
    v, j = len(a.v_template), len(a.parents)
    expected = {
        "weights": (a.weights, (v, j)),
        "J_regressor": (a.J_regressor, (j, v)),
        "posedirs": (a.posedirs, (v, 3, 9 * (j - 1))),
        "hands_components": (a.hands_components, (45, 45)),
        "hands_mean": (a.hands_mean, (45,)),
        "tip_vertex_ids": (a.tip_vertex_ids, (5,)),
    }
    if a.vertex_finger is not None:
        expected["vertex_finger"] = (a.vertex_finger, (v,))
    for key, (array, shape) in expected.items():
        if array.shape != shape:
            raise ModelFileError(f"{label} array {key!r} has shape {array.shape}, expected {shape}")
    if a.shapedirs.ndim != 3 or a.shapedirs.shape[:2] != (v, 3):
        raise ModelFileError(
            f"{label} array 'shapedirs' has shape {a.shapedirs.shape}, expected ({v}, 3, S)"
        )
    faces = a.faces
    if (
        faces.ndim != 2
        or faces.shape[1] != 3
        or not faces.size
        or faces.min() < 0
        or faces.max() >= v
    ):
        raise ModelFileError(f"{label} faces must be (F, 3) indices into its {v} vertices")
    if a.parents[0] != -1 or any(not 0 <= p < i for i, p in enumerate(a.parents[1:], start=1)):
        raise ModelFileError(f"{label} kinematic tree is not a tree rooted at joint 0")
    if a.tip_vertex_ids.min() < 0 or a.tip_vertex_ids.max() >= v:
        raise ModelFileError(f"{label} fingertip vertex ids are outside its {v} vertices")
    if (
        a.vertex_finger is not None
        and a.vertex_finger.size
        and not (0 <= a.vertex_finger.min() and a.vertex_finger.max() <= 5)
    ):
        raise ModelFileError(f"{label} finger labels must lie in 0 (palm) .. 5 (little)")
    for key in _REAL_FIELDS:  # NaN in hands_mean, say, would make every vertex NaN
        if not np.isfinite(getattr(a, key)).all():
            raise ModelFileError(f"{label} array {key!r} holds NaN or inf values")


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


# --------------------------------------------------------------------------- reading
#: Stand-ins for the classes of the official pickles (chumpy, scipy's old and new paths).
_CHUMPY_CH = stand_in_class("chumpy.ch.Ch")
_CHUMPY_SELECT = stand_in_class("chumpy.reordering.Select")
_CSC_MATRIX = stand_in_class("scipy.sparse.csc_matrix")
_CSR_MATRIX = stand_in_class("scipy.sparse.csr_matrix")

#: What a MANO pickle may name: numpy's array rebuilding and the stand-ins above.
MANO_PICKLE_GLOBALS = MappingProxyType(
    {
        **ARRAY_GLOBALS,
        ("chumpy.ch", "Ch"): _CHUMPY_CH,
        ("chumpy", "Ch"): _CHUMPY_CH,
        ("chumpy.reordering", "Select"): _CHUMPY_SELECT,
        **{
            (module, "csc_matrix"): _CSC_MATRIX
            for module in ("scipy.sparse", "scipy.sparse.csc", "scipy.sparse._csc")
        },
        **{
            (module, "csr_matrix"): _CSR_MATRIX
            for module in ("scipy.sparse", "scipy.sparse.csr", "scipy.sparse._csr")
        },
    }
)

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


def _read_pickle(path: Path) -> dict[Any, Any]:
    raw = read_pickle_file(path, MANO_PICKLE_GLOBALS, what=f"MANO model {os.fspath(path)!r}")
    if not isinstance(raw, dict):
        raise ModelFileError(f"{os.fspath(path)!r} is not a MANO model (no dict inside)")
    return raw


def _read_npz(path: Path) -> dict[str, Any]:
    """The required members only, their declared sizes checked before they are inflated."""
    where = f"MANO model {os.fspath(path)!r}"
    if path.stat().st_size > MAX_MODEL_FILE_BYTES:
        raise ModelFileError(
            f"cannot read {where}: it is larger than {MAX_MODEL_FILE_BYTES:,} bytes"
        )
    if not zipfile.is_zipfile(path):
        raise ModelFileError(f"cannot read {where}: it is not an npz archive")
    try:
        with np.load(path, allow_pickle=False) as data:
            keys = [k for k in _REQUIRED if k in data.files]
            sizes = {info.filename: info.file_size for info in data.zip.infolist()}
            declared = sum(sizes.get(f"{k}.npy", sizes.get(k, 0)) for k in keys)
            if declared > MAX_MODEL_FILE_BYTES:
                raise ModelFileError(
                    f"cannot read {where}: its arrays would inflate to {declared:,} bytes, "
                    f"more than the {MAX_MODEL_FILE_BYTES:,} read"
                )
            return {k: data[k] for k in keys}
    except ModelFileError:
        raise
    except Exception as err:  # zip errors, truncation, object arrays
        reason = (
            "an array in it holds Python objects, which are not read"
            if "allow_pickle" in str(err)
            else str(err)
        )
        raise ModelFileError(f"cannot read {where}: {reason}") from None


def read_mano_file(path: str | os.PathLike[str], side: str | None = None) -> HandArrays:
    """Read an official MANO ``.pkl`` (no chumpy needed) or a chumpy-free ``.npz``.

    Args:
        path: the model file.
        side: "right" or "left"; guessed from the file name (``MANO_LEFT``) when None.

    Raises:
        FileNotFoundError: no file there.
        InvalidInputError: ``side`` is neither "right" nor "left".
        ModelFileError: unreadable, corrupted, too large, missing arrays, inconsistent shapes
            or NaN / inf values (the message names the array).
    """
    path = Path(path)
    if side not in (None, "right", "left"):
        raise InvalidInputError(f"side must be 'right' or 'left', got {side!r}")
    if not path.is_file():
        raise FileNotFoundError(f"no MANO model file at {os.fspath(path)!r}. {_MANO_HELP}")
    raw = _read_npz(path) if path.suffix == ".npz" else _read_pickle(path)
    missing = [k for k in _REQUIRED if k not in raw]
    if missing:
        raise ModelFileError(f"{os.fspath(path)!r} lacks the MANO arrays {missing}")
    side = side or ("left" if "LEFT" in path.name.upper() else "right")
    try:
        return _mano_arrays(raw, side)
    except (ValueError, TypeError, IndexError) as err:  # ModelFileError is a ValueError
        raise ModelFileError(f"{os.fspath(path)!r} is not a consistent MANO model: {err}") from None


def _mano_arrays(raw: dict[Any, Any], side: str) -> HandArrays:
    evaluated: dict[int, np.ndarray] = {}
    values = {key: _evaluate(raw[key], key, evaluated) for key in _REQUIRED}
    table = _numbers(values["kintree_table"], "kintree_table", "iu")
    if table.ndim != 2 or table.shape[0] != 2 or table.shape[1] < 1:
        raise ModelFileError(f"MANO array 'kintree_table' has shape {table.shape}, expected (2, J)")
    parents = table[0].astype(np.int64)
    parents[0] = -1  # the root holds a sentinel (often 2^32 - 1)
    return HandArrays(
        name="mano",
        side=side,
        v_template=_numbers(values["v_template"], "v_template"),
        faces=_numbers(values["f"], "f", "iu").astype(np.int64),
        weights=_numbers(values["weights"], "weights"),
        J_regressor=_numbers(values["J_regressor"], "J_regressor"),
        parents=parents,
        shapedirs=_numbers(values["shapedirs"], "shapedirs"),
        posedirs=_numbers(values["posedirs"], "posedirs"),
        hands_components=_numbers(values["hands_components"], "hands_components"),
        hands_mean=_numbers(values["hands_mean"], "hands_mean").reshape(-1),
        tip_vertex_ids=np.asarray(MANO_TIPS[side], dtype=np.int64),
    )


def _numbers(value: Any, key: str, kinds: str = "biuf") -> np.ndarray:
    """``value`` as an array of numbers (float64 unless integers are asked for)."""
    array = np.asarray(value) if isinstance(value, np.ndarray | list | tuple) else None
    if array is None or array.dtype.kind not in kinds:
        what = f"dtype {array.dtype}" if array is not None else type(value).__name__
        number = "integers" if kinds == "iu" else "real numbers"
        raise ModelFileError(f"MANO array {key!r} must hold {number}, not {what}")
    return array if kinds == "iu" else array.astype(np.float64)


def _evaluate(value: Any, key: str, evaluated: dict[int, np.ndarray]) -> Any:
    """A stand-in's value as an array (chumpy's own arithmetic for the classes MANO uses);
    other values unchanged. Each stand-in is evaluated once, however often it is shared."""
    if not isinstance(value, StandIn):
        return value
    if id(value) not in evaluated:
        if isinstance(value, _CHUMPY_CH):
            (x,) = _state(value, ("x",), key)
            result = np.asarray(_evaluate(x, key, evaluated))
        elif isinstance(value, _CHUMPY_SELECT):
            a, idxs, shape = _state(value, ("a", "idxs", "preferred_shape"), key)
            result = _select(np.asarray(_evaluate(a, key, evaluated)), idxs, shape, key)
        else:
            result = _dense_from_sparse(value, key)
        evaluated[id(value)] = result
    return evaluated[id(value)]


def _state(value: StandIn, names: tuple[str, ...], key: str) -> list[Any]:
    state = value.state
    missing = [n for n in names if not isinstance(state, dict) or n not in state]
    if missing:
        raise ModelFileError(f"its {key!r} is a {value.qualified_name} without {missing}")
    return [state[n] for n in names]


def _sizes(shape: Any) -> tuple[int, ...] | None:
    """``shape`` as a tuple of sizes, or None if it is not one."""
    if not isinstance(shape, tuple | list) or not all(
        isinstance(n, int | np.integer) and not isinstance(n, bool) and n >= 0 for n in shape
    ):
        return None
    return tuple(int(n) for n in shape)


def _select(source: np.ndarray, idxs: Any, shape: Any, key: str) -> np.ndarray:
    """chumpy's ``Select``: ``source.ravel()[idxs].reshape(preferred_shape)``."""
    picks = np.asarray(idxs) if isinstance(idxs, np.ndarray | list | tuple) else None
    if picks is None or picks.ndim != 1 or (picks.size and picks.dtype.kind not in "iu"):
        raise ModelFileError(f"its {key!r} selects with something other than a list of indices")
    if picks.size and (picks.min() < 0 or picks.max() >= source.size):
        raise ModelFileError(f"its {key!r} selects outside its {source.size} source values")
    sizes = (len(picks),) if shape is None else _sizes(shape)
    if sizes is None or math.prod(sizes) != len(picks):
        raise ModelFileError(f"its {key!r} selects {len(picks)} values into the shape {shape!r}")
    return source.ravel()[picks.astype(np.int64)].reshape(sizes)


def _dense_from_sparse(matrix: StandIn, key: str) -> np.ndarray:
    """A scipy CSC / CSR matrix's dense array, its declared size bounded before allocation
    and its indices checked; duplicate entries add up, as in scipy's ``toarray``."""
    data, indices, indptr = _state(matrix, ("data", "indices", "indptr"), key)
    state = matrix.state
    shape = _sizes(state.get("_shape", state.get("shape")))
    if shape is None or len(shape) != 2:
        raise ModelFileError(f"its sparse {key!r} has no (rows, columns) shape")
    if math.prod(shape) > MAX_MODEL_ARRAY_ELEMENTS:
        raise ModelFileError(
            f"its sparse {key!r} of shape {shape} would hold {math.prod(shape):,} values "
            f"once dense, more than the {MAX_MODEL_ARRAY_ELEMENTS:,} read"
        )
    values = _numbers(data, key)
    minor_ids = _numbers(indices, key, "iu").astype(np.int64)
    pointers = _numbers(indptr, key, "iu").astype(np.int64)
    csc = isinstance(matrix, _CSC_MATRIX)
    major, minor = (shape[1], shape[0]) if csc else shape
    if (
        values.ndim != 1
        or minor_ids.shape != values.shape
        or pointers.shape != (major + 1,)
        or pointers[0] != 0
        or pointers[-1] != len(values)
        or (np.diff(pointers) < 0).any()
    ):
        raise ModelFileError(f"its sparse {key!r} has inconsistent data, indices and pointers")
    if minor_ids.size and (minor_ids.min() < 0 or minor_ids.max() >= minor):
        side = "rows" if csc else "columns"
        raise ModelFileError(f"its sparse {key!r} has an index outside its {minor} {side}")
    majors = np.repeat(np.arange(major), np.diff(pointers))
    dense = np.zeros(shape)
    np.add.at(dense, (minor_ids, majors) if csc else (majors, minor_ids), values)
    return dense
