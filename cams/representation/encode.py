"""The CAMS representation of one demonstration: contact targets and finger embeddings.

All in each part's own frame (metres), so moving the object and the hand rigidly together
changes nothing; positions are also given in the part's normalised space (NPCS,
:class:`cams.objects.model.Normalization`), normals are unit vectors of the part's frame (the
axis-wise NPCS scaling would bend them).

**Stages.** A motion's ``stage_boundaries`` b_0 < ... < b_S (frames) cut it into S stages;
stage s runs from b_s to b_s+1. Each boundary is a *transition*.

**Contact targets** per (transition j, part k, finger f). At frame b_j the finger's tip
segment (the hand model's ``tip_segment_vertices``) touches part k when one of its vertices
is within ``REPRESENTATION_CONTACT_DISTANCE`` (1 cm) of the part's surface. Its target is
then a surface point: each tip-segment vertex within that distance gives its closest surface
point, weighted by ``exp(-((d - d_min) / REPRESENTATION_TARGET_SPREAD)^2)`` (d its signed
distance: the deepest or closest vertices decide), and their weighted mean is projected back
onto the surface (the engine's closest point); the normal is the surface's outward normal
there. The released code takes instead the medoid of the object's *vertices* within 1 cm, so
its targets hop between vertices and a mesh with few vertices gets none; this rule depends on
the hand's skin only, and the target lies on the surface wherever the mesh is coarse.

**Finger embedding** of finger f relative to a target c on part k, per frame (15 numbers, in
part k's frame): the unit directions from the tip to the DIP, PIP and MCP joints and to the
wrist (12), then the tip's offset from c (3) — the released code's layout. Per stage s and
part k, two embeddings: relative to the targets of the stage's start (b_s) and of its end
(b_s+1); zero where the finger has no target there. Sampled at normalised times tau in [0, 1]
(frame b_s + tau (b_s+1 - b_s)), linearly between frames (directions renormalised).

**Flags** per sample, finger and part: f_c, the tip segment within 1 cm of the part; f_n,
within ``REPRESENTATION_NEAR_DISTANCE`` (10 cm); from the tip segment's smallest signed
distance to the part, interpolated like the embeddings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cams.constants import (
    REPRESENTATION_CONTACT_DISTANCE,
    REPRESENTATION_NEAR_DISTANCE,
    REPRESENTATION_TARGET_SPREAD,
)
from cams.objects.model import ArticulatedObject

__all__ = [
    "EMBEDDING_SIZE",
    "ContactTargets",
    "contact_targets",
    "decode_fingers",
    "finger_embeddings",
    "flags_of",
    "sample_stage",
    "tip_distances",
]

#: Numbers per finger embedding: 4 unit directions and the tip's offset.
EMBEDDING_SIZE = 15


def _tip_joint(finger: int) -> int:
    """Index of finger ``finger``'s tip among the 21 joints (thumb 0 .. little 4)."""
    return 4 + 4 * finger


def _direction_joints(finger: int) -> tuple[int, int, int, int]:
    """The 21-joint indices the embedding points to from the tip: DIP, PIP, MCP, wrist."""
    return (3 + 4 * finger, 2 + 4 * finger, 1 + 4 * finger, 0)


