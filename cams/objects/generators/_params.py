"""Shape parameters: each dataclass field carries its documented range and unit."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from cams.errors import InvalidInputError

__all__ = ["check", "param", "ranges", "uniform"]


def param(lower: float, upper: float, unit: str, doc: str) -> Any:
    """A dataclass field with a documented range [lower, upper] in ``unit``."""
    return dataclasses.field(metadata={"range": (lower, upper), "unit": unit, "doc": doc})


def ranges(cls: type) -> dict[str, tuple[float, float]]:
    """The documented range of every parameter of a parameter dataclass."""
    return {f.name: f.metadata["range"] for f in dataclasses.fields(cls)}


def uniform(rng: np.random.Generator, cls: type) -> dict[str, float]:
    """One uniform draw per parameter, in field order, within its range."""
    return {name: float(rng.uniform(lo, hi)) for name, (lo, hi) in ranges(cls).items()}


def check(params: object) -> None:
    """Raise InvalidInputError unless every parameter is finite and within its range."""
    for f in dataclasses.fields(params):  # type: ignore[arg-type]
        value = getattr(params, f.name)
        lo, hi = f.metadata["range"]
        if not (np.isfinite(value) and lo <= value <= hi):
            raise InvalidInputError(
                f"{type(params).__name__}.{f.name} must lie in [{lo}, {hi}] "
                f"{f.metadata['unit']}, got {value!r}"
            )
