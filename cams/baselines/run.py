"""The baselines' hands for one manipulation, as :func:`cams.synthesis.synthesize` asks for them.

- :func:`grasptta_tracks`: GraspTTA-style grasps at the snapshots, adapted at test time, the
  motion interpolated between them;
- :func:`manipnet_tracks`: the fingers rolled out by the ManipNet-style network along the
  wrist trajectories that CAMS synthesized;
- :func:`finish_hands`: a track as a motion's poses, or for "w/ opt" after the synthesizer's
  stage 2 with the penetration term alone (:func:`cams.synthesis.optimize.refine_penetration`).
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from cams.baselines.common import PointCloud, reference_parts

if TYPE_CHECKING:
    from cams.fitting import HandRig
    from cams.objects.model import ArticulatedObject
    from cams.synthesis.optimize import SynthesisSettings, Track

__all__ = ["finish_hands", "grasptta_tracks", "manipnet_tracks", "object_cloud"]

#: One motion's hand: (F, 48) MANO poses, (F, 3) wrists, the loss terms of its fits.
Hands = tuple[np.ndarray, np.ndarray, dict[str, dict[str, float]]]


def object_cloud(obj: ArticulatedObject, seed: int) -> PointCloud:
    """The object's surface points and normals as the networks saw them in training
    (:func:`cams.representation.surface_condition`, drawn with ``seed``)."""
    from cams.representation import surface_condition

    condition = surface_condition(obj, seed)
    lower = np.stack([p.normalization.lower for p in obj.parts])
    upper = np.stack([p.normalization.upper for p in obj.parts])
    return PointCloud.from_condition(condition, lower, upper)


def _mano(rig: HandRig, rotation: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(F, 48) MANO axis-angle from rotations (F, 3, 3) and anatomical angles (F, 15, 3)."""
    from cams.hand.anatomy import angles_to_axis_angle
    from cams.rotations import matrix_to_axis_angle

    fingers = angles_to_axis_angle(
        torch.as_tensor(angles, dtype=torch.float32), rig.frames, rig.side
    )
    return np.concatenate([matrix_to_axis_angle(rotation), fingers.double().numpy()], axis=1)


def finish_hands(
    rig: HandRig,
    obj: ArticulatedObject,
    poses: np.ndarray,
    track: Track,
    losses: dict[str, dict[str, float]],
    refine: bool,
    settings: SynthesisSettings,
    progress: Any = None,
) -> Hands:
    """A baseline's hand ``track`` as a motion's poses and wrists; with ``refine`` ("w/ opt")
    after the synthesizer's stage 2 with the penetration term only."""
    from cams.synthesis.optimize import refine_penetration

    if refine:
        pose, wrist, terms = refine_penetration(rig, obj, poses, track, settings, progress)
        return pose, wrist, {**losses, "penetration": terms}
    return _mano(rig, track.rotation, track.angles), track.wrist, losses


def grasptta_tracks(
    rig: HandRig,
    obj: ArticulatedObject,
    poses: np.ndarray,
    bounds: np.ndarray,
    start: Track,
    samples: int,
    seed: int,
    checkpoint: str | os.PathLike[str] | None = None,
    hand: str | None = None,
) -> list[tuple[Track, dict[str, dict[str, float]]]]:
    """The GraspTTA-style hands (``samples`` of them, z drawn with ``seed``) for the parts'
    motion ``poses`` (F, P, 4, 4) with stage ``bounds``, from the start hand ``start``, with
    what the test-time adaptation did."""
    from cams.baselines.grasptta import adapt_grasps, load_grasptta, sample_grasps, snapshot_motion
    from cams.synthesis.optimize import Track

    model, _ = load_grasptta(obj.category, checkpoint, hand)
    refs = reference_parts(poses, bounds)
    snapshot_refs = np.array([refs[min(j, len(refs) - 1)] for j in range(1, len(refs) + 1)])
    rotation, wrist, angles = sample_grasps(
        model, rig, object_cloud(obj, seed), poses[bounds], snapshot_refs, samples, seed
    )
    out = []
    for b in range(samples):
        adapted = adapt_grasps(rig, obj, poses[bounds[1:]], rotation[b], wrist[b], angles[b])
        motion = snapshot_motion(
            (start.rotation[0], start.wrist[0], start.angles[0]),
            (adapted.rotation, adapted.wrist, adapted.angles),
            poses,
            bounds,
            refs,
        )
        tta = {
            "contact_before_m": adapted.contact_before,
            "contact_after_m": adapted.contact_after,
            "penetration_before_m": adapted.penetration_before,
            "penetration_after_m": adapted.penetration_after,
        }
        out.append((Track(*motion), {"tta": tta}))
    return out


def manipnet_tracks(
    rig: HandRig,
    obj: ArticulatedObject,
    poses: np.ndarray,
    wrists: list[tuple[np.ndarray, np.ndarray]],
    start: Track,
    seed: int,
    checkpoint: str | os.PathLike[str] | None = None,
    hand: str | None = None,
) -> list[tuple[Track, dict[str, dict[str, float]]]]:
    """The ManipNet-style hands: the fingers rolled out from H0's along each of ``wrists``
    ((F, 48) poses whose global rotation is used, (F, 3) wrists: CAMS's motions)."""
    from cams.baselines.manipnet import load_manipnet, roll_out
    from cams.rotations import axis_angle_to_matrix
    from cams.synthesis.optimize import Track

    model, _ = load_manipnet(obj.category, checkpoint, hand)
    cloud = object_cloud(obj, seed)
    out: list[tuple[Track, dict[str, dict[str, float]]]] = []
    for pose, wrist in wrists:
        rotation = axis_angle_to_matrix(pose[:, :3])
        angles = roll_out(model, rig, cloud, poses, rotation, wrist, start.angles[0])
        out.append((Track(rotation, wrist.copy(), angles), {}))
    return out
