"""Pen / Mov / Art: analytic cases, a second implementation (reference_scorer), bad files."""

import numpy as np
import pytest
import torch
import trimesh
from reference_scorer import score as reference_score

from cams.errors import InvalidInputError
from cams.metrics import ScoreParams, score_sequence
from cams.objects import ArticulatedObject, Joint, Part

BOX = trimesh.creation.box([0.1, 0.1, 0.1])


def _box():
    return ArticulatedObject("kettle", (Part("body", BOX.vertices, BOX.faces),))


def _still(frames, z):
    poses = np.tile(np.eye(4), (frames, 1, 1, 1))
    poses[..., 2, 3] = z
    return poses


def test_a_resting_box_passes_without_a_hand():
    far = np.full((10, 5, 3), 5.0)
    s = score_sequence(_box(), far, _still(10, 0.05))
    assert s.mov == 1.0 and s.pen_percent == 0.0 and s.art is None and s.contact_ratio == 0.0


def test_a_moving_box_with_the_hand_far_away_fails_every_frame():
    poses = _still(10, 0.3)
    poses[:, 0, 2, 3] += 0.002 * np.arange(10) ** 2  # accelerating upward, in the air
    s = score_sequence(_box(), np.full((10, 5, 3), 5.0), poses)
    assert s.mov == 0.0 and s.pen_percent == 0.0


def test_a_box_held_by_opposed_fingertips_passes():
    tips = np.array([[0.0499, 0.0, 0.3], [-0.0499, 0.0, 0.3]])
    held = score_sequence(_box(), np.tile(tips, (10, 1, 1)), _still(10, 0.3))
    assert held.mov == 1.0
    # One fingertip cannot hold it up: friction needs a squeeze.
    one = score_sequence(_box(), np.tile(tips[:1], (10, 1, 1)), _still(10, 0.3))
    assert one.mov == 0.0


def test_a_hand_sunk_one_centimetre_gives_the_exact_pen():
    rng = np.random.default_rng(0)
    xy = rng.uniform(-0.04, 0.04, size=(200, 2))
    depth = rng.uniform(0.0, 0.01, size=200)  # below the top face by up to 1 cm
    hand = np.column_stack([xy, 0.1 - depth])[None]
    s = score_sequence(_box(), hand, _still(1, 0.05))
    assert s.pen_percent == pytest.approx(100 * np.mean(depth > 0.005), abs=1e-12)
    assert s.max_depth_mm == pytest.approx(1e3 * depth.max(), abs=1e-9)


def _laptop(frames=12):
    base = trimesh.creation.box([0.3, 0.24, 0.02])
    lid = trimesh.creation.box([0.3, 0.24, 0.01])
    lid_v = lid.vertices + np.array([0.0, -0.12, 0.005])  # the lid extends toward -y from its hinge
    origin = np.eye(4)
    origin[:3, 3] = [0.0, 0.12, 0.0105]
    joint = Joint("lid_hinge", "revolute", "base", "lid", origin, [-1.0, 0.0, 0.0], 0.0, 2.0)
    root = np.eye(4)
    root[2, 3] = 0.01
    obj = ArticulatedObject(
        "laptop",
        (Part("base", base.vertices, base.faces), Part("lid", lid_v, lid.faces)),
        (joint,),
        root_pose=root,
    )
    q = np.linspace(0.2, 0.8, frames)[:, None]
    poses = np.stack([obj.part_poses({"lid_hinge": v}) for v in q[:, 0]])
    return obj, poses, q


def _on_lid(poses, local_point):
    return np.stack([pose[1, :3, :3] @ local_point + pose[1, :3, 3] for pose in poses])[:, None]


def test_a_push_under_the_front_edge_drives_the_lid_open_and_one_on_top_does_not():
    obj, poses, q = _laptop()
    under_front = _on_lid(poses, np.array([0.0, -0.23, 0.0001]))  # just inside the underside
    on_top = _on_lid(poses, np.array([0.0, -0.23, 0.0099]))  # just inside the top face
    lifting = score_sequence(obj, under_front, poses, q, ("lid_hinge",))
    pressing = score_sequence(obj, on_top, poses, q, ("lid_hinge",))
    assert lifting.art == 1.0
    assert pressing.art == 0.0
    assert len(lifting.art_frame_ids) == len(q) - 1


