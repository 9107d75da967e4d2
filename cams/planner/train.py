"""Training the planner: AdamW, gradient clipping (by value, then by norm, as released),
validation on the test instances every epoch, an atomic state file after every epoch (so a
killed run resumes where it stopped and ends with the weights an uninterrupted run would
have), a CSV log, and data parallelism across processes.

**Data parallel.** Under ``torchrun --nproc_per_node N`` (``WORLD_SIZE`` > 1) each rank takes
its share of every global batch and DistributedDataParallel averages the gradients (nccl on
GPUs, gloo on CPUs). Every loss term is a per-sample mean and each rank's mean is weighted by
its share of the batch, so the averaged gradient is the whole batch's: N processes with the
same seed and global batch size train the same weights as one (to float rounding). The draws
(shuffling, the latent noise, the points used per step) are made for the global batch from
(seed, epoch, step) alone, so ranks and resumed runs share them.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import importlib.util
import io
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cams import __version__
from cams.errors import InvalidInputError
from cams.io.atomic import atomic_write, write_bytes_atomic
from cams.objects import CATEGORIES
from cams.planner.checkpoint import PLANNER_VERSION, save_planner
from cams.planner.data import Batch, TrainingData, epoch_batches, step_generator
from cams.planner.evaluate import (
    ModeClassifier,
    moving_parts,
    prior_samples,
    reconstruct,
    reconstruction_metrics,
    valid_samples,
)
from cams.planner.losses import LossWeights, planner_loss
from cams.planner.model import CamsCvae, PlannerConfig

__all__ = ["SCHEDULES", "TrainSettings", "train_planner"]

#: The learning-rate schedules (see :class:`TrainSettings`).
SCHEDULES = ("cosine", "constant")
#: Prior samples per test instance for the card's validity and mode figures.
_PRIOR_SAMPLES = 20


@dataclass(frozen=True)
class TrainSettings:
    """What a training run does (recorded on the card; a resumed run must match it)."""

    epochs: int = 300
    batch_size: int = 64
    learning_rate: float = 1e-4
    weight_decay: float = 0.01
    clip_value: float = 5.0
    clip_norm: float = 100.0
    #: Surface points per part used per training step (all of them at validation).
    points_per_step: int = 512
    #: "cosine": the learning rate falls from its value to 1/100 of it along a half cosine
    #: over the epochs; "constant": it stays (the released code's, in effect).
    schedule: str = "cosine"
    #: Epochs over which the KL weight rises linearly to its value (0: all of it from the start).
    kl_warmup_epochs: int = 20
    seed: int = 0
    device: str = "cpu"
    weights: LossWeights = field(default_factory=LossWeights)
    #: Overrides of :class:`PlannerConfig`'s widths.
    widths: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out.pop("device")  # where it ran does not change what it learns
        return out


def _ranks() -> tuple[int, int]:
    return int(os.environ.get("RANK", "0")), int(os.environ.get("WORLD_SIZE", "1"))


def _to(batch: Batch, device: torch.device) -> Batch:
    return Batch(**{k: getattr(batch, k).to(device) for k in batch.__dataclass_fields__})


def train_planner(
    data: TrainingData,
    out: str | os.PathLike[str],
    settings: TrainSettings,
    resume: bool = False,
    report: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Train a planner on ``data``; write ``<category>.pt`` / ``.json`` (the checkpoint and its
    card), ``<category>.state.pt`` (to resume) and ``<category>.csv`` (the log) in ``out``.

    ``report`` is called after every epoch with its row of the log.

    Returns:
        the card.

    Raises:
        InvalidInputError: bad settings, an unknown device, or ``resume`` with a state file
            of other settings or data.
    """
    if settings.epochs < 1 or settings.batch_size < 1 or settings.points_per_step < 1:
        raise InvalidInputError("epochs, batch size and points per step must be positive")
    if settings.schedule not in SCHEDULES:
        raise InvalidInputError(
            f"schedule must be 'cosine' or 'constant', got {settings.schedule!r}"
        )
    if settings.device.startswith("cuda") and not torch.cuda.is_available():
        raise InvalidInputError("--device cuda was asked for, but torch sees no CUDA device")
    device = torch.device(settings.device)
    rank, world = _ranks()
    distributed = world > 1
    if distributed and not torch.distributed.is_initialized():
        backend = "nccl" if device.type == "cuda" else "gloo"
        torch.distributed.init_process_group(backend)
    if device.type == "cuda" and distributed:
        device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
        torch.cuda.set_device(device)
    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    name = data.category
    state_path, log_path = directory / f"{name}.state.pt", directory / f"{name}.csv"

    config = PlannerConfig(data.stages, data.parts, **settings.widths)
    torch.manual_seed(settings.seed)  # the initial weights
    model = CamsCvae(config).to(device)
    optimizer = torch.optim.AdamW(
        model.parameters(), lr=settings.learning_rate, weight_decay=settings.weight_decay
    )
    identity = {"settings": settings.as_dict(), "data": data.digest, "version": PLANNER_VERSION}
    history: list[dict[str, Any]] = []
    first_epoch = 0
    if resume and state_path.is_file():
        state = torch.load(state_path, map_location=device, weights_only=True)
        if json.loads(state["identity"]) != identity:
            raise InvalidInputError(
                f"{str(state_path)!r} is a run with other settings or data; start a new one "
                "(drop --resume) or give the same ones"
            )
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        first_epoch, history = int(state["epoch"]), json.loads(state["history"])
    trained = torch.nn.parallel.DistributedDataParallel(model) if distributed else model

    events = _event_writer(directory / "tensorboard" / name) if rank == 0 else None
    points = data.arrays["points"].shape[2]
    test_batch = _to(data.batch(data.test), device) if len(data.test) else None
    for epoch in range(first_epoch, settings.epochs):
        started = time.perf_counter()
        for group in optimizer.param_groups:
            group["lr"] = _learning_rate(settings, epoch)
        model.train()
        sums: dict[str, float] = {}
        seen = 0
        for step, rows in enumerate(
            epoch_batches(len(data.train), settings.batch_size, settings.seed, epoch)
        ):
            generator = step_generator(settings.seed, epoch, step)
            noise = torch.randn(len(rows), config.latent_dim, generator=generator)
            point_ids = None
            if settings.points_per_step < points:
                point_ids = torch.randperm(points, generator=generator)[
                    : settings.points_per_step
                ].numpy()
            mine = np.arange(rank, len(rows), world)
            share = len(mine) / len(rows) * world  # DDP averages: weight by the share
            if len(mine) == 0:  # fewer samples than ranks: take part, with weight 0
                mine, share = np.arange(1), 0.0
            batch = _to(data.batch(data.train[rows[mine]], point_ids), device)
            out, mu, log_var = trained(
                batch.points, batch.goals, batch.start_hand, batch.targets, batch.times,
                batch.start, batch.end, batch.contact, batch.near,
                noise[mine].to(device), batch.times,
            )  # fmt: skip
            total, terms = planner_loss(out, batch, mu, log_var, _weights(settings, epoch))
            optimizer.zero_grad(set_to_none=True)
            (total.mean() * share).backward()
            torch.nn.utils.clip_grad_value_(model.parameters(), settings.clip_value)
            torch.nn.utils.clip_grad_norm_(model.parameters(), settings.clip_norm)
            optimizer.step()
            if share:  # a rank's stand-in sample (weight 0) is not part of the epoch's means
                seen += len(mine)
                for key, value in (("loss", total), *terms.items()):
                    sums[key] = sums.get(key, 0.0) + float(value.detach().sum())
        row: dict[str, Any] = {"epoch": epoch + 1, "lr": _learning_rate(settings, epoch)}
        row.update({f"train_{k}": v / max(seen, 1) for k, v in sums.items()})
        if test_batch is not None:
            row.update(_validate(model, test_batch, settings.weights))
        row["seconds"] = time.perf_counter() - started
        history.append(row)
        if rank == 0:
            _write_state(state_path, model, optimizer, epoch + 1, history, identity)
            _write_log(log_path, history)
        if events is not None:
            for key, value in row.items():
                if key != "epoch":
                    events.add_scalar(key.replace("_", "/", 1), value, epoch + 1)
            events.flush()
        if report is not None and rank == 0:
            report(row)
    if events is not None:
        events.close()
    card = _card(model, data, settings, history)
    if rank == 0:
        save_planner(model, card, directory, name)
    if distributed:
        torch.distributed.barrier()
    return card


