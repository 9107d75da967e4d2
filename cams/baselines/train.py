"""Training and checkpoints shared by the baselines.

A baseline is a small network trained on examples cut from the planner's training file (the
GraspTTA-style one: the grasp at each stage transition; the ManipNet-style one: every frame).
:func:`train_network` runs AdamW over those examples (seeded: the same seed gives the same
weights), validates on the test instances' examples every epoch and logs a CSV;
:func:`save_baseline` / :func:`load_baseline` write and read ``<category>-<method>.pt`` (tensors
only, read with ``weights_only=True``) and its JSON card.
"""

from __future__ import annotations

import csv
import io
import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from cams import __version__
from cams.errors import InvalidInputError, ModelFileError
from cams.io.atomic import atomic_write, write_bytes_atomic
from cams.planner.data import TrainingData

__all__ = [
    "BASELINE_FORMAT",
    "BASELINE_VERSION",
    "BaselineSettings",
    "baseline_card",
    "baseline_path",
    "fit_and_save",
    "load_baseline",
    "pretrained_baselines",
    "save_baseline",
    "train_network",
]

BASELINE_FORMAT = "cams-baseline"
#: Bumped when a baseline's layout or the examples it learns from change.
BASELINE_VERSION = 1

#: ``loss(model, batch, generator) -> {"loss": total, term: value, ...}``.
LossFunction = Callable[[nn.Module, dict[str, Tensor], torch.Generator], dict[str, Tensor]]


@dataclass(frozen=True)
class BaselineSettings:
    """How a baseline is trained (recorded on its card)."""

    epochs: int = 60
    batch_size: int = 64
    learning_rate: float = 1e-3
    weight_decay: float = 1e-4
    clip_norm: float = 10.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1:
            raise InvalidInputError("epochs and batch size must be positive")
        if not self.learning_rate > 0:
            raise InvalidInputError(f"the learning rate must be > 0, got {self.learning_rate}")


def train_network(
    model: nn.Module,
    loss: LossFunction,
    train: dict[str, Tensor],
    test: dict[str, Tensor],
    settings: BaselineSettings,
    log: Path,
    report: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, float]:
    """Train ``model`` on the rows of ``train`` (dict of (N, ...) tensors); return the last
    epoch's validation terms on ``test`` (the training terms where ``test`` is empty)."""
    optimizer = torch.optim.AdamW(
        model.parameters(), lr=settings.learning_rate, weight_decay=settings.weight_decay
    )
    count = len(next(iter(train.values())))
    history: list[dict[str, Any]] = []
    validation: dict[str, float] = {}
    for epoch in range(1, settings.epochs + 1):
        started = time.perf_counter()
        # Cosine decay to 1/100: the planner's schedule.
        rate = settings.learning_rate * (
            0.01 + 0.99 * 0.5 * (1 + np.cos(np.pi * (epoch - 1) / settings.epochs))
        )
        for group in optimizer.param_groups:
            group["lr"] = rate
        generator = torch.Generator().manual_seed(settings.seed * 100_003 + epoch)
        order = torch.randperm(count, generator=generator)
        model.train()
        sums: dict[str, float] = {}
        for start in range(0, count, settings.batch_size):
            rows = order[start : start + settings.batch_size]
            terms = loss(model, {k: v[rows] for k, v in train.items()}, generator)
            optimizer.zero_grad()
            terms["loss"].backward()
            nn.utils.clip_grad_norm_(model.parameters(), settings.clip_norm)
            optimizer.step()
            for name, value in terms.items():
                sums[name] = sums.get(name, 0.0) + float(value.detach()) * len(rows)
        row: dict[str, Any] = {"epoch": epoch, "lr": rate}
        row.update({f"train_{k}": v / count for k, v in sums.items()})
        if test and len(next(iter(test.values()))):
            model.eval()
            with torch.no_grad():
                held = loss(model, test, torch.Generator().manual_seed(settings.seed))
            validation = {k: float(v) for k, v in held.items()}
        else:
            validation = {k: v / count for k, v in sums.items()}
        row.update({f"val_{k}": v for k, v in validation.items()})
        row["seconds"] = time.perf_counter() - started
        history.append(row)
        _write_log(log, history)
        if report is not None:
            report(row)
    return validation


def _write_log(path: Path, history: list[dict[str, Any]]) -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(history[0]))
    writer.writeheader()
    writer.writerows(history)
    write_bytes_atomic(path, buffer.getvalue().encode())


