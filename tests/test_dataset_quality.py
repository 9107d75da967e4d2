"""Human-likeness of demonstrations made at the generator's full settings: one instance of each
category, one sequence of each of its modes, generated together as the dataset does, measured
by cams.dataset.quality (the engine for contacts, the anatomical limits, second differences)."""

import pytest
import torch

from cams.constants import DATASET_MAX_JOINT_ACCELERATION, DATASET_MAX_WRIST_ACCELERATION
from cams.dataset.grasp_modes import load_grasp_modes
from cams.dataset.quality import measure_quality
from cams.dataset.sequence import SequenceSpec, generate_sequences
from cams.objects import CATEGORIES

#: Every (category, mode) of the sample.
MODES = [(c, m.name) for c in sorted(CATEGORIES) for m in load_grasp_modes(c)]
#: Known defects, each failing its test until fixed (strict: a fix makes the test fail, so the
#: mark is removed with it). docs/dataset.md says why.
SLIPS: dict[tuple[str, str], str] = {}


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
            quality = measure_quality(made.motion, made.targets, frames_for_self=2)
            out[(category, spec.mode)] = quality
    assert torch.get_num_threads() == threads  # the generator gives its one-thread mode back
    return out


@pytest.mark.parametrize("mode", MODES, ids="-".join)
def test_every_joint_stays_inside_its_anatomical_limits(measured, mode):
    assert measured[mode].limit_excess < 1e-5


@pytest.mark.parametrize(
    "mode",
    [
        pytest.param(m, marks=pytest.mark.xfail(strict=True, reason=SLIPS[m])) if m in SLIPS else m
        for m in MODES
    ],
    ids="-".join,
)
def test_the_hand_never_moves_the_object_without_touching_it(measured, mode):
    assert measured[mode].untouched_moving_frames == ()


@pytest.mark.parametrize("mode", MODES, ids="-".join)
def test_wrist_and_joints_accelerate_like_a_hand(measured, mode):
    quality = measured[mode]
    assert 0.5 < quality.wrist_acceleration < DATASET_MAX_WRIST_ACCELERATION
    assert quality.joint_acceleration < DATASET_MAX_JOINT_ACCELERATION
