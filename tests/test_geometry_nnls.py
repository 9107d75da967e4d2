"""The engine's non-negative least squares against scipy.optimize.nnls."""

import numpy as np
import pytest
from scipy.optimize import nnls

from cams.errors import InvalidInputError, ShapeError
from cams.geometry.solvers import nnls_batch


def test_matches_scipy_on_random_problems():
    rng = np.random.default_rng(0)
    matrices = [rng.normal(size=(12, n)) for n in rng.integers(1, 200, 100)]
    targets = rng.normal(size=(100, 12))
    x, residual = nnls_batch(matrices, targets)
    for a, b, xk, rk in zip(matrices, targets, x, residual, strict=True):
        ref_x, ref_r = nnls(a, b)
        assert rk == pytest.approx(ref_r, abs=1e-10)
        np.testing.assert_allclose(xk, ref_x, atol=1e-8)
        assert (xk >= 0).all()


def test_exactly_dependent_columns():
    """Opposite column pairs (the scorer's hinge forces) make the normal equations singular."""
    rng = np.random.default_rng(1)
    matrices = []
    for n in rng.integers(2, 150, 100):
        half = rng.normal(size=(12, n // 2))
        matrices.append(np.concatenate([half, -half, rng.normal(size=(12, n % 2))], axis=1))
    targets = rng.normal(size=(100, 12))
    _, residual = nnls_batch(matrices, targets)
    for a, b, rk in zip(matrices, targets, residual, strict=True):
        assert rk == pytest.approx(nnls(a, b)[1], abs=1e-9)


def test_wrench_feasibility_cases():
    # Two opposed pushes along x can cancel; a pull along -y cannot be made from pushes along +y.
    a = np.array([[1.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
    _, residual = nnls_batch(
        [a, a, np.zeros((2, 0))], np.array([[0.0, 1.0], [0.3, -1.0], [1.0, 0.0]])
    )
    assert residual[0] < 1e-12
    assert residual[1] == pytest.approx(1.0)
    assert residual[2] == pytest.approx(1.0)  # no columns at all: the residual is |b|


def test_bad_input():
    with pytest.raises(ShapeError):
        nnls_batch([np.zeros((3, 2))], np.zeros((2, 3)))
    with pytest.raises(InvalidInputError, match="not finite"):
        nnls_batch([np.full((2, 2), np.nan)], np.zeros((1, 2)))


def test_regression_a_scorer_frame_that_made_lawson_hanson_cycle():
    """A Mov frame of a perturbed laptop sequence (hinge forces in opposite pairs, tiny
    columns): a column that cannot enter the passive set used to be retried forever."""
    from pathlib import Path

    with np.load(Path(__file__).parent / "fixtures" / "nnls_cycling.npz") as data:
        a, b = data["a"], data["b"]
    for scale in (1.0, 10.0, 1 / np.linalg.norm(a, axis=0)):
        _, residual = nnls_batch([a * scale], b[None])
        assert residual[0] == pytest.approx(nnls(a * scale, b)[1], abs=1e-8)