def fit_and_save(
    method: str,
    data: TrainingData,
    out: str | os.PathLike[str],
    settings: BaselineSettings,
    examples: Callable[[Any, np.ndarray], dict[str, Tensor]],
    build: Callable[[], tuple[nn.Module, Any]],
    loss: Callable[[Any], LossFunction],
    report: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """What training a baseline is: its examples of the train and test sequences
    (``examples(rig, rows)``), the network ``build()`` makes (with its config) from the seed,
    :func:`train_network` with ``loss(rig)``, then the checkpoint and card
    (``<category>-<method>``) and the CSV log in ``out``. Returns the card."""
    from cams.fitting import shared_rig

    started = time.perf_counter()
    rig = shared_rig(data.manifest["hand"].split()[0])
    train, test = examples(rig, data.train), examples(rig, data.test)
    torch.manual_seed(settings.seed)
    model, config = build()
    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    log = directory / f"{data.category}-{method}.csv"
    validation = train_network(model, loss(rig), train, test, settings, log, report)
    card = baseline_card(data, method, settings, validation, time.perf_counter() - started)
    save_baseline(model, config, card, directory)
    return card


def baseline_card(
    data: TrainingData,
    method: str,
    settings: BaselineSettings,
    validation: dict[str, float],
    seconds: float,
) -> dict[str, Any]:
    """What a baseline's card says of its training on ``data``."""
    return {
        "method": method,
        "category": data.category,
        "hand": data.manifest["hand"],
        "stages": data.manifest["stages"],
        "parts": data.manifest["parts"],
        "settings": asdict(settings),
        "seconds": seconds,
        "data": {
            "sha256": data.digest,
            "train_sequences": len(data.train),
            "test_sequences": len(data.test),
        },
        "validation": validation,
    }


def baseline_path(directory: str | os.PathLike[str], category: str, method: str) -> Path:
    """``<directory>/<category>-<method>.json``, a baseline's card."""
    return Path(directory) / f"{category}-{method}.json"


def pretrained_baselines() -> Path:
    """Where the package's pretrained baselines are (``cams/data/baselines``)."""
    return Path(__file__).resolve().parent.parent / "data" / "baselines"


def save_baseline(
    model: nn.Module, config: Any, card: dict[str, Any], directory: str | os.PathLike[str]
) -> Path:
    """Write the weights then the card (each atomically; the card last, so a card always
    describes the weights beside it). Returns the card's path."""
    path = baseline_path(directory, card["category"], card["method"])
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    torch.save({k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}, buffer)
    write_bytes_atomic(path.with_suffix(".pt"), buffer.getvalue())
    full = {
        "format": BASELINE_FORMAT,
        "baseline_version": BASELINE_VERSION,
        "cams_version": __version__,
        **card,
        "config": asdict(config),
    }
    with atomic_write(path, "w") as f:
        json.dump(full, f, indent=1)
    return path


def load_baseline(
    method: str,
    category: str,
    build: Callable[[dict[str, Any]], nn.Module],
    path: str | os.PathLike[str] | None = None,
    hand: str | None = None,
) -> tuple[nn.Module, dict[str, Any]]:
    """The ``method`` baseline of ``category`` at ``path`` (its card or weights), or the
    package's; ``build(config)`` makes the empty network.

    Raises:
        ModelFileError: none there, unreadable, another version, method, category or hand.
    """
    card_path = (
        baseline_path(pretrained_baselines(), category, method)
        if path is None
        else Path(path).with_suffix(".json")
    )
    if not card_path.is_file():
        raise ModelFileError(
            f"no {method} baseline for {category!r} at {str(card_path)!r} "
            f"(train one with `cams train --method {method} --category {category}`)"
        )
    try:
        card = json.loads(card_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ModelFileError(f"{str(card_path)!r} is not a readable baseline card: {err}") from None
    if not isinstance(card, dict) or card.get("format") != BASELINE_FORMAT:
        raise ModelFileError(f"{str(card_path)!r} is not a CAMS baseline card")
    if card.get("baseline_version") != BASELINE_VERSION:
        raise ModelFileError(
            f"{str(card_path)!r} is a version {card.get('baseline_version')} baseline; this CAMS "
            f"reads version {BASELINE_VERSION} (retrain it with `cams train --method {method}`)"
        )
    for key, want in (("method", method), ("category", category), ("hand", hand)):
        if want is not None and card.get(key) != want:
            raise ModelFileError(
                f"{str(card_path)!r} is a {card.get(key)!r} baseline, not {want!r}"
            )
    try:
        model = build(card["config"])
        state = torch.load(card_path.with_suffix(".pt"), map_location="cpu", weights_only=True)
        model.load_state_dict(state)
    except (OSError, KeyError, TypeError, RuntimeError, ValueError) as err:
        weights = str(card_path.with_suffix(".pt"))
        raise ModelFileError(
            f"{weights!r} does not hold the weights its card describes: {err}"
        ) from None
    model.eval()
    return model, card
