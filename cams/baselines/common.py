"""What both baselines share: hands as vectors, the part a hand rides with, the training file's
whole motions, and the object as a point cloud.

A hand vector (54) is the fits' variables made network-friendly: the global rotation as 6D
(6), the wrist (3, metres) and the 15 x 3 anatomical finger angles mapped to [0, 1] between
the hand's joint limits (45), so that a clamp keeps any output inside the limits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import Tensor

from cams.errors import InvalidInputError
from cams.planner.data import TrainingData
from cams.planner.evaluate import part_motion
from cams.rotations import matrix_to_rotation_6d, rotation_6d_to_matrix

if TYPE_CHECKING:
    from cams.fitting import HandRig

__all__ = [
    "HAND_SIZE",
    "PointCloud",
    "WholeMotions",
    "hand_vectors",
    "limit_span",
    "moving_part",
    "posed_hands",
    "reference_parts",
    "unpack_hands",
    "whole_motions",
    "world_hands",
]

HAND_SIZE = 54


def limit_span(rig: HandRig) -> Tensor:
    """(15, 3) each joint's range (1 for the fixed ones, which then map to 0)."""
    span = rig.upper - rig.lower
    return torch.where(span > 1e-6, span, torch.ones_like(span))


def hand_vectors(rig: HandRig, rotation: Tensor, wrist: Tensor, angles: Tensor) -> Tensor:
    """(..., 54) from rotations (..., 3, 3), wrists (..., 3) and anatomical angles (..., 15, 3)."""
    unit = (angles - rig.lower) / limit_span(rig)
    return torch.cat([matrix_to_rotation_6d(rotation), wrist, unit.flatten(-2)], dim=-1)


