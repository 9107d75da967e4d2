"""Our validating URDF reader against yourdfpy, an independent reader, on real files."""

from pathlib import Path

import numpy as np
import pytest
import trimesh
import yourdfpy

from cams.objects import load_urdf, write_urdf
from cams.objects.generators import generate

FIXTURES = sorted((Path(__file__).parent / "fixtures" / "objects").glob("*/*.urdf"))


def _link_mesh(urdf: yourdfpy.URDF, link: str) -> trimesh.Trimesh | None:
    """A link's visual meshes, merged in the link frame, as yourdfpy (trimesh) loads them."""
    scene = urdf.scene
    meshes = []
    for node in scene.graph.nodes_geometry:
        transform, geometry = scene.graph.get(node)
        parent = scene.graph.transforms.parents.get(node)
        if parent != link:
            continue
        mesh = scene.geometry[geometry].copy()
        mesh.apply_transform(np.linalg.inv(scene.graph.get(link)[0]) @ transform)
        meshes.append(mesh)
    return trimesh.util.concatenate(meshes) if meshes else None


def _compare(path: Path) -> None:
    ours = load_urdf(path, category="laptop")  # the category does not change the geometry
    theirs = yourdfpy.URDF.load(str(path), build_collision_scene_graph=False)
    assert sorted(ours.part_names) == sorted(theirs.link_map)
    by_name = {j.name: j for j in ours.joints}
    assert sorted(by_name) == sorted(theirs.joint_map)
    for name, joint in theirs.joint_map.items():
        mine = by_name[name]
        assert (mine.parent, mine.child) == (joint.parent, joint.child)
        origin = np.eye(4) if joint.origin is None else joint.origin
        np.testing.assert_allclose(mine.origin, origin, atol=1e-12)
        if mine.kind == "revolute":
            np.testing.assert_allclose(mine.axis, joint.axis / np.linalg.norm(joint.axis))
            if joint.type == "revolute":
                assert (mine.lower, mine.upper) == pytest.approx(
                    (joint.limit.lower, joint.limit.upper)
                )
    for part in ours.parts:
        mesh = _link_mesh(theirs, part.name)
        assert mesh is not None
        # The same surface in the same frame: equal areas and bounding boxes.
        assert trimesh.Trimesh(part.vertices, part.faces).area == pytest.approx(mesh.area)
        np.testing.assert_allclose(
            np.sort(part.vertices, axis=0)[[0, -1]],
            np.sort(mesh.vertices, axis=0)[[0, -1]],
            atol=1e-9,
        )


@pytest.mark.parametrize("path", FIXTURES, ids=[p.parent.name for p in FIXTURES])
def test_real_urdfs_read_like_yourdfpy(path):
    _compare(path)


@pytest.mark.parametrize("category", ["laptop", "bucket", "scissors", "pliers", "kettle"])
def test_written_instances_read_like_yourdfpy(tmp_path, category):
    _compare(write_urdf(generate(category, 2), tmp_path / category))
