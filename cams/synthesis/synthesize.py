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

__all__ = ["METHODS", "Synthesis", "synthesize", "synthesize_methods"]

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
        seed: seeds the planner's (or the GraspTTA-style network's) draws.
        method: "cams"; "cams-" (the paper's ablation without the contact-aware
            optimisation: stage 1 alone. The released code's stage 2, FitContact, does contact
            and de-penetration in one attraction term, so the ablation drops both);
            "grasptta", "manipnet" (:mod:`cams.baselines`; the ManipNet-style fingers ride on
            CAMS's wrists) and their "-opt" variants (then stage 2 with the penetration term
            only).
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
        ModelFileError: no planner (or baseline) for the category, or one of another
            category, version or hand model.
    """
    baselines = {} if baseline is None else {method.removesuffix("-opt"): baseline}
    return synthesize_methods(
        obj, goals, start, methods=(method,), samples=samples, seed=seed, planner=planner,
        baselines=baselines, hand=hand, mano_dir=mano_dir, settings=settings, threads=threads,
        progress=progress,
    )[method]  # fmt: skip


def synthesize_methods(
    obj: ArticulatedObject,
    goals: GoalSequence,
    start: StartHand | None = None,
    *,
    methods: tuple[str, ...],
    samples: int = 1,
    seed: int = 0,
    planner: str | os.PathLike[str] | None = None,
    baselines: dict[str, str | os.PathLike[str]] | None = None,
    hand: str = "builtin",
    mano_dir: str | os.PathLike[str] | None = None,
    settings: SynthesisSettings | None = None,
    threads: int | None = None,
    progress: SynthesisProgress | None = None,
    timings: dict[str, float] | None = None,
) -> dict[str, list[Synthesis]]:
    """:func:`synthesize` for several methods at once, sharing what they share: the planner's
    samples (CAMS and CAMS-), CAMS's motions (the ManipNet-style wrists) and each baseline's
    output (its "-opt" variant refines it). Each method's motions equal those
    :func:`synthesize` gives it alone. ``baselines``: "grasptta" / "manipnet" -> checkpoint.
    ``timings``, if given, receives the seconds of each piece of work: "plans", each method's
    own (a "-opt" variant's: its refine alone; "manipnet": its roll-out on CAMS's wrists)."""
    import time

    from cams.baselines.run import finish_hands, grasptta_tracks, manipnet_tracks
    from cams.fitting import shared_rig
    from cams.objects.generators import generate
    from cams.objects.trajectory import object_trajectory
    from cams.planner.checkpoint import load_planner

    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise InvalidInputError(
            f"unknown method {(unknown or [''])[0]!r}; choose one of {', '.join(METHODS)}"
        )
    if hand not in ("builtin", "mano"):
        raise InvalidInputError(f"unknown hand model {hand!r}; choose builtin or mano")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise InvalidInputError(f"samples must be a whole number >= 1, got {samples!r}")
    settings = settings or SynthesisSettings()
    baselines = baselines or {}
    hand_name = f"{hand} right"
    wanted = set(methods)
    needs_cams = bool(wanted & {"cams", "manipnet", "manipnet-opt"})
    if needs_cams or "cams-" in wanted:
        model, _ = load_planner(planner, category=obj.category, hand=hand_name)
    # The planner's canonical spaces are those of the procedural instances' part frames (a
    # URDF's may stand another way): turn the frames to theirs; the object moves the same.
    obj = obj.aligned_to_rest(generate(obj.category, 0))
    trajectory = object_trajectory(obj, goals)
    poses, bounds = trajectory.part_poses, trajectory.stage_boundaries
    if start is None:
        start = default_start_hand(obj, poses[0])
    rig = shared_rig(hand, mano_dir)
    h0 = _start_track(start)
    hands: dict[str, list[Any]] = {}
    sampled: list[Plan] = []
    clock = {} if timings is None else timings
    started = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal started
        now = time.perf_counter()
        clock[name] = clock.get(name, 0.0) + now - started
        started = now

    with _torch_threads(threads):
        if needs_cams or "cams-" in wanted:
            sampled = sample_plans(
                model, obj, poses, bounds, start.pose, start.wrist, samples, seed
            )
            lap("plans")
        runs = [("cams", settings.stage2_rounds)] if needs_cams else []
        runs += [("cams-", ())] if "cams-" in wanted else []
        for name, rounds in runs:
            fits = replace(settings, stage2_rounds=rounds)
            hands[name] = [
                synthesize_hand(rig, obj, poses, plan, h0, fits, _sample_progress(progress, b))
                for b, plan in enumerate(sampled)
            ]
            lap(name)
        for name in ("grasptta", "manipnet"):
            if not wanted & {name, f"{name}-opt"}:
                continue
            checkpoint = baselines.get(name)
            if name == "grasptta":
                tracks = grasptta_tracks(
                    rig, obj, poses, bounds, h0, samples, seed, checkpoint, hand_name
                )
            else:
                wrists = [(pose, wrist) for pose, wrist, _ in hands["cams"]]
                tracks = manipnet_tracks(rig, obj, poses, wrists, h0, seed, checkpoint, hand_name)
            lap(name)
            for variant, refine in ((name, False), (f"{name}-opt", True)):
                if variant not in wanted:
                    continue
                hands[variant] = [
                    finish_hands(
                        rig,
                        obj,
                        poses,
                        track,
                        losses,
                        refine,
                        settings,
                        _sample_progress(progress, b),
                    )
                    for b, (track, losses) in enumerate(tracks)
                ]
                lap(variant)
        out: dict[str, list[Synthesis]] = {}
        for method in methods:
            out[method] = []
            for b, (pose, wrist, losses) in enumerate(hands[method]):
                motion = Motion(
                    hand=HandSpec(hand, "right", np.zeros(rig.model.num_betas)),
                    hand_pose=pose,
                    wrist=wrist,
                    object=obj,
                    part_poses=poses,
                    joint_values=trajectory.joint_values,
                    joint_names=trajectory.joint_names,
                    stage_boundaries=bounds,
                    stage_names=trajectory.stage_names,
                    method=method,
                    seed=seed + b,
                    cams_version=__version__,
                )
                plan = sampled[b] if sampled and not method.startswith("grasptta") else None
                out[method].append(Synthesis(motion, plan, losses))
    return out


def _sample_progress(progress: SynthesisProgress | None, sample: int) -> Any:
    """``progress`` for one sample, as the fits call it (``report(done, total)``)."""
    if progress is None:
        return None

    def report(done: int, total: int) -> None:
        progress(sample, done, total)

    return report
