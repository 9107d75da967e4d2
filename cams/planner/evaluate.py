"""How well a planner does on held-out sequences: reconstruction (encoder then decoder, z = mu),
the validity of prior samples, and which grasp modes prior samples cover.

- reconstruction: contact-flag accuracy over every (transition, part, finger); NPCS position
  error (mean distance) and normal cosine over the true contacts; tip error (metres) and the
  directions' mean cosine where the embedding is supervised (target set, finger near); f_c and
  f_n accuracy.
- validity: a prior sample is valid when, at the end of every stage in which a part moves (in
  the data: its goal pose changes), at least one finger has a contact target on that part.
- modes: a nearest-centroid classifier of the contact pattern (flags, and flagged NPCS
  positions) fitted on the training sequences' true targets; its accuracy on the test
  sequences' true targets says whether the pattern tells the modes apart at all.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from cams.planner.data import Batch, TrainingData
from cams.planner.model import CamsCvae, PlannerOutput
from cams.rotations import angular_displacement, rotation_6d_to_matrix

__all__ = [
    "ModeClassifier",
    "moving_parts",
    "part_motion",
    "prior_samples",
    "reconstruct",
    "reconstruction_metrics",
    "valid_samples",
]

#: A part moves in a stage when its pose changes by more than this (metres, radians).
_MOVE_DISTANCE, _MOVE_ANGLE = 0.005, 0.05


def part_motion(
    start_rotation: np.ndarray,
    end_rotation: np.ndarray,
    start_shift: np.ndarray,
    end_shift: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Whether each part moved between two poses ((..., 3, 3) rotations, (..., 3) positions),
    and by how much (the turn in radians plus the shift in metres)."""
    angle = np.linalg.norm(angular_displacement(start_rotation, end_rotation), axis=-1)
    shift = np.linalg.norm(end_shift - start_shift, axis=-1)
    return (angle > _MOVE_ANGLE) | (shift > _MOVE_DISTANCE), angle + shift


@torch.no_grad()
def reconstruct(model: CamsCvae, batch: Batch) -> tuple[PlannerOutput, Tensor, Tensor]:
    """Encoder then decoder with z = mu, at the batch's own sample times: the output, mu and
    the log-variance."""
    model.eval()
    noise = torch.zeros(len(batch), model.config.latent_dim, device=batch.targets.device)
    return model(
        batch.points, batch.goals, batch.start_hand, batch.targets, batch.times,
        batch.start, batch.end, batch.contact, batch.near, noise, batch.times,
    )  # fmt: skip


@torch.no_grad()
def reconstruction_metrics(out: PlannerOutput, batch: Batch) -> dict[str, float]:
    """The reconstruction figures (module docstring) of ``out``, :func:`reconstruct`'s output
    for ``batch``."""
    flag = batch.targets[..., 0] > 0.5
    predicted = out.target_logits > 0
    distance = (out.target_positions - batch.targets[..., 1:4]).norm(dim=-1)
    cosine = torch.nn.functional.cosine_similarity(out.target_normals, batch.targets[..., 4:7], -1)
    start_mask = flag[:, :-1, :, None] & (batch.near > 0.5)
    end_mask = flag[:, 1:, :, None] & (batch.near > 0.5)
    tip, direction = [], []
    for mask, got, true in ((start_mask, out.start, batch.start), (end_mask, out.end, batch.end)):
        tip.append((got[..., 12:] - true[..., 12:]).norm(dim=-1)[mask])
        cos = torch.nn.functional.cosine_similarity(
            got[..., :12].unflatten(-1, (4, 3)), true[..., :12].unflatten(-1, (4, 3)), -1
        )
        direction.append(cos.mean(-1)[mask])
    tips, directions = torch.cat(tip), torch.cat(direction)
    return {
        "flag_accuracy": float((predicted == flag).float().mean()),
        "position_error": float(distance[flag].mean()) if flag.any() else float("nan"),
        "normal_cosine": float(cosine[flag].mean()) if flag.any() else float("nan"),
        "tip_error": float(tips.mean()) if len(tips) else float("nan"),
        "direction_cosine": float(directions.mean()) if len(directions) else float("nan"),
        "contact_accuracy": float(
            ((out.contact_logits > 0) == (batch.contact > 0.5)).float().mean()
        ),
        "near_accuracy": float(((out.near_logits > 0) == (batch.near > 0.5)).float().mean()),
    }


