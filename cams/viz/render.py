"""A small software rasteriser: orthographic camera, z-buffer, Lambert shading, PNG output.

Pure numpy (and zlib for the PNG), so pictures render the same on any machine without a GPU,
a display or an OpenGL stack. Meant for previews and documentation, not for speed.
"""

from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass

import numpy as np

from cams.io.atomic import write_bytes_atomic

__all__ = [
    "Camera",
    "Shape",
    "contact_sheet",
    "png_bytes",
    "render",
    "render_states",
    "write_png",
]

#: Colours of an object's parts, in order (repeating).
PART_COLORS = ((0.55, 0.62, 0.75), (0.85, 0.55, 0.35), (0.5, 0.75, 0.5), (0.8, 0.75, 0.4))


@dataclass(frozen=True)
class Shape:
    """A triangle mesh to draw: (V, 3) vertices, (F, 3) faces, an RGB colour in [0, 1]."""

    vertices: np.ndarray
    faces: np.ndarray
    color: tuple[float, float, float] = (0.8, 0.7, 0.6)


@dataclass(frozen=True)
class Camera:
    """An orthographic camera looking from ``direction`` (toward the scene) with ``up`` up.

    The view is fitted to the scene's bounds with a margin.
    """

    direction: tuple[float, float, float] = (-1.0, -1.0, -0.8)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    margin: float = 0.08

    def basis(self) -> np.ndarray:
        """(3, 3) rows: right, up, forward (into the screen)."""
        forward = np.asarray(self.direction, dtype=float)
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, np.asarray(self.up, dtype=float))
        if np.linalg.norm(right) < 1e-9:  # looking along `up`: pick any perpendicular
            right = np.cross(forward, [1.0, 0.0, 0.0])
        right /= np.linalg.norm(right)
        return np.stack([right, np.cross(right, forward), forward])


def render(
    shapes: list[Shape],
    camera: Camera | None = None,
    size: tuple[int, int] = (480, 480),
    background: tuple[float, float, float] = (1.0, 1.0, 1.0),
    fit: np.ndarray | None = None,
) -> np.ndarray:
    """Render ``shapes`` to an (H, W, 3) uint8 image (``size`` is width, height).

    The view is fitted to ``fit`` (N, 3) points when given (so that several images share one
    framing), else to the shapes.
    """
    camera = camera or Camera()
    width, height = size
    basis = camera.basis()
    light = -basis[2] * 0.6 + basis[1] * 0.5 - basis[0] * 0.3
    light /= np.linalg.norm(light)
    framed = fit if fit is not None else np.concatenate([s.vertices for s in shapes])
    everything = np.asarray(framed, dtype=float) @ basis.T
    lo, hi = everything[:, :2].min(0), everything[:, :2].max(0)
    extent = max(float((hi - lo).max()), 1e-9) * (1 + 2 * camera.margin)
    scale = min(width, height) / extent
    centre = (lo + hi) / 2
    image = np.tile(np.asarray(background, dtype=float), (height, width, 1))
    depth = np.full((height, width), np.inf)
    for shape in shapes:
        view = np.asarray(shape.vertices, dtype=float) @ basis.T
        px = (view[:, 0] - centre[0]) * scale + width / 2
        py = height / 2 - (view[:, 1] - centre[1]) * scale
        tri = np.asarray(shape.faces, dtype=np.int64)
        normals = np.cross(
            shape.vertices[tri[:, 1]] - shape.vertices[tri[:, 0]],
            shape.vertices[tri[:, 2]] - shape.vertices[tri[:, 0]],
        )
        lengths = np.linalg.norm(normals, axis=1)
        keep = lengths > 0
        normals[keep] /= lengths[keep, None]
        # Two-sided Lambert shading with an ambient floor: open meshes still read well.
        shade = 0.25 + 0.75 * np.abs(normals @ light)
        colors = np.clip(np.asarray(shape.color)[None] * shade[:, None], 0, 1)
        faces = np.flatnonzero(keep)
        span = np.maximum(np.ptp(px[tri[faces]], axis=1), np.ptp(py[tri[faces]], axis=1))
        small = faces[span < _SMALL_TRIANGLE - 1]
        _fill_small_triangles(px[tri[small]], py[tri[small]], view[tri[small], 2],
                              colors[small], image, depth)  # fmt: skip
        for f in faces[span >= _SMALL_TRIANGLE - 1]:
            _fill_triangle(px[tri[f]], py[tri[f]], view[tri[f], 2], colors[f], image, depth)
    return (image * 255 + 0.5).astype(np.uint8)


def render_states(
    scenes: list[list[tuple[np.ndarray, np.ndarray]]],
    camera: Camera | None = None,
    size: int = 360,
) -> list[np.ndarray]:
    """One image per scene (a list of (vertices, faces) parts), all with the same framing and a
    light table at z = 0 under everything, so that motion between scenes shows."""
    camera = camera or Camera(direction=(-0.8, 1.0, -0.7), up=(0.0, 0.0, 1.0))
    everything = np.concatenate([v for scene in scenes for v, _ in scene])
    lo, hi = everything[:, :2].min(axis=0), everything[:, :2].max(axis=0)
    pad = 0.15 * float((hi - lo).max())
    (x0, y0), (x1, y1) = lo - pad, hi + pad
    table = Shape(
        np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]]),
        np.array([[0, 1, 2], [0, 2, 3]]),
        (0.93, 0.93, 0.9),
    )
    images = []
    for scene in scenes:
        shapes = [Shape(v, f, PART_COLORS[k % len(PART_COLORS)]) for k, (v, f) in enumerate(scene)]
        images.append(render([table, *shapes], camera, (size, size), fit=everything))
    return images


