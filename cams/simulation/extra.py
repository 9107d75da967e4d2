"""The optional extra ``cams[sim]``: MuJoCo and CoACD, imported only when a replay runs."""

from __future__ import annotations

import importlib
from typing import Any

from cams.errors import CamsError

__all__ = ["SimulationUnavailableError", "require"]


class SimulationUnavailableError(CamsError, ImportError):
    """The physics simulation's optional packages are not installed."""


def require(module: str) -> Any:
    """Import ``module`` (``mujoco`` or ``coacd``), or say in one sentence how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise SimulationUnavailableError(
            f"the physics simulation needs {module!r}, which is not installed: "
            "pip install 'cams[sim]'"
        ) from None
