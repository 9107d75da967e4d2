"""Rotations and rigid poses, for numpy arrays and torch tensors alike.

One implementation per conversion: each function reads the array library from its input (torch
when any input is a ``torch.Tensor``, numpy otherwise) and keeps the input's dtype and device,
so the same code runs in the scorer (numpy, float64) and in the optimisers (torch, any device,
differentiable). Every function is batched: leading dimensions ``...`` are carried through.
Importing this module does not import torch.

Conventions:
    - A rotation matrix ``R`` (..., 3, 3) maps coordinates in a rotated frame to the reference
      frame: ``x_ref = R @ x_local``, column vectors (its columns are the rotated frame's axes).
    - Axis-angle (..., 3): the unit axis times the angle in radians, right-handed; the angle
      returned lies in [0, pi].
    - RPY (..., 3): URDF's roll, pitch, yaw in radians, fixed axes X then Y then Z, so
      ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
    - 6D rotation (..., 6): the first two columns of ``R``, ``[R[:, 0], R[:, 1]]`` (Zhou et al.,
      "On the Continuity of Rotation Representations in Neural Networks", CVPR 2019).
    - A pose (..., 4, 4) is a homogeneous rigid transform ``[[R, t], [0, 0, 0, 1]]``, translation
      in metres, mapping a local frame to the reference frame. The paper's 6-number part pose
      (the goal files' ``part_poses``) is axis-angle then translation, not a 6D rotation.

Values are not checked for finiteness or orthonormality (NaN propagates); shapes are.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from cams.errors import DTypeError, ShapeError

if TYPE_CHECKING:
    import torch

__all__ = [
    "angular_displacement",
    "axis_angle_to_matrix",
    "compose_pose",
    "fit_rigid",
    "interpolate_rotation",
    "matrix_to_axis_angle",
    "matrix_to_rotation_6d",
    "matrix_to_rpy",
    "pose_from_axis_angle",
    "pose_to_axis_angle",
    "rotation_6d_to_matrix",
    "rpy_to_matrix",
]

ArrayT = TypeVar("ArrayT", np.ndarray, "torch.Tensor")

# Below this squared angle (rad^2) the sinc-like factors use their Taylor series: the first term
# left out is below 1e-21, so the series is exact in float64, and it keeps gradients finite at 0.
# A property of the series, not a tolerance to tune, so it lives here and not in cams.constants.
_SERIES_LIMIT = 1e-6
# Gram-Schmidt divides by vector lengths; a degenerate 6D input gets this floor (unitless).
_NORM_FLOOR = 1e-12


# --------------------------------------------------------------------------- array namespaces
# Each function is written once against ``xp``, the input's own module: numpy, or torch. Only the
# calls both spell alike are used: torch takes numpy's names (arctan2, concatenate, clip) and its
# ``axis=`` keyword (an alias of ``dim``); arithmetic, indexing, ``@`` and ``.swapaxes`` are
# shared. Nothing builds an array from scratch (no eye, no zeros with a dtype and a device), so
# the one difference left is how an argument joins the input's library: ``_prepare``.


def _as_real_array(value: Any, name: str) -> np.ndarray:
    """``value`` as a numpy array of floats (integers become float64)."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as err:
        raise DTypeError(f"{name} cannot be read as a numeric array: {err}") from None
    if np.issubdtype(array.dtype, np.integer):
        return array.astype(np.float64)
    if not np.issubdtype(array.dtype, np.floating):
        raise DTypeError(f"{name} must hold real numbers, got dtype {array.dtype}")
    return array


def _prepare(*named: tuple[Any, tuple[int, ...], str]) -> tuple[Any, list[Any]]:
    """The array module for these inputs (numpy or torch), and the inputs as its arrays.

    Args:
        named: (value, trailing shape, argument name) per input; an empty trailing shape
            accepts any shape (a weight that broadcasts).

    Returns:
        The module, and the values in order: torch tensors (on the first tensor's device, in
        its dtype) when any value is a tensor, else numpy arrays (integers become float64).
    """
    torch_module: Any = sys.modules.get("torch")  # never imported here: a tensor implies it was
    is_tensor = [
        torch_module is not None and isinstance(v, torch_module.Tensor) for v, _, _ in named
    ]
    values: list[Any] = [
        v if tensor else _as_real_array(v, name)
        for (v, _, name), tensor in zip(named, is_tensor, strict=True)
    ]
    xp: Any = np
    if any(is_tensor):
        xp = torch_module
        reference = values[is_tensor.index(True)]
        dtype = reference.dtype if reference.is_floating_point() else xp.get_default_dtype()
        values = [xp.as_tensor(v, dtype=dtype, device=reference.device) for v in values]
    for value, (_, trailing, name) in zip(values, named, strict=True):
        shape = tuple(value.shape)
        if trailing and shape[len(shape) - len(trailing) :] != trailing:
            pretty = ", ".join(["...", *map(str, trailing)])
            raise ShapeError(
                f"{name} must have shape ({pretty}), got {shape}",
                expected=("...", *trailing),
                actual=shape,
            )
    return xp, values


