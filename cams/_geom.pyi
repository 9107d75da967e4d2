"""Type stub of the compiled geometry engine. Use :mod:`cams.geometry`, not this module.

No argument has a default: the wrapper passes every threshold (from :mod:`cams.constants`).
"""

from typing import final

import numpy as np
import numpy.typing as npt

__all__ = ["Mesh", "__version__", "nnls_batch", "num_threads", "set_num_threads"]
__version__: str

def set_num_threads(threads: int) -> None: ...
def num_threads() -> int: ...
def nnls_batch(
    a: npt.NDArray[np.float64], b: npt.NDArray[np.float64], cols: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...

@final
class Mesh:
    def __new__(cls, vertices: npt.NDArray[np.float64], faces: npt.NDArray[np.int64]) -> Mesh: ...
    @property
    def vertices(self) -> npt.NDArray[np.float64]: ...
    @property
    def faces(self) -> npt.NDArray[np.int64]: ...
    @property
    def source_faces(self) -> npt.NDArray[np.int64]: ...
    @property
    def welded_index(self) -> npt.NDArray[np.int64]: ...
    @property
    def face_normals(self) -> npt.NDArray[np.float64]: ...
    @property
    def vertex_normals(self) -> npt.NDArray[np.float64]: ...
    @property
    def is_closed(self) -> bool: ...
    @property
    def is_oriented(self) -> bool: ...
    @property
    def signed_volume(self) -> float: ...
    @property
    def area(self) -> float: ...
    @property
    def bounds(self) -> npt.NDArray[np.float64]: ...
    @property
    def build_seconds(self) -> float: ...
    @property
    def heap_bytes(self) -> tuple[int, int]: ...
    @property
    def has_winding_tree(self) -> bool: ...
    @property
    def winding_build_seconds(self) -> float | None: ...
    def prepare_winding(self) -> float: ...
    def signed_distance(
        self,
        points: npt.NDArray[np.float64],
        sign: str,
        max_distance: float,
    ) -> tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.int64],
        npt.NDArray[np.float64],
    ]: ...
    def winding_number(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
    def project_contact(
        self,
        positions: npt.NDArray[np.float64],
        normals: npt.NDArray[np.float64],
        max_angle: float,
    ) -> tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.int64],
        npt.NDArray[np.float64],
    ]: ...
    def contact_patch(
        self,
        position: tuple[float, float, float],
        normal: tuple[float, float, float],
        max_angle: float,
    ) -> tuple[npt.NDArray[np.int64], int] | None: ...
    def hand_part_frames(
        self,
        hand: npt.NDArray[np.float64],
        poses: npt.NDArray[np.float64],
        axis_origin: tuple[float, float, float] | None,
        axis_direction: tuple[float, float, float] | None,
        penetration_depth: float,
        contact_distance: float,
        sign: str,
        rigid_tolerance: float,
    ) -> dict[str, npt.NDArray[np.generic]]: ...