def _learning_rate(settings: TrainSettings, epoch: int) -> float:
    """The learning rate of an epoch (a function of the epoch alone: resuming needs no more)."""
    if settings.schedule == "constant":
        return settings.learning_rate
    floor = settings.learning_rate / 100
    progress = epoch / max(settings.epochs - 1, 1)
    return floor + 0.5 * (settings.learning_rate - floor) * (1 + math.cos(math.pi * progress))


def _weights(settings: TrainSettings, epoch: int) -> LossWeights:
    """The loss weights of an epoch: the KL weight ramps up over the warm-up epochs."""
    if epoch >= settings.kl_warmup_epochs:
        return settings.weights
    ramp = (epoch + 1) / (settings.kl_warmup_epochs + 1)
    return dataclasses.replace(settings.weights, kl=settings.weights.kl * ramp)


def _event_writer(where: Path) -> Any:
    """A TensorBoard writer when tensorboard is installed (an optional extra), else None."""
    if importlib.util.find_spec("tensorboard") is None:
        return None
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(log_dir=str(where))


@torch.no_grad()
def _validate(model: CamsCvae, batch: Batch, weights: LossWeights) -> dict[str, float]:
    out, mu, log_var = reconstruct(model, batch)
    total, _ = planner_loss(out, batch, mu, log_var, weights)
    figures = {"val_loss": float(total.mean())}
    figures.update({f"val_{k}": v for k, v in reconstruction_metrics(out, batch).items()})
    return figures


