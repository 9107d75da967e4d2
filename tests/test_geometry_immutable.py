"""A Mesh is immutable: its arrays are read-only and it owns its data, pickled or not."""

import copy
import pickle

import numpy as np
import pytest
from conftest import torus

from cams.geometry import Mesh

ARRAYS = [
    "vertices",
    "faces",
    "source_faces",
    "welded_index",
    "face_normals",
    "vertex_normals",
    "bounds",
]
POINTS = np.array([[0.1, 0.0, 0.0], [0.0, 0.0, 0.0], [0.2, 0.1, 0.05], [0.0, 0.14, 0.0]])


@pytest.fixture
def ring():
    v, f = torus(nu=24, nv=12)
    return v, f, Mesh(v, f)


def _answers(mesh):
    sd = mesh.signed_distance(POINTS)
    return sd.distance, sd.face, mesh.vertices.copy(), mesh.faces.copy()


def _assert_same(a, b):
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("name", ARRAYS)
def test_every_array_it_hands_out_is_read_only(ring, name):
    _, _, mesh = ring
    before = _answers(mesh)
    array = getattr(mesh, name)
    assert not array.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        array[0] = 0
    with pytest.raises(ValueError, match="read-only"):
        array += 1
    with pytest.raises(AttributeError):
        setattr(mesh, name, np.zeros_like(array))
    # The same array each time, and the mesh answers as before.
    assert getattr(mesh, name) is array
    _assert_same(_answers(mesh), before)


def test_editing_the_input_after_construction_changes_nothing(ring):
    v, f, mesh = ring
    before = _answers(mesh)
    v[:] = 0.0
    f[:] = 0
    _assert_same(_answers(mesh), before)
    _assert_same(_answers(pickle.loads(pickle.dumps(mesh))), before)
    _assert_same(_answers(copy.deepcopy(mesh)), before)
    _assert_same(_answers(copy.copy(mesh)), before)


def test_what_unpickles_is_what_was_built(ring):
    v, f, mesh = ring
    before = _answers(mesh)
    state = mesh.__reduce__()[1]
    assert not any(np.shares_memory(a, b) for a in state for b in (v, f))
    blob = pickle.dumps(mesh)
    v *= 2.0  # after pickling: neither the blob nor a second pickling may see it
    _assert_same(_answers(pickle.loads(blob)), before)
    again = pickle.loads(pickle.dumps(mesh))
    _assert_same(_answers(again), before)
    np.testing.assert_array_equal(again.source_faces, mesh.source_faces)
    np.testing.assert_array_equal(again.welded_index, mesh.welded_index)
    assert not again.vertices.flags.writeable


def test_a_float32_or_list_input_is_owned_too():
    v, f = torus(nu=12, nv=6)
    v32 = v.astype(np.float32)
    as_lists = (v.tolist(), f.tolist())
    for mesh, source in ((Mesh(v32, f), v32), (Mesh(*as_lists), None)):
        before = mesh.vertices.copy()
        if source is not None:
            source[:] = 0
        np.testing.assert_array_equal(pickle.loads(pickle.dumps(mesh)).vertices, before)
