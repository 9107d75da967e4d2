"""Reading and writing objects: URDF (with its mesh files) and single mesh files.

URDF is the exchange format. :func:`write_urdf` writes any :class:`ArticulatedObject` as a URDF
plus one OBJ per part (coordinates with 17 significant digits, so a round trip is exact), and
a ``<cams category="..." root_pose="..."/>`` element that other tools ignore.

:func:`load_urdf` reads URDFs from anywhere and treats them as untrusted: every number it uses
is checked where it is read (count, finiteness, a non-zero axis and scale, a rigid root pose),
names that could become file names may hold no path separator and no ``..``, only mesh files
(:data:`MESH_SUFFIXES`) are read, and nothing is fetched from a URL. Mesh paths resolve so:

- ``package://NAME/path`` is ``path`` inside the package root of ``NAME``: the folder given as
  ``package_dir`` (``--package-dir`` on the command line) when there is one, else the nearest
  folder, from the URDF's own folder upward, that is named ``NAME`` or whose ``package.xml``
  declares ``<name>NAME</name>`` (the standard ROS layout ``NAME/urdf/x.urdf`` with
  ``NAME/meshes/*.obj`` needs no option).
- A relative path (or ``file://`` path) is taken from the URDF's folder.
- Either way the file must lie inside its root: the package root for ``package://``; for a
  relative path the URDF's folder, or the package root when one is known -- ``package_dir``, or
  the nearest folder above the URDF that holds a ``package.xml`` -- so ``../meshes/x.obj`` from
  ``pkg/urdf/`` loads in a ROS package and is refused elsewhere. Symbolic links are followed
  before the check.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import numpy as np

from cams.constants import MAX_FILE_NUMBER, MAX_URDF_LINKS
from cams.errors import InvalidInputError, InvalidMeshError, ModelFileError, OutputFileError
from cams.io.meshfile import read_mesh_file
from cams.objects.model import (
    CATEGORIES,
    ArticulatedObject,
    Joint,
    Part,
    rigid_pose_problem,
)
from cams.rotations import compose_pose, matrix_to_rpy, rpy_to_matrix

__all__ = ["MESH_SUFFIXES", "load_mesh_object", "load_object", "load_urdf", "write_urdf"]

#: The mesh files CAMS reads, by suffix (lower case), as objects and as URDF meshes.
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off", ".dae")

#: How much of a bad attribute value an error message quotes (characters).
_QUOTE = 60


def _categories() -> str:
    return ", ".join(sorted(CATEGORIES))


def _check_category(category: str) -> str:
    if category not in CATEGORIES:
        raise InvalidInputError(f"unknown category {category!r}; CAMS knows {_categories()}")
    return category


def file_name_problem(name: str) -> str | None:
    """Why ``name`` cannot be used as (part of) a file name inside a folder; None if it can.

    Refused: empty names, path separators (``/``, ``\\``), ``..`` anywhere, NUL and other
    control characters -- anything that could name a file outside the folder it is meant for.
    """
    if not isinstance(name, str) or not name:
        return "it is empty"
    if "/" in name or "\\" in name:
        return "it holds a path separator"
    if ".." in name:
        return "it holds '..'"
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        return "it holds a control character"
    return None


def _read_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """A mesh file's arrays, vertices welded by position (STL soups, OBJ seams)."""
    import trimesh

    vertices, faces = read_mesh_file(path)
    bad = np.flatnonzero(~np.isfinite(vertices).all(axis=1))
    if len(bad):
        raise InvalidMeshError(
            f"{os.fspath(path)!r}: {len(bad)} vertices are not finite (the first is {int(bad[0])})"
        )
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise InvalidMeshError(f"{os.fspath(path)!r}: a face refers to a vertex that is not there")
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.merge_vertices()
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def load_mesh_object(
    path: str | os.PathLike[str], category: str | None = None, name: str = ""
) -> ArticulatedObject:
    """A rigid one-part object from a mesh file (OBJ, STL, PLY, GLB, GLTF, OFF, DAE).

    The object rests on the table: its lowest point is moved to z = 0 by the root pose.

    Args:
        path: the mesh file.
        category: the object's category (one of :data:`~cams.objects.model.CATEGORIES`); a mesh
            file cannot say it, so it is required.
        name: the object's name; default: the file's stem.

    Raises:
        InvalidInputError: no or an unknown category.
        FileNotFoundError, InvalidMeshError: no mesh file, or one without valid triangles.
    """
    path = Path(path)
    if not os.path.isfile(path):  # the missing file first: it is the bigger problem
        raise FileNotFoundError(f"no mesh file at {os.fspath(path)!r}")
    if category is None:
        raise InvalidInputError(
            f"a mesh file does not say what it is: give the category of {os.fspath(path)!r} "
            f"(category=..., or --category on the command line), one of {_categories()}"
        )
    _check_category(category)
    vertices, faces = _read_mesh(path)
    root = np.eye(4)
    root[2, 3] = -vertices[:, 2].min()
    return ArticulatedObject(
        category=category,
        parts=(Part("body", vertices, faces),),
        root_pose=root,
        name=name or path.stem,
    )


