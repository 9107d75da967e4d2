"""Procedural objects: closed meshes, no interpenetration, resting on the table, seeded."""

import dataclasses
import re
from functools import cache

import numpy as np
import pytest

from cams.errors import InvalidInputError
from cams.geometry import Mesh
from cams.geometry.sampling import sample_surface
from cams.objects.generators import (
    GENERATORS,
    TASK_JOINT_RANGE,
    generate,
    parameter_ranges,
    sample_parameters,
    task_joint_range,
    task_start,
)
from cams.objects.model import CATEGORIES

SEEDS = range(100)
ARTICULATED = [c for c in GENERATORS if TASK_JOINT_RANGE[c] is not None]
#: Deepest interpenetration allowed between two parts (m).
PENETRATION = 0.001


@cache
def instance(category, seed):
    """The object, its parts as engine meshes, and 500 surface points per part."""
    obj = generate(category, seed)
    meshes = [Mesh(p.vertices, p.faces) for p in obj.parts]
    rng = np.random.default_rng(seed)
    points = [sample_surface(p.vertices, p.faces, 500, rng).points for p in obj.parts]
    return obj, meshes, points


def test_every_category_has_a_generator():
    assert set(GENERATORS) == set(CATEGORIES) == set(TASK_JOINT_RANGE)


@pytest.mark.parametrize("category", sorted(GENERATORS))
def test_parts_are_closed_outward_meshes(category):
    for seed in SEEDS:
        obj, meshes, _ = instance(category, seed)
        assert obj.category == category
        for part, mesh in zip(obj.parts, meshes, strict=True):
            assert mesh.is_closed, (seed, part.name)
            assert mesh.is_oriented, (seed, part.name)
            assert mesh.volume > 0, (seed, part.name)
            # Nothing welded away or dropped: the part's arrays are the engine's.
            assert len(mesh.faces) == len(part.faces), (seed, part.name)


@pytest.mark.parametrize("category", sorted(GENERATORS))
def test_one_clean_surface_per_part(category):
    """Winding number and pseudo-normal sign agree everywhere: no overlaps, no flipped faces."""
    for seed in range(0, 100, 10):
        obj, meshes, _ = instance(category, seed)
        rng = np.random.default_rng(seed)
        for part, mesh in zip(obj.parts, meshes, strict=True):
            lo, hi = part.vertices.min(0), part.vertices.max(0)
            q = rng.uniform(lo - 0.005, hi + 0.005, (4000, 3))
            winding = mesh.winding_number(q)
            inside = mesh.signed_distance(q).distance < 0
            assert winding.max() < 1.01, (seed, part.name)
            assert np.array_equal(winding > 0.5, inside), (seed, part.name)


@pytest.mark.parametrize("category", ARTICULATED)
def test_parts_never_interpenetrate_within_the_limits(category):
    for seed in SEEDS:
        obj, meshes, points = instance(category, seed)
        (joint,) = obj.revolute_joints
        assert joint.lower < joint.upper
        for value in np.linspace(joint.lower, joint.upper, 7):
            poses = obj.part_poses({joint.name: value})
            for a in range(len(obj.parts)):
                for b in range(len(obj.parts)):
                    if a == b:
                        continue
                    rel = np.linalg.inv(poses[b]) @ poses[a]
                    q = points[a] @ rel[:3, :3].T + rel[:3, 3]
                    depth = -meshes[b].signed_distance(q).distance.min()
                    assert depth <= PENETRATION, (seed, value, obj.parts[a].name, depth)


@pytest.mark.parametrize("category", sorted(GENERATORS))
def test_rests_on_the_table_at_the_task_start(category):
    for seed in SEEDS:
        obj, _, _ = instance(category, seed)
        lowest = min(v[:, 2].min() for v, _ in obj.world_meshes(task_start(obj)))
        assert abs(lowest) <= 1e-9, (seed, lowest)


@pytest.mark.parametrize("category", sorted(GENERATORS))
def test_normalization_maps_into_the_unit_cube_and_back(category):
    for seed in SEEDS:
        obj, _, _ = instance(category, seed)
        for part in obj.parts:
            u = part.normalization.normalize(part.vertices)
            assert u.min() >= 0.0 and u.max() <= 1.0, (seed, part.name)
            back = part.normalization.denormalize(u)
            assert np.abs(back - part.vertices).max() <= 1e-12, (seed, part.name)


