"""The motion file: one hand-object sequence, as the dataset, the synthesizer and the scorer
read and write it. Importing it does not import torch (only :func:`hand_vertices` does)."""

from cams.motion.format import (
    HAND_MODELS,
    HAND_SIDES,
    MOTION_FORMAT,
    MOTION_VERSION,
    HandSpec,
    Motion,
    detected_stage_names,
    hand_segment_poses,
    hand_vertices,
    load_motion,
    motion_bytes,
    posed_hand,
    save_motion,
)

__all__ = [
    "HAND_MODELS",
    "HAND_SIDES",
    "MOTION_FORMAT",
    "MOTION_VERSION",
    "HandSpec",
    "Motion",
    "detected_stage_names",
    "hand_segment_poses",
    "hand_vertices",
    "load_motion",
    "motion_bytes",
    "posed_hand",
    "save_motion",
]
