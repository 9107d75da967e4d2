"""Non-negative least squares, batched (Lawson-Hanson, in the Rust engine)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cams import _geom
from cams.checks import as_float_array
from cams.errors import ShapeError
from cams.geometry.threads import ensure_configured

__all__ = ["nnls_batch"]


def nnls_batch(
    matrices: Sequence[np.ndarray], targets: np.ndarray
) -> tuple[list[np.ndarray], np.ndarray]:
    """Solve ``min |A_k x - b_k|`` with ``x >= 0`` for every k, on the engine's threads.

    Args:
        matrices: F arrays (m, n_k): the same row count m, any column counts.
        targets: (F, m) right-hand sides.

    Returns:
        the F solutions (n_k,) and the residual norms (F,).
    """
    b = as_float_array(targets, ("F", "m"), "targets")
    if len(matrices) != b.shape[0]:
        raise ShapeError(f"{len(matrices)} matrices but {b.shape[0]} targets")
    rows = b.shape[1]
    mats = [as_float_array(a, (rows, "n"), f"matrices[{k}]") for k, a in enumerate(matrices)]
    cols = np.array([a.shape[1] for a in mats], dtype=np.int64)
    padded = np.zeros((len(mats), max(int(cols.max(initial=0)), 1), rows))
    for k, a in enumerate(mats):
        padded[k, : a.shape[1]] = a.T  # each problem column-major: one row per column
    ensure_configured()
    x, residual = _geom.nnls_batch(padded, b, cols)
    return [x[k, : cols[k]] for k in range(len(mats))], residual
