"""The released CAMS meta files (``<category>_meta.torch``) as CAMS motions.

**The file.** ``torch.save`` of a dict keyed by sequence name, in torch's zip format: one
folder ``<name>/`` holding ``data.pkl`` (the pickle), ``data/<key>`` (the raw bytes of each
tensor storage), ``version`` and, from torch 1.10 on, ``byteorder``. Each sequence's entry::

    meta[seq]["data"]: length N; hand_trans (N, 3) the wrist joint's world position;
        hand_theta (N, 48) MANO axis-angle (flat-hand mean); beta_mano (10,);
        obj: one dict per part: obj_mesh (a pickled trimesh.Trimesh, the part's canonical
        frame), obj_rot (N, 3, 3) and obj_trans (N, 3) with x_world = R x + t;
        global_trans, global_rot (maybe None)
    meta[seq]["cams"]: stage_partition (S + 1 frame indices); per part pts_range,
        contact_ref, normalized_contact_ref, joint_seq, min_dist_seq

Values are torch tensors or numpy arrays, and the per-frame ones may be lists of per-frame
arrays. Only ``data`` and ``stage_partition`` are read: the representation is recomputed from
the motion (:func:`cams.representation.represent_motion`), and ``global_trans`` /
``global_rot`` are an extra transform that only the released synthesis applies.

**Reading it runs none of it.** Neither ``torch.load`` nor ``pickle.load`` sees the file. The
zip is opened here, every member's declared size is bounded before it is read, and
``data.pkl`` goes through :func:`cams.io.unpickle.restricted_loads` with an allow-list:
torch's tensor rebuild functions and storage types become inert stand-ins of ours (a tensor
comes back as a numpy array, read from ``data/<key>`` with its storage type's dtype and
exactly the bytes its ``numel`` needs, then sliced by offset, size and stride), numpy's
array globals are the checked ones of :data:`~cams.io.unpickle.ARRAY_GLOBALS`, and every
class of trimesh (plus the scipy / rtree / PIL objects a mesh's cache may hold) is a
:class:`~cams.io.unpickle.StandIn` that only records its state. A pickled
``trimesh.Trimesh`` (trimesh 3.x to 5.x) names ``trimesh.base.Trimesh`` whose state dict
holds ``_data``, a ``trimesh.caching.DataStore`` whose state is ``{"data": {"vertices",
"faces"}}`` (``TrackedArray``\\ s, read here as plain arrays), a ``trimesh.caching.Cache``
whose ``_id_function`` is ``getattr(DataStore, "__hash__")`` (recorded, never looked up),
and visuals and query helpers that refer back to the mesh (cycles through stand-ins, which
are allowed). Anything else (``os.system``, ``builtins.eval``, ...) is refused, and the
file with it: one :class:`~cams.errors.ModelFileError` sentence naming the file. So are a
corrupt zip, a truncated pickle and torch's legacy (pre-1.6, non-zip) files.

**The rules of the conversion.**

- Parts are taken in file order and named as the category's built-in objects name them
  (:data:`PART_NAMES`); part 0 is the root.
- The table frame (:func:`~cams.dataset.importers.common.table_frame`): the root part's
  canonical :data:`RELEASED_UP_AXIS` points up (+z), the object's lowest point in the first
  frame lies on z = 0, centred over the origin. Parts and hand move by the same transform
  (the global axis-angle ``hand_theta[:, :3]`` is rotated, the wrist moved).
- The hand: ``hand="mano"`` gives MANO with ``beta_mano``; ``hand="builtin"`` (for machines
  without MANO) drives the built-in hand with the same pose and ``BUILTIN_STAND_IN_SHAPE``.
  ``hand_trans`` is already the wrist joint's position, so MANO is never loaded.
- A two-part object's child turns about a revolute joint fitted to the relative poses
  (:func:`~cams.dataset.importers.common.fit_revolute_joint`): the child's vertices move by
  ``-pivot`` and its poses by ``@ translation(pivot)``; joint values are the fitted ones,
  limits ``[0, max]``. The recorded part poses are kept as they are; a joint that misses them
  by more than :data:`MAX_JOINT_FIT_ERROR` skips the sequence. Kettles have no joint.
- Stages: ``stage_partition`` clipped to ``[0, N - 1]``, which must rise strictly. Frames
  before its first and after its last index are left out (the motion format's stages span
  the whole motion). Stage names are the category's task stages (its example goal file's)
  when the count matches, else :func:`cams.motion.detected_stage_names`.
- Bad sequences are skipped, each with one sentence in ``Imported.skipped``: a missing key,
  a wrong shape, a frame count that disagrees with ``length``, a missing or non-finite frame
  before the end, a rotation that is not one, a mesh CAMS cannot use, a part that never
  turns. Frames missing at the end (None, NaN or arrays shorter than ``length``) are trimmed
  instead, and the trim recorded there too.
"""

from __future__ import annotations

import functools
import math
import os
import re
import zipfile
import zlib
from collections import deque
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np