def _write_state(
    path: Path,
    model: CamsCvae,
    optimizer: torch.optim.Optimizer,
    epoch: int,
    history: list[dict[str, Any]],
    identity: dict[str, Any],
) -> None:
    buffer = io.BytesIO()
    torch.save(
        {
            "model": model.state_dict(),
            "optimizer": optimizer.state_dict(),
            "epoch": epoch,
            "history": json.dumps(history),
            "identity": json.dumps(identity),
        },
        buffer,
    )
    write_bytes_atomic(path, buffer.getvalue())


def _write_log(path: Path, history: list[dict[str, Any]]) -> None:
    keys = list(dict.fromkeys(k for row in history for k in row))
    with atomic_write(path, "w") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(history)


def prior_figures(
    model: CamsCvae, data: TrainingData, seed: int, count: int = _PRIOR_SAMPLES
) -> dict[str, Any]:
    """Validity of prior samples on every test instance, and the grasp modes covered by
    ``count`` samples on the first test instance against the data's proportions."""
    model = copy.deepcopy(model).cpu()  # the data lives on the CPU
    rows = data.test if len(data.test) else data.train
    instances = data.instance[torch.as_tensor(rows)].numpy()
    firsts = np.array([rows[np.flatnonzero(instances == i)[0]] for i in np.unique(instances)])
    batch = data.batch(firsts)
    out = prior_samples(model, batch, count, seed)
    moving = moving_parts(data)
    valid = valid_samples(out.target_logits, moving)
    figures: dict[str, Any] = {
        "prior_valid": float(valid.mean()),
        "moving_parts": moving.tolist(),
    }
    if all(data.modes) and len(set(data.modes)) > 1:
        classifier = ModeClassifier.fit(data)
        true = data.arrays["targets"][torch.as_tensor(rows)].numpy()
        labels = classifier.classify(true[..., 0], true[..., 1:4])
        figures["mode_classifier_accuracy"] = float(
            np.mean([a == data.modes[r] for a, r in zip(labels, rows, strict=True)])
        )
        flags = (out.target_logits[:count] > 0).float().numpy()
        sampled = classifier.classify(flags, out.target_positions[:count].numpy())
        figures["modes_sampled"] = classifier.proportions(sampled)
        figures["modes_in_data"] = classifier.proportions([data.modes[r] for r in data.train])
        figures["modes_covered"] = len(set(sampled))
    return figures


def _card(
    model: CamsCvae, data: TrainingData, settings: TrainSettings, history: list[dict[str, Any]]
) -> dict[str, Any]:
    manifest = data.manifest
    last = history[-1]
    validation = {k[4:]: v for k, v in last.items() if k.startswith("val_")}
    validation.update(prior_figures(model, data, settings.seed))
    return {
        "cams_version": __version__,
        "category": data.category,
        "task": CATEGORIES.get(data.category, ""),
        "hand": manifest["hand"],
        "stages": manifest["stages"],
        "parts": manifest["parts"],
        "settings": settings.as_dict(),
        "epochs": len(history),
        "seconds": float(sum(row["seconds"] for row in history)),
        "data": {
            "sha256": data.digest,
            "train_sequences": len(data.train),
            "test_sequences": len(data.test),
            "preprocess_parameters": manifest.get("parameters", {}),
        },
        "validation": {k: v for k, v in validation.items() if not _nan(v)},
    }


def _nan(value: Any) -> bool:
    return isinstance(value, float) and math.isnan(value)
