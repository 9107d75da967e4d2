"""The ManipNet-style baseline (Zhang et al. 2021, as the CAMS paper adapted it): an
autoregressive network predicts the fingers frame by frame from geometric sensors of the
hand-object state, given the wrist trajectory that CAMS produced, so that it differs from CAMS
only in the fingers.

**Sensors** (:func:`hand_sensors`), all in the wrist's frame, from the object's surface points
(:class:`~cams.baselines.common.PointCloud`, the planner's condition sampling) at the frame:

- proximity: from each of the 21 joints, the vector to its nearest surface point (clipped to
  ``SENSOR_RANGE``, divided by it) (63);
- signed distance: each joint's (negative behind the nearest point's normal; clipped to
  +- ``SENSOR_RANGE``, divided by it) (21);
- ambient occupancy: the signed distance at the centres of a 4 x 4 x 4 grid of
  ``GRID_SIZE`` around the relaxed hand (clipped to +- ``GRID_CLIP``, divided by it) (64);
- the wrist's next step: its translation (divided by 5 cm) and the 6D of its rotation minus
  the identity's (9);
- the previous frame's finger angles, in [0, 1] between the joint limits (45).

**Network**: an MLP from the sensors (taken with the hand at the frame's wrist and the
previous frame's fingers) to the change of the finger angles; the new angles are clamped into
the limits. Trained with the true previous fingers (teacher forcing) on every frame of the
training sequences; the loss is the angles' L2 and the 21 joints' squared distance (cm^2).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import Tensor, nn

from cams.baselines.common import PointCloud, limit_span, posed_hands, whole_motions
from cams.baselines.train import BaselineSettings, fit_and_save, load_baseline
from cams.planner.data import TrainingData
from cams.planner.model import mlp
from cams.rotations import matrix_to_rotation_6d

if TYPE_CHECKING:
    from cams.fitting import HandRig

__all__ = [
    "SENSOR_SIZE",
    "FingerNet",
    "FingerNetConfig",
    "frame_examples",
    "hand_sensors",
    "load_manipnet",
    "roll_out",
    "train_manipnet",
]

#: Proximity and joint signed distances are clipped at this (metres).
SENSOR_RANGE = 0.1
#: Edge of the ambient grid's cube (metres) and the clip of its signed distances.
GRID_SIZE, GRID_CLIP = 0.2, 0.05
_GRID = 4
SENSOR_SIZE = 21 * 3 + 21 + _GRID**3 + 9 + 45
_JOINTS_WEIGHT = 0.1


@dataclass(frozen=True)
class FingerNetConfig:
    """The network's shape (on the card)."""

    inputs: int = SENSOR_SIZE
    width: int = 512


class FingerNet(nn.Module):
    """Sensors -> the change of the finger angles (in [0, 1] units)."""

    def __init__(self, config: FingerNetConfig) -> None:
        super().__init__()
        self.config = config
        self.net = mlp([config.inputs, config.width, config.width, 45])

    def forward(self, sensors: Tensor) -> Tensor:
        """(B, 45) the new unit angles, clamped to [0, 1]."""
        return (sensors[:, -45:] + self.net(sensors)).clamp(0.0, 1.0)


@functools.cache
def _grid_centres(rig: HandRig) -> np.ndarray:
    """(64, 3) the ambient grid's cell centres in the wrist frame (around the relaxed hand)."""
    from cams.fitting import relaxed_angles

    with torch.no_grad():
        joints = (
            rig.pose(
                rig.rest(),
                torch.eye(3)[None],
                relaxed_angles()[None],
                torch.zeros(1, 3),
                rig.tip_ids[:0],
            )
            .joints[0]
            .double()
            .numpy()
        )
    steps = (np.arange(_GRID) + 0.5) / _GRID - 0.5
    cells = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), -1).reshape(-1, 3)
    return joints.mean(axis=0) + GRID_SIZE * cells