def test_art_is_none_when_the_joint_never_moves():
    obj, poses, q = _laptop()
    still = np.repeat(poses[:1], len(poses), axis=0)
    s = score_sequence(obj, np.full((len(q), 3, 3), 5.0), still, np.zeros_like(q), ("lid_hinge",))
    assert s.art is None


def test_scores_are_deterministic_for_a_seed():
    obj, poses, q = _laptop()
    rng = np.random.default_rng(1)
    hand = np.concatenate([_on_lid(poses, np.array([0.0, -0.23, 0.0001]))] * 3, axis=1)
    hand = hand + rng.normal(scale=0.002, size=hand.shape)
    a = score_sequence(obj, hand, poses, q, ("lid_hinge",), ScoreParams(seed=3))
    b = score_sequence(obj, hand, poses, q, ("lid_hinge",), ScoreParams(seed=3))
    np.testing.assert_array_equal(a.mov_frames, b.mov_frames)
    np.testing.assert_array_equal(a.art_frames, b.art_frames)


def test_bad_parameters():
    with pytest.raises(InvalidInputError, match="friction"):
        ScoreParams(friction=-1)
    with pytest.raises(InvalidInputError, match="table_samples"):
        ScoreParams(table_samples=0)


# --------------------------------------------------------------------------- reference
def _perturbed_sequence(
    category: str, seed: int, points: int, jitter: float, frames_per_stage: int = 6
):
    """An object of the category going through its example task, and a "hand": points on its
    surface, moved with the parts, jittered by a few millimetres. Few points and a wide jitter
    make sparse contacts, so that frames pass and fail."""
    from cams.objects.examples import example_goal_document
    from cams.objects.generators import generate
    from cams.objects.goals import parse_goals
    from cams.objects.trajectory import object_trajectory

    obj = generate(category, seed)
    document = example_goal_document(category)
    for stage in document["stages"]:
        stage["frames"] = frames_per_stage
    traj = object_trajectory(obj, parse_goals(document, obj))
    rng = np.random.default_rng(seed)
    samples = []
    for k, part in enumerate(obj.parts):
        ids = rng.choice(len(part.vertices), size=points, replace=False)
        local = part.vertices[ids]
        samples.append(
            np.einsum("tij,nj->tni", traj.part_poses[:, k, :3, :3], local)
            + traj.part_poses[:, k, None, :3, 3]
        )
    hand = np.concatenate(samples, axis=1)
    hand = hand + rng.normal(scale=jitter, size=hand.shape)
    return obj, hand, traj


@pytest.mark.parametrize("category", ["laptop", "bucket", "scissors", "pliers", "kettle"])
def test_agrees_with_the_reference_implementation(category):
    agree = total = 0
    for seed, points, jitter in ((0, 8, 0.006), (1, 8, 0.006), (2, 15, 0.005), (3, 5, 0.008)):
        obj, hand, traj = _perturbed_sequence(category, seed, points, jitter)
        params = ScoreParams(seed=seed)
        ours = score_sequence(
            obj, hand, traj.part_poses, traj.joint_values, traj.joint_names, params
        )
        pen, mov, art_ids, art = reference_score(
            obj, hand, traj.part_poses, traj.joint_values, traj.joint_names, params
        )
        assert ours.pen_percent == pytest.approx(pen, abs=1e-9)
        agree += int((ours.mov_frames == mov).sum())
        total += len(mov)
        if len(art):
            np.testing.assert_array_equal(ours.art_frame_ids, art_ids)
            agree += int((ours.art_frames == art).sum())
            total += len(art)
    assert agree / total >= 0.99, f"{category}: {agree}/{total} frames agree"


def test_a_real_hand_sequence_scores(tmp_path):
    """The built-in hand closing on a box: finite, bounded scores."""
    from cams.hand import create_hand_model

    hand_model = create_hand_model(dtype=torch.float64)
    poses = torch.zeros(5, 48, dtype=torch.float64)
    wrist = torch.tensor([[0.12, 0.0, 0.05 + 0.035]] * 5, dtype=torch.float64)
    vertices = hand_model(poses, wrist).vertices.numpy()
    s = score_sequence(_box(), vertices, _still(5, 0.05))
    assert 0 <= s.pen_percent <= 100 and 0 <= s.mov <= 1 and 0 <= s.contact_ratio <= 1


