"""The exception hierarchy of CAMS, shared by Python and the Rust engine.

Every error CAMS raises on bad input is a :class:`CamsError`; those about a value a caller
passed are also a :class:`ValueError` (or :class:`TypeError`), so generic handlers still work.
The Rust extension raises these same classes (it imports them by name).
"""

__all__ = [
    "CamsError",
    "DTypeError",
    "GoalError",
    "InvalidInputError",
    "InvalidMeshError",
    "ModelFileError",
    "MotionFileError",
    "OutputFileError",
    "ShapeError",
]


class CamsError(Exception):
    """Base class of every error CAMS raises on purpose."""


class InvalidInputError(CamsError, ValueError):
    """An argument has a value CAMS cannot use (NaN, out of range, unknown option)."""


class InvalidMeshError(InvalidInputError):
    """A triangle mesh is empty, has non-finite vertices or out-of-range face indices."""


class GoalError(InvalidInputError):
    """A goal sequence does not fit its object; ``problems`` lists every problem found."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__("; ".join(problems))
        self.problems = problems


class ModelFileError(CamsError, ValueError):
    """A model or data file is unreadable, corrupted, incomplete or not what it claims to be."""


class MotionFileError(ModelFileError):
    """A motion file has the wrong format or version, misses arrays, or holds bad values."""


class ShapeError(InvalidInputError):
    """An array has the wrong shape; the message gives the expected and the actual shape."""

    def __init__(
        self,
        message: str,
        expected: tuple[int | str, ...] | None = None,
        actual: tuple[int, ...] | None = None,
    ) -> None:
        super().__init__(message)
        self.expected = expected
        self.actual = actual


class DTypeError(CamsError, TypeError):
    """An array has the wrong element type or memory layout."""


class OutputFileError(CamsError, OSError):
    """An output file cannot be written (a folder in the way, no permission, a full disk)."""