def hand_sensors(
    cloud: PointCloud,
    part_poses: np.ndarray,
    joints: np.ndarray,
    rotation: np.ndarray,
    wrist: np.ndarray,
    next_rotation: np.ndarray,
    next_wrist: np.ndarray,
    unit_angles: np.ndarray,
    grid: np.ndarray,
) -> np.ndarray:
    """(B, SENSOR_SIZE) the sensors (module docstring) of B hands: world joints (B, 21, 3),
    rotations (B, 3, 3), wrists (B, 3), the next frame's rotations and wrists, the previous
    unit angles (B, 45); the object's parts at ``part_poses`` (B, P, 4, 4); ``grid`` (64, 3)
    the cell centres in the wrist frame."""
    cells = np.einsum("bij,gj->bgi", rotation, grid) + wrist[:, None]
    queries = np.concatenate([joints, cells], axis=1)
    nearest, signed = cloud.nearest(queries, part_poses)
    to_surface = np.einsum("bji,bqj->bqi", rotation, nearest[:, :21] - joints)  # wrist frame
    length = np.linalg.norm(to_surface, axis=-1, keepdims=True)
    proximity = to_surface * np.minimum(1.0, SENSOR_RANGE / np.maximum(length, 1e-9)) / SENSOR_RANGE
    joint_sd = np.clip(signed[:, :21], -SENSOR_RANGE, SENSOR_RANGE) / SENSOR_RANGE
    ambient = np.clip(signed[:, 21:], -GRID_CLIP, GRID_CLIP) / GRID_CLIP
    step = np.einsum("bji,bj->bi", rotation, next_wrist - wrist) / 0.05
    turn = matrix_to_rotation_6d(np.einsum("bji,bjk->bik", rotation, next_rotation))
    turn = turn - matrix_to_rotation_6d(np.eye(3))
    return np.concatenate(
        [proximity.reshape(len(joints), -1), joint_sd, ambient, step, turn, unit_angles], axis=1
    ).astype(np.float32)


def _unit(rig: HandRig, angles: np.ndarray) -> np.ndarray:
    """(..., 45) unit angles of anatomical angles (..., 15, 3) (numpy)."""
    lower, span = rig.lower.double().numpy(), limit_span(rig).double().numpy()
    return ((angles - lower) / span).reshape(*angles.shape[:-2], 45)


def _angles(rig: HandRig, unit: np.ndarray) -> np.ndarray:
    """The inverse of :func:`_unit`, clamped into the limits."""
    lower, upper = rig.lower.double().numpy(), rig.upper.double().numpy()
    span = limit_span(rig).double().numpy()
    return np.minimum(lower + np.clip(unit.reshape(*unit.shape[:-1], 15, 3), 0, 1) * span, upper)


def frame_examples(data: TrainingData, rig: HandRig, rows: np.ndarray) -> dict[str, Tensor]:
    """Every frame but the first of the sequences ``rows``: the sensors (hand at the frame's
    wrist with the previous fingers), the true unit angles, and the frame's wrist and rotation
    (for the joints loss)."""
    from cams.baselines.common import world_hands
    from cams.fitting import axis_angle_to_angles

    motions = whole_motions(data)
    lower, upper = (
        data.arrays["npcs_lower"].double().numpy(),
        data.arrays["npcs_upper"].double().numpy(),
    )
    points = data.arrays["points"].double().numpy()
    grid = _grid_centres(rig)
    columns: dict[str, list[np.ndarray]] = {
        "sensors": [],
        "target": [],
        "rotation": [],
        "wrist": [],
    }
    for n in rows.tolist():
        count = int(motions.count[n])
        i = int(data.instance[n])
        cloud = PointCloud.from_condition(points[i], lower[i], upper[i])
        rotation, wrist, fingers = world_hands(motions.hands[n, :count])
        angles = (
            axis_angle_to_angles(
                torch.as_tensor(fingers, dtype=torch.float32), rig.frames, rig.side
            )
            .double()
            .numpy()
        )
        unit = _unit(rig, angles)
        now = np.arange(1, count)
        after = np.minimum(now + 1, count - 1)
        joints = posed_hands(rig, rotation[now], wrist[now], angles[now - 1], rig.tip_ids[:0])[0]
        columns["sensors"].append(
            hand_sensors(
                cloud,
                motions.parts[n, now],
                joints,
                rotation[now],
                wrist[now],
                rotation[after],
                wrist[after],
                unit[now - 1],
                grid,
            )
        )
        columns["target"].append(unit[now])
        columns["rotation"].append(rotation[now])
        columns["wrist"].append(wrist[now])
    return {k: torch.as_tensor(np.concatenate(v), dtype=torch.float32) for k, v in columns.items()}