from cams.constants import MAX_COORDINATE, MAX_MODEL_ARRAY_ELEMENTS, MAX_MOTION_FRAMES
from cams.dataset.importers.common import (
    BUILTIN_STAND_IN_SHAPE,
    Imported,
    fit_revolute_joint,
    table_frame,
)
from cams.errors import CamsError, InvalidInputError, ModelFileError
from cams.io.unpickle import ARRAY_GLOBALS, StandIn, restricted_loads, stand_in_class
from cams.motion import HandSpec, Motion, detected_stage_names
from cams.objects.examples import TASK_JOINT, example_goal_document
from cams.objects.model import CATEGORIES, ArticulatedObject, Joint, Part
from cams.rotations import axis_angle_to_matrix, matrix_to_axis_angle

__all__ = [
    "MAX_JOINT_FIT_ERROR",
    "MAX_RELEASED_PICKLE_BYTES",
    "MAX_RELEASED_PICKLE_OBJECTS",
    "MAX_RELEASED_STORAGE_BYTES",
    "PART_NAMES",
    "RELEASED_METHOD",
    "RELEASED_UP_AXIS",
    "import_released",
    "read_released_meta",
]

#: The root part's up direction in its canonical frame, per category. The released parts are
#: HOI4D's, whose canonical frames follow the NOCS convention: +y up for a resting object.
RELEASED_UP_AXIS: Mapping[str, tuple[float, float, float]] = {
    category: (0.0, 1.0, 0.0) for category in CATEGORIES
}
#: The parts of each category in the file's order (the built-in generators' names).
PART_NAMES: Mapping[str, tuple[str, ...]] = {
    "laptop": ("base", "lid"),
    "bucket": ("body", "handle"),
    "scissors": ("lower", "upper"),
    "pliers": ("lower", "upper"),
    "kettle": ("kettle",),
}
#: The built-in hand's shape coefficient for ``hand="builtin"`` (scale 1 + 0.1 * value).
#: The largest distance (metres) between the child part's bounding-box corners posed by its
#: recorded poses and by the fitted joint; beyond it the part does not turn about one axis.
MAX_JOINT_FIT_ERROR = 0.01
#: The ``method`` of every imported motion.
RELEASED_METHOD = "cams-release"
#: Bounds of one file (the sizes of the released files are not published): the pickle's
#: bytes, its opcodes and objects (each shared reference counted again: about 50 per tensor,
#: 200 per mesh), and the tensor storages together, which also bound the arrays rebuilt.
MAX_RELEASED_PICKLE_BYTES = 2 * 2**30
MAX_RELEASED_PICKLE_OBJECTS = 50_000_000
MAX_RELEASED_STORAGE_BYTES = 4 * 2**30

#: A rotation off by at most this (|R^T R - I|, entrywise) is projected onto SO(3) (float32
#: data is off by about 1e-7); beyond it the sequence is skipped.
_ROTATION_REPAIR = 1e-3
#: The most frames a sequence may declare (a bound before arrays are stacked).
_MAX_FRAMES = MAX_MOTION_FRAMES
#: The most objects searched in a mesh stand-in's state for its vertices and faces.
_MESH_SEARCH_LIMIT = 100_000


# --------------------------------------------------------------------------- reading
class _StorageType:
    """What ``torch.FloatStorage`` and the like are while reading: a name and a dtype."""

    __slots__ = ("dtype", "name")

    def __init__(self, name: str, dtype: str | None) -> None:
        self.name, self.dtype = name, dtype

    def __repr__(self) -> str:
        return f"torch.{self.name}"


class _Storage:
    """A tensor storage read from the archive: a flat array of its storage type's dtype."""

    __slots__ = ("data",)

    def __init__(self, data: np.ndarray) -> None:
        self.data = data


#: torch's legacy storage classes (what torch.save names, even in torch 2) and their dtypes;
#: None for what numpy cannot hold.
_STORAGE_DTYPES = {
    "FloatStorage": "f4",
    "DoubleStorage": "f8",
    "HalfStorage": "f2",
    "LongStorage": "i8",
    "IntStorage": "i4",
    "ShortStorage": "i2",
    "CharStorage": "i1",
    "ByteStorage": "u1",
    "BoolStorage": "b1",
    "ComplexFloatStorage": "c8",
    "ComplexDoubleStorage": "c16",
    "UntypedStorage": "u1",
    "BFloat16Storage": None,
}
#: torch's dtype globals (``torch.float32``, ...), read as their names.
_TORCH_DTYPES = {
    "float32": "f4", "float": "f4", "float64": "f8", "double": "f8", "float16": "f2",
    "half": "f2", "int64": "i8", "long": "i8", "int32": "i4", "int": "i4", "int16": "i2",
    "short": "i2", "int8": "i1", "uint8": "u1", "bool": "b1", "complex64": "c8",
    "complex128": "c16", "bfloat16": None,
}  # fmt: skip


