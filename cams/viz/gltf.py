"""An animated binary glTF (GLB) of a motion: the hand and the object's parts, playing.

glTF 2.0 as the specification writes it, in numpy and json alone. The hand is one mesh whose
morph targets are its frames (vertex offsets from frame 0), played by a weights animation that
goes from one frame's target to the next's: exact for any hand model (MANO's pose blend shapes
included), where a skin would keep only four joints per vertex. Each part is a mesh whose node
moves with a translation and a rotation animation. A root node turns CAMS's z-up world into
glTF's y-up, so the table lies flat in Blender and any viewer. Times are frame / fps.
"""

from __future__ import annotations

import json
import os
import struct
from typing import Any

import numpy as np

from cams.io.atomic import write_bytes_atomic

__all__ = ["glb_bytes", "write_glb"]

_FLOAT, _UINT32 = 5126, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
#: The root node's rotation (x, y, z, w): -90 degrees about x takes z-up to y-up.
_Z_UP_TO_Y_UP = [-np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)]


def _quaternions(rotations: np.ndarray) -> np.ndarray:
    """(T, 4) unit quaternions (x, y, z, w) of rotation matrices (T, 3, 3)."""
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(rotations).as_quat()
    # Keep consecutive quaternions on one hemisphere, so LINEAR playback takes the short way.
    for t in range(1, len(q)):
        if q[t] @ q[t - 1] < 0:
            q[t] = -q[t]
    return np.asarray(q)


class _Builder:
    """The buffer, buffer views and accessors of one GLB."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []

    def add(
        self, data: np.ndarray, kind: str, target: int | None = None, bounds: bool = False
    ) -> int:
        """The accessor index of ``data`` (float32 or uint32) laid out as ``kind``."""
        array = np.ascontiguousarray(data, dtype=np.uint32 if kind == "SCALAR_INT" else np.float32)
        while len(self.blob) % 4:
            self.blob.append(0)
        view: dict[str, Any] = {
            "buffer": 0,
            "byteOffset": len(self.blob),
            "byteLength": array.nbytes,
        }
        if target is not None:
            view["target"] = target
        self.blob.extend(array.tobytes())
        self.views.append(view)
        accessor: dict[str, Any] = {
            "bufferView": len(self.views) - 1,
            "componentType": _UINT32 if kind == "SCALAR_INT" else _FLOAT,
            "count": int(array.shape[0]),
            "type": "SCALAR" if kind == "SCALAR_INT" else kind,
        }
        if bounds:
            flat = array.reshape(array.shape[0], -1)
            accessor["min"] = [float(x) for x in flat.min(axis=0)]
            accessor["max"] = [float(x) for x in flat.max(axis=0)]
        self.accessors.append(accessor)
        return len(self.accessors) - 1


def glb_bytes(
    hand_vertices: np.ndarray,
    hand_faces: np.ndarray,
    parts: list[tuple[str, np.ndarray, np.ndarray]],
    part_poses: np.ndarray,
    fps: float,
    hand_color: tuple[float, float, float] = (0.93, 0.76, 0.65),
    part_colors: tuple[tuple[float, float, float], ...] = ((0.55, 0.62, 0.75),),
) -> bytes:
    """The GLB of a motion.

    Args:
        hand_vertices: (T, V, 3) the hand in each frame, world frame, metres.
        hand_faces: (F, 3) its triangles.
        parts: per part, (name, (N, 3) vertices in the part frame, (M, 3) faces).
        part_poses: (T, P, 4, 4) each part's pose per frame.
        fps: frames per second of the animation.
    """
    frames = len(hand_vertices)
    b = _Builder()
    times = b.add(np.arange(frames, dtype=np.float64) / fps, "SCALAR", bounds=True)
    materials = [
        {"pbrMetallicRoughness": {"baseColorFactor": [*color, 1.0], "metallicFactor": 0.0,
                                  "roughnessFactor": 0.8}, "doubleSided": True}
        for color in (hand_color, *part_colors)
    ]  # fmt: skip
    meshes: list[dict[str, Any]] = []
    nodes: list[dict[str, Any]] = [{"name": "world (z up)", "rotation": _Z_UP_TO_Y_UP}]
    channels: list[dict[str, Any]] = []
    samplers: list[dict[str, Any]] = []

    base = hand_vertices[0]
    targets = [
        {"POSITION": b.add(hand_vertices[t] - base, "VEC3", _ARRAY_BUFFER, bounds=True)}
        for t in range(frames)
    ]
    hand_mesh = {
        "name": "hand",
        "primitives": [
            {
                "attributes": {"POSITION": b.add(base, "VEC3", _ARRAY_BUFFER, bounds=True)},
                "indices": b.add(hand_faces.reshape(-1), "SCALAR_INT", _ELEMENT_ARRAY_BUFFER),
                "material": 0,
                "targets": targets,
            }
        ],
        "weights": [1.0] + [0.0] * (frames - 1),
        "extras": {"targetNames": [f"frame {t}" for t in range(frames)]},
    }
    meshes.append(hand_mesh)
    nodes.append({"name": "hand", "mesh": 0})
    # Frame t plays target t alone: one weight per target per key, LINEAR between keys.
    samplers.append(
        {"input": times, "output": b.add(np.eye(frames).reshape(-1), "SCALAR"),
         "interpolation": "LINEAR"}
    )  # fmt: skip
    channels.append({"sampler": 0, "target": {"node": 1, "path": "weights"}})

    for k, (name, vertices, faces) in enumerate(parts):
        meshes.append(
            {
                "name": name,
                "primitives": [
                    {
                        "attributes": {
                            "POSITION": b.add(vertices, "VEC3", _ARRAY_BUFFER, bounds=True)
                        },
                        "indices": b.add(faces.reshape(-1), "SCALAR_INT", _ELEMENT_ARRAY_BUFFER),
                        "material": 1 + k % len(part_colors),
                    }
                ],
            }
        )
        poses = part_poses[:, k]
        node = len(nodes)
        nodes.append(
            {
                "name": name,
                "mesh": len(meshes) - 1,
                "translation": [float(x) for x in poses[0, :3, 3]],
                "rotation": [float(x) for x in _quaternions(poses[:1, :3, :3])[0]],
            }
        )
        for path, values in (
            ("translation", b.add(poses[:, :3, 3], "VEC3")),
            ("rotation", b.add(_quaternions(poses[:, :3, :3]), "VEC4")),
        ):
            samplers.append({"input": times, "output": values, "interpolation": "LINEAR"})
            channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": path}})
    nodes[0]["children"] = list(range(1, len(nodes)))
    document = {
        "asset": {"version": "2.0", "generator": "CAMS (cams.viz.gltf)"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "animations": [{"name": "motion", "channels": channels, "samplers": samplers}],
        "buffers": [{"byteLength": len(b.blob)}],
        "bufferViews": b.views,
        "accessors": b.accessors,
    }
    text = json.dumps(document, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    blob = bytes(b.blob) + b"\0" * (-len(b.blob) % 4)
    total = 12 + 8 + len(text) + 8 + len(blob)
    return b"".join(
        [
            struct.pack("<4sII", b"glTF", 2, total),
            struct.pack("<I4s", len(text), b"JSON"),
            text,
            struct.pack("<I4s", len(blob), b"BIN\0"),
            blob,
        ]
    )


def write_glb(path: str | os.PathLike[str], data: bytes) -> None:
    """Write GLB bytes atomically (a reader never sees half a file)."""
    write_bytes_atomic(path, data)
