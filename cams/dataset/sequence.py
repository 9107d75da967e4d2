"""One demonstration sequence: a pure function of (category, instance, mode, seed, hand).

A sequence is built in three steps, each a fit of :mod:`cams.fitting` where a hand is solved:

1. **Keyframe.** The mode's contact templates are matched onto the instance
   (:func:`cams.dataset.grasp_modes.instantiate`, jittered within their regions) and the hand is
   solved onto them at the grasp frame, the end of the approach stage: finger pads on the
   contact points (a hair outside the surface), pads facing the surface, no vertex inside a part
   or the table, the free fingers near the mode's curl preset. It starts from the mode's palm
   orientation with the fingers at the preset.
2. **Approach** (frames 0 .. grasp). From a varied start hand H0 that does not depend on the
   mode (:func:`cams.dataset.grasp_modes.reach_frame`: its palm centre 25-40 cm from the modes'
   mean contact point, on the far side of their mean palm direction and above, the hand turned
   like their mean palm and then by 15-40 degrees, fingers relaxed), the wrist follows a
   minimum-jerk path (Flash & Hogan 1985) that homes in along the palm's facing direction, the
   wrist's orientation settles during the second half, and the grip opens to a pre-shape that
   peaks at 60-75 % of the reach before it closes onto the object (Jeannerod 1984). The second
   half is refined: penetration pushed out, close to the plan, smooth.
3. **Manipulation** (grasp .. last frame). The object follows
   :func:`cams.objects.object_trajectory`; the hand rides with the mode's anchor part (the
   keyframe hand moved by the part's motion, or by a share of the task joint's turn: the mode's
   ``ride``, :func:`_riding_poses`), then a fit per frame keeps every finger's pad on its contact
   point as the parts move (contacts on other parts included, each touched part's grip weighing
   the same), pushes penetration out and keeps joints and wrist smooth.

Variation between sequences: H0, the contacts' jitter, each stage's duration (within
``GeneratorSettings.timing_jitter``) and the hand's size (the built-in hand's scale, or MANO's
shape coefficients). Every draw comes from one generator seeded by the spec, and the fits are
deterministic, so the same spec always gives the same motion.

The sequences of one instance are made together (:func:`generate_sequences`): each fit solves
them side by side on the fitting's sequence axis, each with its own targets, hand size and
loss terms, which costs little more than solving one (a small hand's fit is dominated by
torch's per-operation overhead); a sequence's bytes then depend on its batch (see
:func:`generate_sequences`). Each stage refines the same number of frames in every sequence
of a category (counted from the goal file's frames before the jitter), so they stack.
"""

from __future__ import annotations

import contextlib
import functools
import os
import zlib
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from cams import __version__
from cams.constants import (
    DATASET_APPROACH_BACKOFF,
    DATASET_PAD_DEPTH,
    DATASET_PAD_FACING,
    DATASET_REACH,
    DATASET_START_TURN,
)
from cams.dataset.grasp_modes import (
    ContactTargets,
    GraspMode,
    ReachFrame,
    instantiate,
    load_grasp_modes,
    reach_frame,
)
from cams.errors import InvalidInputError
from cams.motion import HandSpec, Motion
from cams.objects.examples import example_goal_document
from cams.objects.generators import generate
from cams.objects.goals import parse_goals
from cams.objects.model import CATEGORIES, ArticulatedObject
from cams.objects.trajectory import ObjectTrajectory, object_trajectory
from cams.rotations import fit_rigid

__all__ = [
    "GENERATOR_VERSION",
    "METHOD",
    "GeneratedSequence",
    "GeneratorSettings",
    "SequenceSpec",
    "generate_sequence",
    "generate_sequences",
    "minimum_jerk",
]

#: Bumped whenever a change to the generator changes its output for the same spec.
GENERATOR_VERSION = 6
#: The ``method`` the motion files name.
METHOD = "demonstration"
#: The hand kinds a spec may name.
HAND_KINDS = ("builtin", "mano")
#: Adam's learning rate when a fit refines a track that is nearly right already (the keyframe
#: starts far and takes 0.1): large first steps would throw a good grasp away.
_REFINE_LR = 0.02
#: The fingers of MANO's joints 1..15 (index, middle, little, ring, thumb; 3 joints each).
_MANO_FINGER = ("index", "middle", "little", "ring", "thumb")


@dataclass(frozen=True)
class GeneratorSettings:
    """How hard the generator works (Adam steps per fit) and how much sequences vary.

    Attributes:
        keyframe_steps: Adam steps of the keyframe solve (half without, half with penetration).
        approach_steps: Adam steps of the approach refinement.
        manipulation_steps: Adam steps of the manipulation refinement (all refined frames
            together, with the smoothness terms).
        tracking_steps: Adam steps per refined frame when the grip is first followed frame by
            frame through the manipulation.
        stride: refine about every ``stride``-th frame (the count from the goal file's frames,
            the same for every sequence of a category); the corrections in between follow a
            cubic spline.
        timing_jitter: each stage lasts its goal file's frames times a factor drawn from
            [1 - jitter, 1 + jitter].
        hand_scale_jitter: the built-in hand's shape coefficient is drawn from
            [-jitter, jitter] (1 unit scales it by 10 %); MANO's betas have this deviation.
    """

    keyframe_steps: int = 400
    approach_steps: int = 120
    manipulation_steps: int = 100
    tracking_steps: int = 12
    stride: int = 4
    timing_jitter: float = 0.15
    hand_scale_jitter: float = 1.0

    def __post_init__(self) -> None:
        steps = ("keyframe_steps", "approach_steps", "manipulation_steps", "tracking_steps")
        for name in (*steps, "stride"):
            value = getattr(self, name)
            least = 1 if name == "stride" else 0
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise InvalidInputError(f"{name} must be a whole number >= {least}, got {value!r}")
        if not 0.0 <= self.timing_jitter < 0.5:
            raise InvalidInputError(
                f"timing_jitter must lie in [0, 0.5), got {self.timing_jitter!r}"
            )
        if not 0.0 <= self.hand_scale_jitter <= 3.0:
            raise InvalidInputError(
                f"hand_scale_jitter must lie in [0, 3], got {self.hand_scale_jitter!r}"
            )

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class SequenceSpec:
    """What one sequence is: everything its content depends on.

    Attributes:
        category: the object category.
        instance: the procedural instance's seed (:func:`cams.objects.generators.generate`).
        split: "train" or "test" (recorded, not used by the generator).
        mode: the grasp mode's name.
        seed: the sequence's own seed.
        hand: "builtin" or "mano".
    """

    category: str
    instance: int
    split: str
    mode: str
    seed: int
    hand: str = "builtin"

    @property
    def name(self) -> str:
        """The sequence's file stem: ``CATEGORY-SPLIT-iINSTANCE-MODE-sSEED``."""
        return f"{self.category}-{self.split}-i{self.instance:06d}-{self.mode}-s{self.seed:06d}"


