"""The real-asset URDF fixtures in tests/fixtures/objects/ (built by tools/make_object_fixtures.py).

Each loads with CAMS's URDF loader, has its category, parts and joint, rests on the table, and
its parts are valid engine meshes; the articulated ones stay attached without interpenetrating
(beyond what the source models by design) over their joint range.
"""

from pathlib import Path

import numpy as np
import pytest
import trimesh

from cams.geometry import Mesh
from cams.objects.model import ArticulatedObject
from cams.objects.urdf import load_urdf

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "objects"

#: name -> (category, part names, task joint or None, its limits)
EXPECTED = {
    "metaworld_laptop": ("laptop", ["base", "lid"], "lid_hinge", (0.0, 1.57)),
    "sh3d_scissors": ("scissors", ["lower_half", "upper_half"], "pivot", (0.0, 0.8)),
    "gr_kettle": ("kettle", ["body"], None, None),
    "ycb_pitcher": ("kettle", ["body"], None, None),
    "ycb_mug": ("kettle", ["body"], None, None),
}

#: Whether the engine finds each part closed (watertight). The open ones: the laptop's base
#: (laptop_keys is an open sheet), both scissors halves (the blades are open surfaces) and the
#: kettle (kettle.stl is open). The lid is closed: laptop_screen fills laptop_top's opening.
CLOSED = {
    ("metaworld_laptop", "base"): False,
    ("metaworld_laptop", "lid"): True,
    ("sh3d_scissors", "lower_half"): False,
    ("sh3d_scissors", "upper_half"): False,
    ("gr_kettle", "body"): False,
    ("ycb_pitcher", "body"): True,
    ("ycb_mug", "body"): True,
}

#: The parts that are a single closed shell, where the pseudo-normal sign is exact. The lid is
#: closed but two intersecting shells (the hinge cylinder crosses the lid slab).
SINGLE_SHELL = {("ycb_pitcher", "body"), ("ycb_mug", "body")}

#: A point well inside each part (part frame, metres): the base slab, the lid slab, the lower
#: and upper handle rings' material, a handle post of the kettle, and inside the two YCB scans.
INSIDE = {
    ("metaworld_laptop", "base"): (0.0, 0.0, 0.015),
    ("metaworld_laptop", "lid"): (0.0, 0.01, 0.15),
    ("sh3d_scissors", "lower_half"): (0.030, -0.018, -0.0107),
    ("sh3d_scissors", "upper_half"): (0.0164, 0.0053, -0.0039),
    ("gr_kettle", "body"): (0.092, 0.0, 0.15),
}

#: Deepest interpenetration allowed between the two parts over the joint range (metres).
PENETRATION_BOUND = {
    # Measured 4.0 mm: by design in Meta-World, the lid's hinge cylinder (radius 7 mm, its
    # axis 1 mm above and behind the base's back top edge) encloses that edge at every value.
    "metaworld_laptop": 4.2e-3,
    # Measured 0.21 mm: the two handle rings' pivot bosses overlap by ~0.2 mm along the axis.
    "sh3d_scissors": 0.5e-3,
}

#: Height (z extent, metres) of each fixture at rest: upright, realistic sizes.
HEIGHT = {
    "gr_kettle": (0.28, 0.30),
    "ycb_pitcher": (0.23, 0.25),
    "ycb_mug": (0.075, 0.09),
}


def load(name: str) -> ArticulatedObject:
    return load_urdf(FIXTURES / name / f"{name}.urdf")


def lowest_z(obj: ArticulatedObject, values: dict | None = None) -> float:
    return min(float(v[:, 2].min()) for v, _ in obj.world_meshes(values))


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_structure(name):
    category, parts, joint_name, limits = EXPECTED[name]
    obj = load(name)
    assert obj.name == name
    assert obj.category == category
    assert obj.part_names == parts
    if joint_name is None:
        assert obj.joints == ()
        return
    (joint,) = obj.joints
    assert joint.name == joint_name and joint.kind == "revolute"
    assert (joint.parent, joint.child) == tuple(parts)
    assert np.linalg.norm(joint.axis) == pytest.approx(1.0, abs=1e-12)
    assert (joint.lower, joint.upper) == pytest.approx(limits, abs=1e-12)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_files(name):
    folder = FIXTURES / name
    source = (folder / "SOURCE.md").read_text()
    assert "Licence" in source and "tools/make_object_fixtures.py" in source
    licences = [p for p in folder.iterdir() if p.name.upper().startswith("LICENSE")]
    assert licences, f"{name} has no licence file"
    assert all(p.stat().st_size > 100 for p in licences)


def test_fixtures_are_small():
    total = sum(p.stat().st_size for p in FIXTURES.rglob("*") if p.is_file())
    assert total < 3_000_000


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_rests_on_the_table(name):
    obj = load(name)
    # At rest (joints at 0, the closed state) the lowest point is at z = 0 (STL is float32).
    assert lowest_z(obj) == pytest.approx(0.0, abs=1e-6)
    for joint in obj.revolute_joints:
        for value in np.linspace(joint.lower, joint.upper, 5):
            assert lowest_z(obj, {joint.name: value}) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("name", sorted(HEIGHT))
def test_rigid_objects_are_upright_and_life_size(name):
    ((vertices, _),) = load(name).world_meshes()
    low, high = HEIGHT[name]
    assert low < np.ptp(vertices[:, 2]) < high
    # The handle (kettle) or the rim is the top; the footprint is wider than tall only for
    # the mug (its handle sticks out).
    assert vertices[:, 2].max() == pytest.approx(np.ptp(vertices[:, 2]), abs=1e-6)


