"""From the planner's samples to targets on the real object, frame by frame.

A :class:`Plan` is one prior sample of the CAMS-CVAE for one object, goal sequence and start
hand: its contact targets matched onto the object's surface (the engine's position-plus-normal
projection: the nearest surface point among the faces within 45 degrees of the predicted
normal), each target's contact patch (surface samples within ``PATCH_RADIUS`` whose normals
agree with it, the released code's patch without its coarse-mesh vertices), and the
continuous-time branch decoded at every frame of every stage.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from cams.constants import CONTACT_NORMAL_ANGLE
from cams.errors import InvalidInputError
from cams.objects.model import ArticulatedObject

if TYPE_CHECKING:
    from cams.planner.model import CamsCvae

__all__ = ["PATCH_POINTS", "PATCH_RADIUS", "Plan", "frame_stages", "sample_plans"]

#: A contact patch holds the surface samples within this distance (metres) of its target.
PATCH_RADIUS = 0.02
#: At most this many points per patch (the nearest), so that every patch has one shape.
PATCH_POINTS = 48
#: Surface samples per part from which the patches are cut (about 1 per 4 mm^2 on a laptop).
_PATCH_SAMPLES = 30_000


@dataclass(frozen=True)
class Plan:
    """One planner sample on one object (T = S + 1 transitions, P parts, F frames).

    Attributes:
        flags: (T, P, 5) bool, a contact target of each finger on each part at the transition.
        points: (T, P, 5, 3) the matched targets, part frames, metres (0 where no flag).
        normals: (T, P, 5, 3) their outward unit surface normals, part frames.
        patch_points: (T, P, 5, K, 3) each target's contact patch, part frames.
        patch_valid: (T, P, 5, K) bool, False on the padding of shorter patches.
        start, end: (F, P, 5, 15) the finger embeddings at each frame relative to the targets
            of the frame's stage start and end.
        contact, near: (F, P, 5) the probabilities of f_c (< 1 cm) and f_n (< 10 cm).
        stage: (F,) the stage of each frame.
        tau: (F,) each frame's normalised time within its stage.
        latent: (latent_dim,) the sample's z.
    """

    flags: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    patch_points: np.ndarray
    patch_valid: np.ndarray
    start: np.ndarray
    end: np.ndarray
    contact: np.ndarray
    near: np.ndarray
    stage: np.ndarray
    tau: np.ndarray
    latent: np.ndarray


def frame_stages(boundaries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F,) the stage of each frame and (F,) its normalised time in it, for stage boundaries
    b_0 = 0 < ... < b_S = F - 1: stage s holds frames b_s .. b_s+1 - 1, the last stage its end
    frame too."""
    bounds = np.asarray(boundaries, dtype=np.int64)
    frames = np.arange(int(bounds[-1]) + 1)
    stage = np.clip(np.searchsorted(bounds, frames, side="right") - 1, 0, len(bounds) - 2)
    tau = (frames - bounds[stage]) / (bounds[stage + 1] - bounds[stage])
    return stage, tau