def _transpose(matrix: Any) -> Any:
    return matrix.swapaxes(-1, -2)


def _dot(a: Any, b: Any) -> Any:
    """(..., 1) dot products of (..., 3) vectors."""
    return a[..., 0:1] * b[..., 0:1] + a[..., 1:2] * b[..., 1:2] + a[..., 2:3] * b[..., 2:3]


def _unit(xp: Any, vector: Any) -> Any:
    """(..., 3) vectors scaled to unit length (a zero vector stays finite)."""
    return vector / xp.clip(xp.sqrt(_dot(vector, vector)), _NORM_FLOOR, None)


def _sinc(xp: Any, angle2: Any) -> Any:
    """sin(x) / x from x^2 (any sign of x), exact and smooth through x = 0."""
    small = angle2 < _SERIES_LIMIT
    angle = xp.sqrt(xp.where(small, 1.0, angle2))
    series = 1.0 - angle2 / 6.0 + angle2 * angle2 / 120.0
    return xp.where(small, series, xp.sin(angle) / angle)


# --------------------------------------------------------------------------- axis-angle
def axis_angle_to_matrix(axis_angle: ArrayT) -> ArrayT:
    """Rotation matrices from axis-angle vectors (Rodrigues' formula).

    Differentiable everywhere, zero included (series terms near 0 keep the gradient finite).

    Args:
        axis_angle: (..., 3) unit axis times angle, radians.

    Returns:
        (..., 3, 3) rotation matrices, same library, dtype and device as the input.
    """
    xp, (vector,) = _prepare((axis_angle, (3,), "axis_angle"))
    x, y, z = vector[..., 0], vector[..., 1], vector[..., 2]
    angle2 = x * x + y * y + z * z
    a = _sinc(xp, angle2)  # sin(t) / t
    # (1 - cos t) / t^2 as 2 sin^2(t / 2) / t^2: no cancellation for small t.
    b = 0.5 * _sinc(xp, angle2 / 4.0) ** 2
    c = 1.0 - b * angle2  # cos t
    entries = [
        [c + b * x * x, b * x * y - a * z, b * x * z + a * y],
        [b * x * y + a * z, c + b * y * y, b * y * z - a * x],
        [b * x * z - a * y, b * y * z + a * x, c + b * z * z],
    ]
    return xp.stack([xp.stack(row, axis=-1) for row in entries], axis=-2)


def matrix_to_axis_angle(rotation: ArrayT) -> ArrayT:
    """Axis-angle vectors of rotation matrices, angle in [0, pi].

    Goes through a unit quaternion, taken from the row of Shepperd's method with the largest
    pivot, so it is accurate near 0 and near pi (where the trace formula loses the axis). At
    exactly pi the sign of the axis is arbitrary (both vectors are the same rotation).
    Differentiable away from the angle pi and from ties between pivots.

    Args:
        rotation: (..., 3, 3) rotation matrices.

    Returns:
        (..., 3) unit axis times angle, radians, same library, dtype and device as the input.
    """
    xp, (m,) = _prepare((rotation, (3, 3), "rotation"))
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    # Row k is 4 q_k (w, x, y, z); its k-th entry is 4 q_k^2.
    rows = [
        [1.0 + m00 + m11 + m22, m21 - m12, m02 - m20, m10 - m01],
        [m21 - m12, 1.0 + m00 - m11 - m22, m01 + m10, m02 + m20],
        [m02 - m20, m01 + m10, 1.0 - m00 + m11 - m22, m12 + m21],
        [m10 - m01, m02 + m20, m12 + m21, 1.0 - m00 - m11 + m22],
    ]
    best = xp.argmax(xp.stack([rows[k][k] for k in range(4)], axis=-1), axis=-1)
    row = [xp.where(best == 2, rows[2][i], rows[3][i]) for i in range(4)]
    row = [xp.where(best == 1, rows[1][i], row[i]) for i in range(4)]
    row = [xp.where(best == 0, rows[0][i], row[i]) for i in range(4)]
    # The chosen row's length is 4 |q_k| >= 2, so the division is safe.
    length = xp.sqrt(row[0] * row[0] + row[1] * row[1] + row[2] * row[2] + row[3] * row[3])
    inverse = xp.where(row[0] < 0, -1.0 / length, 1.0 / length)  # w >= 0: angle in [0, pi]
    w, qx, qy, qz = (inverse * r for r in row)
    sin_half2 = qx * qx + qy * qy + qz * qz
    small = sin_half2 < _SERIES_LIMIT
    sin_half = xp.sqrt(xp.where(small, 1.0, sin_half2))
    # angle / sin(angle / 2) = 2 atan(u) / (u w) with u = tan(angle / 2); a series near 0.
    w_small = xp.where(small, w, 1.0)
    u2 = sin_half2 / (w_small * w_small)
    series = 2.0 / w_small * (1.0 - u2 / 3.0 + u2 * u2 / 5.0)
    scale = xp.where(small, series, 2.0 * xp.arctan2(sin_half, w) / sin_half)
    return xp.stack([qx * scale, qy * scale, qz * scale], axis=-1)


