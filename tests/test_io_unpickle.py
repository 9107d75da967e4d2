"""The restricted unpickler: numpy 1 and 2 arrays load, code and resource bombs do not.

Every pickle here is written in the test: real ones by the installed numpy 2, numpy-1 ones by
renaming numpy 2's modules in the opcode stream (or, for a Python-2 file, by hand), hostile
ones by objects whose ``__reduce__`` names the real numpy functions with bad arguments, or
opcode by opcode.
"""

import pickle
import pickletools
import struct

import numpy as np
import pytest

from cams.errors import ModelFileError
from cams.io import ARRAY_GLOBALS, StandIn, read_pickle_file, restricted_loads, stand_in_class

ARRAYS = {
    "float64": np.arange(12.0).reshape(3, 4) - 5.5,
    "big-endian": np.arange(6, dtype=">f8").reshape(2, 3),
    "float32": np.linspace(0, 1, 7, dtype=np.float32),
    "int64": np.array([[-(2**40), 3]], dtype=np.int64),
    "uint32": np.array([2**32 - 1, 0, 7], dtype=np.uint32),
    "bool": np.array([True, False, True]),
    "complex": np.array([1 + 2j, -3j]),
    "unicode": np.array(["lbs", "lrotmin"]),
    "bytes": np.array([b"ab", b"\xff\x00"]),
    "fortran": np.asfortranarray(np.arange(20.0).reshape(4, 5)),
    "strided": np.arange(10.0)[::2],  # not contiguous: _reconstruct even under protocol 5
    "empty": np.zeros((0, 3)),
    "0-d": np.array(2.5),
}


def _assert_same(got, expected):
    assert isinstance(got, np.ndarray) and got.dtype == expected.dtype
    np.testing.assert_array_equal(got, expected)
    assert got.flags.writeable


@pytest.mark.parametrize("protocol", [0, 1, 2, 3, 4, 5])
def test_numpy_2_arrays_and_scalars_load_under_every_protocol(protocol):
    value = {**ARRAYS, "scalar": np.float64(-0.25), "int scalar": np.int32(7), "text": "x"}
    got = restricted_loads(pickle.dumps(value, protocol=protocol), ARRAY_GLOBALS)
    for key, expected in ARRAYS.items():
        _assert_same(got[key], expected)
    assert got["fortran"].flags.f_contiguous
    assert got["scalar"] == np.float64(-0.25) and isinstance(got["scalar"], np.float64)
    assert got["int scalar"] == 7 and got["text"] == "x"


def _rename_numpy_modules(data: bytes) -> bytes:
    """The same pickle as numpy 1 writes it: numpy._core.* -> numpy.core.* (frames dropped,
    every other opcode copied byte for byte)."""
    ops = list(pickletools.genops(data))
    ends = [pos for _, _, pos in ops[1:]] + [len(data)]
    out = bytearray()
    for (op, arg, pos), end in zip(ops, ends, strict=True):
        if op.name == "FRAME":
            continue
        if op.name in ("SHORT_BINUNICODE", "BINUNICODE") and arg.startswith("numpy._core"):
            text = arg.replace("numpy._core", "numpy.core", 1).encode()
            out += b"\x8c" + bytes([len(text)]) + text
        elif op.name == "GLOBAL" and arg.startswith("numpy._core"):
            out += b"c" + arg.replace("numpy._core", "numpy.core", 1).replace(" ", "\n").encode()
            out += b"\n"
        else:
            out += data[pos:end]
    return bytes(out)


@pytest.mark.parametrize("protocol", [2, 5])
def test_numpy_1_module_names_load(protocol):
    value = {**ARRAYS, "scalar": np.float64(1.5)}
    data = _rename_numpy_modules(pickle.dumps(value, protocol=protocol))
    names = {arg for op, arg, _ in pickletools.genops(data) if isinstance(arg, str)}
    assert not any("numpy._core" in n for n in names)
    assert any(n.startswith("numpy.core.") for n in names)
    if protocol == 5:
        assert "numpy.core.numeric" in names and "_frombuffer" in names
    got = restricted_loads(data, ARRAY_GLOBALS)
    for key, expected in ARRAYS.items():
        _assert_same(got[key], expected)
    assert got["scalar"] == 1.5


