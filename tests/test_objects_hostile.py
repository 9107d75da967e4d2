"""Objects from files a hostile or careless author wrote: URDFs, meshes, goal files, names.

Each bad input gets one typed error with one sentence (never a traceback from numpy or
json, never silently accepted), and nothing is read or written outside its folder.
"""

import json
import pickle
from pathlib import Path

import numpy as np
import pytest
import trimesh

from cams.constants import MAX_GOAL_FRAMES, MAX_GOAL_STAGES, MAX_MOTION_FRAMES, MAX_URDF_LINKS
from cams.errors import (
    GoalError,
    InvalidInputError,
    InvalidMeshError,
    ModelFileError,
    OutputFileError,
)
from cams.objects import (
    ArticulatedObject,
    Joint,
    Part,
    load_goals,
    load_mesh_object,
    load_object,
    load_urdf,
    object_trajectory,
    parse_goals,
    resolve_object,
    write_goals,
    write_urdf,
)
from cams.objects.generators import generate

BOX = trimesh.creation.box([0.1, 0.1, 0.1])

LINKS = """
<link name="base"><visual><geometry><mesh filename="a.obj"{scale}/></geometry></visual></link>
<link name="lid"><visual><geometry><mesh filename="a.obj"/></geometry></visual></link>
"""


def _urdf(folder: Path, joint: str = "", scale: str = "", cams: str = 'category="laptop"') -> Path:
    """A two-link URDF (base, lid on a hinge) beside a box mesh ``a.obj``."""
    BOX.export(folder / "a.obj")
    joint = joint or (
        '<joint name="hinge" type="revolute"><parent link="base"/><child link="lid"/>'
        '<origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="1 0 0"/>'
        '<limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>'
    )
    text = f'<robot name="r"><cams {cams}/>{LINKS.format(scale=scale)}{joint}</robot>'
    path = folder / "r.urdf"
    path.write_text(text)
    return path


def _joint(origin: str = 'xyz="0 0 0" rpy="0 0 0"', axis: str = 'xyz="1 0 0"', kind="revolute"):
    return (
        f'<joint name="hinge" type="{kind}"><parent link="base"/><child link="lid"/>'
        f'<origin {origin}/><axis {axis}/><limit lower="0" upper="1" effort="1" velocity="1"/>'
        "</joint>"
    )


# --------------------------------------------------------------------------- URDF values
@pytest.mark.parametrize(
    ("origin", "match"),
    [
        ('xyz="nan 0 0"', "must be finite numbers"),
        ('xyz="1e400 0 0"', "must be finite numbers"),
        ('rpy="0 nan 0"', "must be finite numbers"),
        ('rpy="0 0 -1e400"', "must be finite numbers"),
        ('xyz="1 2"', "must be 3 numbers, not 2"),
        ('xyz="1 2 3 4"', "must be 3 numbers, not 4"),
        ('rpy="a b c"', "must be 3 numbers"),
    ],
)
def test_a_bad_joint_origin_is_one_sentence(tmp_path, origin, match):
    path = _urdf(tmp_path, _joint(origin=origin))
    with pytest.raises(ModelFileError, match=match) as info:
        load_urdf(path)
    assert "joint 'hinge' <origin>" in str(info.value) and "r.urdf" in str(info.value)


@pytest.mark.parametrize(
    ("axis", "match"),
    [
        ('xyz="1 0"', "must be 3 numbers, not 2"),
        ('xyz="0 0 0"', "is zero"),
        ('xyz="nan 1 0"', "must be finite numbers"),
        ('xyz="inf 1 0"', "must be finite numbers"),
    ],
)
def test_a_bad_joint_axis_is_one_sentence(tmp_path, axis, match):
    with pytest.raises(ModelFileError, match=match):
        load_urdf(_urdf(tmp_path, _joint(axis=axis)))


def test_a_fixed_joint_may_have_a_zero_axis(tmp_path):
    # Exporters (the SolidWorks one) write <axis xyz="0 0 0"/> on fixed joints: it means nothing.
    obj = load_urdf(_urdf(tmp_path, _joint(axis='xyz="0 0 0"', kind="fixed")))
    assert obj.joints[0].kind == "fixed"


