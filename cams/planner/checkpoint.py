"""Planner checkpoints: ``<name>.pt`` (``torch.save`` of the weights, tensors only, read with
``weights_only=True``) and ``<name>.json``, the card that says what the weights are.

The card: ``format``, ``planner_version`` (weights of another version are refused),
``cams_version``, ``category``, ``task``, ``hand``, ``stages`` and ``parts`` names, the model
``config``, the training ``settings`` (seed, epochs, batch, learning rate, ...), the training
file's ``data`` (sha256, sequence counts), and the ``validation`` figures.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any

import torch

from cams.errors import InvalidInputError, ModelFileError
from cams.io.atomic import atomic_write, write_bytes_atomic
from cams.planner.model import CamsCvae, PlannerConfig

__all__ = [
    "CHECKPOINT_FORMAT",
    "PLANNER_VERSION",
    "load_planner",
    "pretrained_dir",
    "read_card",
    "save_planner",
]

CHECKPOINT_FORMAT = "cams-planner"
#: Bumped when the model's layout or the representation it is trained on changes.
PLANNER_VERSION = 1


def pretrained_dir() -> Path:
    """Where the package's pretrained checkpoints are (``cams/data/planner``)."""
    return Path(__file__).resolve().parent.parent / "data" / "planner"


def save_planner(model: CamsCvae, card: dict[str, Any], directory: Path, name: str) -> None:
    """Write ``<name>.pt`` then ``<name>.json``, each atomically (the card last, so a card
    always describes the weights beside it)."""
    buffer = io.BytesIO()
    torch.save({k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}, buffer)
    write_bytes_atomic(directory / f"{name}.pt", buffer.getvalue())
    full = {"format": CHECKPOINT_FORMAT, "planner_version": PLANNER_VERSION, **card}
    full["config"] = model.config.as_dict()
    with atomic_write(directory / f"{name}.json", "w") as f:
        json.dump(full, f, indent=1)


def read_card(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A checkpoint's card (``path``: the ``.json`` or the ``.pt`` beside it)."""
    card_path = Path(path).with_suffix(".json")
    try:
        card = json.loads(card_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ModelFileError(f"{str(card_path)!r} is not a readable planner card: {err}") from None
    if not isinstance(card, dict) or card.get("format") != CHECKPOINT_FORMAT:
        raise ModelFileError(f"{str(card_path)!r} is not a CAMS planner card")
    return card


def load_planner(
    path: str | os.PathLike[str] | None = None,
    category: str | None = None,
    hand: str | None = None,
) -> tuple[CamsCvae, dict[str, Any]]:
    """The planner at ``path`` (``.pt`` or ``.json``), or the package's pretrained one for
    ``category``, checked against what the caller needs.

    Raises:
        ModelFileError: no such checkpoint, unreadable weights, another planner version, or a
            checkpoint of another category or hand model than asked.
    """
    if path is None:
        if category is None:
            raise InvalidInputError("give a checkpoint path or a category")
        path = pretrained_dir() / f"{category}.json"
        if not path.is_file():
            raise ModelFileError(f"no pretrained planner for {category!r} in this package")
    card = read_card(path)
    where = str(Path(path).with_suffix(".pt"))
    if card.get("planner_version") != PLANNER_VERSION:
        raise ModelFileError(
            f"{where!r} is a version {card.get('planner_version')} planner; this CAMS reads "
            f"version {PLANNER_VERSION} (retrain it with `cams train`)"
        )
    if category is not None and card.get("category") != category:
        raise ModelFileError(f"{where!r} plans for {card.get('category')!r}, not {category!r}")
    if hand is not None and card.get("hand") != hand:
        raise ModelFileError(
            f"{where!r} was trained with the {card.get('hand')!r} hand, not {hand!r}"
        )
    try:
        state = torch.load(where, map_location="cpu", weights_only=True)
        model = CamsCvae(PlannerConfig(**card["config"]))
        model.load_state_dict(state)
    except (OSError, RuntimeError, KeyError, TypeError, ValueError, EOFError) as err:
        raise ModelFileError(f"{where!r} holds no weights for its card: {err}") from None
    model.eval()
    return model, card
