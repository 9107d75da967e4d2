"""Reading triangle meshes from files (OBJ, STL, PLY, GLB, OFF), without the engine or torch."""

from __future__ import annotations

import os

import numpy as np

from cams.errors import InvalidMeshError

__all__ = ["read_mesh_file"]


def read_mesh_file(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) float64 vertices and (F, 3) int64 faces of a mesh file, all parts merged, as
    stored (OBJ, STL, PLY, GLB, OFF: whatever trimesh reads).

    Raises:
        FileNotFoundError: no file at ``path``.
        InvalidMeshError: the file cannot be read or holds no triangles.
    """
    import trimesh

    if not os.path.isfile(path):
        raise FileNotFoundError(f"no mesh file at {os.fspath(path)!r}")
    try:
        loaded = trimesh.load(os.fspath(path), force="mesh", process=False)
    except Exception as err:  # trimesh raises many types for unreadable files
        raise InvalidMeshError(
            f"cannot read a triangle mesh from {os.fspath(path)!r}: {err}"
        ) from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InvalidMeshError(f"{os.fspath(path)!r} holds no triangles")
    return np.asarray(loaded.vertices, dtype=np.float64), np.asarray(loaded.faces, dtype=np.int64)