def _loss_function(rig: HandRig) -> Any:
    lower, upper, span = rig.lower, rig.upper, limit_span(rig)

    def joints(unit: Tensor, batch: dict[str, Tensor]) -> Tensor:
        angles = torch.minimum(lower + unit.unflatten(-1, (15, 3)) * span, upper)
        return rig.pose(
            rig.rest(), batch["rotation"], angles, batch["wrist"], rig.tip_ids[:0]
        ).joints

    def loss(
        model: nn.Module, batch: dict[str, Tensor], generator: torch.Generator
    ) -> dict[str, Tensor]:
        out = model(batch["sensors"])
        vector = (out - batch["target"]).pow(2).sum(-1)
        gap = joints(out, batch) - joints(batch["target"], batch)
        joint_cm2 = (gap * 100).pow(2).sum(-1).mean(-1)
        return {
            "loss": (vector + _JOINTS_WEIGHT * joint_cm2).mean(),
            "vector": vector.mean(),
            "joints_cm2": joint_cm2.mean(),
            "joint_error_m": gap.norm(dim=-1).mean(),
        }

    return loss


def train_manipnet(
    data: TrainingData,
    out: str | os.PathLike[str],
    settings: BaselineSettings,
    report: Any = None,
) -> dict[str, Any]:
    """Train the ManipNet-style network of ``data``'s category; write its checkpoint and card
    (``<category>-manipnet``) in ``out``; return the card."""
    config = FingerNetConfig()
    return fit_and_save(
        "manipnet", data, out, settings,
        examples=lambda rig, rows: frame_examples(data, rig, rows),
        build=lambda: (FingerNet(config), config),
        loss=_loss_function,
        report=report,
    )  # fmt: skip


def load_manipnet(
    category: str, path: str | os.PathLike[str] | None = None, hand: str | None = None
) -> tuple[FingerNet, dict[str, Any]]:
    """The ManipNet-style network of ``category`` (the package's if ``path`` is None)."""
    model, card = load_baseline(
        "manipnet", category, lambda c: FingerNet(FingerNetConfig(**c)), path, hand
    )
    assert isinstance(model, FingerNet)
    return model, card


@torch.no_grad()
def roll_out(
    model: FingerNet,
    rig: HandRig,
    cloud: PointCloud,
    part_poses: np.ndarray,
    rotation: np.ndarray,
    wrist: np.ndarray,
    first_angles: np.ndarray,
) -> np.ndarray:
    """(F, 15, 3) finger angles along the wrist trajectory (``rotation`` (F, 3, 3), ``wrist``
    (F, 3)), frame by frame from ``first_angles`` (15, 3) at frame 0."""
    grid = _grid_centres(rig)
    frames = len(wrist)
    angles = np.zeros((frames, 15, 3))
    angles[0] = first_angles
    for t in range(1, frames):
        after = min(t + 1, frames - 1)
        now, nxt = slice(t, t + 1), slice(after, after + 1)
        joints = posed_hands(rig, rotation[now], wrist[now], angles[t - 1 : t], rig.tip_ids[:0])[0]
        previous = _unit(rig, angles[t - 1 : t])
        sensors = hand_sensors(
            cloud, part_poses[now], joints, rotation[now], wrist[now], rotation[nxt], wrist[nxt],
            previous, grid,
        )  # fmt: skip
        angles[t] = _angles(rig, model(torch.as_tensor(sensors)).double().numpy())[0]
    return angles
