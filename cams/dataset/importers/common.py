"""What both importers share: their result, the revolute joint found from two parts' poses,
and the move into the table frame (z up, the resting object's lowest point on z = 0).

Captured data gives each part's pose per frame but not always a joint (the released CAMS
meta files have none), and the motion format needs one per non-root part. A revolute joint
is fitted to the relative poses: the axis is the principal direction of the relative rotation
vectors, the pivot the point that stays fixed in both parts (least squares), and the child
part's frame is moved onto the pivot so that it rotates about its own origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cams.errors import InvalidInputError
from cams.motion import Motion
from cams.rotations import axis_angle_to_matrix, matrix_to_axis_angle

__all__ = ["BUILTIN_STAND_IN_SHAPE", "FittedJoint", "Imported", "fit_revolute_joint", "table_frame"]

#: The built-in hand's shape when it stands in for MANO (no MANO file here): its mean size.
BUILTIN_STAND_IN_SHAPE = (0.0,)

#: Below this spread of relative rotation (radians) two parts are taken as rigidly joined.
_STILL_ANGLE = 1e-3


@dataclass(frozen=True)
class Imported:
    """What an importer read.

    Attributes:
        sequences: (name, motion) per sequence read, in a stable order.
        skipped: one record per sequence, frame or file left out: ``{"file": where,
            "reason": one sentence}``.
    """

    sequences: tuple[tuple[str, Motion], ...]
    skipped: tuple[dict[str, str], ...]


@dataclass(frozen=True)
class FittedJoint:
    """A revolute joint fitted to a child part's poses relative to its parent's.

    Attributes:
        origin: (4, 4) the child's (re-centred) frame at value 0 in the parent's frame.
        axis: (3,) unit axis in the child's frame.
        values: (T,) the joint value per frame, the smallest 0.
        pivot: (3,) the point on the axis in the child's original frame; subtract it from the
            child's vertices and right-multiply its poses by ``translation(pivot)``.
    """

    origin: np.ndarray
    axis: np.ndarray
    values: np.ndarray
    pivot: np.ndarray


def fit_revolute_joint(parent_poses: np.ndarray, child_poses: np.ndarray) -> FittedJoint:
    """The revolute joint that best explains ``child_poses`` (T, 4, 4) relative to
    ``parent_poses`` (T, 4, 4), both world poses of the same frames.

    Raises:
        InvalidInputError: the shapes differ, or the child never turns relative to the parent
            (no axis to find).
    """
    parent = np.asarray(parent_poses, dtype=np.float64)
    child = np.asarray(child_poses, dtype=np.float64)
    if parent.shape != child.shape or parent.ndim != 3 or parent.shape[1:] != (4, 4):
        raise InvalidInputError(
            f"part poses must be two (T, 4, 4) arrays of one shape, got {parent.shape} and "
            f"{child.shape}"
        )
    relative = np.linalg.inv(parent) @ child  # child frame in the parent frame, per frame
    # Rotation of each frame relative to the first, in the child's frame: about the axis.
    turn = np.swapaxes(relative[0, :3, :3], -1, -2) @ relative[:, :3, :3]
    vectors = matrix_to_axis_angle(turn)
    if np.linalg.norm(vectors, axis=1).max() < _STILL_ANGLE:
        raise InvalidInputError("the part never turns relative to its parent: no joint axis")
    axis = np.linalg.svd(vectors, full_matrices=False)[2][0]
    angles = vectors @ axis
    if abs(angles.min()) > abs(angles.max()):  # the axis that opens with positive values
        axis, angles = -axis, -angles
    # The pivot x (child frame) stays put: R_t x + p_t = R_0 x + p_0 for every frame.
    rotations, positions = relative[:, :3, :3], relative[:, :3, 3]
    lhs = (rotations - rotations[0]).reshape(-1, 3)
    rhs = (positions[0] - positions).reshape(-1)
    # Any point of the axis solves it; the one nearest the child's origin is asked for by a
    # weak pull toward the origin along the axis (the equations leave that direction free).
    lhs = np.concatenate([lhs, 1e-3 * axis[None]])
    rhs = np.concatenate([rhs, [0.0]])
    pivot = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
    shift = np.eye(4)
    shift[:3, 3] = pivot
    values = angles - angles.min()
    undo = np.eye(4)
    undo[:3, :3] = axis_angle_to_matrix(-axis * angles[0])
    origin = relative[0] @ shift @ undo @ _turn(axis, angles.min())
    return FittedJoint(origin=origin, axis=axis, values=values, pivot=pivot)


def _turn(axis: np.ndarray, angle: float) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = axis_angle_to_matrix(axis * angle)
    return out


def table_frame(root_pose: np.ndarray, up: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """(4, 4) the transform from the data's frame to the table frame.

    ``root_pose`` is the root part's pose (data frame) in the first frame, ``up`` the unit
    direction in the root part's own frame that points up when the object rests (a category
    convention of the data), ``vertices`` (N, 3) the whole object's vertices in the data frame
    at that frame. The table frame keeps the data's heading as far as it can, puts ``up`` on
    +z and the lowest vertex on z = 0, and centres the object over the origin.
    """
    world_up = root_pose[:3, :3] @ (np.asarray(up, dtype=np.float64) / np.linalg.norm(up))
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(world_up, z)
    sine, cosine = np.linalg.norm(axis), float(world_up @ z)
    rotation = np.eye(3)
    if sine > 1e-12:
        rotation = axis_angle_to_matrix(axis / sine * np.arctan2(sine, cosine))
    elif cosine < 0:
        rotation = axis_angle_to_matrix(np.array([np.pi, 0.0, 0.0]))
    moved = vertices @ rotation.T
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = [-moved[:, 0].mean(), -moved[:, 1].mean(), -moved[:, 2].min()]
    return out
