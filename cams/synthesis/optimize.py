"""The synthesizer's two fits, on :mod:`cams.fitting` (the dataset generator's fitting layer).

**Start.** Frame 0 is the start hand H0 and stays fixed. At every frame where two fingers have
a target, the relaxed hand is placed rigidly (Kabsch) onto the joints its targets imply (the
tip, and along each decoded direction the DIP, PIP, MCP and wrist at the relaxed hand's
distances); between H0 and the first such frame the wrist follows a minimum-jerk path and the
rotation the geodesic. The released code starts every frame at H0 and needs 2,000 Adam steps
to travel; from here a few hundred do.

**Stage 1** (the finger embeddings): per frame, finger and part, the tip target
``R (c + offset) + t`` and the four direction targets, from the embedding relative to the
stage's start target and from the one relative to its end target, blended ``(1 - tau, tau)``
where both targets exist (1 for the one that does), gated by ``f_n >= 0.5``; fingers near two
parts take the weighted mean. The released weights (:meth:`FitWeights.stage1`).

**Stage 2** (contact and penetration): where ``f_c >= 0.8`` and the finger has a target (the
stage start's in the first half of the stage if it has one, else the end's), its tip segment
is drawn to the target's patch (the released 2 mm Gaussian attraction); every hand vertex is
pushed out of the parts and the table along the engine's signed distance; the wrist is kept
near stage 1's, the joints smooth; in rounds of rising smoothness, as released. CAMS- (the
paper's ablation without the contact-aware optimisation) stops after stage 1: the released
stage 2 is one attraction term for contact and de-penetration, so the ablation has neither.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from cams.errors import InvalidInputError
from cams.objects.model import ArticulatedObject
from cams.synthesis.plan import Plan

if TYPE_CHECKING:
    from cams.fitting import HandRig

__all__ = [
    "SynthesisSettings",
    "Track",
    "contact_targets",
    "finger_targets",
    "refine_penetration",
    "synthesize_hand",
]

#: Stage 1 gates a finger's targets with f_n at this probability (the released 0.5).
NEAR_GATE = 0.5
#: Stage 2 draws a finger to its patch from this f_c probability on (the released 0.8).
CONTACT_GATE = 0.8
#: The baselines' "w/ opt" keeps the wrist and the fingertips (m^-2) and the finger angles
#: (rad^-2) near the baseline's own: 1 cm off costs what one vertex 1.8 mm deep does at the
#: default penetration weight.
REFINE_ANCHOR, REFINE_POSE_ANCHOR = 100.0, 1.0
#: ... at a fifth of stage 2's learning rate: its steps (1 cm a step for the wrist) overshoot
#: millimetre push-outs when no contact term holds the fingers.
REFINE_LR_SCALE = 0.2


@dataclass(frozen=True)
class SynthesisSettings:
    """How hard the synthesizer works, and its stage-2 weights beyond the released ones.

    Attributes:
        stage1_steps: Adam steps of stage 1 (the released code: 2,000 from H0 everywhere).
        stage1_lr: its learning rate (the released 0.05).
        stage2_rounds: the smoothness coefficient of each stage-2 round (none: stage 1 alone,
            CAMS-; released:
            1, 1, 10, 10, 500, 500, with 500 steps each; with 60 steps a round and the
            released contact weight the hand stays 2-4 mm off its contacts, and Art falls to
            0.3-0.8 on the test instances).
        stage2_steps: Adam steps per round (released: 500).
        stage2_lr: its learning rate (the released 0.01).
        penetration: weight of the signed-distance push-out (m^-2).
        self_penetration: weight of the fingers kept out of each other and the palm (m^-2).
        contact: weight of the patch attraction (the released 80 takes 3,000 steps to bring
            the fingers onto their patches).
    """

    stage1_steps: int = 200
    stage1_lr: float = 0.05
    stage2_rounds: tuple[float, ...] = (1.0, 3.0, 10.0)
    stage2_steps: int = 60
    stage2_lr: float = 0.01
    penetration: float = 3000.0
    self_penetration: float = 1e5
    contact: float = 1000.0

    def __post_init__(self) -> None:
        for name in ("stage1_steps", "stage2_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise InvalidInputError(f"{name} must be a whole number >= 0, got {value!r}")
        for name in ("stage1_lr", "stage2_lr"):
            if not getattr(self, name) > 0:
                raise InvalidInputError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if not all(s >= 0 for s in self.stage2_rounds):
            raise InvalidInputError("stage2_rounds must be smoothness coefficients >= 0")

    def scaled(self, effort: float) -> SynthesisSettings:
        """These settings with every fit's steps times ``effort`` (at least one step each)."""
        if not 0 < effort <= 4:
            raise InvalidInputError(f"effort must lie in (0, 4], got {effort!r}")
        return replace(
            self,
            stage1_steps=max(1, round(self.stage1_steps * effort)),
            stage2_steps=max(1, round(self.stage2_steps * effort)),
        )