def test_parameters_that_divide_must_be_positive_and_counts_whole():
    for bad in ({"fps": 0}, {"gravity": 0.0}, {"gravity": float("nan")}, {"friction": np.inf}):
        with pytest.raises(InvalidInputError, match=next(iter(bad))):
            ScoreParams(**bad)
    with pytest.raises(InvalidInputError, match="hinge_points must be a whole number"):
        ScoreParams(hinge_points=True)


def test_the_defaults_live_in_constants_only():
    import inspect
    import re

    from cams import constants
    from cams.metrics import params

    names = {
        "penetration_depth": "PENETRATION_DEPTH",
        "contact_distance": "CONTACT_DISTANCE",
        "friction": "FRICTION",
        "table_distance": "TABLE_DISTANCE",
        "table_samples": "MOV_TABLE_SAMPLES",
        "art_table_samples": "ART_TABLE_SAMPLES",
        "hinge_points": "HINGE_POINTS",
        "part_contact_distance": "PART_CONTACT_DISTANCE",
        "part_contact_axis_clearance": "PART_CONTACT_AXIS_CLEARANCE",
        "part_contact_samples": "MOV_PART_CONTACT_SAMPLES",
        "residual_threshold": "MOV_RESIDUAL_THRESHOLD",
        "art_threshold": "ART_DRIVE_THRESHOLD",
        "moving_angle": "ART_MOVING_ANGLE",
        "fps": "MOTION_FPS",
        "gravity": "GRAVITY",
    }
    defaults = ScoreParams()
    for field, constant in names.items():
        assert getattr(defaults, field) == getattr(constants, constant), field
    # No number restated as a default in the parameters' source (the seed's 0 aside).
    literal = re.compile(r"^\s+(\w+): (?:float|int) = [-+]?\d", re.MULTILINE)
    assert set(literal.findall(inspect.getsource(params))) <= {"seed"}


def test_chunks_of_frames_do_not_change_the_scores(monkeypatch):
    import cams.metrics.physics as physics

    obj, poses, q = _laptop(frames=23)
    rng = np.random.default_rng(4)
    hand = np.concatenate([_on_lid(poses, np.array([0.0, -0.23, 0.0001]))] * 4, axis=1)
    hand = hand + rng.normal(scale=0.003, size=hand.shape)
    whole = score_sequence(obj, hand, poses, q, ("lid_hinge",))
    monkeypatch.setattr(physics, "_FRAME_CHUNK", 5)  # contacts and NNLS in 5 chunks
    chunked = score_sequence(obj, hand, poses, q, ("lid_hinge",))
    assert whole.contact_ratio > 0 and len(whole.mov_frames) == 21
    for key in ("pen_percent", "max_depth_mm", "contact_ratio", "mov", "art"):
        assert getattr(chunked, key) == getattr(whole, key), key
    np.testing.assert_array_equal(chunked.mov_frames, whole.mov_frames)
    np.testing.assert_array_equal(chunked.art_frames, whole.art_frames)


# --------------------------------------------------------------------------- parts on parts
def _generated_at_rest(category, seed, fraction, frames=12):
    """A generated object standing still with its joint at ``fraction`` of its range, the
    hand far away: (obj, hand, poses, joint values, joint names)."""
    from cams.objects.generators import generate

    obj = generate(category, seed)
    joint = obj.revolute_joints[0]
    q = joint.lower + fraction * (joint.upper - joint.lower)
    poses = np.repeat(obj.part_poses({joint.name: q})[None], frames, axis=0)
    return obj, np.full((frames, 5, 3), 5.0), poses, np.full((frames, 1), q), (joint.name,)


@pytest.mark.parametrize("category", ["laptop", "bucket", "pliers"])
def test_a_closed_two_part_object_rests_on_its_own_parts(category):
    # The hinge carries no torque about its axis: only the lid lying on the base (the bail on
    # the bucket, one half of the pliers on the other) holds it still.
    for seed in (0, 1):
        s = score_sequence(*_generated_at_rest(category, seed, 0.0))
        assert s.mov == 1.0, (category, seed)
        assert s.pen_percent == 0.0 and s.contact_ratio == 0.0


