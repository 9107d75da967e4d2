"""The per-sequence generator: purity, the reach, joint limits, contact while moving, modes."""

import numpy as np
import pytest
import torch

from cams.dataset.grasp_modes import instantiate, load_grasp_modes
from cams.dataset.quality import measure_quality
from cams.dataset.sequence import (
    GeneratorSettings,
    SequenceSpec,
    generate_sequence,
    minimum_jerk,
)
from cams.errors import InvalidInputError
from cams.hand import create_hand_model
from cams.motion import load_motion, save_motion
from cams.objects import CATEGORIES
from cams.objects.generators import generate

#: Few fit steps: these tests check the motion's structure, not the fits' polish (the full
#: settings are held to the human-likeness bounds in tests/test_dataset_quality.py). Every 3rd
#: frame refined: with so few steps, every 4th (the default) lets a grip slip.
QUICK = GeneratorSettings(
    keyframe_steps=40, approach_steps=10, manipulation_steps=20, tracking_steps=5, stride=3
)
#: One mode of each category: the first.
SAMPLE = [SequenceSpec(c, 11, "train", load_grasp_modes(c)[0].name, 3) for c in sorted(CATEGORIES)]


@pytest.fixture(scope="module")
def sample():
    return {spec.category: generate_sequence(spec, QUICK) for spec in SAMPLE}


def test_a_sequence_is_a_pure_function_of_its_spec(tmp_path, sample):
    spec = SAMPLE[sorted(CATEGORIES).index("laptop")]
    again = generate_sequence(spec, QUICK)
    first = sample["laptop"]
    np.testing.assert_array_equal(first.motion.hand_pose, again.motion.hand_pose)
    np.testing.assert_array_equal(first.motion.wrist, again.motion.wrist)
    save_motion(first.motion, tmp_path / "a.npz")
    save_motion(again.motion, tmp_path / "b.npz")
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
    assert load_motion(tmp_path / "a.npz").method == "demonstration"
    other = generate_sequence(SequenceSpec("laptop", 11, "train", spec.mode, 4), QUICK)
    assert not np.allclose(other.motion.wrist[0], first.motion.wrist[0])


def _speed(points: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.diff(points, axis=0), axis=-1)


@pytest.mark.parametrize("category", sorted(CATEGORIES))
def test_the_reach_is_minimum_jerk_and_the_grip_opens_then_closes(sample, category):
    made = sample[category]
    motion, grasp = made.motion, made.grasp_frame
    wrist = motion.wrist[: grasp + 1]
    reach = np.linalg.norm(wrist[0] - wrist[-1])
    assert 0.2 <= reach <= 0.5
    speed = _speed(wrist)
    # Bell-shaped: slow at both ends, fastest in between.
    assert speed[0] < 0.15 * speed.max() and speed[-1] < 0.15 * speed.max()
    assert 0.2 * grasp < np.argmax(speed) < 0.8 * grasp
    hand = create_hand_model(dtype=torch.float64)
    with torch.no_grad():
        joints = hand(
            torch.as_tensor(motion.hand_pose[: grasp + 1]),
            torch.as_tensor(motion.wrist[: grasp + 1]),
            torch.as_tensor(motion.hand.shape)[None].expand(grasp + 1, -1),
        ).joints.numpy()
    aperture = np.linalg.norm(joints[:, 4] - joints[:, 8], axis=-1)  # thumb tip to index tip
    peak = int(np.argmax(aperture))
    assert 0.3 * grasp < peak < grasp
    assert aperture[peak] > aperture[-1] + 0.005


@pytest.mark.parametrize("category", ["bucket", "kettle"])
def test_the_start_hand_does_not_give_the_mode_away(category):
    """H0 is drawn around the instance's reach frame, which every mode shares: the palm centre
    within DATASET_REACH of the modes' mean contact point, on the far side of their mean palm,
    the hand turned 15-40 degrees from their mean palm orientation, whichever mode follows (a
    planner conditioned on H0 can then not read the mode off it)."""
    from cams.constants import DATASET_REACH, DATASET_START_TURN, REACH_PALM_CENTRE
    from cams.dataset.grasp_modes import reach_frame
    from cams.hand.anatomy import palm_rotation
    from cams.rotations import axis_angle_to_matrix

    modes = load_grasp_modes(category)
    obj = generate(category, 11)
    made = [
        generate_sequence(SequenceSpec(category, 11, "train", mode.name, 3), QUICK)
        for mode in modes
    ]
    reach = reach_frame(modes, obj, made[0].motion.part_poses[0])
    base = palm_rotation(reach.palm, reach.fingers)
    for sequence in made:
        motion = sequence.motion
        np.testing.assert_array_equal(motion.part_poses[0], made[0].motion.part_poses[0])
        palm_centre = motion.wrist[0] + REACH_PALM_CENTRE * reach.fingers
        offset = palm_centre - reach.centre
        assert DATASET_REACH[0] - 1e-9 <= np.linalg.norm(offset) <= DATASET_REACH[1] + 1e-9
        assert offset @ -reach.palm > 0 and offset[2] > 0
        turn = axis_angle_to_matrix(motion.hand_pose[0, :3]) @ base.T
        angle = np.degrees(np.arccos(np.clip((np.trace(turn) - 1) / 2, -1, 1)))
        assert DATASET_START_TURN[0] - 1e-6 <= angle <= DATASET_START_TURN[1] + 1e-6


