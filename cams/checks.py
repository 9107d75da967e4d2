"""Input checks shared by every public entry point: one helper, one error type per problem."""

import sys
from collections.abc import Sequence
from typing import Protocol

import numpy as np
import numpy.typing as npt

from cams.errors import DTypeError, InvalidInputError, ShapeError

__all__ = ["as_float_array", "as_index_array", "check_shape"]


class _Shaped(Protocol):
    @property
    def shape(self) -> Sequence[int]: ...


def check_shape(array: _Shaped, expected: Sequence[int | str], name: str) -> None:
    """Raise :class:`ShapeError` unless ``array.shape`` matches ``expected``.

    Args:
        array: the array (numpy, torch, anything with a ``shape``) to check.
        expected: one entry per dimension: an int must match exactly, a str (a symbolic
            name such as ``"N"``) matches any size; the same name must match the same size.
        name: the argument's name, for the message.
    """
    shape = tuple(array.shape)
    sizes: dict[str, int] = {}
    ok = len(shape) == len(expected)
    for size, want in zip(shape, expected, strict=False):
        if isinstance(want, str):
            ok = ok and sizes.setdefault(want, size) == size
        else:
            ok = ok and size == want
    if not ok:
        pretty = "(" + ", ".join(str(e) for e in expected) + ")"
        raise ShapeError(
            f"{name} must have shape {pretty}, got {shape}",
            expected=tuple(expected),
            actual=shape,
        )


def _to_numpy(value: object, name: str) -> np.ndarray:
    # A tensor exists only if torch was imported by someone: look it up instead of importing
    # torch here, which would cost seconds to every caller that never uses it (the CLI).
    torch = sys.modules.get("torch")
    if torch is not None and isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    try:
        return np.asarray(value)
    except (TypeError, ValueError) as err:
        raise DTypeError(f"{name} cannot be read as a numeric array: {err}") from None


def as_float_array(
    value: npt.ArrayLike, expected: Sequence[int | str], name: str, finite: bool = True
) -> np.ndarray:
    """``value`` as a C-contiguous float64 array of shape ``expected``.

    Accepts numpy arrays of any real dtype, nested lists and torch tensors (any device).
    Raises :class:`DTypeError` for non-numeric data, :class:`ShapeError` for a wrong shape and
    :class:`InvalidInputError` for NaN or inf (unless ``finite`` is False).
    """
    array = _to_numpy(value, name)
    if array.dtype == np.bool_ or not (
        np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)
    ):
        raise DTypeError(f"{name} must hold real numbers, got dtype {array.dtype}")
    check_shape(array, expected, name)
    array = np.ascontiguousarray(array, dtype=np.float64)
    if finite and not np.isfinite(array).all():
        bad = np.argwhere(~np.isfinite(array))[0]
        # tolist(): plain ints; numpy 2 would print list(bad) as [np.int64(0), ...].
        raise InvalidInputError(f"{name}{bad.tolist()} is not finite (NaN or inf)")
    return array


def as_index_array(value: npt.ArrayLike, expected: Sequence[int | str], name: str) -> np.ndarray:
    """``value`` as a C-contiguous int64 array of shape ``expected``.

    Floats are accepted only when they hold whole numbers (as some mesh loaders produce).
    """
    array = _to_numpy(value, name)
    if np.issubdtype(array.dtype, np.floating):
        if not (np.isfinite(array).all() and (array == np.round(array)).all()):
            raise DTypeError(f"{name} must hold integer indices, got dtype {array.dtype}")
    elif array.dtype == np.bool_ or not np.issubdtype(array.dtype, np.integer):
        raise DTypeError(f"{name} must hold integer indices, got dtype {array.dtype}")
    check_shape(array, expected, name)
    return np.ascontiguousarray(array, dtype=np.int64)