def _match(
    obj: ArticulatedObject, flags: np.ndarray, npcs: np.ndarray, normals: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flags, metric points and unit normals of the flagged targets matched onto the surface;
    a target with no face within the angle takes the surface's closest point instead."""
    points = np.zeros(npcs.shape)
    found_normals = np.zeros(npcs.shape)
    for k, part in enumerate(obj.parts):
        rows = np.argwhere(flags[:, k])
        if len(rows) == 0:
            continue
        j, f = rows[:, 0], rows[:, 1]
        metric = part.normalization.denormalize(npcs[j, k, f])
        direction = normals[j, k, f]
        length = np.linalg.norm(direction, axis=-1, keepdims=True)
        direction = np.where(length > 1e-9, direction / np.maximum(length, 1e-9), [0, 0, 1.0])
        mesh = part.engine_mesh()
        matched = mesh.project_contact(metric, direction, CONTACT_NORMAL_ANGLE)
        missing = matched.face < 0
        point, normal = matched.point.copy(), matched.normal.copy()
        if missing.any():
            closest = mesh.signed_distance(metric[missing])
            point[missing], normal[missing] = closest.closest, closest.normal
        points[j, k, f], found_normals[j, k, f] = point, normal
    return flags, points, found_normals


def _patches(
    drawn_parts: list[Any], flags: np.ndarray, points: np.ndarray, normals: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(T, P, 5, K, 3) patch points and (T, P, 5, K) validity of each flagged target, cut from
    each part's surface samples ``drawn_parts`` (one ``SurfaceSample`` per part)."""
    cosine = np.cos(np.radians(CONTACT_NORMAL_ANGLE))
    out = np.zeros((*flags.shape, PATCH_POINTS, 3))
    valid = np.zeros((*flags.shape, PATCH_POINTS), dtype=bool)
    for k, drawn in enumerate(drawn_parts):
        rows = np.argwhere(flags[:, k])
        if len(rows) == 0:
            continue
        for j, f in rows:
            gap = np.linalg.norm(drawn.points - points[j, k, f], axis=-1)
            keep = (gap < PATCH_RADIUS) & (drawn.normals @ normals[j, k, f] > cosine)
            ids = np.flatnonzero(keep)
            ids = ids[np.argsort(gap[ids])][: PATCH_POINTS - 1]
            # The target itself is always a patch point (a patch is never empty).
            patch = np.concatenate([points[j, k, f][None], drawn.points[ids]])
            out[j, k, f, : len(patch)] = patch
            valid[j, k, f, : len(patch)] = True
    return out, valid


def sample_plans(
    model: CamsCvae,
    obj: ArticulatedObject,
    part_poses: np.ndarray,
    boundaries: np.ndarray,
    hand_pose: np.ndarray,
    wrist: np.ndarray,
    count: int,
    seed: int,
) -> list[Plan]:
    """``count`` prior samples of ``model`` for ``obj`` moving along ``part_poses`` (F, P, 4, 4)
    through stages ``boundaries`` (S + 1,), from the start hand (``hand_pose`` (48,), ``wrist``
    (3,)); z and the condition's surface points are drawn with ``seed``.

    Raises:
        InvalidInputError: the model plans another number of stages or parts.
    """
    import torch

    from cams.geometry import sample_surface
    from cams.representation import planner_condition, surface_condition

    config = model.config
    stages, parts = len(boundaries) - 1, len(obj.parts)
    if (config.stages, config.parts) != (stages, parts):
        raise InvalidInputError(
            f"the planner plans {config.stages} stages of {config.parts} parts, but the goals "
            f"have {stages} stages and the object {parts} parts"
        )
    if count < 1:
        raise InvalidInputError(f"the number of samples must be >= 1, got {count}")
    bounds = np.asarray(boundaries, dtype=np.int64)
    goals, start_hand = planner_condition(part_poses[0, 0], part_poses[bounds], hand_pose, wrist)
    points = surface_condition(obj, np.random.SeedSequence([seed, 1]))
    stage, tau = frame_stages(bounds)
    lengths = np.diff(bounds)
    steps = np.arange(int(lengths.max()) + 1)
    times = np.minimum(steps[None] / lengths[:, None], 1.0)  # (S, K): every frame of a stage
    with torch.no_grad():
        model.eval()
        condition = model.encode_condition(
            torch.as_tensor(points, dtype=torch.float32)[None],
            torch.as_tensor(goals, dtype=torch.float32)[None],
            torch.as_tensor(start_hand, dtype=torch.float32)[None],
        ).expand(count, -1)
        generator = torch.Generator().manual_seed(seed)
        z = torch.randn(count, config.latent_dim, generator=generator)
        per_sample = torch.as_tensor(times, dtype=torch.float32).expand(count, -1, -1)
        out = model.decode(z, condition, per_sample)
    step_of_frame = np.arange(len(stage)) - bounds[stage]
    # The surface samples the patches are cut from: drawn once, shared by every sample.
    drawn_parts = [
        sample_surface(part.vertices, part.faces, _PATCH_SAMPLES, seed + k)
        for k, part in enumerate(obj.parts)
    ]
    plans = []
    for b in range(count):
        flags = out.target_logits[b].numpy() > 0
        flags, matched, normals = _match(
            obj, flags, out.target_positions[b].double().numpy(), out.target_normals[b].numpy()
        )
        patch_points, patch_valid = _patches(drawn_parts, flags, matched, normals)

        def per_frame(values: torch.Tensor, b: int = b) -> np.ndarray:
            # (S, P, K, ...) -> (F, P, ...): each frame's stage and step.
            return values[b].double().numpy()[stage, :, step_of_frame]

        plans.append(
            Plan(
                flags=flags,
                points=matched,
                normals=normals,
                patch_points=patch_points,
                patch_valid=patch_valid,
                start=per_frame(out.start),
                end=per_frame(out.end),
                contact=1.0 / (1.0 + np.exp(-per_frame(out.contact_logits))),
                near=1.0 / (1.0 + np.exp(-per_frame(out.near_logits))),
                stage=stage,
                tau=tau,
                latent=z[b].double().numpy(),
            )
        )
    return plans
