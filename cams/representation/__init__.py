"""The CAMS representation: contact targets and finger embeddings per stage, in each part's
frame and normalised space (the planner's training data), and the decoder back to per-frame
finger targets in the world (the synthesizer's input). :mod:`cams.representation.encode`
defines them; :mod:`cams.representation.preprocess` turns motion files into one training file.
"""

from cams.representation.encode import (
    EMBEDDING_SIZE,
    ContactTargets,
    contact_targets,
    decode_fingers,
    finger_embeddings,
    flags_of,
    sample_stage,
    tip_distances,
)
from cams.representation.sequence import (
    SequenceRepresentation,
    planner_condition,
    represent_motion,
    surface_condition,
)

__all__ = [
    "EMBEDDING_SIZE",
    "ContactTargets",
    "SequenceRepresentation",
    "contact_targets",
    "decode_fingers",
    "finger_embeddings",
    "flags_of",
    "planner_condition",
    "represent_motion",
    "sample_stage",
    "surface_condition",
    "tip_distances",
]