def test_a_python_2_numpy_1_pickle_loads():
    """As Python 2 wrote an array: byte strings as SHORT_BINSTRING (read back as latin-1 text),
    ints for the dtype's flags and the Fortran flag."""
    raw = struct.pack("<2d", 1.0, -2.5)  # bytes above 0x7f: latin-1 must keep them
    data = (
        b"\x80\x02cnumpy.core.multiarray\n_reconstruct\nq\x01cnumpy\nndarray\nq\x02"
        b"K\x00\x85U\x01b\x87R(K\x01K\x02\x85cnumpy\ndtype\nU\x02f8K\x00K\x01\x87R"
        b"(K\x03U\x01<NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00tbK\x00U\x10" + raw + b"tb."
    )
    _assert_same(restricted_loads(data, ARRAY_GLOBALS), np.array([1.0, -2.5]))


class _Reduces:
    """Pickles as ``function(*args)`` (then BUILD with ``state`` if given)."""

    def __init__(self, function, args, state=None):
        self.reduction = (function, args) if state is None else (function, args, state)

    def __reduce__(self):
        return self.reduction


_frombuffer = np._core.numeric._frombuffer
_reconstruct = np._core.multiarray._reconstruct


class _Evil:
    def __reduce__(self):
        return (print, ("this must never run",))


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (np.array([1, "a", None], dtype=object), "dtype 'O"),
        (np.array([(1.0, None)], dtype=[("x", "f8"), ("o", "O")]), "dtype 'V"),
        (np.array([(1.0, 2)], dtype=[("x", "f8"), ("n", "i4")]), "dtype 'V"),
        (np.array(["2020-01-01"], dtype="M8[D]"), "dtype 'M8"),
        (_Reduces(_frombuffer, (b"\0" * 8, np.dtype("f8"), (10**9,), "C")), "needs 8,000,000,000"),
        (_Reduces(_frombuffer, (b"\0" * 8, np.dtype("f8"), (-1,), "C")), "shape"),
        (_Reduces(_frombuffer, (b"\0" * 8, np.dtype("f8"), (1,), "K")), "memory order"),
        (_Reduces(_frombuffer, (b"", np.dtype("S0"), (10**12,), "C")), "zero size"),
        (_Reduces(_frombuffer, ([1, 2], np.dtype("f8"), (2,), "C")), "list, not bytes"),
        (_Reduces(_reconstruct, (np.ndarray, (0,), b"b")), "without its data"),
        (_Reduces(_reconstruct, (np.ndarray, (0,), b"b"), (1, (1,), "f8", False, b"")), "dtype"),
        (_Reduces(_reconstruct, (np.matrix, (0,), b"b")), r"refusing to load numpy\.matrix"),
        (_Reduces(np.ndarray, ((10**6,),)), "not callable"),
        ({"x": _Evil()}, r"refusing to load (__builtin__|builtins)\.print"),
        (_Reduces(eval, ("1 + 1",)), r"refusing to load (__builtin__|builtins)\.eval"),
        (_Reduces(pickle.loads, (b"",)), r"refusing to load _?pickle\.loads"),
        (_Reduces(object, ()), "object object, which is not read"),
    ],
    ids=[
        "object-array",
        "object-field",
        "structured",
        "datetime",
        "data-too-short",
        "negative-shape",
        "bad-order",
        "zero-size-dtype",
        "list-data",
        "no-state",
        "state-without-dtype",
        "array-subclass",
        "ndarray-called",
        "code",
        "eval",
        "nested-pickle",
        "bare-object",
    ],
)
@pytest.mark.parametrize("protocol", [2, 5])
def test_what_numpy_would_not_write_is_refused(value, match, protocol, capsys):
    data = pickle.dumps(value, protocol=protocol)
    with pytest.raises(ModelFileError, match=match):
        restricted_loads(data, ARRAY_GLOBALS)
    assert "must never run" not in capsys.readouterr().out


