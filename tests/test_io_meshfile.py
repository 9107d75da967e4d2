"""Mesh files are read as one file: nothing their contents name is opened."""

import pytest
import trimesh

from cams.errors import InvalidMeshError
from cams.io import read_mesh_file


@pytest.mark.parametrize("suffix", ["obj", "stl", "ply", "glb", "off"])
def test_every_format_reads_the_box(tmp_path, suffix):
    box = trimesh.creation.box()
    path = tmp_path / f"box.{suffix}"
    box.export(path)
    vertices, faces = read_mesh_file(path)
    assert faces.shape == (12, 3)
    assert trimesh.Trimesh(vertices, faces).volume == pytest.approx(box.volume)


def test_a_gltf_with_external_buffers_is_not_followed(tmp_path):
    # The buffers sit beside the file; a reader that followed them would load the box.
    for name, data in trimesh.creation.box().export(file_type="gltf").items():
        (tmp_path / name).write_bytes(data)
    with pytest.raises(InvalidMeshError, match=r"self-contained \.glb"):
        read_mesh_file(tmp_path / "model.gltf")


def test_garbage_and_empty_files_are_one_sentence(tmp_path):
    (tmp_path / "bad.stl").write_bytes(b"\x00" * 3)
    with pytest.raises(InvalidMeshError, match=r"bad\.stl"):
        read_mesh_file(tmp_path / "bad.stl")
    (tmp_path / "empty.obj").write_text("# nothing\n")
    with pytest.raises(InvalidMeshError, match=r"empty\.obj"):
        read_mesh_file(tmp_path / "empty.obj")
    with pytest.raises(FileNotFoundError):
        read_mesh_file(tmp_path / "missing.obj")
