"""Reading and writing objects: URDF (with its mesh files) and single mesh files.

URDF is the exchange format. :func:`write_urdf` writes any :class:`ArticulatedObject` as a URDF
plus one OBJ per part (coordinates with 17 significant digits, so a round trip is exact), and
a ``<cams category="..." root_pose="..."/>`` element that other tools ignore. :func:`load_urdf`
reads URDFs from anywhere (yourdfpy parses the XML); mesh paths resolve inside the URDF's own
folder, and nothing is fetched from a URL.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from cams.errors import InvalidInputError, ModelFileError
from cams.geometry.mesh import read_mesh_file
from cams.objects.model import CATEGORIES, ArticulatedObject, Joint, Part

__all__ = ["load_mesh_object", "load_object", "load_urdf", "write_urdf"]

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")


def _check_category(category: str) -> str:
    if category not in CATEGORIES:
        raise InvalidInputError(f"unknown category {category!r}; CAMS knows {sorted(CATEGORIES)}")
    return category


def _read_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """A mesh file's arrays, vertices welded by position (STL soups, OBJ seams)."""
    import trimesh

    mesh = trimesh.Trimesh(*read_mesh_file(path), process=False)
    mesh.merge_vertices()
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def load_mesh_object(
    path: str | os.PathLike[str], category: str = "kettle", name: str = ""
) -> ArticulatedObject:
    """A rigid one-part object from a mesh file (OBJ, STL, PLY, GLB: whatever trimesh reads).

    The object rests on the table: its lowest point is moved to z = 0 by the root pose.
    """
    vertices, faces = _read_mesh(Path(path))
    root = np.eye(4)
    root[2, 3] = -vertices[:, 2].min()
    return ArticulatedObject(
        category=_check_category(category),
        parts=(Part("body", vertices, faces),),
        root_pose=root,
        name=name or Path(path).stem,
    )


def load_object(path: str | os.PathLike[str], category: str | None = None) -> ArticulatedObject:
    """A URDF (``.urdf``) or a single mesh file, by suffix."""
    path = Path(path)
    if path.suffix.lower() == ".urdf":
        return load_urdf(path, category)
    if path.suffix.lower() in MESH_SUFFIXES:
        return load_mesh_object(path, category or "kettle")
    raise InvalidInputError(
        f"cannot load {os.fspath(path)!r}: expected a .urdf or a mesh file "
        f"({', '.join(MESH_SUFFIXES)})"
    )


# --------------------------------------------------------------------------- poses
def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _matrix_rpy(rotation: np.ndarray) -> np.ndarray:
    pitch = np.arctan2(-rotation[2, 0], np.hypot(rotation[0, 0], rotation[1, 0]))
    if np.hypot(rotation[0, 0], rotation[1, 0]) < 1e-12:  # gimbal lock: roll absorbs yaw
        return np.array([np.arctan2(-rotation[1, 2], rotation[1, 1]), pitch, 0.0])
    roll = np.arctan2(rotation[2, 1], rotation[2, 2])
    yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
    return np.array([roll, pitch, yaw])