@dataclass(frozen=True)
class GeneratedSequence:
    """A generated sequence and what it was made of.

    Attributes:
        motion: the motion (hand, object, trajectory), ready for :func:`cams.motion.save_motion`.
        targets: the mode's contacts matched onto the instance (part frames).
        grasp_frame: the frame the hand reaches its grasp (the end of the approach stage).
    """

    motion: Motion
    targets: ContactTargets
    grasp_frame: int


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile ``10 s^3 - 15 s^4 + 6 s^5`` for s in [0, 1] (clipped)."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def _rng(spec: SequenceSpec) -> np.random.Generator:
    words = [
        spec.seed,
        spec.instance,
        zlib.crc32(spec.category.encode()),
        zlib.crc32(spec.mode.encode()),
    ]
    return np.random.default_rng(np.random.SeedSequence(words))


@contextlib.contextmanager
def _one_torch_thread() -> Iterator[None]:
    """Run torch on one thread (bit-identical sums in any process), then restore the count."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _rig(kind: str, mano_dir: str | None) -> Any:
    from cams.fitting import shared_rig

    return shared_rig(kind, mano_dir)


def _mode(category: str, name: str, modes: tuple[GraspMode, ...]) -> GraspMode:
    """The mode of ``category`` called ``name``, among its ``modes``."""
    for mode in modes:
        if mode.name == name:
            return mode
    raise InvalidInputError(
        f"{category} has no grasp mode {name!r}; its modes are {[m.name for m in modes]}"
    )


def _goals_with_timing(obj: ArticulatedObject, rng: np.random.Generator, jitter: float) -> Any:
    document = example_goal_document(obj.category)
    for stage in document["stages"]:
        factor = rng.uniform(1.0 - jitter, 1.0 + jitter)
        stage["frames"] = max(2, round(stage["frames"] * factor))
    return parse_goals(document, obj)


def _hand_shape(kind: str, rig: Any, rng: np.random.Generator, jitter: float) -> np.ndarray:
    count = int(rig.model.num_betas)
    if kind == "builtin":
        return np.array([rng.uniform(-jitter, jitter)])
    return np.clip(rng.normal(0.0, jitter, size=count), -2.0, 2.0)


def _curl_angles(curl: np.ndarray) -> np.ndarray:
    """(15, 3) anatomical angles of a curl preset: each finger's share of a closed fist."""
    from cams.hand.anatomy import fist_angles
    from cams.hand.model import FINGERS

    fist = fist_angles().double().numpy()
    per_joint = np.repeat([curl[FINGERS.index(f)] for f in _MANO_FINGER], 3)
    angles: np.ndarray = fist * per_joint[:, None]
    return angles


@dataclass
class _Track:
    """A hand sequence in the fit's variables: rotation matrices, wrist, anatomical angles."""

    rotation: np.ndarray  # (T, 3, 3)
    wrist: np.ndarray  # (T, 3)
    angles: np.ndarray  # (T, 15, 3)

    def frames(self, ids: np.ndarray) -> _Track:
        return _Track(self.rotation[ids], self.wrist[ids], self.angles[ids])


