"""Objects: parts (meshes in their own frames), joints, per-part normalisation, a root pose.

Convention: metres, radians; a part's pose maps its frame to the world; the root part's pose is
the object's root pose. A revolute joint rotates its child about ``axis`` (unit, in the joint
frame) by the joint value; the joint frame sits at ``origin`` (4x4, in the parent's frame), and
at value 0 the child's frame is the joint frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from cams.errors import InvalidInputError

__all__ = ["CATEGORIES", "ArticulatedObject", "Joint", "Normalization", "Part", "axis_angle_matrix"]

#: The categories CAMS knows, with their task.
CATEGORIES = {
    "laptop": "open the lid",
    "bucket": "lift the handle",
    "scissors": "open the blades",
    "pliers": "clamp (close the jaws)",
    "kettle": "pick and place",
}


def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` radians about the unit ``axis`` (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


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
    """A rigid part: a triangle mesh in its own frame."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    normalization: Normalization = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", np.ascontiguousarray(self.vertices, dtype=np.float64))
        object.__setattr__(self, "faces", np.ascontiguousarray(self.faces, dtype=np.int64))
        object.__setattr__(self, "normalization", Normalization.of(self.vertices))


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
        axis = np.asarray(self.axis, dtype=np.float64)
        norm = np.linalg.norm(axis)
        if not np.isfinite(norm) or norm == 0:
            raise InvalidInputError(f"joint {self.name!r} has a zero or non-finite axis")
        object.__setattr__(self, "axis", axis / norm)
        object.__setattr__(self, "origin", np.asarray(self.origin, dtype=np.float64))
        if self.kind == "revolute" and not self.lower <= self.upper:
            raise InvalidInputError(
                f"joint {self.name!r}: lower limit {self.lower} > upper {self.upper}"
            )

    def transform(self, value: float) -> np.ndarray:
        """(4, 4) child frame in the parent frame at joint value ``value``."""
        motion = np.eye(4)
        if self.kind == "revolute":
            motion[:3, :3] = axis_angle_matrix(self.axis, value)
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
        object.__setattr__(self, "root_pose", np.asarray(self.root_pose, dtype=np.float64))

    @property
    def part_names(self) -> list[str]:
        return [p.name for p in self.parts]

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
