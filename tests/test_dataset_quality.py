"""Human-likeness of demonstrations made at the generator's full settings: one instance of each
category, one sequence of each of its modes, generated together as the dataset does, measured
by cams.dataset.quality (the engine for contacts, the anatomical limits, second differences)."""

import numpy as np
import pytest
import torch

from cams.constants import DATASET_MAX_JOINT_ACCELERATION, DATASET_MAX_WRIST_ACCELERATION
from cams.dataset.grasp_modes import load_grasp_modes
from cams.dataset.quality import measure_quality
from cams.dataset.sequence import SequenceSpec, generate_sequence, generate_sequences
from cams.objects import CATEGORIES


@pytest.fixture(scope="module")
def measured():
    threads = torch.get_num_threads()
    out = {}
    for category in sorted(CATEGORIES):
        specs = [
            SequenceSpec(category, 11, "train", mode.name, 3 + k)
            for k, mode in enumerate(load_grasp_modes(category))
        ]
        for spec, made in zip(specs, generate_sequences(specs), strict=True):
            out[spec] = (made, measure_quality(made.motion, made.targets, frames_for_self=2))
    assert torch.get_num_threads() == threads  # the generator gives its one-thread mode back
    return out


def test_every_joint_stays_inside_its_anatomical_limits(measured):
    for spec, (_, quality) in measured.items():
        assert quality.limit_excess < 1e-5, spec.name


def test_the_hand_never_moves_the_object_without_touching_it(measured):
    for spec, (_, quality) in measured.items():
        assert quality.untouched_moving_frames == (), spec.name


def test_wrist_and_joints_accelerate_like_a_hand(measured):
    for spec, (_, quality) in measured.items():
        assert 0.5 < quality.wrist_acceleration < DATASET_MAX_WRIST_ACCELERATION, spec.name
        assert quality.joint_acceleration < DATASET_MAX_JOINT_ACCELERATION, spec.name


def test_a_sequence_made_in_a_batch_is_the_one_made_alone(measured):
    """The batch's fits keep each sequence's terms its own: the same motion, to rounding."""
    spec, (made, _) = next(iter(measured.items()))
    alone = generate_sequence(spec)
    np.testing.assert_allclose(alone.motion.wrist, made.motion.wrist, atol=2e-5)
    np.testing.assert_allclose(alone.motion.hand_pose, made.motion.hand_pose, atol=2e-4)
