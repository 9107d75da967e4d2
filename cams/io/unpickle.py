"""Restricted unpickling: read a pickle without letting it run code or exhaust the machine.

A pickle is a program for a small stack machine that may call any importable function. This
reader runs one only after bounding it, and only with the functions its caller allows:

1. Before anything is built, a scan of the opcodes (which creates no object) bounds the
   input's size, its number of opcodes, the number of objects its result holds when every
   shared reference is counted again, and how deeply those objects nest. Memo references let a
   few hundred bytes describe a structure whose expansion doubles at each level; any walk over
   it that does not remember what it has seen would take hours, so such pickles are refused.
   Structures that contain themselves are refused too, unless the caller lets objects of its
   stand-in classes be reached again from their own state (``stand_in_cycles``: a pickled
   trimesh mesh's visuals and query helpers refer back to the mesh).
2. While loading, each global the pickle names must be in the caller's allow-list, a mapping
   ``(module, name) -> object to use instead``. :data:`ARRAY_GLOBALS` holds checked versions
   of the array-rebuilding functions that numpy 1 and numpy 2 emit (pickle protocols 0 to 5):
   numeric, boolean and string dtypes only (never object dtypes, whose elements would be
   arbitrary objects), and array data of exactly the size its shape and dtype declare.
3. After loading, the result holds only plain values (None, bools, numbers, strings, bytes),
   lists, tuples, dicts, sets, numpy arrays and scalars, and :class:`StandIn` objects: inert
   records of the arguments and state of a class the caller does not want to import.

Every refusal is a :class:`~cams.errors.ModelFileError` with one sentence.
"""

from __future__ import annotations

import math
import os
import pickle
import pickletools
import re
from collections.abc import Callable, Iterator, Mapping
from io import BytesIO
from types import MappingProxyType
from typing import Any

import numpy as np

from cams.constants import MAX_MODEL_FILE_BYTES, MAX_PICKLE_DEPTH, MAX_PICKLE_OBJECTS
from cams.errors import ModelFileError

__all__ = [
    "ARRAY_GLOBALS",
    "StandIn",
    "read_pickle_file",
    "restricted_loads",
    "stand_in_class",
]


# --------------------------------------------------------------------------- stand-ins
class StandIn:
    """An inert object in place of a class that is not imported (chumpy's ``Ch``, ...).

    It keeps what the pickle gave it and runs nothing: ``args`` and ``kwargs`` from the call
    that made it, ``state`` from the pickle's BUILD (None when the pickle gave none). Subclass
    it (or use :func:`stand_in_class`) and list the subclass in the allow-list.
    """

    #: The dotted name of the class this stands in for.
    qualified_name = "StandIn"

    args: tuple[Any, ...]
    kwargs: dict[str, Any]
    state: Any

    def __new__(cls, *args: Any, **kwargs: Any) -> StandIn:
        self = super().__new__(cls)
        self.args, self.kwargs, self.state = args, kwargs, None
        return self

    def __setstate__(self, state: Any) -> None:
        self.state = state

    def __repr__(self) -> str:
        return f"<stand-in for {self.qualified_name}>"


def stand_in_class(qualified_name: str) -> type[StandIn]:
    """A :class:`StandIn` subclass for the class ``qualified_name`` ("module.Class")."""
    name = "StandIn_" + re.sub(r"\W", "_", qualified_name)
    return type(name, (StandIn,), {"qualified_name": qualified_name})


# --------------------------------------------------------------------------- numpy, checked
class _Refused(Exception):
    """The pickle holds something this reader does not build (the message says what)."""


class _Token:
    """A global that may only be passed to a checked function (``numpy.ndarray``)."""

    __slots__ = ("label",)

    def __init__(self, label: str) -> None:
        self.label = label

    def __repr__(self) -> str:
        return self.label


_NDARRAY = _Token("numpy.ndarray")

#: The dtypes read: booleans, integers, floats, complex numbers, byte and unicode strings.
_DTYPE_NAME = re.compile(r"b1|[iu][1248]|f[248]|c(8|16)|[SU]\d*")


