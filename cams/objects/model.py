"""Objects: parts (meshes in their own frames), joints, per-part normalisation, a root pose.

Convention: metres, radians; a part's pose maps its frame to the world; the root part's pose is
the object's root pose. A revolute joint rotates its child about ``axis`` (unit, in the joint
frame) by the joint value; the joint frame sits at ``origin`` (4x4, in the parent's frame), and
at value 0 the child's frame is the joint frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from cams.constants import MAX_COORDINATE, ROTATION_TOLERANCE
from cams.errors import InvalidInputError, InvalidMeshError
from cams.rotations import axis_angle_to_matrix

if TYPE_CHECKING:  # the engine is imported only when a part's engine mesh is first needed
    from cams.geometry import Mesh

__all__ = [
    "CATEGORIES",
    "ArticulatedObject",
    "Joint",
    "Normalization",
    "Part",
    "rigid_pose_problem",
]

#: The categories CAMS knows, with their task.
CATEGORIES = {
    "laptop": "open the lid",
    "bucket": "lift the handle",
    "scissors": "open the blades",
    "pliers": "clamp (close the jaws)",
    "kettle": "pick and place",
}


def rigid_pose_problem(pose: np.ndarray) -> str | None:
    """What keeps ``pose`` from being a rigid (4, 4) pose, in a few words; None if it is one.

    A rigid pose is finite, has the last row (0, 0, 0, 1) and a rotation block ``R`` with
    ``|R^T R - I| <= ROTATION_TOLERANCE`` entrywise and ``det R > 0`` (no mirror, no scale).
    """
    pose = np.asarray(pose)
    if pose.shape != (4, 4):
        return f"it has shape {pose.shape}, not (4, 4)"
    if not np.issubdtype(pose.dtype, np.number) or not np.isfinite(pose).all():
        return "it holds non-finite values"
    if not np.array_equal(pose[3], [0.0, 0.0, 0.0, 1.0]):
        return "its last row is not (0, 0, 0, 1)"
    rotation = pose[:3, :3]
    error = float(np.abs(rotation.T @ rotation - np.eye(3)).max())
    if error > ROTATION_TOLERANCE or np.linalg.det(rotation) <= 0:
        return f"its 3x3 block is not a rotation (off by {error:.3g})"
    if np.abs(pose[:3, 3]).max() > MAX_COORDINATE:
        return f"its translation is more than {MAX_COORDINATE:g} m from the origin"
    return None


@dataclass(frozen=True)
class Normalization:
    """The per-axis min-max box of a part (the released code's NPCS map), exactly invertible.

    ``normalize(x) = (x - lower) / (upper - lower)`` maps the part's vertices into [0, 1]^3;
    ``denormalize(u) = lower + u * (upper - lower)`` maps back.
    """

    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def of(cls, vertices: np.ndarray) -> Normalization:
        lower, upper = vertices.min(axis=0), vertices.max(axis=0)
        # A flat part (zero extent on an axis) keeps a unit extent there: the map stays finite.
        upper = np.where(upper > lower, upper, lower + 1.0)
        return cls(lower=lower, upper=upper)

    @property
    def extent(self) -> np.ndarray:
        return self.upper - self.lower

    def normalize(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points) - self.lower) / self.extent

    def denormalize(self, points: np.ndarray) -> np.ndarray:
        return self.lower + np.asarray(points) * self.extent


@dataclass(frozen=True)
class Part:
    """A rigid part: a triangle mesh in its own frame.

    Args:
        name: the part's name.
        vertices: (V, 3) float, metres, part frame; finite.
        faces: (F, 3) int, vertex indices per triangle, each in [0, V).

    The part keeps read-only copies of the arrays, so its engine mesh (:meth:`engine_mesh`,
    built once) always matches them.

    Raises:
        InvalidMeshError: no vertices or faces, wrong shapes, non-finite vertices, or face
            indices that are not integers in range.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    normalization: Normalization = field(init=False)
    _engine_mesh: list[Mesh] = field(init=False, default_factory=list, repr=False, compare=False)

    def __post_init__(self) -> None:
        vertices, faces = _part_arrays(self.name, self.vertices, self.faces)
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "normalization", Normalization.of(vertices))

    def engine_mesh(self) -> Mesh:
        """The part as a :class:`cams.geometry.Mesh` (part frame), built on first use, then cached.

        Building it builds the engine's BVH; every later call returns the same object.

        Raises:
            InvalidMeshError: the part has no triangle of non-zero area.
        """
        if not self._engine_mesh:
            from cams.geometry import Mesh

            self._engine_mesh.append(Mesh(self.vertices, self.faces))
        return self._engine_mesh[0]

    def __getstate__(self) -> dict[str, object]:
        # The engine mesh is a cache: rebuilt on demand after unpickling, never shipped.
        state = dict(self.__dict__)
        state["_engine_mesh"] = []
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)


