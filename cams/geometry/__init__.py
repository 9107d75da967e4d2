"""The geometry engine: signed distance, contact projection and per-frame hand-object kernels.

Backed by the Rust extension ``cams._geom`` (parry3d BVH, f64, rayon threads); this package
is its only importer. Sign convention everywhere: signed distance is **negative inside**.
"""

from cams.geometry.contact import ContactPatch, ContactProjection
from cams.geometry.mesh import Mesh, SignMode, num_threads, read_mesh_file, set_num_threads
from cams.geometry.metrics import HandPartFrames
from cams.geometry.sdf import SignedDistance, signed_distance_torch

__all__ = [
    "ContactPatch",
    "ContactProjection",
    "HandPartFrames",
    "Mesh",
    "SignMode",
    "SignedDistance",
    "num_threads",
    "read_mesh_file",
    "set_num_threads",
    "signed_distance_torch",
]
