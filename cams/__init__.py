"""CAMS: category-level functional hand-object manipulation synthesis.

The geometry engine (a Rust extension) lives behind :mod:`cams.geometry`.
"""

from cams.errors import CamsError

__version__ = "0.1.0"
__all__ = ["CamsError", "__version__"]