def load_object(
    path: str | os.PathLike[str],
    category: str | None = None,
    package_dir: str | os.PathLike[str] | None = None,
) -> ArticulatedObject:
    """A URDF (``.urdf``, :func:`load_urdf`) or a single mesh file (:func:`load_mesh_object`).

    Args:
        path: the file; its suffix says which.
        category: the object's category; required for a mesh file, and overrides the one a
            URDF declares.
        package_dir: for a URDF, the folder ``package://`` mesh paths point into.
    """
    path = Path(path)
    if path.suffix.lower() == ".urdf":
        return load_urdf(path, category, package_dir=package_dir)
    if path.suffix.lower() in MESH_SUFFIXES:
        return load_mesh_object(path, category)
    raise InvalidInputError(
        f"cannot load {os.fspath(path)!r}: expected a .urdf or a mesh file "
        f"({', '.join(MESH_SUFFIXES)})"
    )


# --------------------------------------------------------------------------- numbers
def _fmt(values: np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in values)


# --------------------------------------------------------------------------- writing
def write_urdf(
    obj: ArticulatedObject,
    folder: str | os.PathLike[str],
    name: str | None = None,
    mesh_format: str = "obj",
) -> Path:
    """Write ``obj`` as ``folder/name.urdf`` plus ``folder/meshes/<part>.<mesh_format>``.

    ``mesh_format`` "obj" keeps every coordinate exactly (17 significant digits); "stl" is a
    compact binary float32 copy for large scans. Written to a temporary folder first and moved
    into place, so a failure leaves nothing half-written. Returns the URDF's path.

    Args:
        obj: the object.
        folder: where to write (created if missing).
        name: the URDF's file stem; default: the object's name, else its category.
        mesh_format: "obj" or "stl".

    Raises:
        InvalidInputError: a bad ``mesh_format``, or a ``name`` or part name that cannot be a
            file name inside ``folder`` (a path separator, ``..``, a control character).
        OutputFileError: the folder cannot be created or written.
    """
    if mesh_format not in ("obj", "stl"):
        raise InvalidInputError(f"mesh_format must be 'obj' or 'stl', got {mesh_format!r}")
    name = name or obj.name or obj.category
    for label, value in [("the URDF name", name), *(("part", p.name) for p in obj.parts)]:
        problem = file_name_problem(value)
        if problem is not None:
            raise InvalidInputError(
                f"{label} {value!r} cannot name a file inside the output folder: {problem}"
            )
    folder = Path(folder)
    try:
        _write_urdf_files(obj, folder, name, mesh_format)
    except OSError as err:
        raise OutputFileError(
            f"cannot write the URDF into {os.fspath(folder)!r}: {err.strerror or err}"
        ) from None
    return folder / f"{name}.urdf"


