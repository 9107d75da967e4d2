"""Synthesis of one manipulation: object, goals and start hand in, motions out.

``synthesize`` runs the pipeline of the paper: the object's trajectory through the goals
(:func:`cams.objects.object_trajectory`), ``samples`` prior samples of the category's planner
matched onto the object (:mod:`cams.synthesis.plan`), and per sample the two fits
(:mod:`cams.synthesis.optimize`). Every random choice comes from ``seed``: the same inputs and
seed give the same motions.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from cams import __version__
from cams.errors import InvalidInputError
from cams.motion import HandSpec, Motion
from cams.objects.goals import GoalSequence
from cams.objects.model import ArticulatedObject
from cams.synthesis.optimize import SynthesisSettings, Track, synthesize_hand
from cams.synthesis.plan import Plan, sample_plans
from cams.synthesis.start import StartHand, default_start_hand, finger_angles

__all__ = ["METHODS", "Synthesis", "synthesize"]

#: The methods ``synthesize`` runs: CAMS, CAMS- (stage 1 alone), and the paper's baselines
#: (:mod:`cams.baselines`), each also followed by the penetration-only optimisation ("-opt").
METHODS = ("cams", "cams-", "grasptta", "grasptta-opt", "manipnet", "manipnet-opt")

#: ``progress(sample, done_steps, total_steps)``.
SynthesisProgress = Callable[[int, int, int], None]


@dataclass(frozen=True)
class Synthesis:
    """One synthesized sample.

    Attributes:
        motion: the motion (hand, object, trajectory), in the scorer's format.
        plan: the planner's sample it was fitted to (None for the GraspTTA-style baseline,
            which has no planner).
        losses: each stage's final loss terms.
    """

    motion: Motion
    plan: Plan | None
    losses: dict[str, dict[str, float]]


@contextlib.contextmanager
def _torch_threads(count: int | None) -> Iterator[None]:
    import torch

    before = torch.get_num_threads()
    if count is not None:
        torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _start_track(start: StartHand) -> Track:
    from cams.rotations import axis_angle_to_matrix

    rotation = axis_angle_to_matrix(start.pose[:3])[None]
    return Track(rotation, start.wrist[None].copy(), finger_angles(start.pose)[None])


def synthesize(
    obj: ArticulatedObject,
    goals: GoalSequence,
    start: StartHand | None = None,
    *,
    samples: int = 1,
    seed: int = 0,
    method: str = "cams",
    planner: str | os.PathLike[str] | None = None,
    baseline: str | os.PathLike[str] | None = None,
    hand: str = "builtin",
    mano_dir: str | os.PathLike[str] | None = None,
    settings: SynthesisSettings | None = None,
    threads: int | None = None,
    progress: SynthesisProgress | None = None,
) -> list[Synthesis]:
    """Synthesize ``samples`` hand motions that take ``obj`` through ``goals``.

    Args:
        obj: the object (a procedural instance, a URDF, a mesh).
        goals: its goal sequence (:func:`cams.objects.load_goals`).
        start: the start hand H0; :func:`~cams.synthesis.default_start_hand` if None.
        samples: how many prior samples (each gives one motion).
        seed: seeds the planner's draws.
        method: "cams"; "cams-" (the paper's ablation without the contact-aware
            optimisation: stage 1 alone. The released code's stage 2, FitContact, does contact
            and de-penetration in one attraction term, so the ablation drops both);
            "grasptta", "manipnet" (:mod:`cams.baselines`; ManipNet-style rides on CAMS's
            wrists) and their "-opt" variants (then stage 2 with the penetration term only).
        planner: a checkpoint (``.pt`` or ``.json``); the package's one for the category if None.
        baseline: the baseline's checkpoint (card or weights); the package's if None.
        hand: "builtin" or "mano" (which needs MANO's model file, ``mano_dir``).
        mano_dir: where MANO's model file is (else ``CAMS_MANO_DIR``).
        settings: the fits' steps and weights.
        threads: torch threads while it runs (None: torch's default).
        progress: called as ``progress(sample, done, total)`` over each sample's Adam steps.

    Raises:
        InvalidInputError: an unknown method or hand, no samples, or a planner that does not
            fit the goals.
        ModelFileError: no planner for the category, or one of another category, version or
            hand model.
    """
    from cams.fitting import shared_rig
    from cams.objects.trajectory import object_trajectory
    from cams.planner.checkpoint import load_planner

    if method not in METHODS:
        raise InvalidInputError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    if hand not in ("builtin", "mano"):
        raise InvalidInputError(f"unknown hand model {hand!r}; choose builtin or mano")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise InvalidInputError(f"samples must be a whole number >= 1, got {samples!r}")
    settings = settings or SynthesisSettings()
    if method == "cams-":
        settings = replace(settings, stage2_rounds=())
    # The canonical spaces are those of the procedural instances' part frames (a URDF's may
    # stand another way): turn the frames to theirs; the object moves the same.
    from cams.objects.generators import generate

    obj = obj.aligned_to_rest(generate(obj.category, 0))
    trajectory = object_trajectory(obj, goals)
    poses = trajectory.part_poses
    if start is None:
        start = default_start_hand(obj, poses[0])
    rig = shared_rig(hand, mano_dir)
    hand_name = f"{hand} right"
    with _torch_threads(threads):
        if method.startswith("grasptta"):
            from cams.baselines.run import grasptta_hands

            hands = grasptta_hands(
                rig, obj, poses, trajectory.stage_boundaries, _start_track(start), samples,
                seed, method.endswith("-opt"), settings, baseline, hand_name, progress,
            )  # fmt: skip
            plans: list[Plan | None] = [None] * samples
        else:
            model, _ = load_planner(planner, category=obj.category, hand=hand_name)
            sampled = sample_plans(
                model,
                obj,
                poses,
                trajectory.stage_boundaries,
                start.pose,
                start.wrist,
                samples,
                seed,
            )
            hands = []
            for b, plan in enumerate(sampled):
                report: Any = None
                if progress is not None:

                    def report(done: int, total: int, b: int = b) -> None:
                        progress(b, done, total)

                hands.append(
                    synthesize_hand(rig, obj, poses, plan, _start_track(start), settings, report)
                )
            plans = list(sampled)
            if method.startswith("manipnet"):
                from cams.baselines.run import manipnet_hands

                hands = manipnet_hands(
                    rig, obj, poses, [(p, w) for p, w, _ in hands], _start_track(start), seed,
                    method.endswith("-opt"), settings, baseline, hand_name, progress,
                )  # fmt: skip
        out = []
        for b, ((pose, wrist, losses), plan) in enumerate(zip(hands, plans, strict=True)):
            motion = Motion(
                hand=HandSpec(hand, "right", np.zeros(rig.model.num_betas)),
                hand_pose=pose,
                wrist=wrist,
                object=obj,
                part_poses=poses,
                joint_values=trajectory.joint_values,
                joint_names=trajectory.joint_names,
                stage_boundaries=trajectory.stage_boundaries,
                stage_names=trajectory.stage_names,
                method=method,
                seed=seed + b,
                cams_version=__version__,
            )
            out.append(Synthesis(motion, plan, losses))
    return out
