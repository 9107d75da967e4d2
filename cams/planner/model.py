"""The CAMS-CVAE planner: condition encoder, motion encoder, and a decoder with a discrete
branch (contact targets) and a continuous-time branch (finger embeddings at any t in [0, 1]).

Shapes (B samples, S stages, P parts, T = S + 1 transitions, L samples per stage, 5 fingers):

- condition: ``points`` (B, P, M, 6) surface points (NPCS) with normals, ``goals`` (B, T, P, 9),
  ``start_hand`` (B, 54) -> z_C (B, condition_dim). A PointNet shared by the parts maps each
  part's points to ``point_dim``; unlike the released code the goals are part of the condition.
- motion encoder (training only): per (stage, part) sample, a token of the embeddings relative
  to the stage's start and end targets (2 x 5 x 15), the flags f_c, f_n (2 x 5), gamma(t) and
  the (stage, part) one-hot; tokens are pooled (mean and max) per (stage, part) and, with all
  contact targets and z_C, mapped to mu, log-variance (B, latent_dim). Pooling over samples,
  instead of the released code's 11732-wide first layer, keeps it small and lets the random
  sample times in.
- decoder: [z ; z_C] -> targets (B, T, P, 5, 7): flag logit, NPCS position, normal; and per
  (stage, part) a head of its own (grouped weights) fed [z ; z_C ; gamma(t)] -> (5, 32): the
  embedding relative to the start target (15), to the end target (15), f_c and f_n logits.

No batch normalisation (the released code's): a sample's output must not depend on the other
samples of its batch, so that a data-parallel run equals a single-process run and a sample
decodes the same alone as in a batch.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import Tensor, nn

__all__ = [
    "FINGER_SLOTS",
    "CamsCvae",
    "PlannerConfig",
    "PlannerOutput",
    "planner_widths",
    "temporal_encoding",
]

#: Per finger in the continuous branch: start embedding 15, end embedding 15, f_c, f_n.
FINGER_SLOTS = 32
#: Per finger in the discrete branch: flag, NPCS position (3), normal (3).
TARGET_SLOTS = 7
_FINGERS = 5
_INITIAL_LOG_VARIANCE = -4.0
_HAND = 54
_GOAL = 9


@dataclass(frozen=True)
class PlannerConfig:
    """The planner's sizes: ``stages`` and ``parts`` come from the category's data, the widths
    are free (the defaults give a checkpoint of about 5 MB)."""

    stages: int
    parts: int
    point_dim: int = 32
    condition_dim: int = 32
    latent_dim: int = 64
    frequencies: int = 6
    token_width: int = 128
    encoder_width: int = 256
    target_width: int = 256
    sequence_width: int = 256

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


def planner_widths(width: int) -> dict[str, int]:
    """The widths of :class:`PlannerConfig` for one hidden ``width`` (256: the defaults)."""
    return {
        "token_width": max(width // 2, 2),
        "encoder_width": width,
        "target_width": width,
        "sequence_width": width,
    }


def temporal_encoding(t: Tensor, frequencies: int) -> Tensor:
    """gamma(t) = (sin 2^k pi t, cos 2^k pi t), k = 0 .. frequencies - 1: (..., 2 frequencies)."""
    scales = math.pi * 2.0 ** torch.arange(frequencies, dtype=t.dtype, device=t.device)
    angles = t[..., None] * scales
    return torch.cat([torch.sin(angles), torch.cos(angles)], dim=-1)


def mlp(widths: list[int]) -> nn.Sequential:
    """Linear layers of the given widths with ELU between them."""
    layers: list[nn.Module] = []
    for i in range(len(widths) - 1):
        layers.append(nn.Linear(widths[i], widths[i + 1]))
        if i < len(widths) - 2:
            layers.append(nn.ELU())
    return nn.Sequential(*layers)


class _GroupedLinear(nn.Module):
    """G independent linear layers applied to (..., G, in): one head per (stage, part)."""

    def __init__(self, groups: int, width_in: int, width_out: int) -> None:
        super().__init__()
        bound = 1.0 / math.sqrt(width_in)
        self.weight = nn.Parameter(torch.empty(groups, width_in, width_out).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(groups, width_out).uniform_(-bound, bound))

    def forward(self, x: Tensor) -> Tensor:
        return torch.einsum("...gi,gio->...go", x, self.weight) + self.bias


class PointNet(nn.Module):
    """Per-point MLP (6 -> 64 -> 128 -> point_dim), max-pooled: one feature per part (or per
    cloud, of ``inputs`` channels a point)."""

    def __init__(self, out: int, inputs: int = 6) -> None:
        super().__init__()
        self.mlp = mlp([inputs, 64, 128, out])

    def forward(self, points: Tensor) -> Tensor:  # (B, P, M, 6) -> (B, P, out)
        return self.mlp(points).amax(dim=-2)


@dataclass
class PlannerOutput:
    """What the decoder gives (logits before the sigmoid)."""

    target_logits: Tensor  # (B, T, P, 5)
    target_positions: Tensor  # (B, T, P, 5, 3) NPCS
    target_normals: Tensor  # (B, T, P, 5, 3) not normalised
    start: Tensor  # (B, S, P, K, 5, 15) relative to the stage-start targets
    end: Tensor  # (B, S, P, K, 5, 15) relative to the stage-end targets
    contact_logits: Tensor  # (B, S, P, K, 5)
    near_logits: Tensor  # (B, S, P, K, 5)


class CamsCvae(nn.Module):
    """The conditional VAE (see the module docstring)."""

    def __init__(self, config: PlannerConfig) -> None:
        super().__init__()
        self.config = c = config
        groups = c.stages * c.parts
        self.point_net = PointNet(c.point_dim)
        self.condition = mlp(
            [c.parts * c.point_dim + (c.stages + 1) * c.parts * _GOAL + _HAND, 128, c.condition_dim]
        )
        token_in = 2 * _FINGERS * 15 + 2 * _FINGERS + 2 * c.frequencies + groups
        self.token = mlp([token_in, c.token_width, c.token_width])
        target_count = (c.stages + 1) * c.parts * _FINGERS * TARGET_SLOTS
        # The targets get a branch of their own: mixed raw into the pooled sample tokens, the
        # encoder is slow to pass a sample's own contact placement on to z.
        self.target_encoder = mlp([target_count, c.encoder_width, c.encoder_width])
        encoder_in = groups * 2 * c.token_width + c.encoder_width + c.condition_dim
        self.encoder = mlp([encoder_in, c.encoder_width, c.encoder_width, 2 * c.latent_dim])
        # Start the posterior narrow (sigma ~ 0.14): with sigma ~ 1 the decoder first learns to
        # ignore z, and the latent is slow to carry a sample's own contact placement after.
        last = self.encoder[-1]
        assert isinstance(last, nn.Linear)
        with torch.no_grad():
            last.bias[c.latent_dim :] = _INITIAL_LOG_VARIANCE
        decoder_in = c.latent_dim + c.condition_dim
        self.targets = mlp(
            [
                decoder_in,
                c.target_width,
                c.target_width,
                (c.stages + 1) * c.parts * _FINGERS * TARGET_SLOTS,
            ]
        )
        sequence_in = decoder_in + 2 * c.frequencies
        self.sequence = nn.Sequential(
            _GroupedLinear(groups, sequence_in, c.sequence_width),
            nn.ELU(),
            _GroupedLinear(groups, c.sequence_width, c.sequence_width),
            nn.ELU(),
            _GroupedLinear(groups, c.sequence_width, _FINGERS * FINGER_SLOTS),
        )

    def encode_condition(self, points: Tensor, goals: Tensor, start_hand: Tensor) -> Tensor:
        """z_C (B, condition_dim) from the parts' points, the goals and H0."""
        features = self.point_net(points).flatten(1)
        return self.condition(torch.cat([features, goals.flatten(1), start_hand], dim=1))

    def encode_motion(
        self,
        condition: Tensor,
        targets: Tensor,
        times: Tensor,
        start: Tensor,
        end: Tensor,
        contact: Tensor,
        near: Tensor,
    ) -> tuple[Tensor, Tensor]:
        """mu, log-variance (B, latent_dim) of a motion: its targets (B, T, P, 5, 7) and its
        samples at ``times`` (B, S, K): ``start``/``end`` (B, S, P, K, 5, 15), ``contact``/
        ``near`` (B, S, P, K, 5)."""
        c = self.config
        b, s, p, k = start.shape[:4]
        gamma = temporal_encoding(times, c.frequencies)[:, :, None].expand(b, s, p, k, -1)
        which = torch.eye(s * p, dtype=start.dtype, device=start.device).reshape(s, p, 1, s * p)
        tokens = torch.cat(
            [
                start.flatten(-2),
                end.flatten(-2),
                contact.to(start.dtype),
                near.to(start.dtype),
                gamma,
                which.expand(b, s, p, k, s * p),
            ],
            dim=-1,
        )
        encoded = self.token(tokens)  # (B, S, P, K, W)
        pooled = torch.cat([encoded.mean(dim=3), encoded.amax(dim=3)], dim=-1)
        placed = self.target_encoder(targets.flatten(1))
        stats = self.encoder(torch.cat([pooled.flatten(1), placed, condition], dim=1))
        return stats.chunk(2, dim=1)

    def decode(self, z: Tensor, condition: Tensor, times: Tensor) -> PlannerOutput:
        """Targets and the embeddings at ``times`` (B, S, K) or (K,) normalised times."""
        c = self.config
        b = z.shape[0]
        code = torch.cat([z, condition], dim=1)
        targets = self.targets(code).reshape(b, c.stages + 1, c.parts, _FINGERS, TARGET_SLOTS)
        if times.ndim == 1:
            times = times.expand(b, c.stages, -1)
        k = times.shape[-1]
        gamma = temporal_encoding(times, c.frequencies)  # (B, S, K, F)
        gamma = gamma[:, :, None].expand(b, c.stages, c.parts, k, -1)
        inputs = torch.cat(
            [code[:, None, None, None].expand(b, c.stages, c.parts, k, -1), gamma], -1
        )
        # (B, S, P, K, in) -> (B, K, S*P, in) for the grouped heads, and back.
        grouped = inputs.permute(0, 3, 1, 2, 4).reshape(b, k, c.stages * c.parts, -1)
        out = self.sequence(grouped).reshape(b, k, c.stages, c.parts, _FINGERS, FINGER_SLOTS)
        out = out.permute(0, 2, 3, 1, 4, 5)
        return PlannerOutput(
            target_logits=targets[..., 0],
            target_positions=targets[..., 1:4],
            target_normals=targets[..., 4:7],
            start=out[..., :15],
            end=out[..., 15:30],
            contact_logits=out[..., 30],
            near_logits=out[..., 31],
        )

    def forward(
        self,
        points: Tensor,
        goals: Tensor,
        start_hand: Tensor,
        targets: Tensor,
        times: Tensor,
        start: Tensor,
        end: Tensor,
        contact: Tensor,
        near: Tensor,
        noise: Tensor,
        decode_times: Tensor,
    ) -> tuple[PlannerOutput, Tensor, Tensor]:
        """Encode a motion, draw z = mu + sigma * ``noise``, decode at ``decode_times``."""
        condition = self.encode_condition(points, goals, start_hand)
        mu, log_var = self.encode_motion(condition, targets, times, start, end, contact, near)
        z = mu + torch.exp(0.5 * log_var) * noise
        return self.decode(z, condition, decode_times), mu, log_var