def _write_urdf_files(obj: ArticulatedObject, folder: Path, name: str, mesh_format: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=folder, prefix=".staging-"))
    try:
        (staging / "meshes").mkdir()
        robot = ET.Element("robot", name=name)
        ET.SubElement(
            robot,
            "cams",
            category=obj.category,
            root_pose=_fmt(obj.root_pose.ravel()),
        )
        for part in obj.parts:
            _write_mesh(staging / "meshes" / f"{part.name}.{mesh_format}", part)
            link = ET.SubElement(robot, "link", name=part.name)
            for tag in ("visual", "collision"):
                element = ET.SubElement(link, tag)
                ET.SubElement(element, "origin", xyz="0 0 0", rpy="0 0 0")
                geometry = ET.SubElement(element, "geometry")
                ET.SubElement(geometry, "mesh", filename=f"meshes/{part.name}.{mesh_format}")
        for joint in obj.joints:
            element = ET.SubElement(robot, "joint", name=joint.name, type=joint.kind)
            ET.SubElement(element, "parent", link=joint.parent)
            ET.SubElement(element, "child", link=joint.child)
            ET.SubElement(
                element,
                "origin",
                xyz=_fmt(joint.origin[:3, 3]),
                rpy=_fmt(matrix_to_rpy(joint.origin[:3, :3])),
            )
            if joint.kind == "revolute":
                ET.SubElement(element, "axis", xyz=_fmt(joint.axis))
                ET.SubElement(
                    element,
                    "limit",
                    lower=repr(float(joint.lower)),
                    upper=repr(float(joint.upper)),
                    effort="1",
                    velocity="1",
                )
        ET.indent(robot)
        ET.ElementTree(robot).write(
            staging / f"{name}.urdf", encoding="unicode", xml_declaration=True
        )
        # Meshes first, the URDF last: a reader never sees a URDF whose meshes are missing.
        (folder / "meshes").mkdir(exist_ok=True)
        for mesh_file in (staging / "meshes").iterdir():
            os.replace(mesh_file, folder / "meshes" / mesh_file.name)
        os.replace(staging / f"{name}.urdf", folder / f"{name}.urdf")
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _write_mesh(path: Path, part: Part) -> None:
    if path.suffix == ".stl":
        import trimesh

        trimesh.Trimesh(part.vertices, part.faces, process=False).export(os.fspath(path))
        return
    lines = [f"# CAMS part {part.name}"]
    lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in part.vertices.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in part.faces.tolist()]
    path.write_text("\n".join(lines) + "\n")


