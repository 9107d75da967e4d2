"""Scoring: Pen / Mov / Art (the paper's Table 2), exact and deterministic."""

from cams.metrics.params import ScoreParams
from cams.metrics.physics import SequenceScore, friction_pyramid, score_sequence
from cams.metrics.score import FileScore, score_file, score_files, summarize

__all__ = [
    "FileScore",
    "ScoreParams",
    "SequenceScore",
    "friction_pyramid",
    "score_file",
    "score_files",
    "score_sequence",
    "summarize",
]
