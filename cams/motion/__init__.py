"""The motion file: one hand-object sequence, as the dataset, the synthesizer and the scorer
read and write it."""

from cams.motion.format import (
    MOTION_FORMAT,
    MOTION_VERSION,
    HandSpec,
    Motion,
    hand_vertices,
    load_motion,
    save_motion,
)

__all__ = [
    "MOTION_FORMAT",
    "MOTION_VERSION",
    "HandSpec",
    "Motion",
    "hand_vertices",
    "load_motion",
    "save_motion",
]
