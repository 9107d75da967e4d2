"""Files that ship inside the package: third-party meshes (each with its licence beside it)."""

from importlib import resources
from pathlib import Path

__all__ = ["LAPTOP_PARTS", "builtin_meshes"]

#: The Meta-World laptop's part meshes (MIT; see cams/data/objects/metaworld_laptop/SOURCE.md).
LAPTOP_PARTS = ("base", "keys", "top", "screen", "hinge")


def builtin_meshes() -> dict[str, Path]:
    """Name -> path of every mesh file that ships with CAMS."""
    folder = resources.files("cams") / "data" / "objects" / "metaworld_laptop"
    return {f"laptop_{part}": Path(str(folder / f"laptop_{part}.stl")) for part in LAPTOP_PARTS}
