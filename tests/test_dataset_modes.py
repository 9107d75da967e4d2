"""Grasp modes: the five mode files, their loader's refusals, and matching onto instances."""

import copy
import json
from importlib import resources

import numpy as np
import pytest

from cams.constants import CONTACT_NORMAL_ANGLE, GRASP_TEMPLATE_MAX_OFFSET
from cams.dataset.grasp_modes import (
    instantiate,
    load_grasp_modes,
    parse_grasp_modes,
    read_grasp_mode_file,
)
from cams.errors import InvalidInputError, ModelFileError
from cams.objects import CATEGORIES
from cams.objects.generators import generate

#: Instances each mode is matched onto (with jitter) in the matching test.
SEEDS = range(12)


def _document(category: str) -> dict:
    path = resources.files("cams") / "data" / "grasp_modes" / f"{category}.json"
    return json.loads(path.read_text())


def test_every_category_has_its_modes():
    counts = {c: len(load_grasp_modes(c)) for c in CATEGORIES}
    assert all(n >= 2 for n in counts.values()), counts
    assert counts["laptop"] >= 3


@pytest.mark.parametrize("category", sorted(CATEGORIES))
def test_every_mode_lands_on_the_surface_with_its_normal(category):
    for seed in SEEDS:
        obj = generate(category, seed)
        for mode in load_grasp_modes(category):
            targets = instantiate(mode, obj, np.random.default_rng(seed))
            assert targets.fingers == mode.fingers
            for k, template in enumerate(mode.contacts):
                part = obj.parts[targets.parts[k]]
                assert part.name == template.part
                distance = part.engine_mesh().signed_distance(targets.points[k][None]).distance
                assert abs(distance[0]) < 1e-7, (mode.name, seed, template.finger)
                angle = np.degrees(np.arccos(np.clip(targets.normals[k] @ template.normal, -1, 1)))
                assert angle <= CONTACT_NORMAL_ANGLE + 1e-6, (mode.name, seed, template.finger)
                assert targets.offsets[k] <= GRASP_TEMPLATE_MAX_OFFSET


def test_jitter_moves_contacts_within_their_region_and_is_seeded():
    obj = generate("laptop", 4)
    mode = load_grasp_modes("laptop")[0]
    plain = instantiate(mode, obj)
    a = instantiate(mode, obj, np.random.default_rng(7))
    b = instantiate(mode, obj, np.random.default_rng(7))
    np.testing.assert_array_equal(a.points, b.points)
    moved = np.linalg.norm(a.points - plain.points, axis=1)
    regions = np.array([c.region for c in mode.contacts])
    assert moved.max() > 0
    # Projection onto a curved edge can move a point a little more than the disc's radius.
    assert (moved <= regions + 0.005).all()


def test_world_targets_follow_the_part():
    obj = generate("laptop", 1)
    mode = load_grasp_modes("laptop")[0]
    targets = instantiate(mode, obj)
    closed = obj.part_poses({"lid_hinge": 0.0})
    opened = obj.part_poses({"lid_hinge": 1.0})
    p0, n0 = targets.world(closed)
    p1, n1 = targets.world(opened)
    lid = obj.part_names.index("lid")
    motion = opened[lid] @ np.linalg.inv(closed[lid])
    np.testing.assert_allclose(p1, p0 @ motion[:3, :3].T + motion[:3, 3], atol=1e-12)
    np.testing.assert_allclose(n1, n0 @ motion[:3, :3].T, atol=1e-12)


