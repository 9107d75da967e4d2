"""Reading triangle meshes from files (OBJ, STL, PLY, GLB, OFF), without the engine or torch."""

from __future__ import annotations

import io
import os

import numpy as np

from cams.constants import MAX_MESH_FILE_BYTES
from cams.errors import InvalidMeshError

__all__ = ["read_mesh_file"]


def read_mesh_file(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) float64 vertices and (F, 3) int64 faces of a mesh file, all parts merged, as
    stored (OBJ, STL, PLY, GLB, OFF: whatever trimesh reads, chosen by the file's suffix).

    Only the one file is read: trimesh gets its bytes, not its path, so a glTF's external
    buffers or an OBJ's material library (paths taken from the file's contents) are never
    opened.

    Raises:
        FileNotFoundError: no file at ``path``.
        InvalidMeshError: the file cannot be read, is larger than ``MAX_MESH_FILE_BYTES``, or
            holds no triangles.
    """
    import trimesh

    where = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"no mesh file at {where!r}")
    suffix = os.path.splitext(where)[1].lower().lstrip(".")
    size = os.path.getsize(path)
    if size > MAX_MESH_FILE_BYTES:
        raise InvalidMeshError(
            f"{where!r} is {size / 2**20:.0f} MiB, more than the {MAX_MESH_FILE_BYTES >> 20} MiB "
            "a mesh file may have"
        )
    try:
        with open(path, "rb") as f:
            data = io.BytesIO(f.read())
        loaded = trimesh.load(data, file_type=suffix, force="mesh", process=False)
    except Exception as err:  # trimesh raises many types for unreadable files
        hint = (
            " (a .gltf that refers to other files is not followed: use a self-contained .glb)"
            if suffix == "gltf"
            else ""
        )
        raise InvalidMeshError(f"cannot read a triangle mesh from {where!r}: {err}{hint}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InvalidMeshError(f"{where!r} holds no triangles")
    return np.asarray(loaded.vertices, dtype=np.float64), np.asarray(loaded.faces, dtype=np.int64)