def _sizes(value: Any, what: str) -> tuple[int, ...]:
    if not isinstance(value, tuple | list) or not all(
        isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in value
    ):
        raise ValueError(f"a tensor's {what} is {value!r:.60}, not a tuple of sizes")
    return tuple(value)


class _Archive:
    """The open zip: finds ``data.pkl``, reads storages on demand, bounds what is read."""

    def __init__(self, archive: zipfile.ZipFile) -> None:
        self.zip = archive
        self.names = frozenset(archive.namelist())
        pickles = [n for n in self.names if re.fullmatch(r"[^/]+/data\.pkl", n)]
        if len(pickles) != 1:
            raise ValueError(
                "it is a zip file but not a torch.save archive (no single <name>/data.pkl)"
                if not pickles
                else "it holds more than one <name>/data.pkl"
            )
        self.prefix = pickles[0][: -len("data.pkl")]
        order = "little"
        if self.prefix + "byteorder" in self.names:
            order = self._read(self.prefix + "byteorder", 16).decode("ascii", "replace")
        if order not in ("little", "big"):
            raise ValueError(f"its byteorder record says {order!r:.20}, not little or big")
        self.order: Literal["<", ">"] = "<" if order == "little" else ">"
        self.storages: dict[str, _Storage] = {}
        self.storage_bytes = 0  # read so far
        self.built_bytes = 0  # of arrays rebuilt so far

    def _read(self, name: str, limit: int) -> bytes:
        info = self.zip.getinfo(name)
        if info.file_size > limit:
            raise ValueError(
                f"its member {name!r} is {info.file_size:,} bytes, more than the {limit:,} read"
            )
        try:
            return self.zip.read(info)  # checks the CRC; never more than file_size bytes
        except (zipfile.BadZipFile, zlib.error, EOFError) as err:
            raise ValueError(f"the archive is damaged ({err})") from None

    def pickle(self) -> bytes:
        return self._read(self.prefix + "data.pkl", MAX_RELEASED_PICKLE_BYTES)

    def persistent_load(self, pid: Any) -> _Storage:
        """A storage from its persistent id ``('storage', type, key, location, numel)``."""
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"):
            raise ValueError(f"it refers to the persistent id {pid!r:.60}, not a storage")
        _, kind, key, location, numel = pid
        if not isinstance(kind, _StorageType):
            raise ValueError(f"a storage has the type {kind!r:.40}, not a torch storage type")
        if kind.dtype is None:
            raise ValueError(f"it holds a {kind.name} tensor, which numpy cannot hold")
        if not (isinstance(key, str) and re.fullmatch(r"\w+", key) and isinstance(location, str)):
            raise ValueError(f"a storage has the key {key!r:.40}")
        if isinstance(numel, bool) or not isinstance(numel, int) or numel < 0:
            raise ValueError(f"a storage declares {numel!r:.40} elements")
        dtype = np.dtype(kind.dtype).newbyteorder(self.order)
        found = self.storages.get(key)
        if found is not None and found.data.dtype == dtype and found.data.size == numel:
            return found
        name = f"{self.prefix}data/{key}"
        if name not in self.names:
            raise ValueError(f"its storage {key!r} is missing from the archive")
        needed = numel * dtype.itemsize
        size = self.zip.getinfo(name).file_size
        if size != needed:
            raise ValueError(
                f"its storage {key!r} holds {size:,} bytes, but {numel:,} elements of "
                f"{kind.name} need {needed:,}"
            )
        if self.storage_bytes + needed > MAX_RELEASED_STORAGE_BYTES:
            raise ValueError(
                f"its tensors hold more than the {MAX_RELEASED_STORAGE_BYTES:,} bytes read"
            )
        self.storage_bytes += needed
        storage = _Storage(np.frombuffer(self._read(name, needed), dtype=dtype))
        self.storages[key] = storage
        return storage

    def rebuild(
        self, storage: Any, offset: Any, size: Any, stride: Any, dtype: Any = None
    ) -> np.ndarray:
        """The tensor ``storage[offset:]`` viewed with ``size`` and ``stride`` (elements), as
        a new native-order array; ``dtype`` (a torch dtype's name) re-views the bytes."""
        if not isinstance(storage, _Storage):
            raise ValueError("a tensor is rebuilt from something that is not a storage")
        flat = storage.data
        if dtype is not None:
            code = _TORCH_DTYPES.get(str(dtype).removeprefix("torch."), None)
            if code is None:
                raise ValueError(f"a tensor has the dtype {dtype!r:.30}, which is not read")
            target = np.dtype(code).newbyteorder(self.order)
            if flat.nbytes % target.itemsize:
                raise ValueError("a tensor's storage does not split into its dtype")
            flat = flat.view(np.uint8).view(target)
        shape, steps = _sizes(size, "size"), _sizes(stride, "stride")
        if len(shape) != len(steps):
            raise ValueError("a tensor's size and stride differ in length")
        if isinstance(offset, bool) or not isinstance(offset, int) or offset < 0:
            raise ValueError(f"a tensor has the storage offset {offset!r:.30}")
        count = math.prod(shape)
        if count > MAX_MODEL_ARRAY_ELEMENTS:
            raise ValueError(f"a tensor of shape {shape} is larger than the arrays read")
        native = flat.dtype.newbyteorder("=")
        if count == 0:
            return np.zeros(shape, dtype=native)
        last = offset + sum((n - 1) * s for n, s in zip(shape, steps, strict=True))
        if last >= flat.size:
            raise ValueError(
                f"a tensor of shape {shape} reaches element {last:,} of a storage of {flat.size:,}"
            )
        self.built_bytes += count * flat.itemsize
        if self.built_bytes > MAX_RELEASED_STORAGE_BYTES:
            raise ValueError(
                f"its tensors expand to more than the {MAX_RELEASED_STORAGE_BYTES:,} bytes read"
            )
        view = np.lib.stride_tricks.as_strided(
            flat[offset:],
            shape=shape,
            strides=[s * flat.itemsize for s in steps],
            writeable=False,
        )
        return np.array(view, dtype=native)  # a copy: nothing shares the storage's buffer


