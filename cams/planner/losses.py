"""The planner's loss, with the released code's weights as defaults.

Every term is a mean over a sample's own elements, then over the samples, so a batch split
across data-parallel ranks gives the same gradient as the whole batch in one process:

- flags: BCE of the target flags + BCE of f_c + BCE of f_n (each a mean), weight 0.1;
- position / normal: squared error over the fingers whose true target flag is set, divided by
  their number (per sample), weights 500 / 100;
- tip / directions: squared error of the tip offset (3) / the four directions (12) of the
  embeddings relative to the stage's start and end targets, where that target exists and the
  finger is near (f_n), averaged over all elements (the released code's plain mean), weights
  100 / 1;
- KL: -0.5 mean(1 + log sigma^2 - mu^2 - sigma^2) over the latent dimensions, weight 5.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import Tensor

from cams.planner.data import Batch
from cams.planner.model import PlannerOutput

__all__ = ["LossWeights", "planner_loss"]


@dataclass(frozen=True)
class LossWeights:
    flags: float = 0.1
    position: float = 500.0
    normal: float = 100.0
    tip: float = 100.0
    directions: float = 1.0
    kl: float = 5.0

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def _per_sample(x: Tensor) -> Tensor:
    return x.flatten(1).mean(dim=1)


def planner_loss(
    out: PlannerOutput, batch: Batch, mu: Tensor, log_var: Tensor, weights: LossWeights
) -> tuple[Tensor, dict[str, Tensor]]:
    """(B,) the total loss per sample, and (B,) each term per sample (unweighted)."""
    flag = batch.targets[..., 0]
    bce = _per_sample(F.binary_cross_entropy_with_logits(out.target_logits, flag, reduction="none"))
    bce = bce + _per_sample(
        F.binary_cross_entropy_with_logits(out.contact_logits, batch.contact, reduction="none")
    )
    bce = bce + _per_sample(
        F.binary_cross_entropy_with_logits(out.near_logits, batch.near, reduction="none")
    )
    flagged = flag.flatten(1).sum(dim=1).clamp(min=1.0)
    position = ((out.target_positions - batch.targets[..., 1:4]) ** 2).sum(-1) * flag
    normal = ((out.target_normals - batch.targets[..., 4:7]) ** 2).sum(-1) * flag
    # Embeddings relative to a stage's start (end) target exist where that target does.
    tip = directions = torch.zeros_like(flagged)
    for got, true, target_flag in (
        (out.start, batch.start, flag[:, :-1]),
        (out.end, batch.end, flag[:, 1:]),
    ):
        mask = (target_flag[:, :, :, None] * batch.near)[..., None]  # (B, S, P, K, 5, 1)
        error = (got - true) ** 2 * mask
        tip = tip + error[..., 12:].flatten(1).mean(1)
        directions = directions + error[..., :12].flatten(1).mean(1)
    kl = -0.5 * (1 + log_var - mu**2 - log_var.exp()).mean(dim=1)
    terms = {
        "flags": bce,
        "position": position.flatten(1).sum(1) / flagged,
        "normal": normal.flatten(1).sum(1) / flagged,
        "tip": tip,
        "directions": directions,
        "kl": kl,
    }
    total = sum(getattr(weights, name) * value for name, value in terms.items())
    assert isinstance(total, Tensor)
    return total, terms