def _edit(category, change):
    document = copy.deepcopy(_document(category))
    change(document)
    return document


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda d: d.update(category="chair"), "unknown category 'chair'"),
        (lambda d: d.update(format="other"), "format must be"),
        (lambda d: d.update(version=2), "version 2 is not supported"),
        (
            lambda d: d["modes"][0]["contacts"][0].update(finger="pinky"),
            "finger 'pinky' does not exist",
        ),
        (
            lambda d: d["modes"][0]["contacts"][0].update(part="screen"),
            "part 'screen' does not exist",
        ),
        (lambda d: d["modes"][0].update(anchor="screen"), "anchor part 'screen' does not exist"),
        (lambda d: d["modes"][0].update(ride=1.5), "ride must be a number in [0, 1]"),
        (lambda d: d["modes"][0].update(ride=True), "ride must be a number in [0, 1]"),
        (
            lambda d: d["modes"][0]["contacts"][0].update(position=[0.5, 1.2, 0.1]),
            "lies outside [0, 1]^3",
        ),
        (
            lambda d: d["modes"][0]["contacts"][0].update(position=[0.5, -0.01, 0.1]),
            "lies outside [0, 1]^3",
        ),
        (lambda d: d["modes"][0]["contacts"][0].update(normal=[0, 0, 0]), "not the zero vector"),
        (lambda d: d["modes"][0]["contacts"][0].update(normal=[0, 1]), "list of 3 finite numbers"),
        (
            lambda d: d["modes"][0]["contacts"][0].update(normal=[0, "up", 1]),
            "list of 3 finite numbers",
        ),
        (lambda d: d["modes"][0]["contacts"][0].update(region=-1), "region must be"),
        (lambda d: d["modes"][0]["contacts"][1].update(finger="thumb"), "at most one contact"),
        (lambda d: d["modes"][0]["curl"].update(index=1.5), "curl of index"),
        (lambda d: d["modes"][0]["palm"].update(fingers=[0, 0.447, -0.894]), "right angles"),
        (lambda d: d["modes"][1].update(name=d["modes"][0]["name"]), "names must be unique"),
        (lambda d: d["modes"][0]["contacts"][0].update(colour="red"), "unknown key 'colour'"),
        (lambda d: d.update(modes=[]), "non-empty list"),
    ],
)
def test_a_bad_mode_document_is_one_sentence(change, words):
    with pytest.raises(ModelFileError) as caught:
        parse_grasp_modes(_edit("laptop", change), "modes.json")
    message = str(caught.value)
    assert words in message
    assert message.startswith("modes.json")
    assert "\n" not in message


def test_the_file_reader_names_the_file(tmp_path):
    path = tmp_path / "laptop.json"
    path.write_text("{not json")
    with pytest.raises(ModelFileError, match=r"laptop\.json: not valid JSON"):
        read_grasp_mode_file(path)
    path.write_text(json.dumps(_document("bucket")))
    with pytest.raises(ModelFileError, match="for bucket, not for laptop"):
        read_grasp_mode_file(path, "laptop")
    with pytest.raises(FileNotFoundError):
        read_grasp_mode_file(tmp_path / "missing.json")


def test_an_unknown_category_and_a_wrong_object_are_refused():
    with pytest.raises(InvalidInputError, match="unknown category 'chair'"):
        load_grasp_modes("chair")
    with pytest.raises(InvalidInputError, match="is for a laptop, not a kettle"):
        instantiate(load_grasp_modes("laptop")[0], generate("kettle", 0))


def test_a_template_that_fits_no_surface_is_refused():
    document = _document("kettle")
    # Under the middle of the floor nothing within reach faces up.
    document["modes"][0]["contacts"][0].update(position=[0.5, 0.5, 0.0], normal=[0, 0, 1])
    mode = parse_grasp_modes(document, "kettle.json")[0]
    with pytest.raises(InvalidInputError, match="finds no surface"):
        instantiate(mode, generate("kettle", 0))


def test_a_mode_rides_only_with_a_joint_its_anchor_is_on():
    document = _document("kettle")
    document["modes"][0]["ride"] = 0.5
    mode = parse_grasp_modes(document, "kettle.json")[0]
    with pytest.raises(InvalidInputError, match="is not a part of that joint"):
        instantiate(mode, generate("kettle", 0))


def test_riding_half_way_turns_the_wrist_by_half_the_opening():
    # Scissors: the hand rides half-way between the halves, so from the grasp on its frame
    # turns about the pivot by half the upper half's turn (an independent check of the
    # blended joint frame against the parts' own poses).
    from cams.dataset.sequence import GeneratorSettings, SequenceSpec, _draw, _riding_poses, _rig
    from cams.rotations import angular_displacement

    obj = generate("scissors", 11)
    mode = load_grasp_modes("scissors")[0]
    assert mode.ride == 0.5
    item = _draw(SequenceSpec("scissors", 11, "train", mode.name, 3), mode, obj,
                 _rig("builtin", None), GeneratorSettings(), None)  # fmt: skip
    riding = _riding_poses(obj, item)
    upper = item.poses[item.grasp :, obj.part_names.index("upper")]
    half = angular_displacement(riding[:1, :3, :3], riding[:, :3, :3])
    full = angular_displacement(upper[:1, :3, :3], upper[:, :3, :3])
    np.testing.assert_allclose(half, 0.5 * full, atol=1e-9)
    assert np.abs(full).max() > 0.5  # the blades do open
    # The frame turns about the pivot: its origin stays on the pivot's axis.
    np.testing.assert_allclose(riding[:, :2, 3], riding[:1, :2, 3].repeat(len(riding), 0))
