"""Fitting a hand to targets: the one optimisation layer of CAMS.

Used by the built-in dataset's generator (hands solved onto contact templates) and by the
synthesizer (stages 1 and 2). Pieces:

- :mod:`cams.fitting.terms`: the loss terms, pure functions of tensors (fingertip, pad and
  tip-segment attraction, pad-normal alignment, direction targets, penetration push-out with
  the engine's signed distance, the natural-pose prior, temporal smoothness, a wrist anchor);
- :class:`FitWeights`: their named weights, with the released synthesizer's presets;
- :func:`fit`: Adam over the global rotation, the wrist and the bounded anatomical finger pose
  (:class:`cams.hand.anatomy.BoundedHandPose`), batched over sequences and frames;
- :class:`HandRig`: a lean forward pass of the hand model for the optimiser, with each
  finger's tip, tip segment, pad and pad normal;
- :mod:`cams.fitting.bounded`: the inverse of the bounded mapping (start a fit at any pose).

Usage::

    rig = HandRig(create_hand_model())
    start = initial_variables(rig, pose, wrist)  # (S, T, 48), (S, T, 3)
    result = fit(rig, start, FitTargets(tips=tips), FitWeights.stage1(), steps=300, lr=0.05)
    result.pose, result.wrist, result.losses
"""

from cams.fitting.bounded import (
    RELAXED_ANGLES_DEG,
    angles_to_raw,
    axis_angle_to_angles,
    matrix_to_angles,
    relaxed_angles,
)
from cams.fitting.rig import (
    FINGER_JOINTS_21,
    HandRig,
    RestHand,
    RigOutput,
    anatomical_rotations,
    shared_rig,
)
from cams.fitting.solver import (
    FitResult,
    FitTargets,
    FitVariables,
    Progress,
    fit,
    initial_variables,
    track_variables,
    variables_to_pose,
)
from cams.fitting.weights import STAGE2_SMOOTHNESS_ROUNDS, FitWeights

__all__ = [
    "FINGER_JOINTS_21",
    "RELAXED_ANGLES_DEG",
    "STAGE2_SMOOTHNESS_ROUNDS",
    "FitResult",
    "FitTargets",
    "FitVariables",
    "FitWeights",
    "HandRig",
    "Progress",
    "RestHand",
    "RigOutput",
    "anatomical_rotations",
    "angles_to_raw",
    "axis_angle_to_angles",
    "fit",
    "initial_variables",
    "matrix_to_angles",
    "relaxed_angles",
    "shared_rig",
    "track_variables",
    "variables_to_pose",
]