def _shared_dict_bomb(levels: int) -> bytes:
    """Each dict holds the previous one twice: tiny, but 2**levels dicts once expanded."""
    value: dict = {}
    for _ in range(levels):
        value = {"a": value, "b": value}
    return pickle.dumps(value, protocol=2)


def test_shared_references_that_double_at_each_level_are_refused():
    data = _shared_dict_bomb(25)
    assert len(data) < 400
    with pytest.raises(ModelFileError, match=r"expands to more than 1,000,000 objects"):
        restricted_loads(data, ARRAY_GLOBALS)
    # Sharing as such is fine: the same dict referenced twice, a few levels deep.
    small = restricted_loads(_shared_dict_bomb(5), ARRAY_GLOBALS)
    assert small["a"] is small["b"]


def _nested_on_the_stack(depth: int) -> bytes:
    """{"a": {"a": ...}} built the way a pickler writes it: all dicts open on the stack."""
    return b"\x80\x02" + b"}X\x01\x00\x00\x00a" * depth + b"}" + b"s" * depth + b"."


def _nested_through_the_memo(depth: int) -> bytes:
    """The same nesting with a constant stack: each dict takes the previous one from the memo."""
    out = b"\x80\x02}q\x00"
    for level in range(1, depth + 1):
        out += b"}X\x01\x00\x00\x00aj" + struct.pack("<I", level - 1)
        out += b"sr" + struct.pack("<I", level)
    return out + b"."


@pytest.mark.parametrize("build", [_nested_on_the_stack, _nested_through_the_memo])
def test_deep_nesting_is_refused_not_a_recursion_error(build):
    with pytest.raises(ModelFileError, match="nest more than 100 deep"):
        restricted_loads(build(5000), ARRAY_GLOBALS)
    value = restricted_loads(build(20), ARRAY_GLOBALS)
    for _ in range(20):
        value = value["a"]
    assert value == {}


def test_an_object_that_contains_itself_is_refused():
    looped: list = []
    looped.append(looped)
    with pytest.raises(ModelFileError, match="contains itself"):
        restricted_loads(pickle.dumps(looped, protocol=2), ARRAY_GLOBALS)


@pytest.mark.parametrize(
    "value",
    [
        {k * (2**61 - 1): 0 for k in range(1, 2000)},  # every key hashes to 0
        {float(k): 0 for k in range(3)},
        {(1, 2): 0},
        frozenset({2**70}),
    ],
    ids=["colliding-ints", "float-keys", "tuple-key", "big-int-member"],
)
def test_dict_keys_whose_hashes_can_collide_are_refused(value):
    with pytest.raises(ModelFileError, match="dict key or set member other than a string"):
        restricted_loads(pickle.dumps(value, protocol=4), ARRAY_GLOBALS)


def test_keys_that_cannot_collide_load():
    value = {"a": 1, b"b": 2, 3: 3, -(2**60): 4, None: 5, True: 6}
    assert restricted_loads(pickle.dumps(value, protocol=4), ARRAY_GLOBALS) == value
    del value[b"b"]  # protocol 2 writes bytes as a call to _codecs.encode
    assert restricted_loads(pickle.dumps(value, protocol=2), ARRAY_GLOBALS) == value
    members = frozenset({"x", 2**40})
    assert restricted_loads(pickle.dumps(members, protocol=4), ARRAY_GLOBALS) == members