def test_the_minimum_jerk_profile():
    s = np.linspace(0, 1, 11)
    profile = minimum_jerk(s)
    assert profile[0] == 0 and profile[-1] == 1 and np.all(np.diff(profile) > 0)
    np.testing.assert_allclose(profile[5], 0.5)


@pytest.mark.parametrize("category", sorted(CATEGORIES))
def test_joints_stay_inside_their_limits_and_moving_parts_are_touched(sample, category):
    made = sample[category]
    quality = measure_quality(made.motion, made.targets, frames_for_self=2)
    assert quality.limit_excess < 1e-5
    assert quality.untouched_moving_frames == ()


def test_the_grip_rides_with_the_lid(sample):
    made = sample["laptop"]
    motion, grasp = made.motion, made.grasp_frame
    hand = create_hand_model(dtype=torch.float64)
    with torch.no_grad():
        tips = hand(
            torch.as_tensor(motion.hand_pose),
            torch.as_tensor(motion.wrist),
            torch.as_tensor(motion.hand.shape)[None].expand(motion.frames, -1),
        ).joints.numpy()[:, [4, 8]]
    lid = motion.object.part_names.index("lid")
    poses = motion.part_poses[grasp:, lid]
    local = np.einsum("tji,tkj->tki", poses[:, :3, :3], tips[grasp:] - poses[:, None, :3, 3])
    # The lid's front edge travels 20-30 cm; the tips stay put on it within the few
    # millimetres the per-frame fits still settle by (with QUICK's few steps).
    drift = np.linalg.norm(local - local[0], axis=-1).max()
    assert drift < 0.01
    assert motion.joint_values[-1, 0] > motion.joint_values[grasp, 0] + 1.0  # the lid opened


@pytest.mark.parametrize("category", sorted(CATEGORIES))
def test_modes_differ_and_one_mode_stays_alike(category):
    """Per instance, the contact pattern: for each finger, its part and its normalised
    position. Modes differ in which fingers touch which part, or where; the same mode on other
    instances (jittered) lands nearest its own mode's mean."""
    modes = load_grasp_modes(category)
    objects = [generate(category, seed) for seed in range(6)]

    def pattern(mode, obj, rng):
        targets = instantiate(mode, obj, rng)
        feature = np.full((5, 4), -1.0)
        for k, finger in enumerate(targets.fingers):
            part = obj.parts[targets.parts[k]]
            feature[("thumb", "index", "middle", "ring", "little").index(finger)] = [
                targets.parts[k],
                *part.normalization.normalize(targets.points[k]),
            ]
        return feature.ravel()

    features = {
        m.name: np.array([pattern(m, o, np.random.default_rng(s)) for s, o in enumerate(objects)])
        for m in modes
    }
    means = {name: f.mean(axis=0) for name, f in features.items()}
    for name, rows in features.items():
        for row in rows:
            nearest = min(means, key=lambda other: np.linalg.norm(row - means[other]))
            assert nearest == name
    patterns = {name: tuple(f[0].reshape(5, 4)[:, 0] >= 0) for name, f in features.items()}
    for a in features:
        for b in features:
            if a < b:
                apart = np.linalg.norm(means[a] - means[b])
                assert patterns[a] != patterns[b] or apart > 0.1, (a, b)


def test_bad_specs_are_one_sentence():
    with pytest.raises(InvalidInputError, match="has no grasp mode 'juggle'"):
        generate_sequence(SequenceSpec("laptop", 0, "train", "juggle", 0), QUICK)
    with pytest.raises(InvalidInputError, match="hand must be one of"):
        generate_sequence(SequenceSpec("laptop", 0, "train", "corner_pinch", 0, "robot"), QUICK)
    with pytest.raises(InvalidInputError, match="unknown category 'chair'"):
        generate_sequence(SequenceSpec("chair", 0, "train", "x", 0), QUICK)
    with pytest.raises(InvalidInputError, match="stride must be"):
        GeneratorSettings(stride=0)


def test_the_self_penetration_measure_tells_a_flat_hand_from_a_fist():
    from cams.dataset.quality import _self_penetration
    from cams.hand.anatomy import fist_pose
    from cams.hand.model import FINGER_JOINTS, FINGERS

    hand = create_hand_model(dtype=torch.float64)
    arrays = (hand.faces.numpy(), hand.vertex_finger.numpy(), hand.vertex_segment.numpy())
    distal = [set(FINGER_JOINTS[f][1:]) for f in FINGERS]
    with torch.no_grad():
        flat = hand(torch.zeros(1, 48, dtype=torch.float64)).vertices[0].numpy()
        fist = hand(fist_pose(hand)).vertices[0].numpy()
    assert _self_penetration(flat, *arrays, distal) == 0.0
    # The built-in hand's closed fist presses its fingertips into the palm.
    assert _self_penetration(fist, *arrays, distal) > 0.002
