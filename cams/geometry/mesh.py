"""``Mesh``: a triangle mesh indexed once for fast queries by the Rust engine."""

from __future__ import annotations

import os
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from cams import _geom
from cams.checks import as_float_array, as_index_array
from cams.constants import (
    CONTACT_DISTANCE,
    CONTACT_NORMAL_ANGLE,
    PENETRATION_DEPTH,
    ROTATION_TOLERANCE,
    WINDING_NUMBER_INSIDE,
)
from cams.errors import InvalidInputError, InvalidMeshError
from cams.geometry.contact import ContactPatch, ContactProjection
from cams.geometry.metrics import HandPartFrames
from cams.geometry.sdf import SignedDistance
from cams.geometry.threads import ensure_configured
from cams.io.meshfile import read_mesh_file

if TYPE_CHECKING:
    import trimesh

__all__ = ["Mesh", "MeshBuildStats", "SignMode"]


class SignMode(StrEnum):
    """How a mesh's inside is decided.

    PSEUDONORMAL: angle-weighted pseudo-normal of the closest feature; exact on closed,
    consistently oriented meshes. WINDING: generalized winding number > 1/2 (fast far-field
    approximation); robust on meshes with holes, overlaps or a few flipped faces.
    """

    PSEUDONORMAL = "pseudonormal"
    WINDING = "winding"


@dataclass(frozen=True)
class MeshBuildStats:
    """What the engine spent on one mesh.

    Attributes:
        seconds: wall time of the build (validation, welding, normals, adjacency, BVH), s.
        bytes: heap the engine holds for the mesh without its winding-number tree, bytes.
        winding_seconds: wall time of the winding-number tree's build (s), or None while no
            winding query (or :meth:`Mesh.prepare_winding`) has built it.
        winding_bytes: heap that tree holds, bytes (0 until it is built).
    """

    seconds: float
    bytes: int
    winding_seconds: float | None
    winding_bytes: int


