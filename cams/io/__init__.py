"""File plumbing shared by every stage: atomic writes, mesh-file reading, restricted unpickling.

Nothing here imports torch or the Rust engine, so reading an OBJ or writing a JSON file stays
cheap for the CLI and for worker processes.
"""

from cams.io.atomic import atomic_write, write_bytes_atomic, write_json_atomic, write_text_atomic
from cams.io.meshfile import read_mesh_file
from cams.io.unpickle import (
    ARRAY_GLOBALS,
    StandIn,
    read_pickle_file,
    restricted_loads,
    stand_in_class,
)

__all__ = [
    "ARRAY_GLOBALS",
    "StandIn",
    "atomic_write",
    "read_mesh_file",
    "read_pickle_file",
    "restricted_loads",
    "stand_in_class",
    "write_bytes_atomic",
    "write_json_atomic",
    "write_text_atomic",
]