class _DTypeSpec:
    """What ``numpy.dtype(name, align, copy)`` gives here; BUILD may then set its byte order."""

    __slots__ = ("dtype", "has_state")

    def __init__(self, dtype: np.dtype) -> None:
        self.dtype, self.has_state = dtype, False

    def __setstate__(self, state: Any) -> None:
        # numpy's state: (3, byte order, subarray, names, fields, elsize, alignment, flags).
        if self.has_state or not isinstance(state, tuple) or len(state) != 8 or state[0] != 3:
            raise _Refused("an array dtype has a state numpy does not write")
        order, subarray, names, fields, elsize = state[1:6]
        if order not in ("<", ">", "|", "=") or (subarray, names, fields) != (None, None, None):
            raise _Refused("structured and sub-array dtypes are not read")
        dtype = self.dtype
        if dtype.kind in "SU" and isinstance(elsize, int) and elsize > 0:
            dtype = np.dtype(f"{dtype.kind}{elsize // (4 if dtype.kind == 'U' else 1)}")
        self.dtype = dtype.newbyteorder(order) if order in "<>" else dtype
        self.has_state = True


def _dtype(name: Any, align: Any = False, copy: Any = True) -> _DTypeSpec:
    if not isinstance(name, str) or not _DTYPE_NAME.fullmatch(name):
        raise _Refused(
            f"refusing the array dtype {name!r} (only boolean, numeric and string dtypes are read)"
        )
    return _DTypeSpec(np.dtype(name))


def _resolve_dtype(dtype: Any) -> np.dtype:
    if not isinstance(dtype, _DTypeSpec):
        raise _Refused("an array's dtype is not a dtype")
    if dtype.dtype.itemsize == 0:
        raise _Refused("an array has a dtype of zero size")
    return dtype.dtype


def _raw_bytes(data: Any) -> bytes | bytearray:
    if isinstance(data, str):  # a Python-2 byte string, decoded as latin-1 by the loader
        try:
            return data.encode("latin-1")
        except UnicodeEncodeError:
            raise _Refused("an array's data is text, not bytes") from None
    if not isinstance(data, bytes | bytearray):
        raise _Refused(f"an array's data is a {type(data).__name__}, not bytes")
    return data


def _array(raw: Any, dtype: Any, shape: Any, fortran: bool) -> np.ndarray:
    """A new array from ``raw`` bytes, which must be exactly what shape and dtype need."""
    dtype = _resolve_dtype(dtype)
    if not isinstance(shape, tuple) or not all(
        isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape
    ):
        raise _Refused(f"an array has the shape {shape!r}, not a tuple of sizes")
    raw = _raw_bytes(raw)
    needed = math.prod(shape) * dtype.itemsize
    if len(raw) != needed:
        raise _Refused(
            f"an array of shape {shape} and dtype {dtype} needs {needed:,} bytes "
            f"but has {len(raw):,}"
        )
    flat = np.frombuffer(raw, dtype=dtype)
    return flat.reshape(shape, order="F" if fortran else "C").copy(order="K")


class _PendingArray:
    """What numpy's ``_reconstruct`` gives here: an empty array that BUILD fills once."""

    __slots__ = ("array",)

    def __init__(self) -> None:
        self.array: np.ndarray | None = None

    def __setstate__(self, state: Any) -> None:
        # ndarray's state: (version, shape, dtype, is_fortran, data), or without the version.
        if self.array is not None:
            raise _Refused("an array is given its data twice")
        if isinstance(state, tuple) and len(state) == 5:
            state = state[1:]
        if not isinstance(state, tuple) or len(state) != 4:
            raise _Refused("an array has a state numpy does not write")
        shape, dtype, fortran, raw = state
        self.array = _array(raw, dtype, shape, bool(fortran))


class _Built:
    """An array or numpy scalar built by a checked function; nothing may change it."""

    __slots__ = ("value",)

    def __init__(self, value: np.ndarray | np.generic) -> None:
        self.value = value

    def __setstate__(self, state: Any) -> None:
        raise _Refused("an array is given its data twice")


def _reconstruct(subtype: Any, shape: Any = None, typecode: Any = None) -> _PendingArray:
    if subtype is not _NDARRAY:
        raise _Refused("only plain numpy arrays are rebuilt, not array subclasses")
    return _PendingArray()