def interpolate_rotation(start: ArrayT, end: ArrayT, weight: float | ArrayT) -> ArrayT:
    """The rotation a fraction ``weight`` along the geodesic from ``start`` to ``end`` (slerp).

    ``start @ exp(weight * log(start^T @ end))``: weight 0 gives ``start``, 1 gives ``end``, at a
    constant angular rate in between. For rotations half a turn apart the geodesic is not unique.

    Args:
        start: (..., 3, 3) rotation matrices at weight 0.
        end: (..., 3, 3) rotation matrices at weight 1.
        weight: a number or an array of shape (...) (broadcast against the batch).

    Returns:
        (..., 3, 3) rotation matrices.
    """
    _, (r0, r1, w) = _prepare(
        (start, (3, 3), "start"), (end, (3, 3), "end"), (weight, (), "weight")
    )
    delta = matrix_to_axis_angle(_transpose(r0) @ r1)  # in start's own (body) frame
    return r0 @ axis_angle_to_matrix(w[..., None] * delta)


def angular_displacement(start: ArrayT, end: ArrayT) -> ArrayT:
    """The world-frame rotation vector that turns ``start`` into ``end``.

    ``end = axis_angle_to_matrix(omega) @ start``; divide by the time step for the angular
    velocity in the world frame (rad/s with a step in seconds).

    Args:
        start: (..., 3, 3) rotation matrices (body to world) at the first time.
        end: (..., 3, 3) rotation matrices (body to world) at the second time.

    Returns:
        (..., 3) axis-angle omega in world axes, radians, angle in [0, pi].
    """
    _, (r0, r1) = _prepare((start, (3, 3), "start"), (end, (3, 3), "end"))
    return matrix_to_axis_angle(r1 @ _transpose(r0))


# --------------------------------------------------------------------------- RPY (URDF)
def rpy_to_matrix(rpy: ArrayT) -> ArrayT:
    """Rotation matrices from URDF roll, pitch, yaw: ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``.

    Args:
        rpy: (..., 3) roll, pitch, yaw in radians (rotations about the fixed X, Y, Z axes, in
            that order).

    Returns:
        (..., 3, 3) rotation matrices.
    """
    xp, (angles,) = _prepare((rpy, (3,), "rpy"))
    cr, sr = xp.cos(angles[..., 0]), xp.sin(angles[..., 0])
    cp, sp = xp.cos(angles[..., 1]), xp.sin(angles[..., 1])
    cy, sy = xp.cos(angles[..., 2]), xp.sin(angles[..., 2])
    entries = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    return xp.stack([xp.stack(row, axis=-1) for row in entries], axis=-2)


def matrix_to_rpy(rotation: ArrayT) -> ArrayT:
    """URDF roll, pitch, yaw of rotation matrices (the inverse of :func:`rpy_to_matrix`).

    Pitch lies in [-pi/2, pi/2], roll and yaw in [-pi, pi]. Roll is solved after yaw is taken
    out, so the result reproduces the matrix even at gimbal lock (pitch = +-pi/2, where only
    roll -+ yaw is defined: there yaw is whatever the rounding of the matrix says, 0 if exact).

    Args:
        rotation: (..., 3, 3) rotation matrices.

    Returns:
        (..., 3) roll, pitch, yaw in radians.
    """
    xp, (m,) = _prepare((rotation, (3, 3), "rotation"))
    pitch = xp.arctan2(-m[..., 2, 0], xp.hypot(m[..., 0, 0], m[..., 1, 0]))
    yaw = xp.arctan2(m[..., 1, 0], m[..., 0, 0])
    cy, sy = xp.cos(yaw), xp.sin(yaw)
    # Row 1 of Rz(yaw)^T R is (0, cos roll, -sin roll) whatever the pitch.
    roll = xp.arctan2(sy * m[..., 0, 2] - cy * m[..., 1, 2], cy * m[..., 1, 1] - sy * m[..., 0, 1])
    return xp.stack([roll, pitch, yaw], axis=-1)