def _pose(xyz: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = _rpy_matrix(rpy)
    pose[:3, 3] = xyz
    return pose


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
    """
    if mesh_format not in ("obj", "stl"):
        raise InvalidInputError(f"mesh_format must be 'obj' or 'stl', got {mesh_format!r}")
    folder = Path(folder)
    name = name or obj.name or obj.category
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
                rpy=_fmt(_matrix_rpy(joint.origin[:3, :3])),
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
    return folder / f"{name}.urdf"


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
def _resolve_mesh(urdf: Path, filename: str) -> Path:
    if "://" in filename and not filename.startswith(("package://", "file://")):
        raise ModelFileError(
            f"{os.fspath(urdf)!r}: mesh {filename!r} is a URL; CAMS fetches nothing"
        )
    relative = filename.split("://", 1)[-1]
    if filename.startswith("package://"):  # package://<pkg>/path: taken relative to the URDF
        relative = relative.split("/", 1)[-1]
    folder = urdf.parent.resolve()
    path = (folder / relative).resolve()
    if folder not in path.parents:
        raise ModelFileError(f"{os.fspath(urdf)!r}: mesh {filename!r} is outside the URDF's folder")
    return path


def load_urdf(path: str | os.PathLike[str], category: str | None = None) -> ArticulatedObject:
    """An object from a URDF and its mesh files.

    Each link becomes a part (its visual meshes, else its collision meshes, merged in the link
    frame); revolute, continuous and fixed joints are supported. The category comes from the
    file's ``<cams category=...>`` element or the ``category`` argument.

    Raises:
        FileNotFoundError: no URDF or a missing mesh file.
        ModelFileError: malformed XML, unsupported joints, links without meshes.
        InvalidInputError: an unknown or missing category.
    """
    import yourdfpy

    urdf = Path(path)
    if not urdf.is_file():
        raise FileNotFoundError(f"no URDF at {os.fspath(urdf)!r}")
    try:
        tree = ET.parse(urdf)
        robot = yourdfpy.URDF.load(
            os.fspath(urdf),
            load_meshes=False,
            build_scene_graph=False,
            build_collision_scene_graph=False,
        ).robot
    except (ET.ParseError, yourdfpy.URDFError, ValueError, KeyError, AttributeError) as err:
        raise ModelFileError(f"{os.fspath(urdf)!r} is not a valid URDF: {err}") from None
    extra = tree.getroot().find("cams")
    category = category or (extra.get("category") if extra is not None else None)
    if category is None:
        raise InvalidInputError(
            f"{os.fspath(urdf)!r} does not say its category; pass one of {sorted(CATEGORIES)}"
        )
    root_pose = np.eye(4)
    if extra is not None and extra.get("root_pose"):
        root_pose = np.array([float(x) for x in extra.get("root_pose", "").split()]).reshape(4, 4)

    parts = {}
    for link in robot.links:
        shapes = [v for v in link.visuals if v.geometry is not None and v.geometry.mesh is not None]
        if not shapes:
            shapes = [
                c for c in link.collisions if c.geometry is not None and c.geometry.mesh is not None
            ]
        if not shapes:
            raise ModelFileError(f"{os.fspath(urdf)!r}: link {link.name!r} has no mesh geometry")
        vertices, faces, offset = [], [], 0
        for shape in shapes:
            v, f = _read_mesh(_resolve_mesh(urdf, shape.geometry.mesh.filename))
            scale = shape.geometry.mesh.scale
            if scale is not None:
                v = v * np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,))
            origin = shape.origin if shape.origin is not None else np.eye(4)
            vertices.append(v @ origin[:3, :3].T + origin[:3, 3])
            faces.append(f + offset)
            offset += len(v)
        parts[link.name] = Part(link.name, np.concatenate(vertices), np.concatenate(faces))

    joints = []
    for j in robot.joints:
        if j.type not in ("revolute", "continuous", "fixed"):
            raise ModelFileError(
                f"{os.fspath(urdf)!r}: joint {j.name!r} is {j.type}; "
                "CAMS supports revolute and fixed joints"
            )
        origin = j.origin if j.origin is not None else np.eye(4)
        lower, upper = 0.0, 0.0
        if j.type == "revolute":
            if j.limit is None or j.limit.lower is None or j.limit.upper is None:
                raise ModelFileError(
                    f"{os.fspath(urdf)!r}: revolute joint {j.name!r} has no limits"
                )
            lower, upper = float(j.limit.lower), float(j.limit.upper)
        elif j.type == "continuous":
            lower, upper = -np.pi, np.pi
        axis = np.asarray(j.axis if j.axis is not None else [1.0, 0.0, 0.0], dtype=np.float64)
        kind = "fixed" if j.type == "fixed" else "revolute"
        joints.append(
            Joint(j.name, kind, j.parent, j.child, np.asarray(origin), axis, lower, upper)
        )

    order = _topological_parts(list(parts), joints, urdf)
    return ArticulatedObject(
        category=_check_category(category),
        parts=tuple(parts[name] for name in order),
        joints=tuple(sorted(joints, key=lambda j: order.index(j.child))),
        root_pose=root_pose,
        name=robot.name,
    )


def _topological_parts(names: list[str], joints: list[Joint], urdf: Path) -> list[str]:
    children = {j.child for j in joints}
    roots = [n for n in names if n not in children]
    if len(roots) != 1:
        raise ModelFileError(f"{os.fspath(urdf)!r}: expected one root link, found {roots}")
    order = roots
    for name in order:
        order += [j.child for j in joints if j.parent == name and j.child not in order]
    if len(order) != len(names):
        raise ModelFileError(
            f"{os.fspath(urdf)!r}: links {sorted(set(names) - set(order))} are not connected"
        )
    return order