@pytest.mark.parametrize(
    ("scale", "match"),
    [
        (' scale="1 1"', "must be 1 or 3 numbers, not 2"),
        (' scale="nan 1 1"', "must be finite numbers"),
        (' scale="0 1 1"', "must not be zero"),
        (' scale="0"', "must not be zero"),
        (' scale="x"', "must be 1 or 3 numbers"),
    ],
)
def test_a_bad_mesh_scale_is_one_sentence(tmp_path, scale, match):
    with pytest.raises(ModelFileError, match=match):
        load_urdf(_urdf(tmp_path, scale=scale))


def test_a_mirroring_scale_keeps_the_mesh_outward(tmp_path):
    obj = load_urdf(_urdf(tmp_path, scale=' scale="-2 1 1"'))
    base = trimesh.Trimesh(obj.parts[0].vertices, obj.parts[0].faces, process=False)
    assert base.volume == pytest.approx(2 * BOX.volume)  # positive: faces still outward
    np.testing.assert_allclose(base.bounds[:, 0], [-0.1, 0.1])


@pytest.mark.parametrize(
    ("root_pose", "match"),
    [
        ("1 2 3", "must be 16 numbers, not 3"),
        (" ".join(["nan"] * 16), "must be finite numbers"),
        (" ".join(["0"] * 16), "last row is not"),
        ("2 0 0 0  0 2 0 0  0 0 2 0  0 0 0 1", "not a rotation"),
        ("-1 0 0 0  0 1 0 0  0 0 1 0  0 0 0 1", "not a rotation"),  # a mirror
        ("1 0 0 0  0 1 0 0  0 0 1 0  0 0 0 1 oops", "must be 16 numbers"),
    ],
)
def test_a_bad_root_pose_is_one_sentence(tmp_path, root_pose, match):
    path = _urdf(tmp_path, cams=f'category="laptop" root_pose="{root_pose}"')
    with pytest.raises(ModelFileError, match=match):
        load_urdf(path)


def test_a_non_finite_mesh_vertex_is_refused(tmp_path):
    (tmp_path / "bad.obj").write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n")
    with pytest.raises(InvalidMeshError, match="not finite"):
        load_mesh_object(tmp_path / "bad.obj", "kettle")


@pytest.mark.parametrize(
    ("body", "match"),
    [
        (
            LINKS.format(scale="") + LINKS.format(scale="").split("\n")[1],
            "link 'base' appears twice",
        ),
        (
            LINKS.format(scale="")
            + '<joint name="j" type="fixed"><parent link="base"/><child link="nope"/></joint>',
            "its child 'nope' is not a link",
        ),
        (
            LINKS.format(scale="") + '<joint name="j" type="fixed"><child link="lid"/></joint>',
            "has no <parent",
        ),
        (
            LINKS.format(scale="")
            + '<joint name="j" type="prismatic"><parent link="base"/><child link="lid"/></joint>',
            "CAMS supports revolute, continuous and fixed",
        ),
        (
            LINKS.format(scale="")
            + '<joint name="j" type="revolute"><parent link="base"/><child link="lid"/>'
            '<limit lower="1" upper="nan"/></joint>',
            "must be finite",
        ),
        (
            LINKS.format(scale="")
            + '<joint name="j" type="revolute"><parent link="base"/><child link="lid"/>'
            '<limit lower="1" upper="0"/></joint>',
            "lower limit 1.0 > upper 0.0",
        ),
        ('<link name="a"><visual><geometry><mesh/></geometry></visual></link>', "no filename"),
    ],
)
def test_bad_urdf_structure_is_one_sentence(tmp_path, body, match):
    BOX.export(tmp_path / "a.obj")
    (tmp_path / "r.urdf").write_text(f'<robot name="r"><cams category="laptop"/>{body}</robot>')
    with pytest.raises(ModelFileError, match=match):
        load_urdf(tmp_path / "r.urdf")


def test_too_many_links_are_refused_before_any_mesh_is_read(tmp_path):
    links = "".join(f'<link name="l{k}"/>' for k in range(MAX_URDF_LINKS + 1))
    (tmp_path / "r.urdf").write_text(f'<robot name="r"><cams category="laptop"/>{links}</robot>')
    with pytest.raises(ModelFileError, match=f"at most {MAX_URDF_LINKS}"):
        load_urdf(tmp_path / "r.urdf")