def moving_parts(data: TrainingData) -> np.ndarray:
    """(S, P) bool: the parts whose goal pose changes in each stage in most training sequences."""
    goals = data.arrays["goals"][torch.as_tensor(data.train)].double().numpy()  # (N, T, P, 9)
    rotation = rotation_6d_to_matrix(goals[..., :6])
    moved, _ = part_motion(
        rotation[:, :-1], rotation[:, 1:], goals[:, :-1, :, 6:], goals[:, 1:, :, 6:]
    )
    return np.asarray(moved.mean(0) > 0.5)


def valid_samples(target_logits: Tensor, moving: np.ndarray) -> np.ndarray:
    """(B,) bool: each sample has a target on every moving part at the end of its stage."""
    touching = (target_logits > 0).any(dim=-1).numpy()  # (B, T, P)
    stages, parts = np.nonzero(moving)
    if len(stages) == 0:
        return np.asarray(touching.any(axis=(1, 2)))
    return np.asarray(touching[:, stages + 1, parts].all(axis=1))


@torch.no_grad()
def prior_samples(
    model: CamsCvae, batch: Batch, count: int, seed: int, times: Tensor | None = None
) -> PlannerOutput:
    """``count`` prior samples (z ~ N(0, I), drawn with ``seed``) for each row of ``batch``:
    the decoder's output with a first axis of B * count (row-major: the samples of row 0
    first)."""
    model.eval()
    condition = model.encode_condition(batch.points, batch.goals, batch.start_hand)
    condition = condition.repeat_interleave(count, dim=0)
    generator = torch.Generator().manual_seed(seed)
    z = torch.randn(len(condition), model.config.latent_dim, generator=generator)
    if times is None:
        times = torch.linspace(0.0, 1.0, 10)
    return model.decode(z, condition, times)


@dataclass(frozen=True)
class ModeClassifier:
    """Nearest centroid over standardised contact-pattern features."""

    names: tuple[str, ...]
    centroids: np.ndarray
    mean: np.ndarray
    scale: np.ndarray

    @staticmethod
    def features(flags: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """(B, F) from flags (B, T, P, 5) in {0, 1} and NPCS positions (B, T, P, 5, 3)."""
        b = len(flags)
        return np.concatenate(
            [flags.reshape(b, -1), (flags[..., None] * positions).reshape(b, -1)], axis=1
        )

    @classmethod
    def fit(cls, data: TrainingData) -> ModeClassifier:
        rows = data.train
        targets = data.arrays["targets"][torch.as_tensor(rows)].numpy()
        x = cls.features(targets[..., 0], targets[..., 1:4])
        modes = np.array([data.modes[i] for i in rows])
        mean, scale = x.mean(0), x.std(0) + 1e-3
        names = tuple(sorted(set(modes)))
        centroids = np.stack([((x[modes == n] - mean) / scale).mean(0) for n in names])
        return cls(names, centroids, mean, scale)

    def classify(self, flags: np.ndarray, positions: np.ndarray) -> list[str]:
        x = (self.features(flags, positions) - self.mean) / self.scale
        nearest = ((x[:, None] - self.centroids[None]) ** 2).sum(-1).argmin(1)
        return [self.names[i] for i in nearest]

    def proportions(self, labels: list[str]) -> dict[str, float]:
        counts = Counter(labels)
        return {name: counts[name] / max(len(labels), 1) for name in self.names}
