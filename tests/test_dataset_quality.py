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
#: Known defects of the sample, each failing its test until fixed (strict: a fix makes the
#: test fail, so the mark goes with it). docs/dataset.md says more.
FACING = {
    ("bucket", "pinch"): "the index pad meets the thin bail at 62 degrees",
    ("laptop", "flat_hand_thumb_lift"): "the thumb pad meets the lid's lip at 76 degrees",
}
#: In each the thumb's proximal phalanx sinks into the palm, where the fit's four palm capsules
#: (rays from the wrist to the knuckles) leave the skin uncovered.
SELF = {
    ("bucket", "hook"): "the thumb's proximal phalanx is 3.7 mm inside the palm",
    ("bucket", "pinch"): "the thumb's proximal phalanx is 2.8 mm inside the palm",
    ("scissors", "rings"): "the thumb's proximal phalanx is 5.2 mm inside the palm",
    ("scissors", "thumb_index_rings"): "the thumb's proximal phalanx is 3.7 mm inside the palm",
}


def _known(defects):
    return [
        pytest.param(m, marks=pytest.mark.xfail(strict=True, reason=defects[m]))
        if m in defects
        else m
        for m in MODES
    ]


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
            quality = measure_quality(made.motion, made.targets, frames_for_self=4)
            out[(category, spec.mode)] = quality
    assert torch.get_num_threads() == threads  # the generator gives its one-thread mode back
    return out


@pytest.mark.parametrize("mode", MODES, ids="-".join)
def test_every_joint_stays_inside_its_anatomical_limits(measured, mode):
    assert measured[mode].limit_excess < 1e-5


@pytest.mark.parametrize("mode", MODES, ids="-".join)
def test_the_hand_never_moves_the_object_without_touching_it(measured, mode):
    assert measured[mode].untouched_moving_frames == ()


@pytest.mark.parametrize("mode", MODES, ids="-".join)
def test_wrist_and_joints_accelerate_like_a_hand(measured, mode):
    quality = measured[mode]
    assert 0.5 < quality.wrist_acceleration < DATASET_MAX_WRIST_ACCELERATION
    assert quality.joint_acceleration < DATASET_MAX_JOINT_ACCELERATION


@pytest.mark.parametrize("mode", _known(FACING), ids="-".join)
def test_contacts_are_on_the_palm_side_of_the_fingers(measured, mode):
    # A touching pad faces the surface: within 60 degrees of its inward normal.
    angles = measured[mode].pad_angles
    assert angles.max(initial=0.0) <= 60.0


@pytest.mark.parametrize("mode", _known(SELF), ids="-".join)
def test_no_finger_passes_through_the_hand(measured, mode):
    # The two distal segments of every finger stay out of the palm and the other fingers
    # (the engine's winding number and distances on the skinned mesh), to 2 mm.
    assert measured[mode].self_penetration < 0.002