@dataclass
class Track:
    """A hand sequence in the fits' variables.

    Attributes:
        rotation: (F, 3, 3) global rotation matrices.
        wrist: (F, 3) world position of joint 0, metres.
        angles: (F, 15, 3) anatomical finger angles, radians.
    """

    rotation: np.ndarray
    wrist: np.ndarray
    angles: np.ndarray


def finger_targets(plan: Plan, part_poses: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stage 1's targets: (F, 5, 3) world tips, (F, 5, 4, 3) unit directions (tip to DIP,
    PIP, MCP, wrist) and (F, 5) weights in [0, 1] (module docstring)."""
    from cams.representation import decode_fingers

    frames, parts = part_poses.shape[:2]
    stage, tau = plan.stage, plan.tau[:, None]
    tips = np.zeros((frames, 5, 3))
    directions = np.zeros((frames, 5, 4, 3))
    total = np.zeros((frames, 5))
    for k in range(parts):
        at_start = plan.flags[stage, k]  # (F, 5)
        at_end = plan.flags[stage + 1, k]
        both = at_start & at_end
        w_start = np.where(both, 1.0 - tau, at_start.astype(float))
        w_end = np.where(both, tau, at_end.astype(float))
        gate = plan.near[:, k] >= NEAR_GATE
        for weight, embedding, targets in (
            (w_start, plan.start[:, k], plan.points[stage, k]),
            (w_end, plan.end[:, k], plan.points[stage + 1, k]),
        ):
            w = weight * gate
            tip, direction = decode_fingers(embedding, targets, part_poses[:, k])
            tips += w[..., None] * tip
            directions += w[..., None, None] * direction
            total += w
    held = total > 0
    tips[held] /= total[held][:, None]
    norm = np.linalg.norm(directions, axis=-1, keepdims=True)
    directions = np.where(norm > 1e-9, directions / np.maximum(norm, 1e-9), 0.0)
    return tips, directions, np.minimum(total, 1.0)


def contact_targets(
    plan: Plan, part_poses: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Stage 2's patches in the world: (F, 5, K, 3) points, (F, 5, K) validity, (F, 5, 3)
    normals and (F, 5) weights (1 where the finger is drawn, module docstring); a finger in
    contact with two parts is drawn to the one with the larger f_c."""
    frames, parts = part_poses.shape[:2]
    k_points = plan.patch_points.shape[-2]
    points = np.zeros((frames, 5, k_points, 3))
    valid = np.zeros((frames, 5, k_points), dtype=bool)
    normals = np.zeros((frames, 5, 3))
    weights = np.zeros((frames, 5))
    best = np.full((frames, 5), CONTACT_GATE)
    stage = plan.stage
    first_half = plan.tau < 0.5
    for k in range(parts):
        at_start, at_end = plan.flags[stage, k], plan.flags[stage + 1, k]
        use_start = at_start & (first_half[:, None] | ~at_end)
        which = np.where(use_start, stage[:, None], stage[:, None] + 1)  # (F, 5) transition
        has = at_start | at_end
        chosen = has & (plan.contact[:, k] >= best)
        rows, fingers = np.nonzero(chosen)
        if len(rows) == 0:
            continue
        j = which[rows, fingers]
        rotation = part_poses[rows, k, :3, :3]
        shift = part_poses[rows, k, :3, 3]
        local = plan.patch_points[j, k, fingers]  # (N, K, 3)
        points[rows, fingers] = np.einsum("nij,nkj->nki", rotation, local) + shift[:, None]
        valid[rows, fingers] = plan.patch_valid[j, k, fingers]
        normals[rows, fingers] = np.einsum("nij,nj->ni", rotation, plan.normals[j, k, fingers])
        weights[rows, fingers] = 1.0
        best[rows, fingers] = plan.contact[rows, k, fingers]
    return points, valid, normals, weights


def _relaxed_joints(rig: HandRig) -> np.ndarray:
    """(21, 3) the relaxed hand's joints, no global rotation, wrist at the origin."""
    import torch

    from cams.fitting import relaxed_angles

    dtype = rig.model.v_template.dtype
    with torch.no_grad():
        out = rig.pose(
            rig.rest(),
            torch.eye(3, dtype=dtype)[None],
            relaxed_angles(dtype)[None],
            torch.zeros(1, 3, dtype=dtype),
            rig.tip_ids[:0],
        )
    return out.joints[0].double().numpy()