def _frombuffer(buffer: Any, dtype: Any, shape: Any, order: Any = "C") -> _Built:
    if order not in ("C", "F"):
        raise _Refused(f"an array has the memory order {order!r}")
    return _Built(_array(buffer, dtype, shape, fortran=order == "F"))


def _scalar(dtype: Any, data: Any = None) -> _Built:
    raw = _array(data, dtype, (), fortran=False)
    return _Built(raw[()])


def _encode(text: Any, encoding: Any = "utf-8") -> bytes:
    # How a protocol-2 pickle written by Python 3 stores bytes: _codecs.encode(str, "latin1").
    if not isinstance(text, str) or encoding not in ("latin1", "latin-1"):
        raise _Refused("_codecs.encode is only read as latin-1 bytes")
    return text.encode("latin-1")


def _empty_bytes(*args: Any) -> bytes:
    # How a protocol-2 pickle written by Python 3 stores b"" (an empty array's data): bytes().
    if args:
        raise _Refused("bytes() is only read without arguments")
    return b""


def _reconstructor(cls: Any, base: Any, state: Any) -> StandIn:
    # Protocols 0 and 1 make plain objects with copyreg._reconstructor(cls, object, None).
    if not (isinstance(cls, type) and issubclass(cls, StandIn)) or base is not object or state:
        raise _Refused("copyreg._reconstructor is only read for allowed classes")
    return cls()


_NUMPY_MODULES = {
    "multiarray": ("numpy.core.multiarray", "numpy._core.multiarray"),  # numpy 1, numpy 2
    "numeric": ("numpy.core.numeric", "numpy._core.numeric"),
}

#: The globals numpy 1 and 2 pickle arrays, dtypes and scalars with, in checked form, and the
#: plumbing that Python-2 and protocol-2 pickles use; combine with the caller's own entries.
ARRAY_GLOBALS: Mapping[tuple[str, str], object] = MappingProxyType(
    {
        **{(m, "_reconstruct"): _reconstruct for m in _NUMPY_MODULES["multiarray"]},
        **{(m, "scalar"): _scalar for m in _NUMPY_MODULES["multiarray"]},
        **{(m, "_frombuffer"): _frombuffer for m in _NUMPY_MODULES["numeric"]},
        ("numpy", "ndarray"): _NDARRAY,
        ("numpy", "dtype"): _dtype,
        ("_codecs", "encode"): _encode,
        ("builtins", "bytes"): _empty_bytes,
        ("__builtin__", "bytes"): _empty_bytes,
        ("copyreg", "_reconstructor"): _reconstructor,
        ("copy_reg", "_reconstructor"): _reconstructor,
        ("builtins", "object"): object,
        ("__builtin__", "object"): object,
    }
)


# --------------------------------------------------------------------------- the scan
#: Opcodes that add to the container below them and leave it on the stack.
_MUTATORS = frozenset({"APPEND", "APPENDS", "SETITEM", "SETITEMS", "ADDITEMS", "BUILD"})

#: Where the dict keys and set members are among each opcode's inputs. Keys whose hashes an
#: attacker can make equal (large ints, floats, tuples, objects) would make each insertion
#: scan all earlier ones, hours for a few hundred thousand; only keys that cannot collide are
#: read: strings and bytes (hashed with a per-process random key), small ints, bools, None.
_KEY_POSITIONS = {
    "SETITEM": slice(1, None, 2),
    "SETITEMS": slice(1, None, 2),
    "DICT": slice(0, None, 2),
    "ADDITEMS": slice(1, None),
    "FROZENSET": slice(0, None),
}
_STRING_OPCODES = frozenset(
    {
        "STRING", "BINSTRING", "SHORT_BINSTRING", "BINBYTES", "SHORT_BINBYTES", "BINBYTES8",
        "UNICODE", "SHORT_BINUNICODE", "BINUNICODE", "BINUNICODE8", "NONE", "NEWTRUE", "NEWFALSE",
    }
)  # fmt: skip
_INT_OPCODES = frozenset({"INT", "BININT", "BININT1", "BININT2", "LONG", "LONG1", "LONG4"})
#: An int's hash is the int itself below this (2^61 - 1), so such ints never collide.
_INT_HASH_MODULUS = 2**61 - 1


