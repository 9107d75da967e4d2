"""The planner's view of a training file (what ``cams preprocess`` writes): tensors by
sequence, the train/test split, and the batches of one epoch.

Every random choice of training is a pure function of (seed, epoch, step), drawn for the whole
global batch: a data-parallel rank takes its share of the same draws, and a resumed run draws
what the uninterrupted run drew.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor

from cams.errors import InvalidInputError
from cams.representation.preprocess import read_training_file

__all__ = ["Batch", "TrainingData", "load_training_data", "step_generator"]

#: Arrays a batch takes per sequence (``points`` comes through ``instance``).
_FIELDS = (
    "targets", "goals", "start_hand", "even_start", "even_end", "even_contact", "even_near",
    "random_times", "random_start", "random_end", "random_contact", "random_near",
)  # fmt: skip
#: Arrays the baselines (cams.baselines) read besides: whole motions and the normalisation.
_WHOLE = ("stage_frames", "frame_hands", "frame_parts", "frame_count", "npcs_lower", "npcs_upper")


@dataclass(frozen=True)
class Batch:
    """Tensors of a batch (B sequences); see :mod:`cams.planner.model` for the shapes."""

    points: Tensor
    goals: Tensor
    start_hand: Tensor
    targets: Tensor
    times: Tensor  # (B, S, 2L): the even then the random sample times
    start: Tensor
    end: Tensor
    contact: Tensor
    near: Tensor

    def __len__(self) -> int:
        return int(self.targets.shape[0])


@dataclass(frozen=True)
class TrainingData:
    """One category's training file as tensors (float32).

    Attributes:
        arrays: per field, (N, ...) tensors; ``points`` (I, P, M, 6) per instance.
        instance: (N,) the instance row of each sequence.
        train, test: indices of the sequences of each split (by instance when the file's
            sequences carry no split: every fifth instance is a test instance).
        modes: (N,) the grasp mode of each sequence ("" where unknown).
        manifest: the file's manifest.
        digest: sha256 of the file.
    """

    arrays: dict[str, Tensor]
    instance: Tensor
    train: np.ndarray
    test: np.ndarray
    modes: tuple[str, ...]
    manifest: dict[str, Any]
    digest: str

    @property
    def category(self) -> str:
        return str(self.manifest["category"])

    @property
    def stages(self) -> int:
        return int(self.arrays["targets"].shape[1]) - 1

    @property
    def parts(self) -> int:
        return int(self.arrays["targets"].shape[2])

    def batch(self, rows: np.ndarray, point_ids: np.ndarray | None = None) -> Batch:
        """The sequences ``rows``; ``point_ids`` picks a subset of each part's points."""
        index = torch.as_tensor(rows, dtype=torch.int64)
        a = {name: self.arrays[name][index] for name in _FIELDS}
        points = self.arrays["points"][self.instance[index]]
        if point_ids is not None:
            points = points[:, :, torch.as_tensor(point_ids, dtype=torch.int64)]
        even = self.arrays["even_times"].expand(len(rows), self.stages, -1)
        return Batch(
            points=points,
            goals=a["goals"],
            start_hand=a["start_hand"],
            targets=a["targets"],
            times=torch.cat([even, a["random_times"]], dim=-1),
            start=torch.cat([a["even_start"], a["random_start"]], dim=3),
            end=torch.cat([a["even_end"], a["random_end"]], dim=3),
            contact=torch.cat([a["even_contact"], a["random_contact"]], dim=3),
            near=torch.cat([a["even_near"], a["random_near"]], dim=3),
        )


def load_training_data(path: str | os.PathLike[str]) -> TrainingData:
    """Read a training file (raises InvalidInputError for anything else)."""
    arrays, manifest = read_training_file(path)
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    tensors = {
        name: torch.as_tensor(np.asarray(value, dtype=np.float32))
        for name, value in arrays.items()
        if name in (*_FIELDS, *_WHOLE, "points", "even_times")
    }
    instance = torch.as_tensor(arrays["instance"], dtype=torch.int64)
    records = manifest.get("sequences", [])
    if len(records) != len(instance):
        raise InvalidInputError(f"{os.fspath(path)!r}: the manifest does not list every sequence")
    splits = [str(r.get("split", "")) for r in records]
    if {"train", "test"} <= set(splits):
        train = np.flatnonzero(np.array(splits) == "train")
        test = np.flatnonzero(np.array(splits) == "test")
    else:  # no split recorded: hold out every fifth instance, so test shapes are unseen
        held = instance.numpy() % 5 == 4
        train, test = np.flatnonzero(~held), np.flatnonzero(held)
    if len(train) == 0:
        raise InvalidInputError(f"{os.fspath(path)!r} holds no training sequence")
    modes = tuple(str(r.get("mode", "")) for r in records)
    return TrainingData(tensors, instance, train, test, modes, manifest, digest.hexdigest())


def step_generator(seed: int, epoch: int, step: int) -> torch.Generator:
    """The generator of one training step's draws (a pure function of its arguments; step
    -1 is the epoch's shuffle)."""
    mixed = np.random.SeedSequence([seed, epoch, step + 1]).generate_state(1, dtype=np.uint64)[0]
    return torch.Generator().manual_seed(int(mixed) & ((1 << 63) - 1))


def epoch_batches(count: int, batch_size: int, seed: int, epoch: int) -> Iterator[np.ndarray]:
    """Positions 0 .. count - 1, shuffled by (seed, epoch), in global batches."""
    order = torch.randperm(count, generator=step_generator(seed, epoch, -1)).numpy()
    for start in range(0, count, batch_size):
        yield order[start : start + batch_size]