@pytest.mark.parametrize("category", ["laptop", "bucket"])
def test_a_lid_standing_open_with_no_hand_still_falls(category):
    # Near the axis the parts touch at every angle (knuckle, lugs): those contacts must not
    # hold the lid up.
    for fraction in (0.25, 0.5):
        s = score_sequence(*_generated_at_rest(category, 0, fraction))
        assert s.mov == 0.0, (category, fraction)
    # It is the axis clearance that makes it fall: counted in full, the knuckle holds it up.
    knuckle = ScoreParams(part_contact_axis_clearance=0.0)
    assert score_sequence(*_generated_at_rest(category, 0, 0.5), knuckle).mov > 0.5


def test_part_contacts_agree_with_the_reference_at_rest_and_open():
    for category, fraction in (("laptop", 0.0), ("laptop", 0.5), ("pliers", 0.0)):
        obj, hand, poses, q, names = _generated_at_rest(category, 1, fraction, frames=6)
        ours = score_sequence(obj, hand, poses, q, names, ScoreParams(seed=1))
        _, mov, _, _ = reference_score(obj, hand, poses, q, names, ScoreParams(seed=1))
        np.testing.assert_array_equal(ours.mov_frames, mov)
        assert ours.mov == float(fraction == 0.0)


def test_a_lid_lifted_by_the_hand_scores_as_without_part_contacts():
    """The generated laptop's lid opened by a grip at its front edge: every frame passes, as it
    did before parts rested on each other; the same lid moving with the hand away fails."""
    from cams.objects.generators import generate

    obj = generate("laptop", 0)
    joint = obj.revolute_joints[0]
    q = np.linspace(0.4, 1.4, 12)[:, None]
    poses = np.stack([obj.part_poses({joint.name: v}) for v in q[:, 0]])
    lid = obj.parts[1].vertices
    world = lid @ poses[0, 1, :3, :3].T + poses[0, 1, :3, 3]
    frame = poses[0, 0] @ joint.origin
    rel = world - frame[:3, 3]
    axis = frame[:3, :3] @ joint.axis
    radial = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
    front = lid[radial > np.quantile(radial, 0.9)]  # a grip on both faces of the front edge
    hand = np.einsum("tab,vb->tva", poses[:, 1, :3, :3], front) + poses[:, 1, None, :3, 3]
    held = score_sequence(obj, hand, poses, q, (joint.name,))
    assert held.mov == 1.0 and held.contact_ratio == 1.0
    loose = score_sequence(obj, np.full((12, 5, 3), 5.0), poses, q, (joint.name,))
    assert loose.mov == 0.0


@pytest.mark.parametrize("category", ["pliers", "scissors"])
def test_a_thin_object_at_rest_passes_wherever_its_whole_footprint_holds_it(category):
    # The table supports are spread over the footprint: the default 20 decide every frame as
    # all of the part's table vertices would (a random 20 failed one frame in ten on pliers).
    everything = ScoreParams(table_samples=100_000)
    held = 0
    for seed in range(8):
        for fraction in (0.0, 1.0):
            scene = _generated_at_rest(category, seed, fraction, frames=20)
            ours = score_sequence(*scene).mov_frames
            np.testing.assert_array_equal(ours, score_sequence(*scene, everything).mov_frames)
            held += int(ours.all())
    assert held >= 12  # most stand; wide-open pliers whose upper handle hangs out tip over


def test_table_supports_span_the_footprint():
    from cams.metrics.physics import _table_supports

    rng = np.random.default_rng(0)
    strip = np.column_stack([rng.uniform(-0.1, 0.1, 500), rng.uniform(-0.005, 0.005, 500)])
    world = np.column_stack([strip, np.zeros(500)])
    chosen = _table_supports(world, 0.0, ScoreParams(), 20)
    assert len(chosen) == 20 and np.all(np.diff(chosen) > 0)
    # Both ends of the strip are taken, to within a millimetre.
    assert world[chosen, 0].min() < world[:, 0].min() + 1e-3
    assert world[chosen, 0].max() > world[:, 0].max() - 1e-3