def _scan(data: bytes, max_objects: int, max_depth: int, stand_in_cycles: bool = False) -> None:
    """Bound the objects and the nesting a pickle would build, without building any.

    The opcodes run on a stack of node numbers: each new object is a node, linked to the
    objects it was made from (a container to its items, a call to its function and
    arguments). Memo references link to an existing node, so sharing stays visible. With
    ``stand_in_cycles``, a link back to an object made by a call that is still being built
    is an allowed cycle (counted once, not expanded); :func:`_materialise` then checks that
    the object is a :class:`StandIn`.
    """
    try:
        children, root, called = _graph(data, max_objects)
    except (IndexError, KeyError):  # the stack or the memo ran dry
        raise _Refused("it is not a valid pickle") from None
    except ValueError as err:  # an unknown opcode, a truncated argument, no STOP
        raise _Refused(f"it is not a valid pickle ({err})") from None
    _measure(children, root, max_objects, max_depth, called if stand_in_cycles else None)


#: Opcodes whose result is an object made by calling a global (a class or a function).
_CALL_OPCODES = frozenset({"REDUCE", "NEWOBJ", "NEWOBJ_EX", "OBJ", "INST"})


def _graph(data: bytes, max_objects: int) -> tuple[list[list[int]], int, bytearray]:
    """The nodes a pickle makes, each with the nodes it links to, the result's node, and per
    node whether a call made it."""
    children: list[list[int]] = []
    called = bytearray()  # per node: 1 if made by a call
    safe_key: list[bool] = []  # per node: may it be a dict key or a set member
    stack: list[int] = []
    marks: list[list[int]] = []
    memo: dict[Any, int] = {}  # memo index -> node
    root = -1
    opcodes: Iterator[tuple[pickletools.OpcodeInfo, Any, int | None]] = pickletools.genops(data)
    for count, (opcode, arg, _) in enumerate(opcodes, start=1):
        if count > max_objects:
            raise _Refused(f"it holds more than {max_objects:,} opcodes")
        name = opcode.name
        if name in ("PUT", "BINPUT", "LONG_BINPUT"):
            memo[arg] = stack[-1]
        elif name == "MEMOIZE":
            memo[len(memo)] = stack[-1]
        elif name in ("GET", "BINGET", "LONG_BINGET"):
            stack.append(memo[arg])
        elif name == "DUP":
            stack.append(stack[-1])
        elif name == "MARK":
            marks.append(stack)
            stack = []
        elif name == "POP":
            if stack:
                stack.pop()
            else:  # POP right after MARK removes the mark
                stack = marks.pop()
        elif name == "STOP":
            root = stack.pop()
        elif name == "READONLY_BUFFER":  # marks the object on top, which stays
            if not stack:
                raise IndexError("stack underflow")
        else:
            before = opcode.stack_before
            above_mark: list[int] = []
            if pickletools.markobject in before:
                above_mark, stack = stack, marks.pop()
                before = before[: before.index(pickletools.markobject)]
            if len(stack) < len(before):
                raise IndexError("stack underflow")
            inputs = stack[len(stack) - len(before) :] + above_mark
            del stack[len(stack) - len(before) :]
            keys = _KEY_POSITIONS.get(name)
            if keys is not None and not all(safe_key[k] for k in inputs[keys]):
                raise _Refused(
                    "it has a dict key or set member other than a string, bytes, an int "
                    "below 2^61 - 1, a bool or None"
                )
            if name in _MUTATORS:
                children[inputs[0]].extend(inputs[1:])
                stack.append(inputs[0])
            elif opcode.stack_after:
                children.append(inputs)
                called.append(name in _CALL_OPCODES)
                safe_key.append(
                    name in _STRING_OPCODES
                    or (name in _INT_OPCODES and abs(arg) < _INT_HASH_MODULUS)
                )
                stack.append(len(children) - 1)
    if root < 0:
        raise IndexError("no STOP")
    return children, root, called