#: Triangles whose bounding box spans fewer pixels than this are filled all at once.
_SMALL_TRIANGLE = 8


def _barycentric(
    x: np.ndarray, y: np.ndarray, gx: np.ndarray, gy: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Barycentric weights of pixel centres (gx, gy) in triangles (x, y: (..., 3), the pixel
    arrays broadcast against x[..., 0]) and whether each pixel is inside."""
    area = (x[..., 1] - x[..., 0]) * (y[..., 2] - y[..., 0]) - (x[..., 2] - x[..., 0]) * (
        y[..., 1] - y[..., 0]
    )
    area = np.where(np.abs(area) < 1e-12, np.nan, area)
    w0 = ((x[..., 1] - gx) * (y[..., 2] - gy) - (x[..., 2] - gx) * (y[..., 1] - gy)) / area
    w1 = ((x[..., 2] - gx) * (y[..., 0] - gy) - (x[..., 0] - gx) * (y[..., 2] - gy)) / area
    w2 = 1.0 - w0 - w1
    return w0, w1, w2, (w0 >= 0) & (w1 >= 0) & (w2 >= 0)


def _fill_small_triangles(
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    colors: np.ndarray,
    image: np.ndarray,
    depth: np.ndarray,
) -> None:
    """Fill triangles (N, 3) that fit in a _SMALL_TRIANGLE-pixel square, all at once: the
    same pixels and depths as :func:`_fill_triangle` one by one (the nearest fragment wins)."""
    if len(x) == 0:
        return
    height, width = depth.shape
    step = np.arange(_SMALL_TRIANGLE)
    left = np.floor(x.min(axis=1)).astype(np.int64)[:, None, None]
    top = np.floor(y.min(axis=1)).astype(np.int64)[:, None, None]
    cx, cy = left + step[None, None, :], top + step[None, :, None]  # (N, S, S) pixels
    w0, w1, w2, inside = _barycentric(x[:, None, None, :], y[:, None, None, :], cx + 0.5, cy + 0.5)
    inside &= (cx >= 0) & (cx < width) & (cy >= 0) & (cy < height)
    face, row, col = np.nonzero(inside)
    pixel = cy[face, row, 0] * width + cx[face, 0, col]
    fragment_z = (
        w0[face, row, col] * z[face, 0] + w1[face, row, col] * z[face, 1]
        + w2[face, row, col] * z[face, 2]
    )  # fmt: skip
    # The nearest fragment of each pixel, then the depth test against what is drawn.
    order = np.lexsort((fragment_z, pixel))
    pixel, fragment_z, face = pixel[order], fragment_z[order], face[order]
    first = np.ones(len(pixel), dtype=bool)
    first[1:] = pixel[1:] != pixel[:-1]
    pixel, fragment_z, face = pixel[first], fragment_z[first], face[first]
    flat_depth, flat_image = depth.reshape(-1), image.reshape(-1, 3)
    nearer = fragment_z < flat_depth[pixel]
    flat_depth[pixel[nearer]] = fragment_z[nearer]
    flat_image[pixel[nearer]] = colors[face[nearer]]


def _fill_triangle(
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    color: np.ndarray,
    image: np.ndarray,
    depth: np.ndarray,
) -> None:
    height, width = depth.shape
    x0, x1 = max(int(np.floor(x.min())), 0), min(int(np.ceil(x.max())), width - 1)
    y0, y1 = max(int(np.floor(y.min())), 0), min(int(np.ceil(y.max())), height - 1)
    if x0 > x1 or y0 > y1:
        return
    gx, gy = np.meshgrid(np.arange(x0, x1 + 1) + 0.5, np.arange(y0, y1 + 1) + 0.5)
    w0, w1, w2, inside = _barycentric(x, y, gx, gy)
    if not inside.any():
        return
    z_pix = w0 * z[0] + w1 * z[1] + w2 * z[2]
    window = depth[y0 : y1 + 1, x0 : x1 + 1]
    nearer = inside & (z_pix < window)
    window[nearer] = z_pix[nearer]
    image[y0 : y1 + 1, x0 : x1 + 1][nearer] = color


def contact_sheet(
    images: list[np.ndarray], columns: int, gap: int = 6, background: int = 255
) -> np.ndarray:
    """Tile same-sized images into a grid, row by row."""
    height, width = images[0].shape[:2]
    rows = -(-len(images) // columns)
    sheet = np.full(
        (rows * height + (rows + 1) * gap, columns * width + (columns + 1) * gap, 3),
        background,
        dtype=np.uint8,
    )
    for k, image in enumerate(images):
        r, c = divmod(k, columns)
        top, left = gap + r * (height + gap), gap + c * (width + gap)
        sheet[top : top + height, left : left + width] = image
    return sheet


def write_png(path: str | os.PathLike[str], image: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 image as PNG, atomically (:func:`cams.io.atomic.atomic_write`).

    Raises:
        OutputFileError: the file cannot be written; no temporary file is left, and an old file
            at ``path`` stays as it was.
    """
    write_bytes_atomic(path, png_bytes(image))


def png_bytes(image: np.ndarray) -> bytes:
    """An (H, W, 3) uint8 image as the bytes of a PNG file."""
    image = np.ascontiguousarray(image, dtype=np.uint8)
    height, width = image.shape[:2]
    raw = b"".join(b"\x00" + image[row].tobytes() for row in range(height))

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw, 9))
        + chunk(b"IEND", b"")
    )
