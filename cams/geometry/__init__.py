"""The geometry engine: signed distance, contact projection and per-frame hand-object kernels.

Backed by the Rust extension ``cams._geom`` (parry3d BVH, f64, rayon threads); this package
is its only importer. Sign convention everywhere: signed distance is **negative inside**.

Names load on first use: the extension with :class:`Mesh`, torch only with
:func:`signed_distance_torch`, so the scorer and the numpy-only :mod:`cams.geometry.sampling`
start without torch.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from cams.geometry.autograd import signed_distance_torch
    from cams.geometry.contact import ContactPatch, ContactProjection
    from cams.geometry.mesh import Mesh, SignMode
    from cams.geometry.metrics import HandPartFrames
    from cams.geometry.sampling import SurfaceSample, sample_query_points, sample_surface
    from cams.geometry.sdf import SignedDistance
    from cams.geometry.threads import max_num_threads, num_threads, set_num_threads

__all__ = [
    "ContactPatch",
    "ContactProjection",
    "HandPartFrames",
    "Mesh",
    "SignMode",
    "SignedDistance",
    "SurfaceSample",
    "max_num_threads",
    "num_threads",
    "sample_query_points",
    "sample_surface",
    "set_num_threads",
    "signed_distance_torch",
]

#: Public name -> the module that defines it.
_HOMES = {
    "ContactPatch": "contact",
    "ContactProjection": "contact",
    "HandPartFrames": "metrics",
    "Mesh": "mesh",
    "SignMode": "mesh",
    "SignedDistance": "sdf",
    "SurfaceSample": "sampling",
    "max_num_threads": "threads",
    "num_threads": "threads",
    "sample_query_points": "sampling",
    "sample_surface": "sampling",
    "set_num_threads": "threads",
    "signed_distance_torch": "autograd",
}


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'cams.geometry' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"cams.geometry.{home}"), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