# --------------------------------------------------------------------------- reading
class _UrdfReader:
    """Reads the values of one URDF's elements, each checked, each failure one sentence."""

    def __init__(self, urdf: Path, package_dir: Path | None) -> None:
        self.urdf = urdf
        self.where = repr(os.fspath(urdf))
        self.folder = urdf.parent.resolve()
        self.package_dir = package_dir.resolve() if package_dir is not None else None

    def error(self, message: str) -> ModelFileError:
        return ModelFileError(f"{self.where}: {message}")

    def numbers(
        self, element: ET.Element | None, attribute: str, count: tuple[int, ...], what: str
    ) -> np.ndarray | None:
        """The attribute's whitespace- (or comma-) separated finite numbers; None if absent."""
        text = element.get(attribute) if element is not None else None
        if text is None:
            return None
        quoted = repr(text if len(text) <= _QUOTE else text[:_QUOTE] + "...")
        wanted = " or ".join(str(n) for n in count)
        try:
            values = np.array([float(v) for v in text.replace(",", " ").split()])
        except ValueError:
            raise self.error(f"{what} {attribute}={quoted} must be {wanted} numbers") from None
        if len(values) not in count:
            raise self.error(
                f"{what} {attribute}={quoted} must be {wanted} numbers, not {len(values)}"
            )
        if not np.isfinite(values).all():
            raise self.error(f"{what} {attribute}={quoted} must be finite numbers")
        if np.abs(values).max(initial=0.0) > MAX_FILE_NUMBER:
            raise self.error(
                f"{what} {attribute}={quoted} holds a number beyond ±{MAX_FILE_NUMBER:g}"
            )
        return values

    def origin(self, element: ET.Element | None, what: str) -> np.ndarray:
        """The (4, 4) pose of an ``<origin xyz=... rpy=...>`` child of ``element``."""
        origin = element.find("origin") if element is not None else None
        xyz = self.numbers(origin, "xyz", (3,), f"{what} <origin>")
        rpy = self.numbers(origin, "rpy", (3,), f"{what} <origin>")
        return compose_pose(
            rpy_to_matrix(rpy if rpy is not None else np.zeros(3)),
            xyz if xyz is not None else np.zeros(3),
        )

    def name(self, element: ET.Element, what: str, file_name: bool) -> str:
        name = element.get("name")
        if not name:
            raise self.error(f"a <{element.tag}> has no name")
        problem = file_name_problem(name) if file_name else None
        if problem is not None:
            raise self.error(f"{what} name {name!r} is refused: {problem}")
        return name

    def root_pose(self, extra: ET.Element | None) -> np.ndarray:
        values = self.numbers(extra, "root_pose", (16,), "<cams>")
        if values is None:
            return np.eye(4)
        pose = values.reshape(4, 4)
        problem = rigid_pose_problem(pose)
        if problem is not None:
            raise self.error(f"<cams root_pose> is not a rigid pose: {problem}")
        return pose

    def package_root(self, package: str) -> Path:
        """The root of ``package://package/``: ``package_dir``, else the nearest named folder."""
        if self.package_dir is not None:
            return self.package_dir
        for folder in (self.folder, *self.folder.parents):
            if folder.name == package or _declared_package(folder) == package:
                return folder
        raise self.error(
            f"no folder named {package!r} (or whose package.xml names it) holds the URDF, so "
            f"package://{package}/ cannot be resolved; give the package's folder with "
            "package_dir (--package-dir)"
        )

    def relative_root(self) -> Path | None:
        """The package root a relative mesh path may reach into, when one is known."""
        if self.package_dir is not None:
            return self.package_dir
        for folder in self.folder.parents:
            if (folder / "package.xml").is_file():
                return folder
        return None

    def mesh_path(self, filename: str) -> Path:
        """The checked path of a ``<mesh filename=...>`` (see the module's rules)."""
        quoted = repr(filename if len(filename) <= _QUOTE else filename[:_QUOTE] + "...")
        if "://" in filename and not filename.startswith(("package://", "file://")):
            raise self.error(f"mesh {quoted} is a URL; CAMS fetches nothing")
        if filename.startswith("package://"):
            package, _, inside = filename.removeprefix("package://").partition("/")
            problem = file_name_problem(package)
            if problem is not None:  # an empty name would match the file system's root "/"
                raise self.error(f"mesh {quoted} names no package: {problem}")
            root = self.package_root(package)
            path = (root / inside).resolve()
            if root not in path.parents:
                raise self.error(
                    f"mesh {quoted} is outside its package {package!r} at {os.fspath(root)!r}"
                )
        else:
            path = (self.folder / filename.removeprefix("file://")).resolve()
            package_root = self.relative_root()
            if self.folder not in path.parents and (
                package_root is None or package_root not in path.parents
            ):
                where = "the URDF's folder"
                if package_root is not None:
                    where += f" and its package root {os.fspath(package_root)!r}"
                else:
                    where += " (no package root is known: package_dir / --package-dir gives one)"
                raise self.error(f"mesh {quoted} is outside {where}")
        if path.suffix.lower() not in MESH_SUFFIXES:
            raise self.error(
                f"mesh {quoted} is not a mesh file CAMS reads ({', '.join(MESH_SUFFIXES)})"
            )
        return path

    def link_part(self, link: ET.Element, name: str) -> Part:
        """A link's visual meshes (else its collision meshes), merged in the link frame."""
        shapes = [
            (element, mesh)
            for tag in ("visual", "collision")
            for element in link.findall(tag)
            if (mesh := element.find("geometry/mesh")) is not None
        ]
        visual = [(e, m) for e, m in shapes if e.tag == "visual"]
        shapes = visual or shapes
        if not shapes:
            raise self.error(f"link {name!r} has no mesh geometry")
        vertices, faces, offset = [], [], 0
        for element, mesh in shapes:
            what = f"link {name!r} <mesh>"
            filename = mesh.get("filename")
            if not filename:
                raise self.error(f"{what} has no filename")
            # Every value is checked before the mesh file is read.
            scale = self.numbers(mesh, "scale", (1, 3), what)
            if scale is not None and np.any(scale == 0):
                raise self.error(f"{what} scale must not be zero (it flattens the mesh)")
            origin = self.origin(element, f"link {name!r} <{element.tag}>")
            v, f = _read_mesh(self.mesh_path(filename))
            if scale is not None:
                v = v * np.broadcast_to(scale, (3,))
                if np.prod(np.broadcast_to(scale, (3,))) < 0:
                    f = f[:, ::-1]  # a mirror turns the mesh inside out: keep faces outward
            vertices.append(v @ origin[:3, :3].T + origin[:3, 3])
            faces.append(f + offset)
            offset += len(v)
        return Part(name, np.concatenate(vertices), np.concatenate(faces))

    def joint(self, element: ET.Element, links: dict[str, Part]) -> Joint:
        name = self.name(element, "joint", file_name=False)
        kind = element.get("type")
        if kind not in ("revolute", "continuous", "fixed"):
            raise self.error(
                f"joint {name!r} is {kind or 'of no type'}; CAMS supports revolute, continuous "
                "and fixed joints"
            )
        ends = []
        for tag in ("parent", "child"):
            end = element.find(tag)
            link = end.get("link") if end is not None else None
            if link is None:
                raise self.error(f"joint {name!r} has no <{tag} link=...>")
            if link not in links:
                raise self.error(f"joint {name!r}: its {tag} {link!r} is not a link of the file")
            ends.append(link)
        origin = self.origin(element, f"joint {name!r}")
        lower, upper = -np.pi, np.pi  # continuous: one turn either way
        if kind == "revolute":
            limit = element.find("limit")
            bounds = [
                self.numbers(limit, key, (1,), f"joint {name!r} <limit>")
                for key in ("lower", "upper")
            ]
            if bounds[0] is None or bounds[1] is None:
                raise self.error(f"revolute joint {name!r} has no limits")
            lower, upper = float(bounds[0][0]), float(bounds[1][0])
            if lower > upper:
                raise self.error(f"joint {name!r}: lower limit {lower} > upper {upper}")
        axis = self.numbers(element.find("axis"), "xyz", (3,), f"joint {name!r} <axis>")
        if kind == "fixed":
            # A fixed joint has no axis (exporters often write "0 0 0"): the default stands in.
            axis, lower, upper = None, 0.0, 0.0
        elif axis is not None and not np.linalg.norm(axis) > 0:
            raise self.error(f"joint {name!r} <axis> is zero: a {kind} joint needs a direction")
        if axis is None:
            axis = np.array([1.0, 0.0, 0.0])  # the URDF default
        try:
            return Joint(
                name,
                "fixed" if kind == "fixed" else "revolute",
                ends[0],
                ends[1],
                origin,
                axis,
                lower,
                upper,
            )
        except InvalidInputError as err:  # the joint's own checks: say which file
            raise self.error(str(err)) from None