def _part_arrays(name: str, vertices: object, faces: object) -> tuple[np.ndarray, np.ndarray]:
    """Read-only contiguous float64 (V, 3) and int64 (F, 3) copies, checked."""
    try:
        v = np.array(vertices, dtype=np.float64)
        f_raw = np.array(faces)
    except (TypeError, ValueError):
        raise InvalidMeshError(
            f"part {name!r}: vertices and faces must be arrays of numbers"
        ) from None
    if v.ndim != 2 or v.shape[1:] != (3,) or len(v) == 0:
        raise InvalidMeshError(
            f"part {name!r}: vertices must have shape (V, 3), V > 0, got {v.shape}"
        )
    if not np.isfinite(v).all():
        raise InvalidMeshError(
            f"part {name!r}: vertex {int(np.argmin(np.isfinite(v).all(1)))} is not finite"
        )
    if np.abs(v).max() > MAX_COORDINATE:
        raise InvalidMeshError(
            f"part {name!r}: vertex {int(np.abs(v).max(axis=1).argmax())} is more than "
            f"{MAX_COORDINATE:g} m from the part's origin (a mesh in millimetres needs a scale)"
        )
    if f_raw.ndim != 2 or f_raw.shape[1:] != (3,) or len(f_raw) == 0:
        raise InvalidMeshError(
            f"part {name!r}: faces must have shape (F, 3), F > 0, got {f_raw.shape}"
        )
    integral = np.issubdtype(f_raw.dtype, np.integer) or (
        np.issubdtype(f_raw.dtype, np.floating) and bool(np.all(np.mod(f_raw, 1) == 0))
    )
    if not integral or f_raw.min() < 0 or f_raw.max() >= len(v):
        raise InvalidMeshError(
            f"part {name!r}: face indices must be integers in [0, {len(v)}) (the vertex count)"
        )
    f = np.ascontiguousarray(f_raw, dtype=np.int64)
    v.setflags(write=False)
    f.setflags(write=False)
    return v, f


@dataclass(frozen=True)
class Joint:
    """A joint between two parts: "revolute" (about ``axis``, within limits) or "fixed"."""

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    lower: float = 0.0
    upper: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("revolute", "fixed"):
            raise InvalidInputError(
                f"joint {self.name!r}: kind must be 'revolute' or 'fixed', got {self.kind!r}"
            )
        try:
            axis = np.array(self.axis, dtype=np.float64)
            origin = np.array(self.origin, dtype=np.float64)
            lower, upper = float(self.lower), float(self.upper)
        except (TypeError, ValueError):
            raise InvalidInputError(
                f"joint {self.name!r}: origin, axis and limits must be numbers"
            ) from None
        if axis.shape != (3,):
            raise InvalidInputError(
                f"joint {self.name!r}: the axis must be 3 numbers, got shape {axis.shape}"
            )
        norm = np.linalg.norm(axis)
        if not np.isfinite(norm) or norm == 0:
            raise InvalidInputError(f"joint {self.name!r} has a zero or non-finite axis")
        problem = rigid_pose_problem(origin)
        if problem is not None:
            raise InvalidInputError(
                f"joint {self.name!r}: the origin is not a rigid pose: {problem}"
            )
        if not (np.isfinite(lower) and np.isfinite(upper)):
            raise InvalidInputError(f"joint {self.name!r}: the limits must be finite")
        if self.kind == "revolute" and not lower <= upper:
            raise InvalidInputError(f"joint {self.name!r}: lower limit {lower} > upper {upper}")
        axis /= norm
        if self.kind == "revolute":
            # Finite limits can still be too large to rotate by (1e300 rad overflows to NaN).
            with np.errstate(over="ignore", invalid="ignore"):
                extremes = axis_angle_to_matrix(np.outer([lower, upper], axis))
            if not np.isfinite(extremes).all():
                raise InvalidInputError(
                    f"joint {self.name!r}: the limits [{lower:g}, {upper:g}] are too large to "
                    "rotate by"
                )
        for array in (axis, origin):
            array.setflags(write=False)
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    def transform(self, value: float) -> np.ndarray:
        """(4, 4) child frame in the parent frame at joint value ``value``."""
        motion = np.eye(4)
        if self.kind == "revolute":
            motion[:3, :3] = axis_angle_to_matrix(self.axis * value)
        return self.origin @ motion