# --------------------------------------------------------------------------- names -> files
@pytest.mark.parametrize("name", ["../evil", "a/b", "a\\b", "..", "x\x00y", "a\nb"])
def test_link_and_robot_names_that_could_be_paths_are_refused(tmp_path, name):
    BOX.export(tmp_path / "a.obj")
    link = (
        f'<link name="{name}"><visual><geometry><mesh filename="a.obj"/></geometry></visual></link>'
    )
    # As character references: XML would turn a raw newline in an attribute into a space.
    text = f'<robot name="r"><cams category="kettle"/>{link}</robot>'
    (tmp_path / "r.urdf").write_text(text.replace("\x00", "&#0;").replace("\n", "&#10;"))
    if "\x00" in name:  # XML cannot even hold NUL: the parser refuses the file
        with pytest.raises(ModelFileError, match="not a valid URDF"):
            load_urdf(tmp_path / "r.urdf")
        return
    with pytest.raises(ModelFileError, match=r"link name .* is refused"):
        load_urdf(tmp_path / "r.urdf")
    (tmp_path / "s.urdf").write_text(
        f'<robot name="{name.replace(chr(10), "&#10;")}"><cams category="kettle"/>'
        '<link name="a"><visual><geometry><mesh filename="a.obj"/></geometry></visual></link>'
        "</robot>"
    )
    with pytest.raises(ModelFileError, match=r"robot name .* is refused"):
        load_urdf(tmp_path / "s.urdf")


@pytest.mark.parametrize("name", ["../escaped", "sub/part", "..", ""])
def test_write_urdf_never_writes_outside_its_folder(tmp_path, name):
    out = tmp_path / "out"
    obj = ArticulatedObject("kettle", (Part(name, BOX.vertices, BOX.faces),))
    with pytest.raises(InvalidInputError, match="cannot name a file inside the output folder"):
        write_urdf(obj, out, name="fine")
    good = ArticulatedObject("kettle", (Part("body", BOX.vertices, BOX.faces),))
    if name:
        with pytest.raises(InvalidInputError, match="the URDF name"):
            write_urdf(good, out, name=name)
    assert not list(tmp_path.rglob("*"))  # refused before anything is written


def test_write_urdf_into_a_blocked_folder_is_one_sentence(tmp_path):
    (tmp_path / "file").write_text("")
    obj = ArticulatedObject("kettle", (Part("body", BOX.vertices, BOX.faces),))
    with pytest.raises(OutputFileError, match="cannot write the URDF into"):
        write_urdf(obj, tmp_path / "file" / "sub")


# --------------------------------------------------------------------------- package:// paths
def _ros_package(root: Path, folder: str, mesh_ref: str, manifest: str | None = None) -> Path:
    """``root/folder/urdf/x.urdf`` using ``mesh_ref``, with ``root/folder/meshes/a.obj``."""
    package = root / folder
    (package / "urdf").mkdir(parents=True)
    (package / "meshes").mkdir()
    BOX.export(package / "meshes" / "a.obj")
    if manifest is not None:
        (package / "package.xml").write_text(f"<package><name>{manifest}</name></package>")
    urdf = package / "urdf" / "x.urdf"
    urdf.write_text(
        '<robot name="x"><cams category="kettle"/><link name="body"><visual><geometry>'
        f'<mesh filename="{mesh_ref}"/></geometry></visual></link></robot>'
    )
    return urdf


def test_package_paths_resolve_in_the_standard_ros_layout(tmp_path):
    urdf = _ros_package(tmp_path, "my_pkg", "package://my_pkg/meshes/a.obj")
    assert len(load_urdf(urdf).parts[0].vertices) == 8


def test_package_paths_follow_package_xml_when_the_folder_is_renamed(tmp_path):
    urdf = _ros_package(tmp_path, "my_pkg-main", "package://my_pkg/meshes/a.obj", "my_pkg")
    assert len(load_urdf(urdf).parts[0].vertices) == 8


