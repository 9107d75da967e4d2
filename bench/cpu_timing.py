"""CPU seconds spent inside chosen functions, for the benchmarks' breakdowns of where time goes."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from types import ModuleType
from typing import Any


def cpu_timed(spent: dict[str, float], name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn``, adding the CPU seconds of each call to ``spent[name]``."""

    def run(*args: Any, **kwargs: Any) -> Any:
        start = time.process_time()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[name] = spent.get(name, 0.0) + time.process_time() - start

    return run


def time_functions(module: ModuleType, names: Iterable[str]) -> dict[str, float]:
    """Replace the functions ``names`` of ``module`` with timed ones (callers that look them up
    in the module find those); returns the dict their CPU seconds add up in."""
    spent: dict[str, float] = {}
    for name in names:
        setattr(module, name, cpu_timed(spent, name, getattr(module, name)))
    return spent