def _measure(
    children: list[list[int]],
    root: int,
    max_objects: int,
    max_depth: int,
    reenterable: bytearray | None = None,
) -> None:
    """Refuse a graph deeper than ``max_depth``, larger than ``max_objects`` as a tree, or
    cyclic; each node is visited once (an iterative depth-first walk). A link back to a node
    marked in ``reenterable`` (when given) is allowed and not expanded."""
    size = [0] * len(children)  # objects in the expanded tree below a node, capped
    depth = [0] * len(children)
    colour = bytearray(len(children))  # 0 unseen, 1 on the current path, 2 done
    path = [(root, 0)]
    colour[root] = 1
    while path:
        node, next_child = path[-1]
        kids = children[node]
        if next_child < len(kids):
            path[-1] = (node, next_child + 1)
            kid = kids[next_child]
            if colour[kid] == 1:
                if reenterable is not None and reenterable[kid]:
                    continue  # back into an object still being built: counted there once
                raise _Refused("it holds an object that contains itself")
            if colour[kid] == 0:
                if len(path) >= max_depth:
                    raise _Refused(f"its objects nest more than {max_depth} deep")
                colour[kid] = 1
                path.append((kid, 0))
            continue
        path.pop()
        colour[node] = 2
        size[node] = min(1 + sum(size[k] for k in kids), max_objects + 1)
        depth[node] = 1 + max((depth[k] for k in kids), default=0)
        if depth[node] > max_depth:
            raise _Refused(f"its objects nest more than {max_depth} deep")
        if size[node] > max_objects:
            raise _Refused(
                f"it expands to more than {max_objects:,} objects "
                "(each shared reference counted again)"
            )


# --------------------------------------------------------------------------- loading
class _RestrictedUnpickler(pickle.Unpickler):
    def __init__(
        self,
        data: bytes,
        allowed: Mapping[tuple[str, str], object],
        encoding: str,
        persistent_load: Callable[[Any], Any] | None,
    ) -> None:
        super().__init__(BytesIO(data), encoding=encoding)
        self._allowed = allowed
        self._persistent_load = persistent_load

    def persistent_load(self, pid: Any) -> Any:
        if self._persistent_load is None:
            raise pickle.UnpicklingError("it refers to a persistent id, which is not read here")
        return self._persistent_load(pid)

    def find_class(self, module: str, name: str) -> Any:
        try:
            return self._allowed[(module, name)]
        except KeyError:
            raise pickle.UnpicklingError(f"refusing to load {module}.{name}") from None


#: Values returned as they are.
_ATOMS = (type(None), bool, int, float, complex, str, bytes)


def _materialise(value: Any, max_depth: int, stand_in_cycles: bool = False) -> Any:
    """The loaded object with the checked placeholders replaced by arrays and dtypes.

    Each object is converted once (shared references stay shared), so the work is linear in
    the number of distinct objects. With ``stand_in_cycles``, a :class:`StandIn` may be
    reached again from its own arguments or state (it is converted in place, so the
    reference back finds it); any other object that contains itself is refused.
    """
    done: dict[int, tuple[Any, Any]] = {}  # id -> (the object, kept alive; its conversion)
    active: set[int] = set()

    def visit(item: Any, level: int) -> Any:
        kind = type(item)
        if kind in _ATOMS:
            return item
        key = id(item)
        if key in done:
            return done[key][1]
        if key in active:
            raise _Refused("it holds an object that contains itself")
        if level > max_depth:
            raise _Refused(f"its objects nest more than {max_depth} deep")
        active.add(key)
        out: Any
        if kind is _PendingArray:
            if item.array is None:
                raise _Refused("it holds an array without its data")
            out = item.array
        elif kind is _Built:
            out = item.value
        elif kind is _DTypeSpec:
            out = item.dtype
        elif kind is list:
            out = [visit(x, level + 1) for x in item]
        elif kind in (tuple, set, frozenset):
            out = kind(visit(x, level + 1) for x in item)
        elif kind is dict:
            try:
                out = {visit(k, level + 1): visit(v, level + 1) for k, v in item.items()}
            except TypeError:  # an array or a list as a key
                raise _Refused("it holds a dict whose key is not hashable") from None
        elif isinstance(item, StandIn):
            if stand_in_cycles:
                done[key] = (item, item)  # before its state, which may lead back to it
            item.args = visit(item.args, level + 1)
            item.kwargs = visit(item.kwargs, level + 1)
            item.state = visit(item.state, level + 1)
            out = item
        elif kind is bytearray:
            out = item
        elif isinstance(item, np.ndarray | np.generic) and not item.dtype.hasobject:
            out = item  # made by a function of the caller's allow-list
        else:
            raise _Refused(f"it holds a {kind.__qualname__} object, which is not read")
        active.discard(key)
        done[key] = (item, out)
        return out

    return visit(value, 1)


