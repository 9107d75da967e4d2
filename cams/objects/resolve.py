"""One name for an object, as commands take it: a URDF, a mesh file, or ``CATEGORY[:SEED]``.

``laptop:3`` is procedural instance 3 of the laptop generator (``laptop`` alone is instance 0);
anything else is a file path. A path that exists always wins, so a file named ``laptop`` is read
as a file.
"""

from __future__ import annotations

import os
from pathlib import Path

from cams.errors import InvalidInputError
from cams.objects.model import CATEGORIES, ArticulatedObject
from cams.objects.urdf import MESH_SUFFIXES, load_object

__all__ = ["MAX_SEED", "parse_instance", "resolve_object"]

#: The largest seed of a procedural instance (the generators take any 64-bit seed).
MAX_SEED = 2**63 - 1
_DIGITS = frozenset("0123456789")


def parse_instance(spec: str) -> tuple[str, int] | None:
    """``(category, seed)`` when ``spec`` is written ``CATEGORY[:SEED]``, else None.

    Only ASCII decimal seeds count (``str.isdigit`` would take ``'²'``), from 0 to
    :data:`MAX_SEED`.

    Raises:
        InvalidInputError: a known category with a seed that is not such a number.
    """
    category, colon, seed = spec.partition(":")
    if category not in CATEGORIES:
        return None
    if not colon:
        return category, 0
    # At most 19 digits: a longer string is no 64-bit seed (and int() of 5,000 digits raises).
    if not seed or not set(seed) <= _DIGITS or len(seed) > 19 or int(seed) > MAX_SEED:
        raise InvalidInputError(
            f"the seed in {spec!r} must be a whole number from 0 to {MAX_SEED}, "
            f"written in digits 0-9 (e.g. {category}:3)"
        )
    return category, int(seed)


def resolve_object(
    spec: str | os.PathLike[str],
    category: str | None = None,
    package_dir: str | os.PathLike[str] | None = None,
) -> ArticulatedObject:
    """The object ``spec`` names: a ``.urdf`` or mesh file, or a procedural ``CATEGORY[:SEED]``.

    Args:
        spec: a file path, or e.g. ``"laptop:3"``.
        category: the object's category, for a file that does not say it (a mesh file never
            does); for a procedural instance it must agree with ``spec``'s.
        package_dir: for a URDF, the folder its ``package://`` mesh paths point into.

    Raises:
        InvalidInputError: a bad seed, a category that disagrees, or a name that is neither a
            file nor a known category.
        FileNotFoundError, ModelFileError, InvalidMeshError: as :func:`load_object` raises them.
    """
    path = Path(spec)
    text = os.fspath(spec)
    # os.path.exists, not Path.exists: a name too long for the file system is not a file here,
    # where Path.exists would raise.
    exists = os.path.exists(path)
    instance = None if exists else parse_instance(text)
    if instance is not None:
        name, seed = instance
        if category is not None and category != name:
            raise InvalidInputError(f"{text!r} is a {name}, but the category given is {category!r}")
        from cams.objects.generators import generate

        return generate(name, seed)
    if not exists and path.suffix.lower() not in (".urdf", *MESH_SUFFIXES):
        raise InvalidInputError(
            f"{text!r} is neither a file nor CATEGORY[:SEED] (e.g. laptop:3) with one of the "
            f"categories {', '.join(sorted(CATEGORIES))}"
        )
    return load_object(path, category, package_dir=package_dir)