def test_an_unknown_package_says_how_to_give_it(tmp_path):
    urdf = _ros_package(tmp_path, "elsewhere", "package://my_pkg/meshes/a.obj")
    with pytest.raises(ModelFileError, match=r"no folder named 'my_pkg'.*package_dir"):
        load_urdf(urdf)
    assert len(load_urdf(urdf, package_dir=tmp_path / "elsewhere").parts) == 1


def test_a_package_path_stays_inside_its_package(tmp_path):
    BOX.export(tmp_path / "secret.obj")
    urdf = _ros_package(tmp_path, "my_pkg", "package://my_pkg/../secret.obj")
    with pytest.raises(ModelFileError, match="outside its package 'my_pkg'"):
        load_urdf(urdf)
    with pytest.raises(ModelFileError, match="outside its package"):
        load_urdf(urdf, package_dir=tmp_path / "my_pkg")
    # An empty package name must not match the file system's root, whose name is "".
    nameless = _ros_package(tmp_path / "n", "my_pkg", f"package:///{tmp_path}/secret.obj")
    with pytest.raises(ModelFileError, match="names no package"):
        load_urdf(nameless)


def test_a_relative_path_may_reach_into_its_package_only(tmp_path):
    # ../meshes from pkg/urdf/: inside the package when one is known, refused otherwise.
    ros = _ros_package(tmp_path / "a", "my_pkg", "../meshes/a.obj", manifest="my_pkg")
    assert len(load_urdf(ros).parts) == 1
    bare = _ros_package(tmp_path / "b", "my_pkg", "../meshes/a.obj")
    with pytest.raises(ModelFileError, match=r"outside the URDF's folder .*--package-dir"):
        load_urdf(bare)
    assert len(load_urdf(bare, package_dir=tmp_path / "b" / "my_pkg").parts) == 1
    BOX.export(tmp_path / "a" / "secret.obj")
    leaving = _ros_package(tmp_path / "c", "my_pkg", "../../../a/secret.obj", manifest="p")
    with pytest.raises(ModelFileError, match="outside the URDF's folder and its package root"):
        load_urdf(leaving)


def test_only_mesh_files_are_read(tmp_path):
    (tmp_path / "a.zip").write_bytes(b"PK")
    (tmp_path / "r.urdf").write_text(
        '<robot name="r"><cams category="kettle"/><link name="a"><visual><geometry>'
        '<mesh filename="a.zip"/></geometry></visual></link></robot>'
    )
    with pytest.raises(ModelFileError, match="not a mesh file CAMS reads"):
        load_urdf(tmp_path / "r.urdf")


# --------------------------------------------------------------------------- categories
def test_a_mesh_file_needs_its_category(tmp_path):
    BOX.export(tmp_path / "thing.stl")
    for load in (load_mesh_object, load_object, resolve_object):
        with pytest.raises(InvalidInputError, match="bucket, kettle, laptop, pliers, scissors"):
            load(tmp_path / "thing.stl")
    assert load_object(tmp_path / "thing.stl", "kettle").category == "kettle"
    assert resolve_object(str(tmp_path / "thing.stl"), category="bucket").category == "bucket"


def test_a_urdf_without_a_category_takes_one_from_the_caller(tmp_path):
    path = _urdf(tmp_path, cams='root_pose="1 0 0 0 0 1 0 0 0 0 1 0.5 0 0 0 1"')
    with pytest.raises(InvalidInputError, match="does not say its category"):
        load_urdf(path)
    obj = load_object(path, category="laptop")
    assert obj.category == "laptop" and obj.root_pose[2, 3] == 0.5
    with pytest.raises(InvalidInputError, match="unknown category 'toaster'"):
        load_urdf(path, category="toaster")


# --------------------------------------------------------------------------- OBJECT names
@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("laptop:²", "whole number"),
        ("laptop:٣", "whole number"),  # an Arabic-Indic digit: isdigit() says yes
        ("laptop:", "whole number"),
        ("laptop:-1", "whole number"),
        ("laptop:1" + "0" * 5000, "whole number"),
        ("laptop:9223372036854775808", "whole number"),  # 2**63
        ("toaster:3", "neither a file nor CATEGORY"),
    ],
)
def test_bad_object_names_are_one_sentence(spec, match):
    with pytest.raises(InvalidInputError, match=match):
        resolve_object(spec)