def _start_track(
    rig: HandRig, start: Track, tips: np.ndarray, directions: np.ndarray, weights: np.ndarray
) -> Track:
    """The fits' starting track (module docstring: Start)."""
    from cams.dataset.sequence import minimum_jerk
    from cams.fitting import relaxed_angles
    from cams.rotations import fit_rigid, interpolate_rotation

    frames = len(tips)
    rest = _relaxed_joints(rig)
    relaxed = relaxed_angles().double().numpy()
    placed = np.zeros(frames, dtype=bool)
    rotation = np.repeat(start.rotation[:1], frames, axis=0)
    wrist = np.repeat(start.wrist[:1], frames, axis=0)
    for i in range(1, frames):
        fingers = np.flatnonzero(weights[i] > 0.25)
        if len(fingers) < 2:  # one finger's joints leave the turn about its axis open
            continue
        source, target = [], []
        for f in fingers.tolist():
            tip = 4 + 4 * f
            chain = np.array([3 + 4 * f, 2 + 4 * f, 1 + 4 * f, 0])
            lengths = np.linalg.norm(rest[chain] - rest[tip], axis=-1)
            source += [rest[tip], *rest[chain]]
            target += [tips[i, f], *(tips[i, f] + lengths[:, None] * directions[i, f])]
        turn, shift = fit_rigid(np.array(source), np.array(target))
        rotation[i], wrist[i] = turn, shift  # the rest wrist is the origin
        placed[i] = True
    angles = np.repeat(relaxed[None], frames, axis=0)
    if not placed.any():
        return Track(rotation, wrist, np.repeat(start.angles[:1], frames, axis=0))
    ids = np.flatnonzero(placed)
    first = int(ids[0])
    # Between placed frames (a finger's gate flickering), the wrist and rotation in between.
    for a, b in itertools.pairwise(ids):
        for i in range(a + 1, b):
            w = (i - a) / (b - a)
            wrist[i] = (1 - w) * wrist[a] + w * wrist[b]
            rotation[i] = interpolate_rotation(rotation[a], rotation[b], w)
    wrist[ids[-1] + 1 :], rotation[ids[-1] + 1 :] = wrist[ids[-1]], rotation[ids[-1]]
    s = minimum_jerk(np.arange(first + 1) / max(first, 1))
    for i in range(first):
        wrist[i] = (1 - s[i]) * start.wrist[0] + s[i] * wrist[first]
        rotation[i] = interpolate_rotation(start.rotation[0], rotation[first], float(s[i]))
        angles[i] = (1 - s[i]) * start.angles[0] + s[i] * relaxed
    rotation[0], wrist[0], angles[0] = start.rotation[0], start.wrist[0], start.angles[0]
    return Track(rotation, wrist, angles)


def _variables(rig: HandRig, track: Track) -> Any:
    from cams.fitting import track_variables

    return track_variables(rig, track.rotation[None], track.wrist[None], track.angles[None])


def synthesize_hand(
    rig: HandRig,
    obj: ArticulatedObject,
    part_poses: np.ndarray,
    plan: Plan,
    start: Track,
    settings: SynthesisSettings,
    progress: Any = None,
) -> tuple[np.ndarray, np.ndarray, dict[str, dict[str, float]]]:
    """The hand's motion for one plan: stage 1 then stage 2 (module docstring).

    Args:
        rig: the hand's rig.
        obj: the object; ``part_poses`` (F, P, 4, 4) its motion.
        plan: the planner's sample, matched onto ``obj``.
        start: the start hand H0 as a one-frame :class:`Track`.
        settings: steps, rates and weights.
        progress: called as ``progress(done, total)`` over all Adam steps.

    Returns:
        (F, 48) MANO axis-angle poses, (F, 3) wrist positions, and each stage's final loss
        terms (``{"stage1": {...}, "stage2": {...}}``).
    """
    import torch

    from cams.fitting import FitTargets, FitWeights, fit, variables_to_pose

    frames = len(part_poses)
    tips, directions, weights = finger_targets(plan, part_poses)
    initial = _start_track(rig, start, tips, directions, weights)
    fixed = _start_held(frames)
    total = settings.stage1_steps + settings.stage2_steps * len(settings.stage2_rounds)
    done = [0]

    def report(step: int, steps: int) -> None:
        if progress is not None:
            progress(done[0] + step, total)

    with torch.no_grad():
        variables = _variables(rig, initial)
    first = fit(
        rig,
        variables,
        FitTargets(
            tips=tips[None],
            tip_weights=weights[None],
            directions=directions[None],
            direction_weights=weights[None],
            fixed_frames=fixed,
        ),
        FitWeights.stage1(),
        steps=settings.stage1_steps,
        lr=settings.stage1_lr,
        progress=report,
    )
    done[0] += settings.stage1_steps
    points, valid, normals, contact = contact_targets(plan, part_poses)
    patches = {
        "patch_points": points[None],
        "patch_valid": valid[None],
        "patch_normals": normals[None],
        "patch_weights": contact[None],
    }
    current, losses = _stage2(
        rig, obj, part_poses, first, patches, settings, bool(contact.any()), report, done
    )
    pose, wrist = variables_to_pose(rig, current.variables)
    return (
        pose[0].double().numpy(),
        wrist[0].detach().double().numpy(),
        {"stage1": first.losses, "stage2": losses},
    )


