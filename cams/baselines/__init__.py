"""The paper's baselines, adapted as the CAMS paper did, trained on the planner's training file:

- :mod:`cams.baselines.grasptta`: GraspTTA-style static grasps at the stage transitions
  (a CVAE), test-time adaptation, the motion interpolated between them;
- :mod:`cams.baselines.manipnet`: ManipNet-style fingers, frame by frame from geometric
  sensors, along CAMS's wrist trajectory;
- :mod:`cams.baselines.run`: their motions for :func:`cams.synthesis.synthesize` (and the
  "w/ opt" variants: then the synthesizer's stage 2 with the penetration term only);
- :mod:`cams.baselines.train`: the shared training loop and checkpoints (``<category>-<method>``
  with a JSON card).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from cams.baselines.train import BaselineSettings, load_baseline, pretrained_baselines
from cams.errors import InvalidInputError

if TYPE_CHECKING:
    from cams.planner.data import TrainingData

__all__ = [
    "BASELINES",
    "BaselineSettings",
    "load_baseline",
    "pretrained_baselines",
    "train_baseline",
]

#: The baselines' networks (each also gives a "-opt" method to the synthesizer).
BASELINES = ("grasptta", "manipnet")


def train_baseline(
    method: str,
    data: TrainingData,
    out: str | os.PathLike[str],
    settings: BaselineSettings,
    report: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Train the ``method`` baseline ("grasptta" or "manipnet") on ``data``; its card.

    Raises:
        InvalidInputError: another method.
    """
    if method == "grasptta":
        from cams.baselines.grasptta import train_grasptta

        return train_grasptta(data, out, settings, report)
    if method == "manipnet":
        from cams.baselines.manipnet import train_manipnet

        return train_manipnet(data, out, settings, report)
    raise InvalidInputError(f"unknown baseline {method!r}; choose grasptta or manipnet")
