"""One demonstration as the planner's training sample: targets, embeddings, flags, condition.

The condition inputs: per part, ``REPRESENTATION_SURFACE_POINTS`` surface points with normals
in its normalised space, drawn uniformly by area (any mesh with one proper triangle works);
the goal sequence, each part's pose at each transition relative to the first part's pose in
the first frame (6D rotation: the first two columns, then the translation); the start hand
H0 in that same frame (6D global rotation, wrist position, 45 finger axis-angles).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass

import numpy as np

from cams.constants import REPRESENTATION_SURFACE_POINTS, REPRESENTATION_TIME_SAMPLES
from cams.errors import InvalidInputError
from cams.motion import Motion, detected_stage_names, posed_hand
from cams.objects.model import ArticulatedObject
from cams.representation.encode import (
    ContactTargets,
    contact_targets,
    finger_embeddings,
    flags_of,
    sample_stage,
    tip_distances,
)
from cams.representation.stages import stages_from_motion
from cams.rotations import axis_angle_to_matrix, matrix_to_rotation_6d

__all__ = [
    "Seed",
    "SequenceRepresentation",
    "hands_in_frame",
    "planner_condition",
    "poses_in_frame",
    "represent_motion",
    "surface_condition",
]

#: What seeds a draw: an int, a numpy SeedSequence or a Generator (used as it is).
Seed = int | np.random.SeedSequence | np.random.Generator


@dataclass(frozen=True)
class SequenceRepresentation:
    """The CAMS representation of one motion (S stages, P parts, L samples per stage).

    Attributes:
        targets: the contact targets at the S + 1 transitions.
        even_times: (L,) the evenly spaced normalised times of the samples.
        random_times: (S, L) the random normalised times (the seed's), per stage.
        even_start, even_end: (S, P, L, 5, 15) embeddings at ``even_times`` relative to the
            stage's start and end targets.
        random_start, random_end: (S, P, L, 5, 15) the same at ``random_times``.
        even_contact, even_near, random_contact, random_near: (S, P, L, 5) flags f_c, f_n.
        goals: (S + 1, P, 9) each part's pose at each transition in the first part's start
            frame: 6D rotation, translation.
        start_hand: (54,) H0 in that frame: 6D global rotation, wrist (3), finger pose (45).
        stage_frames: (S,) frames per stage.
        stage_names: (S,) the stages' names.
    """

    targets: ContactTargets
    even_times: np.ndarray
    random_times: np.ndarray
    even_start: np.ndarray
    even_end: np.ndarray
    random_start: np.ndarray
    random_end: np.ndarray
    even_contact: np.ndarray
    even_near: np.ndarray
    random_contact: np.ndarray
    random_near: np.ndarray
    goals: np.ndarray
    start_hand: np.ndarray
    stage_frames: np.ndarray
    stage_names: tuple[str, ...]


@functools.cache
def _tip_segments(kind: str, side: str, mano_dir: str | None) -> tuple[np.ndarray, ...]:
    from cams.hand import create_hand_model
    from cams.hand.model import FINGERS

    hand = create_hand_model(kind, side, mano_dir)
    return tuple(hand.tip_segment_vertices(f).numpy() for f in FINGERS)


def surface_condition(
    obj: ArticulatedObject,
    seed: Seed,
    count: int = REPRESENTATION_SURFACE_POINTS,
) -> np.ndarray:
    """(P, count, 6) per part: surface points in its normalised space and their unit normals
    (part frame), drawn uniformly by area with ``seed``."""
    from cams.geometry import sample_surface

    rng = np.random.default_rng(seed)
    out = []
    for part in obj.parts:
        drawn = sample_surface(part.vertices, part.faces, count, rng)
        out.append(np.concatenate([part.normalization.normalize(drawn.points), drawn.normals], 1))
    return np.stack(out)


def hands_in_frame(frame: np.ndarray, hand_pose: np.ndarray, wrist: np.ndarray) -> np.ndarray:
    """(..., 54) hands (``hand_pose`` (..., 48) MANO axis-angle, ``wrist`` (..., 3)) in the
    frame whose world pose is ``frame`` (4, 4): 6D global rotation, wrist, finger pose."""
    inverse = np.linalg.inv(frame)
    rotation = inverse[:3, :3] @ axis_angle_to_matrix(hand_pose[..., :3])
    moved = wrist @ inverse[:3, :3].T + inverse[:3, 3]
    return np.concatenate([matrix_to_rotation_6d(rotation), moved, hand_pose[..., 3:]], axis=-1)


def poses_in_frame(frame: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(..., 9) poses (..., 4, 4) in the frame whose world pose is ``frame``: 6D rotation and
    translation."""
    relative = np.linalg.inv(frame) @ poses
    return np.concatenate(
        [matrix_to_rotation_6d(relative[..., :3, :3]), relative[..., :3, 3]], axis=-1
    )


def planner_condition(
    first_pose: np.ndarray, transition_poses: np.ndarray, hand_pose: np.ndarray, wrist: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The goal sequence (T, P, 9) and the start hand (54,) as the planner reads them: the
    parts' poses at the transitions (T, P, 4, 4) and the start hand (48 axis-angle values and
    the wrist) in the frame of ``first_pose``, the first part's pose in the first frame."""
    return (
        poses_in_frame(first_pose, transition_poses),
        hands_in_frame(first_pose, hand_pose, wrist),
    )


def represent_motion(
    motion: Motion,
    seed: Seed,
    samples: int = REPRESENTATION_TIME_SAMPLES,
    mano_dir: str | os.PathLike[str] | None = None,
    stages: str = "labels",
) -> SequenceRepresentation:
    """The representation (see :mod:`cams.representation.encode`) of ``motion``; ``seed``
    draws the random sample times. ``stages``: "labels", the motion's own stages, or
    "motion", found from the object's motion (:mod:`cams.representation.stages`).

    Raises:
        InvalidInputError: ``stages`` is neither, or "motion" and the object never moves.
        MotionFileError: the motion's hand shape does not fit its hand model.
        FileNotFoundError: the motion names MANO and no MANO file is found.
    """
    rng = np.random.default_rng(seed)
    segments = list(
        _tip_segments(
            motion.hand.model, motion.hand.side, None if mano_dir is None else os.fspath(mano_dir)
        )
    )
    # Only the tip segments' skin is used: skin just those (a fifth of the hand).
    ids = np.concatenate(segments)
    vertices, joints = posed_hand(motion, mano_dir, ids)
    starts = np.cumsum([0] + [len(s) for s in segments[:-1]])
    segments = [start + np.arange(len(s)) for start, s in zip(starts, segments, strict=True)]
    obj, poses = motion.object, motion.part_poses
    distances = tip_distances(obj, vertices, segments, poses)
    if stages == "labels":
        bounds, names = [int(b) for b in motion.stage_boundaries], motion.stage_names
    elif stages == "motion":
        bounds = [int(b) for b in stages_from_motion(obj, poses, distances)]
        names = detected_stage_names(len(bounds) - 1)
    else:
        raise InvalidInputError(f"stages must be 'labels' or 'motion', got {stages!r}")
    count = len(bounds) - 1
    targets = contact_targets(obj, vertices[bounds], segments, poses[bounds])
    even_times = np.linspace(0.0, 1.0, samples)
    random_times = rng.random((count, samples))
    shape = (count, len(obj.parts), samples, 5)
    out = {name: np.zeros((*shape, 15)) for name in ("es", "ee", "rs", "re")}
    flags = {name: np.zeros(shape, dtype=bool) for name in ("ec", "en", "rc", "rn")}
    for s in range(count):
        start, end = bounds[s], bounds[s + 1]
        frames = slice(start, end + 1)
        for which, j in (("s", s), ("e", s + 1)):
            per_frame = finger_embeddings(
                joints[frames], poses[frames], targets.positions[j], targets.flags[j]
            )
            for kind, times in (("e", even_times), ("r", random_times[s])):
                sampled = sample_stage(per_frame, 0, end - start, times, directions=True)
                out[kind + which][s] = sampled.transpose(1, 0, 2, 3)
        for kind, times in (("e", even_times), ("r", random_times[s])):
            contact, near = flags_of(sample_stage(distances[frames], 0, end - start, times))
            flags[kind + "c"][s] = contact.transpose(1, 0, 2)
            flags[kind + "n"][s] = near.transpose(1, 0, 2)
    goals, start_hand = planner_condition(
        poses[0, 0], poses[bounds], motion.hand_pose[0], motion.wrist[0]
    )
    return SequenceRepresentation(
        targets=targets,
        even_times=even_times,
        random_times=random_times,
        even_start=out["es"],
        even_end=out["ee"],
        random_start=out["rs"],
        random_end=out["re"],
        even_contact=flags["ec"],
        even_near=flags["en"],
        random_contact=flags["rc"],
        random_near=flags["rn"],
        goals=goals,
        start_hand=start_hand,
        stage_frames=np.diff(bounds),
        stage_names=tuple(names),
    )