def _ordered_dict(*args: Any) -> dict[str, Any]:
    # torch passes OrderedDict() as a tensor's backward hooks; items come after by SETITEMS,
    # whose keys the scan checks (a list given here would not be).
    if args:
        raise ValueError("collections.OrderedDict is only read without arguments")
    return {}


_GETATTR = stand_in_class("builtins.getattr")


def _getattr(target: Any, name: Any) -> StandIn:
    # A pickled bound method (trimesh's Cache keeps DataStore.__hash__): recorded, not looked up.
    if not isinstance(target, StandIn) or not isinstance(name, str):
        raise ValueError("getattr is only read on objects that stand in for trimesh's")
    return _GETATTR(target, name)


#: Classes whose pickled instances may sit in a trimesh mesh's cache (kdtree, triangles_tree,
#: the sparse vertex-face matrix trimesh 3 and 4 keep after vertex_normals) or visuals (a
#: texture's image).
_CACHE_CLASSES = (
    "scipy.sparse._coo.coo_matrix",
    "scipy.sparse._csr.csr_matrix",
    "scipy.sparse._csc.csc_matrix",
    "scipy.sparse.coo.coo_matrix",  # scipy < 1.8
    "scipy.sparse.csr.csr_matrix",
    "scipy.sparse.csc.csc_matrix",
    "scipy.sparse._coo.coo_array",
    "scipy.sparse._arrays.coo_array",  # scipy 1.8 to 1.10
    "scipy.spatial._ckdtree.cKDTree",
    "scipy.spatial.ckdtree.cKDTree",
    "scipy.spatial._kdtree.KDTree",
    "scipy.spatial.kdtree.KDTree",
    "rtree.index.Index",
    "rtree.index.Property",
    "PIL.Image.Image",
    "PIL.PngImagePlugin.PngImageFile",
    "PIL.JpegImagePlugin.JpegImageFile",
)


@functools.cache
def _stand_in(qualified_name: str) -> type[StandIn]:
    return stand_in_class(qualified_name)


class _AllowList(Mapping[tuple[str, str], object]):
    """The globals a meta file may name: fixed entries, and any class of trimesh's modules
    (each an inert stand-in, so that the layouts of several trimesh versions read)."""

    def __init__(self, fixed: Mapping[tuple[str, str], object]) -> None:
        self._fixed = fixed

    def __getitem__(self, key: tuple[str, str]) -> object:
        found = self._fixed.get(key)
        if found is not None:
            return found
        module, name = key
        if (module == "trimesh" or module.startswith("trimesh.")) and name.isidentifier():
            return _stand_in(f"{module}.{name}")
        raise KeyError(key)

    def __iter__(self) -> Iterator[tuple[str, str]]:
        return iter(self._fixed)

    def __len__(self) -> int:
        return len(self._fixed)


