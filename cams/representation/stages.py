"""Stages of a demonstration whose stages are not labelled, from the object's motion.

The approach ends where the hand starts to hold the object: the first frame a finger's tip
segment is within ``REPRESENTATION_CONTACT_DISTANCE`` of a part, or the first frame the object
moves if that comes first. After it, the object moves in runs (a part's fastest vertex faster
than ``STAGE_REST_SPEED``); each stage is one run, and two runs are cut in the middle of the
rest between them. An eased goal sequence (cams.objects.trajectory) slows to a stop at each
stage's end, so its stages come back where they were labelled; captured data cut the same way
gives a stage per movement. The last stage ends on the last frame.
"""

from __future__ import annotations

import itertools

import numpy as np

from cams.constants import MOTION_FPS, REPRESENTATION_CONTACT_DISTANCE, STAGE_REST_SPEED
from cams.errors import InvalidInputError
from cams.objects.model import ArticulatedObject

__all__ = ["stages_from_motion"]


def _part_speeds(obj: ArticulatedObject, part_poses: np.ndarray, fps: float) -> np.ndarray:
    """(T - 1,) the fastest vertex speed of any part from each frame to the next (m/s)."""
    speeds = np.zeros(len(part_poses) - 1)
    for k, part in enumerate(obj.parts):
        world = np.einsum("tij,vj->tvi", part_poses[:, k, :3, :3], part.vertices)
        world += part_poses[:, k, None, :3, 3]
        step = np.linalg.norm(np.diff(world, axis=0), axis=-1).max(axis=1)
        speeds = np.maximum(speeds, step * fps)
    return speeds


def stages_from_motion(
    obj: ArticulatedObject,
    part_poses: np.ndarray,
    tip_distances: np.ndarray,
    fps: float = MOTION_FPS,
) -> np.ndarray:
    """Stage boundaries (frames, first 0, last T - 1) of a demonstration from the parts' poses
    (T, P, 4, 4) and the fingers' tip-segment distances to them (T, P, 5; see
    :func:`cams.representation.encode.tip_distances`).

    Raises:
        InvalidInputError: the object never moves, so there is no manipulation to cut.
    """
    frames = len(part_poses)
    moving = _part_speeds(obj, part_poses, fps) > STAGE_REST_SPEED
    if not moving.any():
        raise InvalidInputError("the object never moves, so no stage can be found from it")
    first_move = int(np.argmax(moving))
    touching = (tip_distances < REPRESENTATION_CONTACT_DISTANCE).any(axis=(1, 2))
    grasp = min(int(np.argmax(touching)), first_move) if touching.any() else first_move
    boundaries = [0, max(grasp, 1)]
    # Runs of motion after the grasp: (start, end) frame pairs of True stretches.
    edges = np.flatnonzero(np.diff(np.concatenate([[0], moving.astype(np.int8), [0]])))
    runs = list(zip(edges[::2], edges[1::2], strict=True))
    for (_, end), (start, _) in itertools.pairwise(runs):
        cut = int((end + start) // 2)
        if cut > boundaries[-1]:
            boundaries.append(cut)
    if boundaries[-1] < frames - 1:
        boundaries.append(frames - 1)
    return np.array(boundaries, dtype=np.int64)