@pytest.mark.parametrize("category", sorted(GENERATORS))
def test_same_seed_same_arrays(category):
    for seed in (0, 7, 123456789):
        a, b = generate(category, seed), generate(category, seed)
        assert a.name == b.name == f"{category}_{seed}"
        assert sample_parameters(category, seed) == sample_parameters(category, seed)
        for pa, pb in zip(a.parts, b.parts, strict=True):
            assert pa.name == pb.name
            assert np.array_equal(pa.vertices, pb.vertices)
            assert np.array_equal(pa.faces, pb.faces)
        for ja, jb in zip(a.joints, b.joints, strict=True):
            assert np.array_equal(ja.origin, jb.origin) and np.array_equal(ja.axis, jb.axis)
            assert (ja.lower, ja.upper) == (jb.lower, jb.upper)
        assert np.array_equal(a.root_pose, b.root_pose)


@pytest.mark.parametrize("category", sorted(GENERATORS))
def test_parameters_differ_by_seed_and_stay_in_their_documented_ranges(category):
    module = GENERATORS[category]
    limits = parameter_ranges(category)
    assert len(limits) >= 5
    # The docstring's table lists every parameter with its range.
    for name, (lo, hi) in limits.items():
        row = re.search(rf"``{name}``\s+(\S+) \.\. (\S+)\s", module.Params.__doc__)
        assert row, name
        assert (float(row[1]), float(row[2])) == (lo, hi), name
    drawn = [dataclasses.astuple(sample_parameters(category, seed)) for seed in SEEDS]
    assert len(set(drawn)) == len(drawn)
    values = np.array(drawn)
    for k, (lo, hi) in enumerate(limits.values()):
        assert (values[:, k] >= lo).all() and (values[:, k] <= hi).all()
        assert np.ptp(values[:, k]) > 0.3 * (hi - lo)  # the range is actually explored


@pytest.mark.parametrize("category", sorted(GENERATORS))
def test_build_rejects_parameters_out_of_range(category):
    module = GENERATORS[category]
    params = sample_parameters(category, 0)
    name, (lo, hi) = next(iter(parameter_ranges(category).items()))
    for bad in (hi + 0.5 * (hi - lo), np.nan):
        with pytest.raises(InvalidInputError, match=name):
            module.build(dataclasses.replace(params, **{name: bad}))


def test_unknown_category_and_bad_seeds_are_refused():
    with pytest.raises(InvalidInputError, match=r"unknown object category 'teapot'"):
        generate("teapot", 0)
    with pytest.raises(InvalidInputError, match="unknown object category"):
        sample_parameters("Laptop", 0)
    for seed in (-1, 1.5, "3", True):
        with pytest.raises(InvalidInputError, match="non-negative integer"):
            generate("laptop", seed)


@pytest.mark.parametrize("category", sorted(GENERATORS))
def test_task_joint_range_matches_the_example_goals(category):
    from cams.objects.examples import TASK_JOINT, example_goal_document

    obj = generate(category, 5)
    spec = TASK_JOINT_RANGE[category]
    if spec is None:
        assert TASK_JOINT[category] is None and obj.joints == () and task_joint_range(obj) == {}
        return
    name, start, end = spec
    assert name == TASK_JOINT[category]
    document = example_goal_document(category)
    assert document["start"]["joints"][name] == {"fraction": start}
    assert document["stages"][-1]["end"]["joints"][name] == {"fraction": end}
    joint = obj.joint(name)
    s, e = task_joint_range(obj)[name]
    assert joint.lower <= min(s, e) < max(s, e) <= joint.upper
    assert task_start(obj) == {name: s}


def test_category_specific_geometry():
    # Laptop: the closed lid rests 0.5 mm above the base and opens past 130 degrees.
    lap = generate("laptop", 1)
    base, lid = lap.world_meshes({"lid_hinge": 0.0})
    assert abs(lid[0][:, 2].min() - base[0][:, 2].max() - 0.0005) < 1e-9
    assert lap.joint("lid_hinge").upper >= np.radians(130)
    # Bucket: resting, the handle hangs below the rim; lifted, its top is above the rim.
    bucket = generate("bucket", 1)
    joint = bucket.joint("handle_hinge")
    (body, _), (down, _) = bucket.world_meshes({"handle_hinge": joint.lower})
    (_, _), (up, _) = bucket.world_meshes({"handle_hinge": joint.upper})
    rim = body[:, 2].max()
    assert down[:, 2].max() < rim < up[:, 2].max() - 0.05
    assert np.pi / 2 < joint.upper < np.pi
    # Scissors and pliers: the halves are stacked along the vertical pivot axis.
    for category in ("scissors", "pliers"):
        obj = generate(category, 1)
        (lower, _), (upper, _) = obj.world_meshes()
        assert upper[:, 2].min() > lower[:, 2].max()
        assert np.allclose(obj.joint("pivot").axis, [0.0, 0.0, 1.0])
    # Kettle: one rigid part, its spout toward +x and its handle toward -x.
    kettle = generate("kettle", 1)
    assert len(kettle.parts) == 1 and kettle.joints == ()
    v = kettle.parts[0].vertices
    assert v[:, 0].max() > 0.1 and v[:, 0].min() < -0.1