# --------------------------------------------------------------------------- 6D (Zhou et al.)
def matrix_to_rotation_6d(rotation: ArrayT) -> ArrayT:
    """The 6D representation of rotation matrices: their first two columns, one after the other.

    Args:
        rotation: (..., 3, 3) rotation matrices.

    Returns:
        (..., 6) ``[R[..., :, 0], R[..., :, 1]]``.
    """
    xp, (m,) = _prepare((rotation, (3, 3), "rotation"))
    return xp.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def rotation_6d_to_matrix(rotation_6d: ArrayT) -> ArrayT:
    """Rotation matrices from 6D vectors by Gram-Schmidt (any two independent 3-vectors will do).

    Column 0 is the first vector normalised, column 1 the second made orthogonal to it and
    normalised, column 2 their cross product. Differentiable; a degenerate input (a zero vector,
    or parallel vectors) gives a non-rotation instead of NaN.

    Args:
        rotation_6d: (..., 6) two 3-vectors, as :func:`matrix_to_rotation_6d` writes them.

    Returns:
        (..., 3, 3) rotation matrices.
    """
    xp, (six,) = _prepare((rotation_6d, (6,), "rotation_6d"))
    b1 = _unit(xp, six[..., 0:3])
    a2 = six[..., 3:6]
    b2 = _unit(xp, a2 - _dot(b1, a2) * b1)
    b3 = xp.stack(
        [
            b1[..., 1] * b2[..., 2] - b1[..., 2] * b2[..., 1],
            b1[..., 2] * b2[..., 0] - b1[..., 0] * b2[..., 2],
            b1[..., 0] * b2[..., 1] - b1[..., 1] * b2[..., 0],
        ],
        axis=-1,
    )
    return xp.stack([b1, b2, b3], axis=-1)


# --------------------------------------------------------------------------- poses
def compose_pose(rotation: ArrayT, translation: Any) -> ArrayT:
    """Rigid poses ``[[R, t], [0, 0, 0, 1]]`` from rotations and translations.

    Args:
        rotation: (..., 3, 3) rotation matrices.
        translation: (..., 3) translations, metres, same batch shape (any array-like; it takes
            the rotation's library, dtype and device).

    Returns:
        (..., 4, 4) homogeneous transforms.
    """
    xp, (matrix, shift) = _prepare(
        (rotation, (3, 3), "rotation"), (translation, (3,), "translation")
    )
    batch: tuple[int, ...] = tuple(matrix.shape[:-2])
    if tuple(shift.shape[:-1]) != batch:
        raise ShapeError(
            f"translation must have shape {(*batch, 3)} to match the rotation's batch, "
            f"got {tuple(shift.shape)}",
            expected=(*batch, 3),
            actual=tuple(shift.shape),
        )
    top = xp.concatenate([matrix, shift[..., :, None]], axis=-1)
    row = shift[..., None, :]  # (..., 1, 3)
    bottom = xp.concatenate([xp.zeros_like(row), xp.ones_like(row[..., :1])], axis=-1)
    return xp.concatenate([top, bottom], axis=-2)


def pose_from_axis_angle(axis_angle: ArrayT, position: Any) -> ArrayT:
    """Rigid poses from axis-angle rotations and positions (the goal files' pose vocabulary).

    The paper's raw 6-number part pose ``[rx, ry, rz, tx, ty, tz]`` is
    ``pose_from_axis_angle(v[..., :3], v[..., 3:])``.

    Args:
        axis_angle: (..., 3) unit axis times angle, radians.
        position: (..., 3) translation, metres.

    Returns:
        (..., 4, 4) homogeneous transforms.
    """
    return compose_pose(axis_angle_to_matrix(axis_angle), position)


def pose_to_axis_angle(pose: ArrayT) -> tuple[ArrayT, ArrayT]:
    """Axis-angle rotations and positions of rigid poses, inverting :func:`pose_from_axis_angle`.

    Args:
        pose: (..., 4, 4) homogeneous transforms (the last row is not read).

    Returns:
        (..., 3) axis-angle in radians (angle in [0, pi]) and (..., 3) positions in metres.
    """
    _, (matrix,) = _prepare((pose, (4, 4), "pose"))
    return matrix_to_axis_angle(matrix[..., :3, :3]), matrix[..., :3, 3]


# --------------------------------------------------------------------------- point sets
def fit_rigid(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rotation R and translation t minimising sum |R p + t - q|^2 over the point pairs of
    ``source`` and ``target`` (N, 3) (Kabsch; a proper rotation, never a reflection). numpy
    only."""
    a, b = source.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((source - a).T @ (target - b))
    sign = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rotation = vt.T @ np.diag([1.0, 1.0, sign]) @ u.T
    return rotation, b - rotation @ a