def _declared_package(folder: Path) -> str | None:
    """The ``<name>`` a ROS ``package.xml`` in ``folder`` declares, if there is one."""
    manifest = folder / "package.xml"
    if not manifest.is_file():
        return None
    try:
        element = ET.parse(manifest).getroot().find("name")
    except (ET.ParseError, OSError):
        return None
    return element.text.strip() if element is not None and element.text else None


def load_urdf(
    path: str | os.PathLike[str],
    category: str | None = None,
    package_dir: str | os.PathLike[str] | None = None,
) -> ArticulatedObject:
    """An object from a URDF and its mesh files.

    Each link becomes a part (its visual meshes, else its collision meshes, merged in the link
    frame; primitive shapes such as boxes are skipped); revolute, continuous (limits -pi..pi)
    and fixed joints are supported. Mesh paths resolve as the module docstring says.

    Args:
        path: the URDF.
        category: the object's category; default: the file's ``<cams category=...>``. Given,
            it overrides the file's.
        package_dir: the folder ``package://NAME/`` points into, for every NAME; default: the
            nearest folder above the URDF named NAME (or whose package.xml declares NAME).

    Raises:
        FileNotFoundError: no URDF or a missing mesh file.
        ModelFileError: malformed XML or values (a NaN or infinite origin, a 2-number axis, a
            zero scale, a root pose that is not rigid), unsupported joints, links without meshes,
            names with path separators or ``..``, mesh paths outside their root.
        InvalidInputError: an unknown or missing category.
        InvalidMeshError: a mesh file without valid triangles.
    """
    urdf = Path(path)
    if not os.path.isfile(urdf):  # False, not an error, for a name the file system refuses
        raise FileNotFoundError(f"no URDF at {os.fspath(urdf)!r}")
    reader = _UrdfReader(urdf, Path(package_dir) if package_dir is not None else None)
    if reader.package_dir is not None and not os.path.isdir(reader.package_dir):
        raise FileNotFoundError(f"no package folder at {os.fspath(package_dir or '')!r}")
    try:
        robot = ET.parse(urdf).getroot()
    except ET.ParseError as err:
        raise ModelFileError(f"{reader.where} is not a valid URDF: {err}") from None
    except OSError as err:
        raise ModelFileError(f"cannot read {reader.where}: {err.strerror or err}") from None
    if robot.tag != "robot":
        raise ModelFileError(f"{reader.where} is not a valid URDF: its root is <{robot.tag}>")
    extra = robot.find("cams")
    category = category or (extra.get("category") if extra is not None else None)
    if category is None:
        raise InvalidInputError(
            f"{reader.where} does not say its category; give one (category=..., or --category "
            f"on the command line) of {_categories()}"
        )
    _check_category(category)
    root_pose = reader.root_pose(extra)
    robot_name = reader.name(robot, "robot", file_name=True) if robot.get("name") else urdf.stem

    links = robot.findall("link")
    if len(links) > MAX_URDF_LINKS:
        raise reader.error(f"it has {len(links)} links; CAMS reads at most {MAX_URDF_LINKS}")
    parts: dict[str, Part] = {}
    for link in links:
        name = reader.name(link, "link", file_name=True)
        if name in parts:
            raise reader.error(f"link {name!r} appears twice")
        parts[name] = reader.link_part(link, name)
    joints = [reader.joint(element, parts) for element in robot.findall("joint")]
    seen: set[str] = set()
    for joint in joints:
        if joint.name in seen:
            raise reader.error(f"joint {joint.name!r} appears twice")
        seen.add(joint.name)

    order = _topological_parts(list(parts), joints, urdf)
    rank = {name: k for k, name in enumerate(order)}
    return ArticulatedObject(
        category=category,
        parts=tuple(parts[name] for name in order),
        joints=tuple(sorted(joints, key=lambda j: rank[j.child])),
        root_pose=root_pose,
        name=robot_name,
    )


def _topological_parts(names: list[str], joints: list[Joint], urdf: Path) -> list[str]:
    """The link names, the root first and every parent before its children."""
    children = Counter(j.child for j in joints)
    twice = sorted(c for c, n in children.items() if n > 1)
    if twice:
        raise ModelFileError(f"{os.fspath(urdf)!r}: links {twice} are the child of two joints")
    roots = [n for n in names if n not in children]
    if len(roots) != 1:
        raise ModelFileError(f"{os.fspath(urdf)!r}: expected one root link, found {roots}")
    below: dict[str, list[str]] = {}
    for joint in joints:
        below.setdefault(joint.parent, []).append(joint.child)
    order = roots
    for name in order:  # breadth first; each link is a child once, so each is visited once
        order += below.get(name, [])
    if len(order) != len(names):
        raise ModelFileError(
            f"{os.fspath(urdf)!r}: links {sorted(set(names) - set(order))} are not connected"
        )
    return order