class _Solver:
    """The fits of a batch of sequences of one instance: the hand rig, each sequence's hand
    shape, the obstacles (the instance's parts and the table).

    A fit solves every sequence of the batch at once (the fitting's S axis): the terms are
    sums, so each sequence's gradient is its own, and one Adam step moves them all for little
    more than the cost of one (torch's per-operation overhead dominates a single small hand).
    """

    def __init__(self, rig: Any, shapes: list[np.ndarray], obj: ArticulatedObject) -> None:
        import torch

        from cams.fitting.table import table_mesh

        self.torch = torch
        self.rig = rig
        dtype = rig.model.v_template.dtype
        self.shapes = torch.as_tensor(np.stack(shapes), dtype=dtype)
        self.meshes = [*obj.engine_meshes(), table_mesh()]
        self.lower = rig.lower.double().numpy()
        self.upper = rig.upper.double().numpy()

    def poses_with_table(self, part_poses: np.ndarray) -> np.ndarray:
        """(..., P + 1, 4, 4): the parts' poses (..., P, 4, 4) and the table's (identity)."""
        table = np.broadcast_to(np.eye(4), (*part_poses.shape[:-3], 1, 4, 4))
        return np.concatenate([part_poses, table], axis=-3)

    def variables(self, tracks: list[_Track]) -> Any:
        """The fit's variables of tracks of equal length, one sequence each."""
        from cams.fitting import track_variables

        return track_variables(
            self.rig,
            np.stack([t.rotation for t in tracks]),
            np.stack([t.wrist for t in tracks]),
            np.stack([t.angles for t in tracks]),
        )

    def tracks(self, variables: Any) -> list[_Track]:
        from cams.rotations import rotation_6d_to_matrix

        torch = self.torch
        with torch.no_grad():
            rotation = rotation_6d_to_matrix(variables.rotation)
            angles = self.rig.lower + (self.rig.upper - self.rig.lower) * torch.sigmoid(
                variables.raw
            )
        rotation_np = rotation.double().numpy()
        wrist = variables.wrist.detach().double().numpy()
        angles_np = angles.double().numpy()
        return [_Track(rotation_np[k], wrist[k], angles_np[k]) for k in range(len(wrist))]

    def pad_frames(self, track: _Track, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(T, 5, 3) world pad points and (T, 5, 3) their outward (palmar) unit normals of
        sequence ``k``'s hand posed along ``track``."""
        torch = self.torch
        dtype = self.rig.model.v_template.dtype
        with torch.no_grad():
            out = self.rig.pose(
                self.rig.rest(self.shapes[k]),
                torch.as_tensor(track.rotation, dtype=dtype),
                torch.as_tensor(track.angles, dtype=dtype),
                torch.as_tensor(track.wrist, dtype=dtype),
                self.rig.pad_ids.flatten(),
            )
            normals = self.rig.pad_normals(out.rotations)
        points = out.vertices.reshape(len(track.wrist), 5, -1, 3).mean(2)
        return points.double().numpy(), normals.double().numpy()

    def fit(
        self,
        tracks: list[_Track],
        targets: dict[str, Any],
        weights: Any,
        steps: int,
        lr: float = 0.1,
        which: list[int] | None = None,
    ) -> list[_Track]:
        """Adam from ``tracks`` (one per sequence, equal lengths; ``lr`` for angles and
        rotation, a tenth of it in metres for the wrist, decaying to a tenth by the last step).

        ``targets`` holds :class:`~cams.fitting.FitTargets` fields as lists, one (T, ...) array
        per sequence (``meshes`` and the obstacles' poses are added here). ``which``: the
        batch's sequences the tracks are (all, in order, if None).
        """
        from cams.fitting import FitTargets, fit

        if steps == 0:
            return tracks
        stacked = {name: np.stack(values) for name, values in targets.items()}
        if "part_poses" in stacked:
            stacked["part_poses"] = self.poses_with_table(stacked["part_poses"])
        frames = len(tracks[0].wrist)
        shapes = self.shapes if which is None else self.shapes[which]
        result = fit(
            self.rig,
            self.variables(tracks),
            FitTargets(meshes=self.meshes, **stacked),
            weights,
            steps=steps,
            lr=lr,
            wrist_lr=0.1 * lr,
            final_lr=0.1,
            shape=shapes[:, None].expand(-1, frames, -1),
        )
        return self.tracks(result.variables)


@functools.cache
def _finger_thickness(kind: str, mano_dir: str | None) -> np.ndarray:
    """(5,) palmar-to-dorsal thickness of each finger's tip segment at its pad (metres)."""
    import torch

    rig = _rig(kind, mano_dir)
    with torch.no_grad():
        rest = rig.model(torch.zeros(1, 48, dtype=rig.model.v_template.dtype)).vertices[0]
    out = []
    for k in range(5):
        ids = rig.segment_ids[k][rig.segment_mask[k]]
        across = (rest[ids] - rest[rig.pad_ids[k]].mean(0)) @ rig.pad_rest_normals[k]
        out.append(float(-across.min()))
    return np.array(out)


def _facing_weight(side: str) -> float:
    """How much a contact's facing weighs: ``DATASET_PAD_FACING`` for a pad, 1 for a back."""
    return 1.0 if side == "back" else DATASET_PAD_FACING


def _pad_targets(
    targets: ContactTargets, part_poses: np.ndarray, thickness: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per frame (T, 5, 3) pad targets, the directions the pads face against, (T, 5) weights
    and (T, 5) weights of the facing.

    A pad that touches aims a little inside the surface (``DATASET_PAD_DEPTH``; the
    penetration term holds it at the surface) and faces against the template's normal, with
    ``DATASET_PAD_FACING`` times the facing weight; a finger whose back touches has its pad a
    finger's ``thickness`` (5,) outside, facing away.
    """
    from cams.hand.model import FINGERS

    frames = len(part_poses)
    points = np.zeros((frames, 5, 3))
    normals = np.zeros((frames, 5, 3))
    weights = np.zeros((frames, 5))
    facing_weights = np.zeros((frames, 5))
    for t in range(frames):
        p, n = targets.world(part_poses[t])
        facing = targets.world_facing(part_poses[t])
        for k, finger in enumerate(targets.fingers):
            f = FINGERS.index(finger)
            back = targets.sides[k] == "back"
            standoff = thickness[f] - DATASET_PAD_DEPTH if back else -DATASET_PAD_DEPTH
            points[t, f] = p[k] + standoff * n[k]
            normals[t, f] = -facing[k] if back else facing[k]
            weights[t, f] = 1.0
            facing_weights[t, f] = _facing_weight(targets.sides[k])
    return points, normals, weights, facing_weights


def _keyframe_start(
    solver: _Solver, item: _Sequence, k: int
) -> tuple[_Track, dict[str, np.ndarray]]:
    """Sequence ``k``'s keyframe start and targets (one frame each).

    The preset hand is placed rigidly (Kabsch) so that its touching pads sit 1.5 cm along
    their targets' normals (a finger touching with its back: 1.5 cm nearer) and face them: each
    pad and a point 2 cm along its normal matched to its target and a point 2 cm along the
    target's normal, reversed; the palm's facing and the fingers' direction from the mode keep
    the rotation determined with a single contact.
    """
    from cams.hand.anatomy import palm_rotation
    from cams.hand.model import FINGERS

    mode, part_poses = item.mode, item.poses[item.grasp]
    anchor_pose = part_poses[item.anchor]
    rotation = palm_rotation(
        anchor_pose[:3, :3] @ mode.palm_normal, anchor_pose[:3, :3] @ mode.palm_fingers
    )
    preset = _curl_angles(mode.curl)
    start = _Track(rotation[None], np.zeros((1, 3)), preset[None])
    pads, normals, weights, facing = _pad_targets(item.targets, part_poses[None], item.thickness)
    touching = weights[0] > 0
    now, now_normals = solver.pad_frames(start, k)
    lift = 0.015 * normals[0, touching]
    source = [now[0, touching], now[0, touching] + 0.02 * now_normals[0, touching]]
    goal = [pads[0, touching] + lift, pads[0, touching] + lift - 0.02 * normals[0, touching]]
    centre = now[0, touching].mean(0)
    palm, fingers = -rotation[:, 1], -rotation[:, 0]
    source += [(centre + 0.03 * palm)[None], (centre + 0.03 * fingers)[None]]
    goal += [(goal[0].mean(0) + 0.03 * palm)[None], (goal[0].mean(0) + 0.03 * fingers)[None]]
    turn, shift = fit_rigid(np.concatenate(source), np.concatenate(goal))
    start = _Track((turn @ rotation)[None], shift[None], preset[None])
    prior_weights = np.ones((15, 3))
    for j, finger in enumerate(_MANO_FINGER):
        if touching[FINGERS.index(finger)]:
            prior_weights[3 * j : 3 * j + 3] = 0.05
    targets = {
        "pads": pads,
        "pad_weights": weights,
        "pad_normals": normals,
        "pad_normal_weights": facing,
        "prior_angles": preset[None],
        "prior_weights": prior_weights[None],
        "part_poses": part_poses[None],
    }
    return start, targets


#: A pad target that moves more than this (metres) in the hand's frame from one refined frame
#: to the next is on a part that slides under the hand (the other half of pliers or scissors).
_SLIDING = 1e-3

#: Weight of the hand's own capsules kept apart in the keyframe and manipulation fits
#: (cams.fitting's self-penetration term): at 1e6 a thumb tip no longer sinks 5-13 mm into
#: the index or the palm of a wrap or an edge lift (0-2 mm by cams.dataset.quality), and the
#: sample's Pen / Mov / Art are unchanged. The approach (an open hand) and the frame-by-frame
#: tracking (the refinement after it applies the term) do without it.
_SELF_PENETRATION = 1e6


def _solve_keyframes(
    solver: _Solver, batch: list[_Sequence], which: list[int], steps: int
) -> list[_Track]:
    """The grasps of the sequences ``which`` of the batch (``batch`` holds just those): pads
    onto the contacts from the placed preset hand, half the steps free, then with the parts
    and table pushing the skin out."""
    from cams.fitting import FitWeights

    starts, targets = _gather(
        _keyframe_start(solver, item, k) for k, item in zip(which, batch, strict=True)
    )
    free = FitWeights(pad=1e5, pad_normal=5.0, pose_prior=0.2)
    reached = solver.fit(starts, targets, free, steps // 2, which=which)
    held = replace(free, penetration=3e4, self_penetration=_SELF_PENETRATION)
    return solver.fit(reached, targets, held, steps - steps // 2, which=which)


def _gather(
    pairs: Iterator[tuple[_Track, dict[str, np.ndarray]]],
) -> tuple[list[_Track], dict[str, list[np.ndarray]]]:
    """Per-sequence (track, targets) pairs as a list of tracks and targets as lists."""
    tracks, found = zip(*pairs, strict=True)
    return list(tracks), _collect(found)


def _collect(per_sequence: Iterable[dict[str, np.ndarray]]) -> dict[str, list[np.ndarray]]:
    """Per-sequence targets (name -> array) as one list per name, the form _Solver.fit takes."""
    targets: dict[str, list[np.ndarray]] = {}
    for found in per_sequence:
        for name, value in found.items():
            targets.setdefault(name, []).append(value)
    return targets


def _random_rotation(rng: np.random.Generator, low: float, high: float) -> np.ndarray:
    from cams.rotations import axis_angle_to_matrix

    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    matrix: np.ndarray = axis_angle_to_matrix(axis * np.radians(rng.uniform(low, high)))
    return matrix


def _plan_approach(
    key: _Track,
    outward: np.ndarray,
    reach: ReachFrame,
    frames: int,
    rng: np.random.Generator,
) -> _Track:
    """The approach's planned track, frames 0 .. ``frames - 1`` (the last is the keyframe).

    H0 is drawn around ``reach``, the same for every mode of the instance: the wrist on the far
    side of the modes' mean palm direction (and up), the hand turned like their mean palm. The
    last part of the reach homes in along ``outward``, the side this grasp's palm faces away
    from.
    """
    from cams.fitting import relaxed_angles
    from cams.hand.anatomy import palm_rotation
    from cams.rotations import interpolate_rotation

    up = np.array([0.0, 0.0, 1.0])
    length = float(np.linalg.norm(outward))
    outward = outward / length if length > 1e-6 else up
    behind_palms = -reach.palm
    side = np.cross(behind_palms, up)
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-6 else np.array([1.0, 0, 0])
    away = behind_palms + rng.uniform(0.3, 0.8) * up + rng.uniform(-0.4, 0.4) * side
    away /= np.linalg.norm(away)
    # The reach starts above the grasp (never from under the table), at least 17 degrees up.
    away[2] = max(away[2], 0.3)
    away /= np.linalg.norm(away)
    grasp_wrist = key.wrist[0]
    start_wrist = reach.wrist(rng.uniform(*DATASET_REACH) * away)
    start_rotation = _random_rotation(rng, *DATASET_START_TURN) @ palm_rotation(
        reach.palm, reach.fingers
    )
    relaxed = relaxed_angles().double().numpy()
    start_angles = relaxed + np.radians(rng.normal(0.0, 4.0, size=(15, 3)))
    # The pre-shape: fingers well straighter than the grasp, the thumb extended and abducted
    # at its base (CMC bend and spread negative), so the grip opens wider than it starts.
    open_angles = (1.0 - rng.uniform(0.6, 0.85)) * key.angles[0]
    open_angles[12, 1] = -np.radians(rng.uniform(0.0, 10.0))
    open_angles[12, 2] = -np.radians(rng.uniform(15.0, 30.0))
    peak = rng.uniform(0.6, 0.75)
    s = np.linspace(0.0, 1.0, frames)
    u = minimum_jerk(s)[:, None]
    # Quadratic Bezier: from H0 through a point off the grasp on the side it comes from, so
    # the last part of the reach homes in along the direction the palm faces.
    behind = grasp_wrist + DATASET_APPROACH_BACKOFF * outward
    wrist = (1 - u) ** 2 * start_wrist + 2 * (1 - u) * u * behind + u**2 * grasp_wrist
    turn = minimum_jerk(np.clip(s / 0.85, 0.0, 1.0))
    rotation = np.stack(
        [interpolate_rotation(start_rotation, key.rotation[0], float(w)) for w in turn]
    )
    opening = minimum_jerk(np.clip(s / peak, 0.0, 1.0))[:, None, None]
    closing = minimum_jerk(np.clip((s - peak) / (1.0 - peak), 0.0, 1.0))[:, None, None]
    angles = start_angles + (open_angles - start_angles) * opening
    angles = angles + (key.angles[0] - open_angles) * closing
    wrist[-1], rotation[-1], angles[-1] = grasp_wrist, key.rotation[0], key.angles[0]
    return _Track(rotation, wrist, np.clip(angles, *_limits()))


def _limits() -> tuple[np.ndarray, np.ndarray]:
    """(15, 3) lower and upper anatomical limits, radians."""
    from cams.hand.anatomy import JOINT_LIMITS_DEG

    limits = np.radians(np.array(JOINT_LIMITS_DEG))
    return limits[..., 0], limits[..., 1]


def _refine_ids(first: int, last: int, count: int) -> np.ndarray:
    """``count`` frames spread evenly from ``first`` to ``last``, both ends included (fewer
    when the span holds fewer)."""
    count = max(2, min(count, last - first + 1))
    return np.unique(np.round(np.linspace(first, last, count)).astype(int))


def _refine_counts(category: str, stride: int) -> tuple[int, int]:
    """How many frames the approach's second half and the manipulation refine.

    Counted from the category's goal frames before the timing jitter (about every
    ``stride``-th frame), so every sequence of a category refines the same number and a batch
    of them is solved in one fit.
    """
    frames = [stage["frames"] for stage in example_goal_document(category)["stages"]]
    approach = round(frames[0] / 2 / stride) + 1
    manipulation = round(sum(frames[1:]) / stride) + 1
    return approach, manipulation


def _spread_corrections(plan: _Track, refined: _Track, ids: np.ndarray, settle: bool) -> _Track:
    """The plan with the refinement's corrections at ``ids`` spread to every frame between.

    The corrections (wrist offsets, angle offsets, rotation vectors of ``R_refined R_plan^T``)
    follow a cubic spline through the refined frames, so velocities and accelerations stay
    continuous (a piecewise-linear spread would kink at every refined frame). It starts with
    zero slope (the first refined frame continues the plan), and with ``settle`` ends with zero
    slope too (the hand arrives at rest).
    """
    from scipy.interpolate import CubicSpline

    from cams.rotations import axis_angle_to_matrix, matrix_to_axis_angle

    lo, hi = int(ids[0]), int(ids[-1])
    span = np.arange(lo, hi + 1)
    out = _Track(plan.rotation.copy(), plan.wrist.copy(), plan.angles.copy())
    if len(ids) < 2:
        return out
    turn = matrix_to_axis_angle(refined.rotation @ np.swapaxes(plan.rotation[ids], -1, -2))
    values = np.concatenate(
        [
            refined.wrist - plan.wrist[ids],
            (refined.angles - plan.angles[ids]).reshape(len(ids), -1),
            turn,
        ],
        axis=1,
    )
    flat = (1, np.zeros(values.shape[1]))
    end: tuple[int, np.ndarray] | str = flat if settle else "natural"
    spread = CubicSpline(ids, values, axis=0, bc_type=(flat, end))(span)
    out.wrist[lo : hi + 1] += spread[:, :3]
    out.angles[lo : hi + 1] += spread[:, 3:48].reshape(-1, 15, 3)
    out.rotation[lo : hi + 1] = axis_angle_to_matrix(spread[:, 48:]) @ plan.rotation[lo : hi + 1]
    out.angles = np.clip(out.angles, *_limits())
    return out


def _refine_approaches(
    solver: _Solver, plans: list[_Track], batch: list[_Sequence], steps: int, count: int
) -> list[_Track]:
    """The approaches' second halves refined at ``count`` frames each: penetration pushed
    out, close to the plan, smooth, the first refined frame and the keyframe held."""
    from cams.fitting import FitWeights

    spans = [(len(plan.wrist) // 2, len(plan.wrist) - 1) for plan in plans]
    count = min([count] + [last - first + 1 for first, last in spans])
    if steps == 0 or count < 2:
        return plans
    ids = [_refine_ids(first, last, count) for first, last in spans]
    subs = [plan.frames(i) for plan, i in zip(plans, ids, strict=True)]
    fixed = np.zeros(count, dtype=bool)
    fixed[[0, -1]] = True  # continuity with the plan before, and the keyframe
    targets = {
        "part_poses": [item.poses[i] for item, i in zip(batch, ids, strict=True)],
        "prior_angles": [sub.angles for sub in subs],
        "wrist_reference": [sub.wrist for sub in subs],
        "fixed_frames": [fixed] * len(batch),
    }
    weights = FitWeights(
        penetration=3e4, pose_prior=1.0, wrist_anchor=200.0, joint_velocity=50.0,
        joint_acceleration=2000.0,
    )  # fmt: skip
    refined = solver.fit(subs, targets, weights, steps, lr=_REFINE_LR)
    return [
        _spread_corrections(plan, found, i, settle=True)
        for plan, found, i in zip(plans, refined, ids, strict=True)
    ]


def _riding_poses(obj: ArticulatedObject, item: _Sequence) -> np.ndarray:
    """(T - grasp, 4, 4) world pose of the frame the wrist rides with, from the grasp on.

    The anchor part's pose; with a mode's ``ride`` share ``s``, the frame the task joint's
    child would have at the joint value turned ``s`` of the way from the anchor toward the
    other part (relative to the grasp), on the parent's pose of each frame.
    """
    poses = item.poses[item.grasp :]
    if item.mode.ride == 0:
        return poses[:, item.anchor]
    joint = obj.revolute_joints[0]
    names = obj.part_names
    values = item.trajectory.joint_values[
        item.grasp :, item.trajectory.joint_names.index(joint.name)
    ]
    # From the parent the share is s of the turn; from the child, the rest of it.
    share = item.mode.ride if item.mode.anchor == joint.parent else 1.0 - item.mode.ride
    blended = values[0] + share * (values - values[0])
    parent = poses[:, names.index(joint.parent)]
    return np.stack([pose @ joint.transform(q) for pose, q in zip(parent, blended, strict=True)])


def _carry(key: _Track, motion: np.ndarray) -> _Track:
    """The keyframe hand moved by per-frame rigid motions (T, 4, 4) of the frame it rides with."""
    rotation = motion[:, :3, :3] @ key.rotation[0]
    wrist = np.einsum("tij,j->ti", motion[:, :3, :3], key.wrist[0]) + motion[:, :3, 3]
    angles = np.broadcast_to(key.angles[0], (len(motion), 15, 3)).copy()
    return _Track(rotation, wrist, angles)


@dataclass(frozen=True)
class _Grip:
    """Where the keyframe hand's touching pads are, each in its part's frame.

    Attributes:
        fingers: (N,) finger index (CAMS order) of each touching finger.
        parts: (N,) the part each touches.
        points: (N, 3) its pad point, part frame.
        normals: (N, 3) its pad's outward normal, part frame.
        facing: (N,) the weight of its facing (``DATASET_PAD_FACING`` for a pad, 1 for a
            finger's back).
    """

    fingers: np.ndarray
    parts: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    facing: np.ndarray

    def targets(
        self, part_poses: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Pad targets (T, 5, 3), surface-normal targets (T, 5, 3), weights (T, 5) and facing
        weights (T, 5) with the parts at ``part_poses`` (T, P, 4, 4): the grip carried along
        by its parts."""
        frames = len(part_poses)
        poses = part_poses[:, self.parts]
        rotations, shifts = poses[..., :3, :3], poses[..., :3, 3]
        points = np.zeros((frames, 5, 3))
        normals = np.zeros((frames, 5, 3))
        weights = np.zeros((frames, 5))
        points[:, self.fingers] = np.einsum("tnij,nj->tni", rotations, self.points) + shifts
        # The pad term turns a pad's normal against its target: the target is the pad's
        # own normal, reversed.
        normals[:, self.fingers] = -np.einsum("tnij,nj->tni", rotations, self.normals)
        # Each touched part's grip weighs the same in all: four fingers on one handle do not
        # drag the thumb off the other (mean weight 1).
        _, index, counts = np.unique(self.parts, return_inverse=True, return_counts=True)
        weights[:, self.fingers] = len(self.parts) / (len(counts) * counts[index])
        facing = np.zeros((frames, 5))
        facing[:, self.fingers] = self.facing
        return points, normals, weights, facing


def _grip(
    solver: _Solver, key: _Track, k: int, targets: ContactTargets, part_poses: np.ndarray
) -> _Grip:
    """Sequence ``k``'s keyframe grip: its touching pads, each held in its part's frame (poses
    (P, 4, 4))."""
    from cams.hand.model import FINGERS

    pads, normals = solver.pad_frames(key, k)
    fingers = np.array([FINGERS.index(f) for f in targets.fingers])
    poses = part_poses[targets.parts]
    rotations, shifts = poses[:, :3, :3], poses[:, :3, 3]
    local = np.einsum("nji,nj->ni", rotations, pads[0, fingers] - shifts)
    local_normals = np.einsum("nji,nj->ni", rotations, normals[0, fingers])
    facing = np.array([_facing_weight(side) for side in targets.sides])
    return _Grip(fingers, targets.parts, local, local_normals, facing)


@dataclass(frozen=True)
class _Hold:
    """What a sequence's manipulation is refined toward, at its refined frames.

    Attributes:
        ids: (K,) the refined frames, counted from the grasp.
        carried: the keyframe hand carried by the frame it rides with, at those frames.
        key: the keyframe.
        pads, normals, weights, facing: the grip's pad targets (K, 5, 3), the normals the
            pads face against (K, 5, 3), their weights (K, 5) and their facing's (K, 5).
        part_poses: (K, P, 4, 4) the parts' poses.
    """

    ids: np.ndarray
    carried: _Track
    key: _Track
    pads: np.ndarray
    normals: np.ndarray
    weights: np.ndarray
    facing: np.ndarray
    part_poses: np.ndarray

    def sliding(self, n: int) -> np.ndarray:
        """(15,) the joints (MANO order) of fingers whose pad target moved more than
        ``_SLIDING`` in the carried hand's frame from refined frame ``n - 1`` to ``n``."""
        from cams.hand.model import FINGERS

        local = [
            self.carried.rotation[m].T @ (self.pads[m] - self.carried.wrist[m]).T
            for m in (n - 1, n)
        ]
        moved = (np.linalg.norm(local[1] - local[0], axis=0) > _SLIDING) & (self.weights[n] > 0)
        return np.repeat([moved[FINGERS.index(f)] for f in _MANO_FINGER], 3)

    def targets(self, frames: slice) -> dict[str, np.ndarray]:
        """The pad, obstacle and prior targets of the refined frames ``frames``."""
        count = len(self.ids[frames])
        return {
            "pads": self.pads[frames],
            "pad_weights": self.weights[frames],
            "pad_normals": self.normals[frames],
            "pad_normal_weights": self.facing[frames],
            "part_poses": self.part_poses[frames],
            "prior_angles": np.broadcast_to(self.key.angles[0], (count, 15, 3)),
        }


def _follow(solver: _Solver, holds: list[_Hold], steps: int) -> list[_Track]:
    """Track every grip frame by frame: each frame starts from the one before (moved with the
    anchor part) and takes ``steps`` Adam steps toward its pad targets, out of the parts.

    The parts move a few millimetres from one refined frame to the next, so a few small steps
    follow them where one fit of the whole stage from the carried hand would have to move a
    finger centimetres (the other part of a two-part grasp moves relative to the anchor).
    """
    from cams.fitting import FitWeights

    outs = [
        _Track(h.carried.rotation.copy(), h.carried.wrist.copy(), h.carried.angles.copy())
        for h in holds
    ]
    if steps == 0:
        return outs
    weights = FitWeights(
        pad=1e5, pad_normal=5.0, penetration=3e4, pose_prior=0.2, wrist_anchor=10.0
    )
    for n in range(1, len(holds[0].ids)):
        starts = []
        for hold, out in zip(holds, outs, strict=True):
            # Keep the previous frame's correction of the carried wrist and orientation.
            carried = hold.carried
            shift = out.wrist[n - 1] - carried.wrist[n - 1]
            turn = out.rotation[n - 1] @ carried.rotation[n - 1].T
            # A finger whose part moves in the hand's frame goes on as it moved over the last
            # step: started where it was, it would trail a fast-moving part by a step (a
            # scissors ring slipping to its other side). The others start where they were.
            angles = out.angles[n - 1].copy()
            if n >= 2:
                going = hold.sliding(n)
                angles[going] += angles[going] - out.angles[n - 2][going]
                angles = np.clip(angles, solver.lower, solver.upper)
            starts.append(
                _Track(
                    (turn @ carried.rotation[n])[None],
                    (carried.wrist[n] + shift)[None],
                    angles[None],
                )
            )
        targets = _collect(
            {**hold.targets(slice(n, n + 1)), "wrist_reference": hold.carried.wrist[n : n + 1]}
            for hold in holds
        )
        for out, found_track in zip(
            outs, solver.fit(starts, targets, weights, steps, lr=_REFINE_LR), strict=True
        ):
            out.rotation[n], out.wrist[n], out.angles[n] = (
                found_track.rotation[0],
                found_track.wrist[0],
                found_track.angles[0],
            )
    return outs


def _refine_manipulations(
    solver: _Solver,
    carried: list[_Track],
    keys: list[_Track],
    grips: list[_Grip],
    batch: list[_Sequence],
    settings: GeneratorSettings,
    count: int,
) -> list[_Track]:
    """The manipulations refined at ``count`` frames each: first tracked frame by frame, then
    fitted together with the smoothness terms; the corrections spread to every frame."""
    from cams.fitting import FitWeights

    spans = [len(c.wrist) - 1 for c in carried]
    count = min([count] + [span + 1 for span in spans])
    if settings.manipulation_steps == 0 or count < 2:
        return carried
    holds = []
    for track, key, grip, item, span in zip(carried, keys, grips, batch, spans, strict=True):
        ids = _refine_ids(0, span, count)
        poses = item.poses[item.grasp + ids]
        pads, normals, weights, facing = grip.targets(poses)
        holds.append(_Hold(ids, track.frames(ids), key, pads, normals, weights, facing, poses))
    subs = _follow(solver, holds, settings.tracking_steps)
    fixed = np.zeros(count, dtype=bool)
    fixed[0] = True  # the keyframe
    targets = _collect(
        {**hold.targets(slice(None)), "wrist_reference": sub.wrist, "fixed_frames": fixed}
        for hold, sub in zip(holds, subs, strict=True)
    )
    fit_weights = FitWeights(
        pad=1e5, pad_normal=5.0, penetration=3e4, pose_prior=0.2, wrist_anchor=100.0,
        joint_velocity=20.0, joint_acceleration=50.0, self_penetration=_SELF_PENETRATION,
    )  # fmt: skip
    refined = solver.fit(subs, targets, fit_weights, settings.manipulation_steps, lr=_REFINE_LR)
    return [
        _spread_corrections(track, found, hold.ids, settle=False)
        for track, found, hold in zip(carried, refined, holds, strict=True)
    ]


def _assemble_pose(solver: _Solver, track: _Track) -> np.ndarray:
    """(T, 48) MANO axis-angle of a track."""
    from cams.fitting import variables_to_pose

    pose, _ = variables_to_pose(solver.rig, solver.variables([track]))
    return pose[0].detach().double().numpy()


def generate_sequence(
    spec: SequenceSpec,
    settings: GeneratorSettings | None = None,
    modes_folder: str | os.PathLike[str] | None = None,
    mano_dir: str | os.PathLike[str] | None = None,
) -> GeneratedSequence:
    """Generate one demonstration (see the module docstring); :func:`generate_sequences` of
    the one spec."""
    return generate_sequences([spec], settings, modes_folder, mano_dir)[0]


def generate_sequences(
    specs: Sequence[SequenceSpec],
    settings: GeneratorSettings | None = None,
    modes_folder: str | os.PathLike[str] | None = None,
    mano_dir: str | os.PathLike[str] | None = None,
) -> list[GeneratedSequence]:
    """Generate demonstrations of one instance together (see the module docstring).

    Every fit solves the specs side by side, each with its own loss terms. The same batch
    always gives the same bytes; another batch of the same spec gives nearly the same motion,
    not the same bits (the float32 hand's batched sums round differently, and many Adam steps
    over a non-smooth penetration term carry that to a few millimetres), so the dataset always
    makes an instance's sequences as one batch.

    Args:
        specs: what to generate: one or more specs of the same category, instance and hand.
        settings: the generator's settings (the defaults if None).
        modes_folder: a folder of grasp-mode files (``CATEGORY.json``); the built-in modes if
            None.
        mano_dir: where MANO is, for ``hand == "mano"``.

    Returns:
        the sequences, in the order of ``specs``.

    Raises:
        InvalidInputError: no specs, specs of different instances, an unknown category, hand
            kind or mode name.
    """
    settings = settings or GeneratorSettings()
    if not specs:
        raise InvalidInputError("generate_sequences needs at least one spec")
    first = specs[0]
    for spec in specs:
        if (spec.category, spec.instance, spec.hand) != (
            first.category,
            first.instance,
            first.hand,
        ):
            raise InvalidInputError(
                "specs generated together must share category, instance and hand; got "
                f"{first.name} and {spec.name}"
            )
    if first.category not in CATEGORIES:
        raise InvalidInputError(
            f"unknown category {first.category!r}; CAMS knows {sorted(CATEGORIES)}"
        )
    if first.hand not in HAND_KINDS:
        raise InvalidInputError(f"hand must be one of {list(HAND_KINDS)}, got {first.hand!r}")
    folder = None if modes_folder is None else os.fspath(modes_folder)
    every_mode = load_grasp_modes(first.category, folder)
    modes = [_mode(spec.category, spec.mode, every_mode) for spec in specs]
    with _one_torch_thread():
        return _generate(
            list(specs),
            settings,
            modes,
            every_mode,
            None if mano_dir is None else os.fspath(mano_dir),
        )


@dataclass(frozen=True)
class _Sequence:
    """One sequence of a batch: its spec, its draws and the object's motion.

    Attributes:
        spec: the spec.
        mode: its grasp mode.
        rng: its generator (the approach's draws are still to come).
        trajectory: the object's motion (stage timing jittered).
        shape: the hand's shape coefficients.
        targets: the mode's contacts matched onto the instance.
        thickness: (5,) each finger's thickness at its pad, for this hand's size (metres).
        grasp: the grasp frame (the end of the approach).
        anchor: the part the hand rides with.
    """

    spec: SequenceSpec
    mode: GraspMode
    rng: np.random.Generator
    trajectory: ObjectTrajectory
    shape: np.ndarray
    targets: ContactTargets
    thickness: np.ndarray
    grasp: int
    anchor: int

    @property
    def poses(self) -> np.ndarray:
        """(T, P, 4, 4) the parts' poses per frame."""
        return self.trajectory.part_poses


def _draw(
    spec: SequenceSpec,
    mode: GraspMode,
    obj: ArticulatedObject,
    rig: Any,
    settings: GeneratorSettings,
    mano_dir: str | None,
) -> _Sequence:
    """A sequence's draws, in a fixed order from its own generator: timing, hand, contacts."""
    rng = _rng(spec)
    goals = _goals_with_timing(obj, rng, settings.timing_jitter)
    trajectory = object_trajectory(obj, goals)
    shape = _hand_shape(spec.hand, rig, rng, settings.hand_scale_jitter)
    targets = instantiate(mode, obj, rng)
    # The shape scales the built-in hand (1 unit: 10 %); MANO's fingers keep their thickness.
    scale = 1.0 + 0.1 * float(shape[0]) if spec.hand == "builtin" else 1.0
    thickness = scale * _finger_thickness(spec.hand, mano_dir)
    grasp = int(trajectory.stage_boundaries[1])
    anchor = obj.part_names.index(mode.anchor)
    return _Sequence(spec, mode, rng, trajectory, shape, targets, thickness, grasp, anchor)


def _generate(
    specs: list[SequenceSpec],
    settings: GeneratorSettings,
    modes: list[GraspMode],
    every_mode: tuple[GraspMode, ...],
    mano_dir: str | None,
) -> list[GeneratedSequence]:
    first = specs[0]
    obj = generate(first.category, first.instance)
    rig = _rig(first.hand, mano_dir)
    batch = [
        _draw(spec, mode, obj, rig, settings, mano_dir)
        for spec, mode in zip(specs, modes, strict=True)
    ]
    solver = _Solver(rig, [item.shape for item in batch], obj)
    approach_count, manipulation_count = _refine_counts(first.category, settings.stride)

    keys = _solve_keyframes(solver, batch, list(range(len(batch))), settings.keyframe_steps)
    # Every sequence of the instance starts in the same stance; the objects' start state is the
    # same whatever the timing.
    reach = reach_frame(every_mode, obj, batch[0].poses[0])
    plans = []
    for item, key in zip(batch, keys, strict=True):
        # The hand comes from behind its palm: the side opposite the one the palm faces.
        behind_palm = -(item.poses[item.grasp, item.anchor, :3, :3] @ item.mode.palm_normal)
        plans.append(_plan_approach(key, behind_palm, reach, item.grasp + 1, item.rng))
    approaches = _refine_approaches(solver, plans, batch, settings.approach_steps, approach_count)
    carried, grips = [], []
    for k, (item, key) in enumerate(zip(batch, keys, strict=True)):
        riding = _riding_poses(obj, item)
        carried.append(_carry(key, riding @ np.linalg.inv(riding[0])))
        grips.append(_grip(solver, key, k, item.targets, item.poses[item.grasp]))
    manipulations = _refine_manipulations(
        solver, carried, keys, grips, batch, settings, manipulation_count
    )
    out = []
    for item, approach, manipulation in zip(batch, approaches, manipulations, strict=True):
        track = _Track(
            np.concatenate([approach.rotation, manipulation.rotation[1:]]),
            np.concatenate([approach.wrist, manipulation.wrist[1:]]),
            np.concatenate([approach.angles, manipulation.angles[1:]]),
        )
        trajectory = item.trajectory
        motion = Motion(
            hand=HandSpec(item.spec.hand, "right", item.shape),
            hand_pose=_assemble_pose(solver, track),
            wrist=track.wrist,
            object=obj,
            part_poses=trajectory.part_poses,
            joint_values=trajectory.joint_values,
            joint_names=trajectory.joint_names,
            stage_boundaries=trajectory.stage_boundaries,
            stage_names=trajectory.stage_names,
            method=METHOD,
            seed=item.spec.seed,
            cams_version=__version__,
        )
        out.append(GeneratedSequence(motion, item.targets, item.grasp))
    return out