class Mesh:
    """An immutable triangle mesh, validated, welded and indexed for queries.

    Vertices with identical positions are welded and degenerate triangles dropped; ids that
    queries return refer to the cleaned :attr:`vertices` and :attr:`faces`
    (:attr:`source_faces` and :attr:`welded_index` map back to the input).

    Convention: metres; faces counter-clockwise seen from outside; signed distance is
    **negative inside**.

    Immutable: the mesh keeps its own copy of the input, and every array it hands out
    (:attr:`vertices`, :attr:`faces`, the normals...) is read-only, so neither editing the
    arrays it was built from nor writing into the ones it returns changes what it answers
    (or what a pickled copy holds).

    Args:
        vertices: (V, 3) float, positions.
        faces: (F, 3) int, vertex indices per triangle.

    Raises:
        InvalidMeshError: empty mesh, non-finite vertex, face index out of range, or no
            triangle with a non-zero area.
        ShapeError, DTypeError: arrays of the wrong shape or type.
    """

    def __init__(self, vertices: npt.ArrayLike, faces: npt.ArrayLike) -> None:
        ensure_configured()
        # Copies, owned: the caller's arrays may be edited after this (as_float_array returns
        # them as they are when they already have the right dtype and layout).
        v = _read_only(as_float_array(vertices, ("V", 3), "vertices", finite=False).copy())
        f = _read_only(as_index_array(faces, ("F", 3), "faces").copy())
        self._input = (v, f)
        self._engine = _geom.Mesh(v, f)
        self._arrays: dict[str, np.ndarray] = {}

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_trimesh(cls, mesh: trimesh.Trimesh) -> Mesh:
        """A mesh from a :class:`trimesh.Trimesh` (its vertices and faces as given)."""
        return cls(np.asarray(mesh.vertices), np.asarray(mesh.faces))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Mesh:
        """Load a mesh file (OBJ, STL, PLY, GLB, OFF: whatever trimesh reads), all parts merged.

        Raises:
            FileNotFoundError: no file at ``path``.
            InvalidMeshError: the file holds no triangles, or they are invalid.
        """
        vertices, faces = read_mesh_file(path)
        try:
            return cls(vertices, faces)
        except InvalidMeshError as err:  # name the file: a command may load several
            raise InvalidMeshError(f"{os.fspath(path)!r}: {err}") from None

    def to_trimesh(self) -> trimesh.Trimesh:
        """The cleaned mesh as a :class:`trimesh.Trimesh` (no further processing)."""
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    def __reduce__(self) -> tuple[type[Mesh], tuple[np.ndarray, np.ndarray]]:
        # Rebuild from the (copied) input so every id stays the same after unpickling.
        return (Mesh, self._input)

    def __repr__(self) -> str:
        return repr(self._engine)

    # -- data ---------------------------------------------------------------------------
    def _array(self, name: str) -> np.ndarray:
        """The engine's array ``name``, fetched once, read-only."""
        array = self._arrays.get(name)
        if array is None:
            array = self._arrays[name] = _read_only(getattr(self._engine, name))
        return array

    @property
    def vertices(self) -> np.ndarray:
        """(V, 3) float64, the welded vertices (read-only)."""
        return self._array("vertices")

    @property
    def faces(self) -> np.ndarray:
        """(F, 3) int64, the kept faces, indexing :attr:`vertices` (read-only)."""
        return self._array("faces")

    @property
    def source_faces(self) -> np.ndarray:
        """(F,) int64, for each kept face the input face it came from (read-only)."""
        return self._array("source_faces")

    @property
    def welded_index(self) -> np.ndarray:
        """(V_in,) int64, for each input vertex the welded vertex it became (read-only)."""
        return self._array("welded_index")

    @property
    def face_normals(self) -> np.ndarray:
        """(F, 3) float64, unit face normals (read-only)."""
        return self._array("face_normals")

    @property
    def vertex_normals(self) -> np.ndarray:
        """(V, 3) float64, unit angle-weighted vertex normals (read-only)."""
        return self._array("vertex_normals")

    @property
    def is_closed(self) -> bool:
        """Whether every edge is shared by exactly two faces (watertight)."""
        return self._engine.is_closed

    @property
    def is_oriented(self) -> bool:
        """Whether neighbouring faces agree on orientation (and no edge has three faces)."""
        return self._engine.is_oriented

    @property
    def volume(self) -> float:
        """Signed enclosed volume (m³; positive for a closed outward-oriented mesh)."""
        return self._engine.signed_volume

    @property
    def area(self) -> float:
        """Surface area (m²)."""
        return self._engine.area

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64, min and max corners of the bounding box (read-only)."""
        return self._array("bounds")

    @property
    def build_stats(self) -> MeshBuildStats:
        """Build time and memory of the engine's structures for this mesh, as of now."""
        mesh_bytes, winding_bytes = self._engine.heap_bytes
        return MeshBuildStats(
            seconds=self._engine.build_seconds,
            bytes=mesh_bytes,
            winding_seconds=self._engine.winding_build_seconds,
            winding_bytes=winding_bytes,
        )

    def prepare_winding(self) -> float:
        """Build the winding-number tree now (the first winding query would); returns its build
        time in seconds. The pseudo-normal sign, the closest point and contacts never need it."""
        return self._engine.prepare_winding()

    # -- queries ------------------------------------------------------------------------
    def signed_distance(
        self,
        points: npt.ArrayLike,
        sign: SignMode | str = SignMode.PSEUDONORMAL,
        max_distance: float | None = None,
    ) -> SignedDistance:
        """Signed distance of each point to the surface, **negative inside**.

        Args:
            points: (N, 3) float, mesh frame.
            sign: how inside is decided (:class:`SignMode`).
            max_distance: skip the closest-point search beyond this distance; such points get
                distance ``±inf`` (the sign from the winding number), face -1 and NaN rows.

        Returns:
            :class:`SignedDistance` with distance (N,), closest (N, 3), face (N,), normal (N, 3).
        """
        p = as_float_array(points, ("N", 3), "points")
        limit = np.inf if max_distance is None else float(max_distance)
        d, c, f, n = self._engine.signed_distance(p, _sign(sign), limit)
        return SignedDistance(distance=d, closest=c, face=f, normal=n)

    def winding_number(self, points: npt.ArrayLike) -> np.ndarray:
        """(N,) generalized winding number of each point: 1 inside, 0 outside a closed mesh."""
        return self._engine.winding_number(as_float_array(points, ("N", 3), "points"))

    def contains(
        self, points: npt.ArrayLike, sign: SignMode | str = SignMode.WINDING
    ) -> np.ndarray:
        """(N,) bool, whether each point is inside (by the winding number unless told)."""
        if SignMode(_sign(sign)) is SignMode.WINDING:
            return self.winding_number(points) > WINDING_NUMBER_INSIDE
        return self.signed_distance(points, sign=sign).distance < 0

    def project_contact(
        self,
        positions: npt.ArrayLike,
        normals: npt.ArrayLike,
        max_angle: float = CONTACT_NORMAL_ANGLE,
    ) -> ContactProjection:
        """Match predicted contacts (position + normal) onto the surface.

        For each query, the surface point nearest ``positions[i]`` among the faces whose unit
        normal is within ``max_angle`` degrees of ``normals[i]``.

        Args:
            positions: (N, 3) float, mesh frame.
            normals: (N, 3) float, any non-zero length (normalised here).
            max_angle: cone half-angle in degrees, 0 to 180.
        """
        p = as_float_array(positions, ("N", 3), "positions")
        n = as_float_array(normals, (p.shape[0], 3), "normals")
        point, normal, face, distance = self._engine.project_contact(p, n, float(max_angle))
        return ContactProjection(point=point, normal=normal, face=face, distance=distance)

    def contact_patch(
        self,
        position: npt.ArrayLike,
        normal: npt.ArrayLike,
        max_angle: float = CONTACT_NORMAL_ANGLE,
    ) -> ContactPatch | None:
        """The contact patch of the paper's released code, or None when no vertex qualifies.

        The vertices whose normal is within ``max_angle`` degrees of ``normal`` are split into
        edge-connected patches; the patch holding the accepted vertex nearest ``position``
        is returned.
        """
        p = as_float_array(position, (3,), "position")
        n = as_float_array(normal, (3,), "normal")
        found = self._engine.contact_patch(tuple(p), tuple(n), float(max_angle))
        if found is None:
            return None
        ids, nearest = found
        return ContactPatch(
            vertices=ids,
            nearest=int(nearest),
            positions=self.vertices[ids],
            normals=self.vertex_normals[ids],
        )

    def hand_part_frames(
        self,
        hand: npt.ArrayLike,
        poses: npt.ArrayLike | None = None,
        axis: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
        penetration_depth: float = PENETRATION_DEPTH,
        contact_distance: float = CONTACT_DISTANCE,
        sign: SignMode | str = SignMode.PSEUDONORMAL,
    ) -> HandPartFrames:
        """Per-frame penetration, contact and torque of a hand sequence against this part.

        Args:
            hand: (T, V, 3) float, hand vertices, world frame.
            poses: (T, 4, 4) float, the part's pose (part frame -> world) per frame;
                identity when None.
            axis: (origin (3,), direction (3,)) in the part frame, for the torque of a unit
                push along the inward normal at each contact; no torque when None.
            penetration_depth: metres; deeper vertices count as penetrating.
            contact_distance: metres; vertices inside or this close are in contact.
            sign: how inside is decided.
        """
        h = as_float_array(hand, ("T", "V", 3), "hand")
        if poses is None:
            m = np.broadcast_to(np.eye(4), (h.shape[0], 4, 4)).copy()
        else:
            m = as_float_array(poses, (h.shape[0], 4, 4), "poses")
        origin = direction = None
        if axis is not None:
            origin = tuple(as_float_array(axis[0], (3,), "axis origin"))
            direction = tuple(as_float_array(axis[1], (3,), "axis direction"))
        out = self._engine.hand_part_frames(
            h,
            m,
            origin,
            direction,
            float(penetration_depth),
            float(contact_distance),
            _sign(sign),
            ROTATION_TOLERANCE,
        )
        return HandPartFrames(
            depth=out["depth"],
            penetrating_share=out["penetrating_share"],
            max_depth=out["max_depth"],
            contact=out["contact"],
            contact_points=out["contact_points"],
            contact_normals=out["contact_normals"],
            torque=out.get("torque"),
        )


def _read_only(array: np.ndarray) -> np.ndarray:
    """``array``, no longer writeable (in place; returned for chaining)."""
    array.flags.writeable = False
    return array


def _sign(sign: SignMode | str) -> str:
    try:
        return SignMode(sign).value
    except ValueError:
        raise InvalidInputError(
            f"sign must be one of {[m.value for m in SignMode]}, got {sign!r}"
        ) from None