def test_procedural_names_resolve(tmp_path):
    assert resolve_object("laptop:3").name == generate("laptop", 3).name
    assert resolve_object("bucket").name == "bucket_0"
    with pytest.raises(InvalidInputError, match="is a laptop, but the category given"):
        resolve_object("laptop:3", category="bucket")


# --------------------------------------------------------------------------- the object model
def test_parts_validate_and_own_their_arrays():
    vertices = np.array(BOX.vertices)
    part = Part("p", vertices, BOX.faces)
    vertices[0] = 99.0  # the caller's array is not the part's
    assert part.vertices[0, 0] != 99.0
    with pytest.raises(ValueError, match="read-only"):
        part.vertices[0, 0] = 1.0
    bad = np.array(BOX.vertices)
    bad[3, 1] = np.inf
    with pytest.raises(InvalidMeshError, match="vertex 3 is not finite"):
        Part("p", bad, BOX.faces)
    with pytest.raises(InvalidMeshError, match="face indices"):
        Part("p", BOX.vertices, BOX.faces + 100)
    with pytest.raises(InvalidMeshError, match="shape"):
        Part("p", BOX.vertices[:, :2], BOX.faces)


def test_objects_refuse_unknown_categories_and_non_rigid_poses():
    part = Part("p", BOX.vertices, BOX.faces)
    with pytest.raises(InvalidInputError, match="unknown category 'toaster'"):
        ArticulatedObject("toaster", (part,))
    for pose in (np.full((4, 4), np.nan), np.zeros((4, 4)), np.diag([2.0, 2, 2, 1]), np.eye(3)):
        with pytest.raises(InvalidInputError, match="not a rigid pose"):
            ArticulatedObject("kettle", (part,), root_pose=pose)
    with pytest.raises(InvalidInputError, match="axis must be 3 numbers"):
        Joint("j", "revolute", "a", "b", np.eye(4), [1.0, 0.0], 0.0, 1.0)
    with pytest.raises(InvalidInputError, match="limits must be finite"):
        Joint("j", "revolute", "a", "b", np.eye(4), [1.0, 0, 0], 0.0, np.nan)


def test_joint_limits_too_large_to_rotate_by_are_refused(tmp_path, recwarn):
    # lower="-1e300" upper="1e300" passed the finiteness check, then the example goal's pose
    # was NaN and `cams object render` crashed with a traceback.
    with pytest.raises(InvalidInputError, match=r"limits \[-1e\+300, 1e\+300\] are too large"):
        Joint("j", "revolute", "a", "b", np.eye(4), [1.0, 0, 0], -1e300, 1e300)
    huge = _joint().replace('lower="0" upper="1"', 'lower="0" upper="1e200"')
    with pytest.raises(ModelFileError, match=r"holds a number beyond ±1e\+06") as info:
        load_urdf(_urdf(tmp_path, huge))
    assert "r.urdf" in str(info.value)  # names the file, as the reader's own checks do
    Joint("j", "revolute", "a", "b", np.eye(4), [1.0, 0, 0], -1e16, 1e16)  # large, still usable
    Joint("j", "fixed", "a", "b", np.eye(4), [1.0, 0, 0], -1e300, 1e300)  # fixed: not rotated
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_each_part_has_one_cached_engine_mesh():
    obj = generate("laptop", 1)
    meshes = obj.engine_meshes()
    assert len(meshes) == len(obj.parts)
    assert all(a is b for a, b in zip(meshes, obj.engine_meshes(), strict=True))
    assert obj.parts[1].engine_mesh() is meshes[1]
    np.testing.assert_array_equal(meshes[0].vertices.shape[1], 3)
    # The cache is not pickled: the copy builds its own mesh, with the same arrays.
    again = pickle.loads(pickle.dumps(obj.parts[0]))
    assert not again._engine_mesh
    np.testing.assert_array_equal(again.engine_mesh().faces, meshes[0].faces)


# --------------------------------------------------------------------------- goal files
@pytest.fixture(scope="module")
def laptop():
    return generate("laptop", 0)


def _stage(end, name="open", frames=5):
    return {"stages": [{"name": name, "frames": frames, "end": end}]}