def restricted_loads(
    data: bytes,
    allowed: Mapping[tuple[str, str], object],
    *,
    what: str = "the pickle",
    encoding: str = "latin1",
    persistent_load: Callable[[Any], Any] | None = None,
    max_bytes: int = MAX_MODEL_FILE_BYTES,
    max_objects: int = MAX_PICKLE_OBJECTS,
    max_depth: int = MAX_PICKLE_DEPTH,
    stand_in_cycles: bool = False,
) -> Any:
    """Unpickle ``data`` with only the globals in ``allowed``, within bounds.

    Args:
        data: the pickle.
        allowed: ``(module, name) -> object`` to use for each global the pickle may name,
            e.g. ``{**ARRAY_GLOBALS, ("chumpy.ch", "Ch"): stand_in_class("chumpy.ch.Ch")}``.
        what: how messages name the input, e.g. ``"MANO model 'MANO_RIGHT.pkl'"``.
        encoding: how Python-2 byte strings are decoded; latin-1 keeps array data intact.
        persistent_load: called with each persistent id (torch's storages), if any.
        max_bytes: the largest input read (bytes).
        max_objects: the most opcodes, and the most objects in the result with every shared
            reference counted again (count).
        max_depth: the deepest nesting of objects (levels; a container, a call or an object
            made by a call is one level each). At most a few hundred: the result is walked
            recursively.
        stand_in_cycles: let a :class:`StandIn` be reached again from its own arguments or
            state (a pickled trimesh mesh's visuals refer back to the mesh); other objects
            that contain themselves are still refused. The caller's own walk over the result
            must then remember what it has seen.

    Returns:
        The unpickled object: plain values, containers, numpy arrays and scalars (without
        object dtypes) and :class:`StandIn` objects. Whatever the allowed functions and
        ``persistent_load`` return must be one of these too.

    Raises:
        ModelFileError: too large, too deep, not a pickle, or it names a global that is not
            allowed or gives a checked function what numpy would never write.
    """
    if len(data) > max_bytes:
        raise ModelFileError(
            f"cannot read {what}: it is {len(data):,} bytes, more than the {max_bytes:,} read"
        )
    try:
        _scan(data, max_objects, max_depth, stand_in_cycles)
        loaded = _RestrictedUnpickler(data, allowed, encoding, persistent_load).load()
        return _materialise(loaded, max_depth, stand_in_cycles)
    except _Refused as err:
        raise ModelFileError(f"cannot read {what}: {err}") from None
    except MemoryError:
        raise ModelFileError(f"cannot read {what}: it does not fit in memory") from None
    except Exception as err:  # truncated, refused global, refused arguments, ...
        raise ModelFileError(f"cannot read {what}: {err}") from None


def read_pickle_file(
    path: str | os.PathLike[str],
    allowed: Mapping[tuple[str, str], object],
    *,
    what: str | None = None,
    max_bytes: int = MAX_MODEL_FILE_BYTES,
    **options: Any,
) -> Any:
    """:func:`restricted_loads` of a file, whose size is checked before it is read.

    ``what`` defaults to the quoted path; ``options`` are those of :func:`restricted_loads`.

    Raises:
        ModelFileError: unreadable, too large, or refused by :func:`restricted_loads`.
    """
    what = what or repr(os.fspath(path))
    try:
        with open(path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            if size > max_bytes:
                raise ModelFileError(
                    f"cannot read {what}: it is {size:,} bytes, more than the {max_bytes:,} read"
                )
            data = f.read(max_bytes + 1)  # a file growing under us stays bounded
    except OSError as err:
        raise ModelFileError(f"cannot read {what}: {err.strerror or err}") from None
    return restricted_loads(data, allowed, what=what, max_bytes=max_bytes, **options)
