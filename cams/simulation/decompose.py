"""Convex pieces of a part's mesh, for the simulator's collision shapes, cached per mesh.

A physics engine collides convex shapes; the convex hull of a whole part would fill a laptop
lid's hinge cut-out, a scissors ring or a bucket's inside. CoACD (Wei et al. 2022, PyPI
``coacd``) cuts a mesh into near-convex pieces; its result is cached on disk by the mesh's
hash and the settings, because it takes seconds to tens of seconds per part (a 12k-triangle
bucket body: about 20 s) while a replay takes a second.

The cache folder is ``$CAMS_CACHE_DIR/convex`` (default ``~/.cache/cams/convex``); each entry
is one ``.npz`` of the pieces' vertices, written atomically.
"""

from __future__ import annotations

import hashlib
import io
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from cams.errors import InvalidMeshError
from cams.simulation.extra import require

__all__ = ["DECOMPOSITION", "cache_folder", "convex_pieces"]

#: CoACD's settings: concavity threshold, at most this many pieces, its voxel resolution and
#: its tree search. Stricter settings cost minutes per part for a finer fit than a hand needs.
DECOMPOSITION = {
    "threshold": 0.05,
    "max_convex_hull": 32,
    "resolution": 1000,
    "mcts_iterations": 60,
    "mcts_max_depth": 2,
    "seed": 0,
}
#: A piece thinner than this (metres) in some direction is dropped: the simulator cannot give
#: a flat hull a volume, and a sliver adds nothing a hand could feel.
_MIN_THICKNESS = 2e-4


def cache_folder() -> Path:
    """Where decompositions are cached (``$CAMS_CACHE_DIR/convex`` or ``~/.cache/cams/convex``)."""
    root = os.environ.get("CAMS_CACHE_DIR") or os.path.join(Path.home(), ".cache", "cams")
    return Path(root) / "convex"


def _key(vertices: np.ndarray, faces: np.ndarray) -> str:
    """The mesh, its shapes, the settings, the sliver filter and CoACD's version."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        made_by = version("coacd")
    except PackageNotFoundError:
        made_by = "unknown"
    digest = hashlib.sha256()
    digest.update(repr((vertices.shape, faces.shape)).encode())
    digest.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    digest.update(repr((sorted(DECOMPOSITION.items()), _MIN_THICKNESS, made_by)).encode())
    return digest.hexdigest()[:32]


def _thickness(points: np.ndarray) -> float:
    """The smallest extent of ``points`` along their principal axes (0 for fewer than 4)."""
    if len(points) < 4:
        return 0.0
    centred = points - points.mean(axis=0)
    axes = np.linalg.svd(centred, full_matrices=False)[2]
    return float(np.ptp(centred @ axes.T, axis=0).min())


def convex_pieces(
    vertices: np.ndarray, faces: np.ndarray, name: str = "mesh", cache: bool = True
) -> list[np.ndarray]:
    """The near-convex pieces of a mesh, each as its (N, 3) vertices (the hull's corners).

    Args:
        vertices: (V, 3) metres.
        faces: (F, 3) vertex indices.
        name: what the mesh is, for the error message.
        cache: read and write the on-disk cache (:func:`cache_folder`).

    Raises:
        InvalidMeshError: the mesh is flat or degenerate (no piece with a volume).
        SimulationUnavailableError: CoACD is not installed.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    used = vertices[np.unique(faces)] if faces.size else vertices[:0]
    if len(used) < 4 or _thickness(used) < _MIN_THICKNESS:
        raise InvalidMeshError(
            f"{name} cannot be decomposed into convex pieces: it is flat or degenerate "
            "(no volume to collide with)"
        )
    path = cache_folder() / f"{_key(vertices, faces)}.npz"
    if cache and path.is_file():
        try:
            with np.load(path) as stored:
                return [stored[f"piece_{k}"] for k in range(len(stored.files))]
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            pass  # a damaged entry is made again
    coacd = require("coacd")
    coacd.set_log_level("error")
    found = coacd.run_coacd(coacd.Mesh(vertices, faces), **DECOMPOSITION)
    pieces = [np.asarray(v, dtype=np.float64) for v, _ in found]
    pieces = [p for p in pieces if len(p) >= 4 and _thickness(p) >= _MIN_THICKNESS]
    if not pieces:
        raise InvalidMeshError(
            f"{name} cannot be decomposed into convex pieces: every piece CoACD found is flat"
        )
    if cache:
        _store(path, pieces)
    return pieces


def _store(path: Path, pieces: list[np.ndarray]) -> None:
    from cams.io.atomic import write_bytes_atomic

    buffer = io.BytesIO()
    named: dict[str, Any] = {f"piece_{k}": p for k, p in enumerate(pieces)}
    np.savez(buffer, **named)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(path, buffer.getvalue())
    except OSError:
        pass  # an unwritable cache only costs time