@pytest.mark.parametrize("key", sorted(CLOSED))
def test_parts_are_engine_meshes(key):
    name, part_name = key
    part = load(name).part(part_name)
    mesh = Mesh(part.vertices, part.faces)
    assert mesh.is_closed == CLOSED[key]
    lo, hi = mesh.bounds
    size = float(np.linalg.norm(hi - lo))
    far = (lo + hi) / 2 + np.array([[2.0, 0, 0], [0, -2.0, 0], [0, 0, 2.0]]) * size
    rng = np.random.default_rng(0)
    near = rng.uniform(lo - 0.05 * size, hi + 0.05 * size, (2000, 3))
    winding = mesh.signed_distance(near, sign="winding")
    assert np.isfinite(winding.distance).all()
    assert (np.abs(mesh.winding_number(far)) < 0.05).all()
    assert (mesh.signed_distance(far, sign="winding").distance > size).all()
    if mesh.is_closed:
        assert mesh.volume > 0
    if key in SINGLE_SHELL:
        # On a closed single shell both sign modes agree away from the surface.
        pseudo = mesh.signed_distance(near).distance
        clear = np.abs(pseudo) > 1e-3
        assert np.array_equal(pseudo[clear] < 0, winding.distance[clear] < 0)
    if key in INSIDE:
        inside = np.array([INSIDE[key]])
        assert mesh.winding_number(inside)[0] > 0.5
        assert mesh.signed_distance(inside, sign="winding").distance[0] < -1e-3


def surface_points(obj: ArticulatedObject, spacing: float) -> list[np.ndarray]:
    """Each part's vertices plus about one random surface point per ``spacing``² (seeded)."""
    points = []
    for part in obj.parts:
        mesh = trimesh.Trimesh(part.vertices, part.faces, process=False)
        count = int(np.ceil(mesh.area / spacing**2))
        points.append(
            np.concatenate([part.vertices, trimesh.sample.sample_surface(mesh, count, seed=0)[0]])
        )
    return points


def separation(
    obj: ArticulatedObject, points: list[np.ndarray], value: float
) -> tuple[float, float]:
    """(deepest interpenetration, smallest distance) between the two parts at ``value``.

    The depth uses the winding-number sign (robust on open and overlapping pieces); only
    points inside the other part's bounding box can be inside it, so only those are signed.
    """
    (joint,) = obj.joints
    poses = obj.part_poses({joint.name: value})
    engines = [Mesh(p.vertices, p.faces) for p in obj.parts]
    depth, gap = 0.0, np.inf
    for i, j in ((0, 1), (1, 0)):
        relative = np.linalg.inv(poses[j]) @ poses[i]
        moved = points[i] @ relative[:3, :3].T + relative[:3, 3]
        gap = min(gap, float(np.abs(engines[j].signed_distance(moved).distance).min()))
        lo, hi = engines[j].bounds
        moved = moved[np.all((moved >= lo) & (moved <= hi), axis=1)]
        if len(moved):
            distance = engines[j].signed_distance(moved, sign="winding").distance
            depth = max(depth, float(-distance.min()))
    return depth, gap


@pytest.mark.parametrize("name", sorted(PENETRATION_BOUND))
def test_parts_stay_attached_without_interpenetrating(name):
    obj = load(name)
    (joint,) = obj.joints
    points = surface_points(obj, spacing=0.002)
    depths = []
    for value in np.linspace(joint.lower, joint.upper, 9):
        depth, gap = separation(obj, points, float(value))
        depths.append(depth)
        assert gap < 1e-3, f"{name}: the parts separate at {value:.3f} rad"
    assert max(depths) < PENETRATION_BOUND[name], f"{name}: {1000 * max(depths):.2f} mm"


def test_laptop_opens_from_closed():
    obj = load("metaworld_laptop")
    base_top = float(obj.parts[0].vertices[:, 2].max())
    closed, opened = (obj.world_meshes({"lid_hinge": v})[1][0] for v in (0.0, 1.57))
    # Closed: the lid lies flat on the base, within 2 mm above its top (away from the hinge
    # cylinder, which sits on the base's back edge).
    slab = closed[closed[:, 1] < 0.14]
    assert base_top < slab[:, 2].min() < base_top + 2e-3
    assert np.ptp(closed[:, 2]) < 0.03
    # Open (1.57): the lid stands upright behind the base, 30 cm tall.
    assert opened[:, 2].max() > 0.3
    assert opened[:, 1].min() > 0.14


def test_scissors_open_from_closed():
    obj = load("sh3d_scissors")

    def blade_gap(value: float) -> float:
        """Angle (degrees, about the pivot) between the lower blade's and the upper blade's
        facing cutting edges: negative while the blades overlap. The blades point along -x."""
        sectors = []
        for vertices, _ in obj.world_meshes({"pivot": value}):
            blade = vertices[vertices[:, 0] < -0.03]
            sectors.append(np.degrees(np.arctan2(blade[:, 1], -blade[:, 0])))
        lower, upper = sectors
        return float(lower.min() - upper.max())

    gaps = [blade_gap(v) for v in np.linspace(0.0, 0.8, 5)]
    assert -5.0 < gaps[0] < 0.0  # closed: the cutting edges have crossed (by ~3 degrees)
    assert np.all(np.diff(gaps) > 0)  # opening, monotonically
    assert gaps[-1] > 40.0