def test_the_limits_are_the_callers():
    data = pickle.dumps(list(range(100)), protocol=2)
    assert restricted_loads(data, ARRAY_GLOBALS) == list(range(100))
    with pytest.raises(ModelFileError, match="more than 50 opcodes"):
        restricted_loads(data, ARRAY_GLOBALS, max_objects=50)
    with pytest.raises(ModelFileError, match="more than 10 deep"):
        restricted_loads(_nested_on_the_stack(11), ARRAY_GLOBALS, max_depth=10)
    with pytest.raises(ModelFileError, match=r"a list file: it is 2\d\d bytes, more than the 100"):
        restricted_loads(data, ARRAY_GLOBALS, max_bytes=100, what="a list file")


def test_a_file_too_large_is_refused_before_it_is_read(tmp_path):
    path = tmp_path / "big.pkl"
    path.write_bytes(pickle.dumps(b"x" * 5000, protocol=2))
    with pytest.raises(ModelFileError, match=r"big\.pkl.*5,0\d\d bytes, more than the 1,000"):
        read_pickle_file(path, ARRAY_GLOBALS, max_bytes=1000)
    assert read_pickle_file(path, ARRAY_GLOBALS) == b"x" * 5000
    with pytest.raises(ModelFileError, match=r"cannot read 'nowhere\.pkl'"):
        read_pickle_file("nowhere.pkl", ARRAY_GLOBALS)


@pytest.mark.parametrize(
    "data",
    [b"", b"\x80\x02", b"not a pickle", b"\x80\x02]q\x00h\x05.", b"\x80\x02e.", b"\x80\x02\xff."],
    ids=["empty", "no-stop", "garbage", "unknown-memo", "stack-underflow", "unknown-opcode"],
)
def test_what_is_not_a_pickle_is_refused(data):
    with pytest.raises(ModelFileError, match="cannot read the pickle"):
        restricted_loads(data, ARRAY_GLOBALS)


def test_plumbing_globals_accept_only_their_harmless_use():
    import codecs
    import copyreg

    with pytest.raises(ModelFileError, match="latin-1"):
        restricted_loads(pickle.dumps(_Reduces(codecs.encode, ("x", "rot13")), 2), ARRAY_GLOBALS)
    reconstruct = copyreg._reconstructor  # type: ignore[attr-defined]
    with pytest.raises(ModelFileError, match="allowed classes"):
        restricted_loads(
            pickle.dumps(_Reduces(reconstruct, (object, object, None)), 2), ARRAY_GLOBALS
        )


class Ch:  # pickled here under its own name, read back as a stand-in
    def __init__(self, x):
        self.x = x


@pytest.mark.parametrize("protocol", [0, 1, 2, 5])
def test_stand_ins_keep_their_state_and_run_nothing(protocol):
    data = pickle.dumps({"c": Ch(np.arange(3.0)), "d": _Reduces(Ch, (4,))}, protocol=protocol)
    with pytest.raises(ModelFileError, match=r"refusing to load test_io_unpickle\.Ch"):
        restricted_loads(data, ARRAY_GLOBALS)
    stand_in = stand_in_class("somewhere.Ch")
    got = restricted_loads(data, {**ARRAY_GLOBALS, ("test_io_unpickle", "Ch"): stand_in})
    assert isinstance(got["c"], StandIn) and isinstance(got["c"], stand_in)
    assert got["c"].qualified_name == "somewhere.Ch"
    _assert_same(got["c"].state["x"], np.arange(3.0))
    assert got["d"].args == (4,) and got["d"].state is None


def test_persistent_ids_need_the_callers_function():
    class WithId(pickle.Pickler):
        def persistent_id(self, obj):
            return "storage-0" if isinstance(obj, bytes) else None

    import io

    buffer = io.BytesIO()
    WithId(buffer, protocol=2).dump({"data": b"external"})
    with pytest.raises(ModelFileError, match="persistent"):
        restricted_loads(buffer.getvalue(), ARRAY_GLOBALS)
    got = restricted_loads(buffer.getvalue(), ARRAY_GLOBALS, persistent_load=lambda pid: [pid])
    assert got == {"data": ["storage-0"]}