def _start_held(frames: int) -> np.ndarray:
    """(1, frames) bool: the fits hold frame 0, the given start hand."""
    fixed = np.zeros((1, frames), dtype=bool)
    fixed[0, 0] = True
    return fixed


def _scene(obj: ArticulatedObject, part_poses: np.ndarray) -> dict[str, Any]:
    """What stage 2 and the baselines' refine push the hand out of, with frame 0 held: the
    parts and the table, in :class:`~cams.fitting.FitTargets`' fields."""
    from cams.fitting.table import table_mesh

    frames = len(part_poses)
    table = np.broadcast_to(np.eye(4), (frames, 1, 4, 4))
    return {
        "meshes": [*obj.engine_meshes(), table_mesh()],
        "part_poses": np.concatenate([part_poses, table], axis=1)[None],
        "fixed_frames": _start_held(frames),
    }


def _stage2(
    rig: HandRig,
    obj: ArticulatedObject,
    part_poses: np.ndarray,
    start: Any,
    patches: dict[str, Any],
    settings: SynthesisSettings,
    contact: bool,
    report: Any,
    done: list[int],
) -> tuple[Any, dict[str, float]]:
    """Stage 2's rounds from the fit result ``start``: the patches' attraction (where
    ``contact``), the push-out of the parts and the table, the wrist kept near ``start``'s."""
    from cams.fitting import FitTargets, FitWeights, fit

    targets = FitTargets(
        **patches,
        **_scene(obj, part_poses),
        wrist_reference=start.wrist.detach().double().numpy(),
    )
    current, losses = start, {}
    for smoothness in settings.stage2_rounds:
        weights = replace(
            FitWeights.stage2(smoothness),
            segment=settings.contact if contact else 0.0,
            penetration=settings.penetration,
            self_penetration=settings.self_penetration,
        )
        current = fit(
            rig,
            current.variables,
            targets,
            weights,
            steps=settings.stage2_steps,
            lr=settings.stage2_lr,
            progress=report,
        )
        done[0] += settings.stage2_steps
        losses = current.losses
    return current, losses


def refine_penetration(
    rig: HandRig,
    obj: ArticulatedObject,
    part_poses: np.ndarray,
    track: Track,
    settings: SynthesisSettings,
    progress: Any = None,
) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """The baselines' "w/ opt": the hand ``track`` de-penetrated with stage 2's penetration
    term (the parts and the table), without contact targets, as in the paper, for stage 2's
    step budget (frame 0 kept).

    Stage 2's joint-velocity term is left out with the contact term: alone, it drags the hand
    back toward H0 (the approach's own speed is penalised) and off its contacts (the wrist 3-8
    cm from the input, Mov 0.39-0.49 on laptop 392026), which is not a de-penetration. Instead
    the hand is anchored to the input: its wrist, its fingertips (which hold the global
    rotation: Adam turns an unanchored one under the faintest push) and its finger angles;
    stage 2's joint-acceleration term stays (without it single frames jump 5 cm), and the
    steps are a fifth of stage 2's (:data:`REFINE_LR_SCALE`).

    Returns:
        (F, 48) poses, (F, 3) wrists and the final loss terms.
    """
    import torch

    from cams.fitting import FitTargets, FitWeights, fit, variables_to_pose

    dtype = rig.model.v_template.dtype
    with torch.no_grad():
        tips = rig.pose(
            rig.rest(),
            torch.as_tensor(track.rotation, dtype=dtype),
            torch.as_tensor(track.angles, dtype=dtype),
            torch.as_tensor(track.wrist, dtype=dtype),
            rig.tip_ids,
        ).vertices
    targets = FitTargets(
        tips=tips.double().numpy()[None],
        **_scene(obj, part_poses),
        wrist_reference=track.wrist[None],
        prior_angles=track.angles[None],
    )
    weights = FitWeights(
        penetration=settings.penetration,
        wrist_anchor=REFINE_ANCHOR,
        tip=REFINE_ANCHOR,
        pose_prior=REFINE_POSE_ANCHOR,
        joint_acceleration=FitWeights.stage2().joint_acceleration,
    )
    steps = settings.stage2_steps * len(settings.stage2_rounds)
    result = fit(
        rig, _variables(rig, track), targets, weights, steps=steps,
        lr=settings.stage2_lr * REFINE_LR_SCALE, progress=progress,
    )  # fmt: skip
    pose, wrist = variables_to_pose(rig, result.variables)
    return pose[0].detach().double().numpy(), wrist[0].detach().double().numpy(), result.losses