@pytest.mark.parametrize("joints", [["lid_hinge", 1.0], "lid_hinge", 3, True])
def test_joints_that_are_not_an_object_are_one_sentence(laptop, joints):
    with pytest.raises(GoalError, match="joints must be an object of joint name -> value"):
        parse_goals(_stage({"joints": joints}), laptop)


def test_a_deeply_nested_goal_file_is_one_sentence(laptop, tmp_path):
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(GoalError, match="nested too deeply"):
        load_goals(tmp_path / "deep.json", laptop)
    (tmp_path / "long.json").write_text('{"version": 1' + "0" * 5000 + "}")
    with pytest.raises(GoalError, match="ordinary numbers") as info:
        load_goals(tmp_path / "long.json", laptop)
    assert "set_int_max_str_digits" not in str(info.value)  # Python's advice is not ours


def test_a_key_given_twice_is_refused(laptop, tmp_path):
    # JSON keeps the last of two equal keys: a misspelt duplicate would win without a word.
    (tmp_path / "twice.json").write_text(
        '{"stages": [{"name": "open", "frames": 5, "frames": 50, "end": {}}]}'
    )
    with pytest.raises(GoalError, match="names the key 'frames' twice"):
        load_goals(tmp_path / "twice.json", laptop)


def test_a_goal_position_farther_than_any_table_is_one_sentence(laptop):
    far = {"root_pose": {"position": [1e300, 0.0, 0.0], "axis_angle": [0.0, 0.0, 0.0]}}
    with pytest.raises(GoalError, match="more than 1000 m from the origin"):
        parse_goals(_stage(far), laptop)


@pytest.mark.parametrize(
    ("joint", "scale", "match"),
    [
        (_joint(origin='xyz="1e300 0 0"'), "", r"holds a number beyond ±1e\+06"),
        (_joint(axis='xyz="1e308 1e308 0"'), "", r"holds a number beyond ±1e\+06"),
        ("", ' scale="1e300 1 1"', r"holds a number beyond ±1e\+06"),
        (_joint(origin='xyz="2000 0 0"'), "", "more than 1000 m from the origin"),
        ("", ' scale="1e5 1e5 1e5"', "more than 1000 m from the part's origin"),
    ],
)
def test_huge_finite_urdf_numbers_are_one_sentence_without_warnings(tmp_path, joint, scale, match):
    # pytest turns warnings into errors here, so numpy's overflow warnings would fail too.
    with pytest.raises((ModelFileError, InvalidInputError), match=match):
        load_urdf(_urdf(tmp_path, joint, scale=scale))


def test_a_root_pose_farther_than_any_table_is_one_sentence(tmp_path):
    far = "1 0 0 2000 0 1 0 0 0 0 1 0 0 0 0 1"
    with pytest.raises((ModelFileError, InvalidInputError), match="more than 1000 m"):
        load_urdf(_urdf(tmp_path, cams=f'category="laptop" root_pose="{far}"'))


def test_the_example_task_that_does_not_fit_says_to_give_goals(tmp_path):
    from cams.objects import load_mesh_object
    from cams.objects.examples import example_goals

    BOX.export(tmp_path / "box.obj")
    with pytest.raises(GoalError) as info:
        example_goals(load_mesh_object(tmp_path / "box.obj", category="laptop"))
    assert info.value.problems[-1].endswith("(--goals on the command line)")


def test_every_unknown_key_is_reported(laptop):
    document = {
        "stages": [
            {
                "name": "move",
                "frames": 5,
                "durtion": 3,
                "end": {
                    "root_pose": {"xyz": [0, 0, 0], "rpy": [0, 0, 0]},
                    "joint": {"lid_hinge": 1.0},
                },
            },
            {"name": "typo", "frames": 5, "end": {"root_pose": {"positon": [0.1, 0, 0]}}},
            {
                "name": "offset",
                "frames": 5,
                "end": {"root_pose": {"offset": {"position": [0.1, 0, 0], "angle": 1}}},
            },
            {"name": "nested", "frames": 5, "end": {"root_pose": {"offset": {"offset": {}}}}},
        ],
    }
    with pytest.raises(GoalError) as info:
        parse_goals(document, laptop)
    problems = info.value.problems
    text = "\n".join(problems)
    for key in ("'durtion'", "'joint'", "'xyz'", "'rpy'", "'positon'", "'angle'", "'offset'"):
        assert key in text, key
    assert len(problems) == 6  # stage keys, state keys, and one per bad pose