def _allow_list(archive: _Archive) -> _AllowList:
    def tensor_v2(
        storage: Any,
        offset: Any,
        size: Any,
        stride: Any,
        requires_grad: Any = False,
        hooks: Any = None,
        metadata: Any = None,
    ) -> np.ndarray:
        return archive.rebuild(storage, offset, size, stride)

    def tensor_v3(
        storage: Any,
        offset: Any,
        size: Any,
        stride: Any,
        requires_grad: Any,
        hooks: Any,
        dtype: Any,
        metadata: Any = None,
    ) -> np.ndarray:
        return archive.rebuild(storage, offset, size, stride, dtype)

    def tensor_v1(storage: Any, offset: Any, size: Any, stride: Any) -> np.ndarray:
        return archive.rebuild(storage, offset, size, stride)

    def parameter(
        data: Any, requires_grad: Any = False, hooks: Any = None, state: Any = None
    ) -> np.ndarray:
        if not isinstance(data, np.ndarray):
            raise ValueError("a parameter is rebuilt from something that is not a tensor")
        return data

    fixed: dict[tuple[str, str], object] = {
        **ARRAY_GLOBALS,
        ("torch._utils", "_rebuild_tensor_v2"): tensor_v2,
        ("torch._utils", "_rebuild_tensor_v3"): tensor_v3,
        ("torch._utils", "_rebuild_tensor"): tensor_v1,
        ("torch._utils", "_rebuild_parameter"): parameter,
        ("torch._utils", "_rebuild_parameter_with_state"): parameter,
        ("collections", "OrderedDict"): _ordered_dict,
        ("builtins", "getattr"): _getattr,
        ("__builtin__", "getattr"): _getattr,
        # A TrackedArray is an ndarray subclass: numpy's checked _reconstruct builds it plain.
        ("trimesh.caching", "TrackedArray"): ARRAY_GLOBALS[("numpy", "ndarray")],
    }
    for name, dtype in _STORAGE_DTYPES.items():
        for module in ("torch", "torch.storage", "torch.cuda"):
            fixed[(module, name)] = _StorageType(name, dtype)
    for name in _TORCH_DTYPES:
        fixed[("torch", name)] = f"torch.{name}"
    for qualified in _CACHE_CLASSES:
        module, _, name = qualified.rpartition(".")
        fixed[(module, name)] = _stand_in(qualified)
    return _AllowList(fixed)


def _describe(path: Path) -> str:
    return f"released CAMS meta file {path.name!r}"