def _to_part(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """World points (..., N, 3) in the frame of a part at ``pose`` (..., 4, 4)."""
    rotation, shift = pose[..., :3, :3], pose[..., None, :3, 3]
    return np.einsum("...ij,...ni->...nj", rotation, points - shift)


@dataclass(frozen=True)
class ContactTargets:
    """Contact targets at the transitions (J of them) for each part (P) and finger (5).

    Attributes:
        flags: (J, P, 5) bool, the finger touches the part at the transition.
        positions: (J, P, 5, 3) the target, part frame, metres (0 where no flag).
        normals: (J, P, 5, 3) the surface's outward unit normal there (0 where no flag).
        npcs: (J, P, 5, 3) the target in the part's normalised space (0 where no flag).
    """

    flags: np.ndarray
    positions: np.ndarray
    normals: np.ndarray
    npcs: np.ndarray

    def packed(self) -> np.ndarray:
        """(J, P, 5, 7): flag, NPCS position (3), normal (3) — the planner's target layout."""
        return np.concatenate([self.flags[..., None], self.npcs, self.normals], axis=-1)


def tip_distances(
    obj: ArticulatedObject,
    vertices: np.ndarray,
    tip_segments: list[np.ndarray],
    part_poses: np.ndarray,
) -> np.ndarray:
    """(T, P, 5) the smallest signed distance (metres, negative inside) from each finger's tip
    segment (vertex ids, thumb first) to each part, hand vertices (T, V, 3) and part poses
    (T, P, 4, 4) in the world; clipped to twice ``REPRESENTATION_NEAR_DISTANCE`` either way."""
    frames = len(vertices)
    out = np.empty((frames, len(obj.parts), 5))
    ids = np.concatenate(tip_segments)
    owner = np.repeat(np.arange(5), [len(s) for s in tip_segments])
    for k, part in enumerate(obj.parts):
        local = _to_part(vertices[:, ids], part_poses[:, k])
        # Beyond twice the near distance the exact value does not matter: the engine stops
        # there (answering +-inf), and the clip keeps the interpolated flags finite.
        far = 2 * REPRESENTATION_NEAR_DISTANCE
        found = part.engine_mesh().signed_distance(local.reshape(-1, 3), max_distance=far)
        distance = np.clip(found.distance, -far, far)
        distance = distance.reshape(frames, len(ids))
        for f in range(5):
            out[:, k, f] = distance[:, owner == f].min(axis=1)
    return out


def contact_targets(
    obj: ArticulatedObject,
    vertices: np.ndarray,
    tip_segments: list[np.ndarray],
    part_poses: np.ndarray,
) -> ContactTargets:
    """The contact targets (see the module docstring) of the hand vertices (J, V, 3) at J
    transitions, with the parts at ``part_poses`` (J, P, 4, 4)."""
    count, parts = len(vertices), len(obj.parts)
    flags = np.zeros((count, parts, 5), dtype=bool)
    positions = np.zeros((count, parts, 5, 3))
    normals = np.zeros((count, parts, 5, 3))
    npcs = np.zeros((count, parts, 5, 3))
    for k, part in enumerate(obj.parts):
        mesh = part.engine_mesh()
        for j in range(count):
            for f, ids in enumerate(tip_segments):
                local = _to_part(vertices[j, ids], part_poses[j, k])
                found = mesh.signed_distance(local)
                near = found.distance < REPRESENTATION_CONTACT_DISTANCE
                if not near.any():
                    continue
                d = found.distance[near]
                weights = np.exp(-(((d - d.min()) / REPRESENTATION_TARGET_SPREAD) ** 2))
                mean = weights @ found.closest[near] / weights.sum()
                on_surface = mesh.signed_distance(mean[None])
                flags[j, k, f] = True
                positions[j, k, f] = on_surface.closest[0]
                normals[j, k, f] = on_surface.normal[0]
                npcs[j, k, f] = part.normalization.normalize(on_surface.closest[:1])[0]
    return ContactTargets(flags, positions, normals, npcs)


def finger_embeddings(
    joints: np.ndarray, part_poses: np.ndarray, targets: np.ndarray, flags: np.ndarray
) -> np.ndarray:
    """(T, P, 5, 15) embeddings of the hand's joints (T, 21, 3, world) relative to targets
    (P, 5, 3, part frames) of the parts at ``part_poses`` (T, P, 4, 4); zero where ``flags``
    (P, 5) is False."""
    frames, parts = len(joints), part_poses.shape[1]
    out = np.zeros((frames, parts, 5, EMBEDDING_SIZE))
    for k in range(parts):
        local = _to_part(joints, part_poses[:, k])
        for f in range(5):
            if not flags[k, f]:
                continue
            tip = local[:, _tip_joint(f)]
            ahead = local[:, list(_direction_joints(f))] - tip[:, None]
            out[:, k, f, :12] = (ahead / np.linalg.norm(ahead, axis=-1, keepdims=True)).reshape(
                frames, 12
            )
            out[:, k, f, 12:] = tip - targets[k, f]
    return out


def decode_fingers(
    embeddings: np.ndarray, targets: np.ndarray, part_poses: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World tip positions (..., 5, 3) and unit directions (..., 5, 4, 3: tip to DIP, PIP,
    MCP, wrist) from embeddings (..., 5, 15) relative to targets (..., 5, 3, part frame, metres)
    on a part at ``part_poses`` (..., 4, 4): the synthesizer's per-frame finger targets."""
    rotation, shift = part_poses[..., None, :3, :3], part_poses[..., None, :3, 3]
    local_tips = targets + embeddings[..., 12:]
    tips = np.einsum("...ij,...j->...i", rotation, local_tips) + shift
    directions = embeddings[..., :12].reshape(*embeddings.shape[:-1], 4, 3)
    directions = np.einsum("...ij,...dj->...di", rotation, directions)
    norm = np.linalg.norm(directions, axis=-1, keepdims=True)
    return tips, directions / np.where(norm > 0, norm, 1.0)


def sample_stage(
    values: np.ndarray, start: int, end: int, times: np.ndarray, directions: bool = False
) -> np.ndarray:
    """Per-frame values (T, ...) at normalised times ``times`` (L,) of the stage from frame
    ``start`` to ``end``: linear between frames. With ``directions``, values are embeddings
    (..., 15) and their four directions are renormalised."""
    where = start + np.clip(times, 0.0, 1.0) * (end - start)
    low = np.minimum(np.floor(where).astype(np.int64), end)
    high = np.minimum(low + 1, end)
    share = (where - low).reshape(-1, *([1] * (values.ndim - 1)))
    out = (1 - share) * values[low] + share * values[high]
    if directions:
        dirs = out[..., :12].reshape(*out.shape[:-1], 4, 3)
        norm = np.linalg.norm(dirs, axis=-1, keepdims=True)
        out[..., :12] = (dirs / np.where(norm > 0, norm, 1.0)).reshape(*out.shape[:-1], 12)
    return out


def flags_of(distances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Contact and near flags (f_c, f_n) from tip-segment distances (metres)."""
    return distances < REPRESENTATION_CONTACT_DISTANCE, distances < REPRESENTATION_NEAR_DISTANCE