def test_goal_files_are_bounded(laptop):
    many = {"stages": [{"name": f"s{k}", "frames": 1} for k in range(MAX_GOAL_STAGES + 1)]}
    with pytest.raises(GoalError, match=f"at most {MAX_GOAL_STAGES}"):
        parse_goals(many, laptop)
    with pytest.raises(GoalError, match="frames must be a positive integer up to"):
        parse_goals(_stage({}, frames=10**100), laptop)
    half = MAX_GOAL_FRAMES // 2 + 1
    long = {"stages": [{"name": "a", "frames": half}, {"name": "b", "frames": half}]}
    with pytest.raises(GoalError, match=f"CAMS takes at most {MAX_GOAL_FRAMES}"):
        parse_goals(long, laptop)
    assert MAX_GOAL_FRAMES <= MAX_MOTION_FRAMES  # a goal sequence always fits a motion file


@pytest.mark.parametrize(
    ("document", "match"),
    [
        (_stage({"joints": {"lid_hinge": {"fraction": True}}}), "fraction must be between"),
        (_stage({"root_pose": {"position": [0, 0, float("nan")]}}), "3 finite numbers"),
        (_stage({"root_pose": {"position": [True, 0, 0]}}), "3 finite numbers"),
        (_stage({"root_pose": [0, 0, 0]}), "root_pose must be"),
        ({**_stage({}), "version": True}, "version True is not supported"),
        ({**_stage({}), "category": ["laptop"]}, "category must be a string"),
        ({"stages": [{"name": 3, "frames": 2}]}, "name must be a non-empty string"),
        (
            {"stages": [{"name": "a", "frames": 1}], "part_poses": [[[float("nan")] * 6] * 2] * 2},
            "part_poses must be finite numbers",
        ),
        (
            {
                "start": {},
                "stages": [{"name": "a", "frames": 1}],
                "part_poses": [[[0] * 6] * 2] * 2,
            },
            "part_poses gives every state, so start must not be given too",
        ),
    ],
)
def test_bad_goal_values_are_one_sentence_each(laptop, document, match):
    with pytest.raises(GoalError, match=match):
        parse_goals(document, laptop)


def test_numbers_too_large_for_a_finite_pose_are_one_sentence(laptop, recwarn):
    # Finite in the file, but the rotation of 1e300 rad and offsets adding up past 1e308 made
    # NaN and inf poses that crashed the renderer with a traceback.
    huge_angle = _stage({"root_pose": {"position": [0, 0, 0], "axis_angle": [1e300, 0, 0]}})
    far = {"root_pose": {"offset": {"position": [1e308, 0, 0]}}}
    adding_up = {"stages": [{"name": n, "frames": 5, "end": far} for n in ("a", "b")]}
    with pytest.raises(GoalError) as info:
        parse_goals(huge_angle, laptop)
    assert info.value.problems == ["stage 'open': root_pose values too large to make a finite pose"]
    with pytest.raises(GoalError) as info:
        parse_goals(adding_up, laptop)
    assert info.value.problems == [
        f"stage '{n}': root_pose puts the object more than 1000 m from the origin" for n in "ab"
    ]
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_write_goals_is_atomic(laptop, tmp_path):
    goals = parse_goals(_stage({"joints": {"lid_hinge": {"fraction": 0.5}}}), laptop)
    (tmp_path / "folder.json").mkdir()
    with pytest.raises(OutputFileError, match="it is a folder"):
        write_goals(goals, tmp_path / "folder.json")
    write_goals(goals, tmp_path / "g.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.json", "g.json"]
    assert json.loads((tmp_path / "g.json").read_text())["stages"][0]["name"] == "open"


def test_trajectories_and_goals_name_their_stage_boundaries_alike(laptop):
    goals = parse_goals(
        {"stages": [{"name": "a", "frames": 3}, {"name": "b", "frames": 4}]}, laptop
    )
    trajectory = object_trajectory(laptop, goals)
    assert list(goals.stage_boundaries) == [0, 3, 7] == list(trajectory.stage_boundaries)
    assert not hasattr(goals, "boundaries") and not hasattr(trajectory, "boundaries")