@dataclass(frozen=True)
class ArticulatedObject:
    """An object of a category: parts, joints between them, and a root pose in the world.

    ``parts[0]`` is the root; every other part is the child of exactly one joint, and a joint's
    parent comes before its child in ``parts``.
    """

    category: str
    parts: tuple[Part, ...]
    joints: tuple[Joint, ...] = ()
    root_pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    name: str = ""

    def __post_init__(self) -> None:
        names = [p.name for p in self.parts]
        if not names:
            raise InvalidInputError("an object needs at least one part")
        if len(set(names)) != len(names):
            raise InvalidInputError(f"part names must be unique, got {names}")
        children = [j.child for j in self.joints]
        for joint in self.joints:
            for end in (joint.parent, joint.child):
                if end not in names:
                    raise InvalidInputError(
                        f"joint {joint.name!r} refers to an unknown part {end!r}"
                    )
            if names.index(joint.parent) >= names.index(joint.child):
                raise InvalidInputError(
                    f"joint {joint.name!r}: parent must come before child in parts"
                )
        if sorted(children) != sorted(names[1:]):
            raise InvalidInputError(
                "every part but the root must be the child of exactly one joint"
            )
        if len({j.name for j in self.joints}) != len(self.joints):
            raise InvalidInputError("joint names must be unique")
        if self.category not in CATEGORIES:
            raise InvalidInputError(
                f"unknown category {self.category!r}; CAMS knows {sorted(CATEGORIES)}"
            )
        try:
            root_pose = np.array(self.root_pose, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidInputError("the root pose must be a (4, 4) array of numbers") from None
        problem = rigid_pose_problem(root_pose)
        if problem is not None:
            raise InvalidInputError(f"the root pose is not a rigid pose: {problem}")
        root_pose.setflags(write=False)
        object.__setattr__(self, "root_pose", root_pose)

    @property
    def part_names(self) -> list[str]:
        return [p.name for p in self.parts]

    def engine_meshes(self) -> tuple[Mesh, ...]:
        """Each part's :class:`cams.geometry.Mesh` (part frame, ``parts`` order), cached.

        Each is built (with its BVH) on first use and then shared by every later query, so a
        scorer or planner never rebuilds them. ``import cams.objects`` does not import the
        engine; this is the first place that does.
        """
        return tuple(part.engine_mesh() for part in self.parts)

    @property
    def revolute_joints(self) -> list[Joint]:
        return [j for j in self.joints if j.kind == "revolute"]

    def joint(self, name: str) -> Joint:
        for j in self.joints:
            if j.name == name:
                return j
        raise InvalidInputError(
            f"unknown joint {name!r}; this object has {[j.name for j in self.joints]}"
        )

    def part(self, name: str) -> Part:
        for p in self.parts:
            if p.name == name:
                return p
        raise InvalidInputError(f"unknown part {name!r}; this object has {self.part_names}")

    def aligned_to_rest(self, reference: ArticulatedObject | None = None) -> ArticulatedObject:
        """The same object with each part's frame turned so that, at rest (every joint at 0),
        it has the rotation the same part of ``reference`` has (the root's axes when None);
        origins kept, and the object moves the same in the world for any joint values.

        A category's canonical spaces (the planner's NPCS) assume its instances share their
        part frames' axes; a URDF whose lid frame stands upright where the built-in laptops'
        lies flat would not. Each part is turned by ``R_k``, the axis-to-axis rotation (one of
        24) nearest ``A_k^T B_k`` (``A_k`` part k's rest rotation, ``B_k`` the reference's), so
        a procedural instance of the reference's category comes back unchanged (``self``).
        Vertices become ``R_k^T v`` and joints ``origin' = M_p^-1 origin M_c``, ``axis' = R_c^T
        axis`` (``M_k`` the pose of ``R_k``).
        """

        def rest_rotations(obj: ArticulatedObject) -> np.ndarray:
            poses = obj.part_poses({j.name: 0.0 for j in obj.revolute_joints}, np.eye(4))
            return poses[:, :3, :3]

        wanted = np.broadcast_to(np.eye(3), (len(self.parts), 3, 3))
        if reference is not None and len(reference.parts) == len(self.parts):
            wanted = rest_rotations(reference)
        # Only the frames' conventions are changed: the turn to the reference, snapped to the
        # nearest of the 24 axis-to-axis rotations (a bucket handle's rest angle differs from
        # instance to instance; that is its shape, not its frame).
        turns = {
            part.name: _nearest_axis_rotation(have.T @ want)
            for part, have, want in zip(self.parts, rest_rotations(self), wanted, strict=True)
        }
        if all(np.allclose(turn, np.eye(3), atol=1e-9) for turn in turns.values()):
            return self

        def turned(name: str) -> np.ndarray:
            pose = np.eye(4)
            pose[:3, :3] = turns[name]
            return pose

        parts = tuple(Part(p.name, p.vertices @ turns[p.name], p.faces) for p in self.parts)
        joints = tuple(
            replace(
                j,
                origin=np.linalg.inv(turned(j.parent)) @ j.origin @ turned(j.child),
                axis=turns[j.child].T @ j.axis,
            )
            for j in self.joints
        )
        return replace(self, parts=parts, joints=joints)

    def part_poses(
        self, joint_values: Mapping[str, float] | None = None, root_pose: np.ndarray | None = None
    ) -> np.ndarray:
        """(P, 4, 4) world pose of every part (``parts`` order) at the given joint values.

        Joints not named are at 0 (or their lower limit when 0 is outside the limits).
        """
        values = dict(joint_values or {})
        for name in values:
            self.joint(name)
        poses = {self.parts[0].name: self.root_pose if root_pose is None else np.asarray(root_pose)}
        for joint in self.joints:
            value = values.get(joint.name, self.rest_value(joint))
            poses[joint.child] = poses[joint.parent] @ joint.transform(value)
        return np.stack([poses[name] for name in self.part_names])

    @staticmethod
    def rest_value(joint: Joint) -> float:
        """The value a joint takes when none is given: 0, clamped into its limits."""
        return float(np.clip(0.0, joint.lower, joint.upper)) if joint.kind == "revolute" else 0.0

    def world_meshes(
        self, joint_values: Mapping[str, float] | None = None, root_pose: np.ndarray | None = None
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each part's (vertices in the world, faces) at the given joint values."""
        poses = self.part_poses(joint_values, root_pose)
        return [
            (p.vertices @ pose[:3, :3].T + pose[:3, 3], p.faces)
            for p, pose in zip(self.parts, poses, strict=True)
        ]


def _axis_rotations() -> np.ndarray:
    """(24, 3, 3) the proper rotations that take each axis to an axis (signed permutations)."""
    import itertools

    out = []
    for order in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            matrix = np.zeros((3, 3))
            matrix[range(3), order] = signs
            if np.linalg.det(matrix) > 0:
                out.append(matrix)
    return np.stack(out)


def _nearest_axis_rotation(rotation: np.ndarray) -> np.ndarray:
    """The axis-to-axis rotation nearest ``rotation`` (the largest trace of ``P^T R``)."""
    candidates = _axis_rotations()
    nearest: np.ndarray = candidates[np.argmax(np.einsum("kij,ij->k", candidates, rotation))]
    return nearest