def read_released_meta(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The dict a released ``<category>_meta.torch`` holds, read without running it.

    Tensors come back as numpy arrays, each ``obj_mesh`` as a
    :class:`~cams.io.unpickle.StandIn` for ``trimesh.Trimesh`` (its pickled state in
    ``.state``; the vertices and faces are found by :func:`import_released`). The stand-ins'
    states may refer back to them (a mesh's visuals name the mesh).

    Raises:
        ModelFileError: the file cannot be read, is not a torch zip archive (or is torch's
            legacy format), is corrupt, too large, names a global outside the allow-list, or
            does not hold a dict; one sentence naming the file.
    """
    path = Path(path)
    what = _describe(path)
    try:
        with open(path, "rb") as handle:
            head = handle.read(512)
            if not zipfile.is_zipfile(handle):
                raise ModelFileError(f"cannot read {what}: {_not_zip(head)}")
            handle.seek(0)
            with zipfile.ZipFile(handle) as opened:
                archive = _Archive(opened)
                data = archive.pickle()
                loaded = restricted_loads(
                    data,
                    _allow_list(archive),
                    what=what,
                    persistent_load=archive.persistent_load,
                    max_bytes=MAX_RELEASED_PICKLE_BYTES,
                    max_objects=MAX_RELEASED_PICKLE_OBJECTS,
                    stand_in_cycles=True,
                )
    except ModelFileError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, zlib.error) as err:
        raise ModelFileError(f"cannot read {what}: the archive is damaged ({err})") from None
    except (OSError, RuntimeError, NotImplementedError, ValueError) as err:
        # OSError: unreadable; RuntimeError: encrypted; NotImplementedError: an unknown
        # compression; ValueError: what _Archive refuses before the pickle is read.
        reason = getattr(err, "strerror", None) or str(err) or type(err).__name__
        raise ModelFileError(f"cannot read {what}: {reason}") from None
    if not isinstance(loaded, dict):
        raise ModelFileError(
            f"cannot read {what}: it holds a {type(loaded).__name__}, not a dict of sequences"
        )
    return loaded


def _not_zip(head: bytes) -> str:
    if head[:1] == b"\x80" or head[257:262] == b"ustar":
        return (
            "it is in torch's legacy (pre-1.6, non-zip) format, which is only read by running "
            "its pickle; re-save it in the zip format with torch >= 1.6 where it is trusted"
        )
    return "it is not a zip archive written by torch.save, or it is cut short"


# --------------------------------------------------------------------------- converting
class _Skip(Exception):
    """This sequence is left out; the message says why, in one sentence."""


def _get(mapping: Any, key: str, where: str) -> Any:
    if not isinstance(mapping, dict):
        raise _Skip(f"{where} is a {type(mapping).__name__}, not a dict")
    if key not in mapping or mapping[key] is None:
        raise _Skip(f"{where} has no {key!r}")
    return mapping[key]


def _numbers(value: Any, what: str) -> np.ndarray:
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):
        raise _Skip(f"{what} is not an array of numbers") from None
    if array.dtype.kind not in "iuf":
        raise _Skip(f"{what} is not an array of numbers (dtype {array.dtype})")
    return array.astype(np.float64)


def _frames(value: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    """(n, *shape) float64 from an array or a list of per-frame arrays; a None frame is NaN."""
    size = math.prod(shape)
    if isinstance(value, list | tuple):
        if len(value) > _MAX_FRAMES:
            raise _Skip(f"{what} has {len(value)} frames, more than the {_MAX_FRAMES} read")
        out = np.full((len(value), *shape), np.nan)
        for k, item in enumerate(value):
            if item is None:
                continue
            frame = _numbers(item, f"{what}[{k}]")
            if frame.size != size:
                raise _Skip(f"{what}[{k}] has shape {frame.shape}, expected {shape}")
            out[k] = frame.reshape(shape)
        return out
    array = _numbers(value, what)
    if array.ndim == 0 or array.size != len(array) * size:
        raise _Skip(f"{what} has shape {array.shape}, expected (N, {', '.join(map(str, shape))})")
    return array.reshape(len(array), *shape)


def _mesh(value: Any, where: str) -> tuple[np.ndarray, np.ndarray]:
    """The vertices and faces of a pickled trimesh (its stand-in) or of a plain dict.

    The state is searched breadth-first, remembering what was seen (the visuals refer back
    to the mesh), for a dict holding ``vertices`` (V, 3) and ``faces`` (F, 3): in trimesh 3
    to 5 that is the ``data`` of the mesh's ``_data`` DataStore, two levels down.
    """
    queue: deque[Any] = deque([value])
    seen: set[int] = set()
    while queue and len(seen) < _MESH_SEARCH_LIMIT:
        item = queue.popleft()
        if id(item) in seen:
            continue
        seen.add(id(item))
        if isinstance(item, StandIn):
            queue += [item.state, item.args, item.kwargs]
        elif isinstance(item, dict):
            vertices, faces = item.get("vertices"), item.get("faces")
            if isinstance(vertices, np.ndarray) and isinstance(faces, np.ndarray):
                if vertices.ndim == 2 and vertices.shape[1] == 3 and faces.ndim == 2:
                    return vertices, faces
            queue += list(item.values())
        elif isinstance(item, list | tuple):
            queue += list(item)
    raise _Skip(f"{where} holds no mesh vertices and faces (a trimesh.Trimesh was expected)")


def _rotations(rotations: np.ndarray, what: str) -> np.ndarray:
    """The nearest rotations to (T, 3, 3) nearly orthonormal matrices, or a skip."""
    gram = np.swapaxes(rotations, -1, -2) @ rotations
    error = np.abs(gram - np.eye(3)).max(axis=(1, 2))
    determinant = np.linalg.det(rotations)
    bad = np.flatnonzero((error > _ROTATION_REPAIR) | (determinant <= 0))
    if len(bad):
        k = int(bad[0])
        raise _Skip(
            f"{what} at frame {k} is not a rotation (|R^T R - I| = {error[k]:.3g}, "
            f"determinant {determinant[k]:.3g})"
        )
    u, _, vt = np.linalg.svd(rotations)
    return u @ vt


def _length(data: dict[str, Any], arrays: dict[str, np.ndarray]) -> int:
    raw = data.get("length")
    if raw is None:
        return max(len(a) for a in arrays.values())
    value = np.asarray(raw)
    if value.shape != () or value.dtype.kind not in "iuf" or value != np.round(value):
        raise _Skip(f"its length is {raw!r:.40}, not a whole number of frames")
    length = int(value)
    if not 2 <= length <= _MAX_FRAMES:
        raise _Skip(f"its length is {length} frames; CAMS reads 2 to {_MAX_FRAMES}")
    return length


def _stage_names(category: str, count: int) -> tuple[str, ...]:
    stages = example_goal_document(category)["stages"]
    if len(stages) == count:  # the category's task: name its stages as the built-in data do
        return tuple(str(s["name"]) for s in stages)

    return detected_stage_names(count)


def _partition(raw: Any, frames: int) -> np.ndarray:
    values = _numbers(raw, "stage_partition")
    if values.ndim != 1 or len(values) < 2 or not np.isfinite(values).all():
        raise _Skip(f"its stage_partition has shape {values.shape}, not S + 1 >= 2 frame indices")
    if np.any(values != np.round(values)):
        raise _Skip("its stage_partition holds frame indices that are not whole numbers")
    bounds = np.clip(values, 0, frames - 1).astype(np.int64)
    if np.any(np.diff(bounds) <= 0):
        raise _Skip(
            f"its stage_partition {[int(v) for v in values[:8]]} does not rise strictly "
            f"within frames 0..{frames - 1}"
        )
    return bounds


def _articulate(
    category: str, parts: list[Part], poses: np.ndarray
) -> tuple[list[Part], Joint, np.ndarray, np.ndarray]:
    """The child re-centred on a fitted revolute joint: (parts, joint, (T, 1) values, poses)."""
    root, child = parts
    try:
        fitted = fit_revolute_joint(poses[:, 0], poses[:, 1])
    except InvalidInputError:
        raise _Skip(
            f"part {child.name!r} never turns relative to {root.name!r}: no joint to fit"
        ) from None
    shift = np.eye(4)
    shift[:3, 3] = fitted.pivot
    poses = poses.copy()
    poses[:, 1] = poses[:, 1] @ shift  # the child's frame now sits on the axis
    child = Part(child.name, child.vertices - fitted.pivot, child.faces)
    joint = Joint(
        name=str(TASK_JOINT[category]),
        kind="revolute",
        parent=root.name,
        child=child.name,
        origin=fitted.origin,
        axis=fitted.axis,
        lower=0.0,
        upper=float(fitted.values.max()),
    )
    # How far the joint misses the recorded poses, at the child's bounding-box corners (the
    # largest miss of a rigid map over the mesh lies on its hull, inside that box).
    turn = np.tile(np.eye(4), (len(poses), 1, 1))
    turn[:, :3, :3] = axis_angle_to_matrix(fitted.values[:, None] * joint.axis)
    miss = poses[:, 0] @ joint.origin @ turn - poses[:, 1]
    lower, upper = child.vertices.min(axis=0), child.vertices.max(axis=0)
    corners = np.stack(np.meshgrid(*zip(lower, upper, strict=True), indexing="ij"), -1)
    corners = corners.reshape(-1, 3)
    error = np.linalg.norm(
        corners @ np.swapaxes(miss[:, :3, :3], 1, 2) + miss[:, None, :3, 3], axis=-1
    )
    if error.max() > MAX_JOINT_FIT_ERROR:
        raise _Skip(
            f"the joint fitted to part {child.name!r} misses its recorded poses by up to "
            f"{error.max():.3g} m (more than {MAX_JOINT_FIT_ERROR:g}): it does not turn about "
            "one axis"
        )
    return [root, child], joint, fitted.values[:, None], poses


def _hand(data: dict[str, Any], hand: str) -> HandSpec:
    if hand == "builtin":
        return HandSpec("builtin", "right", np.array(BUILTIN_STAND_IN_SHAPE))
    beta = _numbers(_get(data, "beta_mano", "its data"), "beta_mano").reshape(-1)
    if beta.shape != (10,) or not np.isfinite(beta).all():
        raise _Skip(f"beta_mano has {beta.size} values or non-finite ones; MANO takes 10")
    return HandSpec("mano", "right", beta)


def _per_frame(data: dict[str, Any], parts: list[Any]) -> dict[str, np.ndarray]:
    arrays = {
        "hand_trans": _frames(_get(data, "hand_trans", "its data"), (3,), "hand_trans"),
        "hand_theta": _frames(_get(data, "hand_theta", "its data"), (48,), "hand_theta"),
    }
    for p, part in enumerate(parts):
        for key, shape in (("obj_rot", (3, 3)), ("obj_trans", (3,))):
            what = f"obj[{p}].{key}"
            arrays[what] = _frames(_get(part, key, f"obj[{p}]"), shape, what)
    return arrays


def _complete_frames(arrays: dict[str, np.ndarray], length: int) -> int:
    """How many leading frames are complete in every array; the rest must all be missing."""
    valid = np.ones(length, dtype=bool)
    first_bad: dict[str, int] = {}
    for key, array in arrays.items():
        if len(array) > length:
            raise _Skip(f"{key} has {len(array)} frames, but its length is {length}")
        finite = np.zeros(length, dtype=bool)  # frames past an array's end are missing
        finite[: len(array)] = np.isfinite(array).reshape(len(array), -1).all(axis=1)
        if not finite.all():
            first_bad[key] = int(np.argmin(finite))
        valid &= finite
    kept = length if valid.all() else int(np.argmin(valid))
    if valid[kept:].any():
        key = min(first_bad, key=first_bad.__getitem__)
        raise _Skip(
            f"{key} is missing or not finite at frame {first_bad[key]}, before the end "
            "(missing frames are only trimmed at the end)"
        )
    if kept < 2:
        raise _Skip(f"only {kept} of its {length} frames are complete")
    return kept


def _convert(name: str, entry: Any, category: str, hand: str) -> tuple[Motion, list[str]]:
    """The motion of one sequence and notes on the frames left out; raises :class:`_Skip`,
    or the :class:`~cams.errors.CamsError` of a mesh, pose or motion CAMS cannot use."""
    data = _get(entry, "data", f"sequence {name!r}")
    raw_parts = _get(data, "obj", "its data")
    names = PART_NAMES[category]
    if not isinstance(raw_parts, list | tuple) or len(raw_parts) != len(names):
        count = len(raw_parts) if isinstance(raw_parts, list | tuple) else "no list of"
        raise _Skip(f"it has {count} parts; a {category} has {len(names)} ({', '.join(names)})")
    arrays = _per_frame(data, list(raw_parts))
    length = _length(data, arrays)
    complete = _complete_frames(arrays, length)
    notes = []
    if complete < length:
        notes.append(f"frames {complete}..{length - 1} are missing or not finite; trimmed")
    cams = _get(entry, "cams", f"sequence {name!r}")
    bounds = _partition(_get(cams, "stage_partition", "its cams"), complete)
    start, stop = int(bounds[0]), int(bounds[-1]) + 1
    if start > 0:
        notes.append(f"frames 0..{start - 1} come before its first stage; left out")
    if stop < complete:
        notes.append(f"frames {stop}..{complete - 1} come after its last stage; left out")
    frames = slice(start, stop)

    # Part poses in the data's frame, then everything moved into the table frame.
    raw_poses = np.tile(np.eye(4), (stop - start, len(names), 1, 1))
    meshes = []
    for p, part in enumerate(raw_parts):
        rotations = arrays[f"obj[{p}].obj_rot"][frames]
        raw_poses[:, p, :3, :3] = _rotations(rotations, f"obj[{p}].obj_rot")
        raw_poses[:, p, :3, 3] = arrays[f"obj[{p}].obj_trans"][frames]
        meshes.append(_mesh(_get(part, "obj_mesh", f"obj[{p}]"), f"obj[{p}].obj_mesh"))
    if np.abs(raw_poses[..., :3, 3]).max() > MAX_COORDINATE:
        raise _Skip(f"a part is more than {MAX_COORDINATE:g} m from the origin")
    parts = [Part(n, v, f) for n, (v, f) in zip(names, meshes, strict=True)]
    resting = np.concatenate(
        [
            p.vertices @ pose[:3, :3].T + pose[:3, 3]
            for p, pose in zip(parts, raw_poses[0], strict=True)
        ]
    )
    table = table_frame(raw_poses[0, 0], np.array(RELEASED_UP_AXIS[category]), resting)
    poses = table @ raw_poses
    hand_pose = arrays["hand_theta"][frames].copy()
    global_rotation = table[:3, :3] @ axis_angle_to_matrix(hand_pose[:, :3])
    hand_pose[:, :3] = matrix_to_axis_angle(global_rotation)
    wrist = arrays["hand_trans"][frames] @ table[:3, :3].T + table[:3, 3]

    joints: tuple[Joint, ...] = ()
    values = np.zeros((len(poses), 0))
    if len(parts) == 2:
        parts, joint, values, poses = _articulate(category, parts, poses)
        joints = (joint,)
    obj = ArticulatedObject(category, tuple(parts), joints, poses[0, 0], name=name)
    motion = Motion(
        hand=_hand(data, hand),
        hand_pose=hand_pose,
        wrist=wrist,
        object=obj,
        part_poses=poses,
        joint_values=values,
        joint_names=tuple(j.name for j in joints),
        stage_boundaries=bounds - start,
        stage_names=_stage_names(category, len(bounds) - 1),
        method=RELEASED_METHOD,
    )
    return motion, notes


def _category_of(path: Path, category: str | None) -> str:
    if category is None:
        found = re.match(r"([a-z]+)_meta", path.name)
        category = found.group(1) if found else None
        if category not in CATEGORIES:
            raise InvalidInputError(
                f"cannot tell the category of {path.name!r} from its name (expected "
                f"'<category>_meta.torch'); pass category= one of {sorted(CATEGORIES)}"
            )
    elif category not in CATEGORIES:
        raise InvalidInputError(f"unknown category {category!r}; CAMS knows {sorted(CATEGORIES)}")
    return category


def import_released(
    path: str | os.PathLike[str],
    category: str | None = None,
    hand: str = "mano",
    mano_dir: str | os.PathLike[str] | None = None,
) -> Imported:
    """The sequences of a released CAMS meta file as motions (see the module docstring).

    Args:
        path: the ``<category>_meta.torch`` file.
        category: one of :data:`cams.objects.CATEGORIES`; by default the file name's prefix
            (``pliers_meta.torch`` is pliers).
        hand: "mano" (the data's hand, with its ``beta_mano``) or "builtin" (the same pose on
            the built-in hand, shape ``BUILTIN_STAND_IN_SHAPE``).
        mano_dir: accepted for symmetry with the HOI4D importer; unused, since the file
            already gives the wrist joint's position and MANO is not needed to convert it.

    Returns:
        The motions by sequence name (sorted), and one record per sequence skipped or frames
        left out: ``{"file": "<file name>:<sequence>", "reason": one sentence}``.

    Raises:
        InvalidInputError: an unknown category or hand, or no category in the file name.
        ModelFileError: the file is unreadable or refused (see :func:`read_released_meta`).
    """
    del mano_dir  # see Args
    path = Path(path)
    chosen = _category_of(path, category)
    if hand not in ("mano", "builtin"):
        raise InvalidInputError(f"hand must be 'mano' or 'builtin', got {hand!r}")
    meta = read_released_meta(path)
    sequences: list[tuple[str, Motion]] = []
    skipped: list[dict[str, str]] = []
    for name in sorted(meta, key=str):
        where = f"{path.name}:{name}"
        try:
            motion, notes = _convert(str(name), meta[name], chosen, hand)
        except (_Skip, CamsError) as reason:  # CamsError: a mesh or motion CAMS refuses
            skipped.append({"file": where, "reason": str(reason)})
            continue
        sequences.append((str(name), motion))
        skipped += [{"file": where, "reason": note} for note in notes]
    return Imported(sequences=tuple(sequences), skipped=tuple(skipped))