def unpack_hands(rig: HandRig, vectors: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """The inverse of :func:`hand_vectors`: rotations, wrists, angles (clamped into the limits)."""
    unit = vectors[..., 9:].unflatten(-1, (15, 3)).clamp(0.0, 1.0)
    angles = torch.minimum(rig.lower + unit * limit_span(rig), rig.upper)
    return rotation_6d_to_matrix(vectors[..., :6]), vectors[..., 6:9], angles


def posed_hands(
    rig: HandRig,
    rotation: np.ndarray,
    wrist: np.ndarray,
    angles: np.ndarray,
    vertex_ids: Tensor | None = None,
    chunk: int = 4096,
) -> tuple[np.ndarray, np.ndarray]:
    """B hands (rotations (B, 3, 3), wrists (B, 3), anatomical angles (B, 15, 3)) posed without
    gradients, ``chunk`` at a time: (B, 21, 3) world joints and (B, N, 3) the vertices
    ``vertex_ids`` (every vertex if None)."""
    joints, vertices = [], []
    with torch.no_grad():
        for start in range(0, len(rotation), chunk):
            part = slice(start, start + chunk)
            out = rig.pose(
                rig.rest(),
                torch.as_tensor(rotation[part], dtype=torch.float32),
                torch.as_tensor(angles[part], dtype=torch.float32),
                torch.as_tensor(wrist[part], dtype=torch.float32),
                vertex_ids,
            )
            joints.append(out.joints.double().numpy())
            vertices.append(out.vertices.double().numpy())
    return np.concatenate(joints), np.concatenate(vertices)


def _pose_matrices(poses: np.ndarray) -> np.ndarray:
    """(..., 4, 4) from (..., 9) poses (6D rotation, translation)."""
    out = np.zeros((*poses.shape[:-1], 4, 4))
    out[..., :3, :3] = rotation_6d_to_matrix(np.asarray(poses[..., :6], dtype=np.float64))
    out[..., :3, 3] = poses[..., 6:]
    out[..., 3, 3] = 1.0
    return out


def moving_part(poses: np.ndarray, start: int, end: int) -> int | None:
    """The part whose pose (frames, P, 4, 4) changes most between frames ``start`` and ``end``
    (rotation in radians plus translation in metres), or None if none moves."""
    a, b = poses[start], poses[end]
    moved, amount = part_motion(a[:, :3, :3], b[:, :3, :3], a[:, :3, 3], b[:, :3, 3])
    if not moved.any():
        return None
    return int(np.argmax(np.where(moved, amount, -1.0)))


def reference_parts(poses: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """(S,) the part the hand rides with in each stage: the one that moves most in it; in a
    stage where nothing moves (the approach), the next moving stage's (else the root)."""
    stages = len(bounds) - 1
    found = [moving_part(poses, int(bounds[s]), int(bounds[s + 1])) for s in range(stages)]
    out = np.zeros(stages, dtype=np.int64)
    later = 0
    for s in reversed(range(stages)):
        here = found[s]
        later = later if here is None else here
        out[s] = later
    return out


@dataclass(frozen=True)
class WholeMotions:
    """The training file's sequences frame by frame, in the goals' frame (float64 numpy).

    Attributes:
        hands: (N, F, 54) per frame: 6D rotation, wrist, 45 MANO finger axis-angle values.
        parts: (N, F, P, 4, 4) the parts' poses.
        count: (N,) frames of each sequence (the rest repeat the last frame).
        bounds: (N, S + 1) the first frame of each stage, then the last frame.
    """

    hands: np.ndarray
    parts: np.ndarray
    count: np.ndarray
    bounds: np.ndarray


def whole_motions(data: TrainingData) -> WholeMotions:
    """The per-frame arrays of a training file (``cams preprocess`` version 2 on).

    Raises:
        InvalidInputError: an older training file without them.
    """
    if "frame_hands" not in data.arrays:
        raise InvalidInputError(
            "this training file holds no whole motions (it predates version 2 of "
            "`cams preprocess`); preprocess the dataset again"
        )
    stage_frames = data.arrays["stage_frames"].numpy().astype(np.int64)
    bounds = np.concatenate([np.zeros((len(stage_frames), 1), np.int64), stage_frames], 1)
    return WholeMotions(
        hands=data.arrays["frame_hands"].double().numpy(),
        parts=_pose_matrices(data.arrays["frame_parts"].double().numpy()),
        count=data.arrays["frame_count"].numpy().astype(np.int64),
        bounds=np.cumsum(bounds, axis=1),
    )


def world_hands(hands: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(..., 3, 3) rotations, (..., 3) wrists and (..., 45) finger axis-angles of (..., 54)
    stored hands."""
    rotation = rotation_6d_to_matrix(np.asarray(hands[..., :6], dtype=np.float64))
    return rotation, hands[..., 6:9], hands[..., 9:]


@dataclass(frozen=True)
class PointCloud:
    """An object's surface as points with outward normals, per part in its own frame (the
    planner's condition sampling, :func:`cams.representation.surface_condition`), with a
    k-d tree per part for nearest-point queries.

    Attributes:
        points: per part (M, 3), metres, part frame.
        normals: per part (M, 3), unit.
    """

    points: tuple[np.ndarray, ...]
    normals: tuple[np.ndarray, ...]

    @classmethod
    def from_condition(
        cls, condition: np.ndarray, lower: np.ndarray, upper: np.ndarray
    ) -> PointCloud:
        """From (P, M, 6) NPCS points and normals and each part's normalisation (P, 3)."""
        points = tuple(
            lower[p] + condition[p, :, :3] * (upper[p] - lower[p]) for p in range(len(condition))
        )
        return cls(
            points,
            tuple(
                np.asarray(condition[p, :, 3:6], dtype=np.float64) for p in range(len(condition))
            ),
        )

    def nearest(self, query: np.ndarray, part_poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For world points ``query`` (B, Q, 3) and part poses (B, P, 4, 4): the nearest surface
        point (B, Q, 3, world) and its signed distance (B, Q) (negative behind the normal)."""
        trees = self._trees()
        best = np.full(query.shape[:2], np.inf)
        nearest = np.zeros(query.shape)
        signed = np.zeros(query.shape[:2])
        for p, tree in enumerate(trees):
            rotation, shift = part_poses[:, p, :3, :3], part_poses[:, p, :3, 3]
            local = np.einsum("bji,bqj->bqi", rotation, query - shift[:, None])
            distance, index = tree.query(local.reshape(-1, 3))
            distance, index = distance.reshape(best.shape), index.reshape(best.shape)
            closer = distance < best
            found = self.points[p][index]
            side = np.einsum("bqi,bqi->bq", local - found, self.normals[p][index])
            world = np.einsum("bij,bqj->bqi", rotation, found) + shift[:, None]
            best = np.where(closer, distance, best)
            signed = np.where(closer, np.where(side < 0, -distance, distance), signed)
            nearest = np.where(closer[..., None], world, nearest)
        return nearest, signed

    def _trees(self) -> tuple[Any, ...]:
        from scipy.spatial import cKDTree

        cached = getattr(self, "_cache", None)
        if cached is None:
            cached = tuple(cKDTree(p) for p in self.points)
            object.__setattr__(self, "_cache", cached)
        return cached
