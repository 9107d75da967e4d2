"""Procedural objects of the five CAMS categories: each a pure function of (category, seed).

Every category has a module with a frozen ``Params`` dataclass (each field with a documented
range), ``sample(rng) -> Params`` and ``build(params) -> ArticulatedObject``. Meshes are closed
and outward-oriented, each in its part's frame; the object rests on z = 0 at the start of its
category's task; parts never interpenetrate anywhere within their joint limits.

Usage::

    from cams.objects.generators import generate, task_joint_range, task_start

    laptop = generate("laptop", 3)
    task_joint_range(laptop)  # {"lid_hinge": (0.0, <85 % of the upper limit>)}
    laptop.world_meshes(task_start(laptop))  # the closed laptop on the table
"""

from __future__ import annotations

import zlib
from types import ModuleType
from typing import Any

import numpy as np

from cams.errors import InvalidInputError
from cams.objects.generators import bucket, kettle, laptop, pliers, scissors
from cams.objects.generators._params import ranges
from cams.objects.model import ArticulatedObject

__all__ = [
    "GENERATORS",
    "TASK_JOINT_RANGE",
    "generate",
    "parameter_ranges",
    "sample_parameters",
    "task_joint_range",
    "task_start",
]

#: The generator module of each category.
GENERATORS: dict[str, ModuleType] = {
    "laptop": laptop,
    "bucket": bucket,
    "scissors": scissors,
    "pliers": pliers,
    "kettle": kettle,
}

#: For each category, the joint its task moves and where the sweep starts and ends, as
#: fractions of the joint's range from its lower limit (the example goal files' values);
#: None for a rigid object. Laptop: closed -> 85 % open; bucket: resting against the side ->
#: upright; scissors: closed -> 90 % open; pliers: fully open -> closed.
TASK_JOINT_RANGE: dict[str, tuple[str, float, float] | None] = {
    "laptop": (laptop.JOINT, 0.0, 0.85),
    "bucket": (bucket.JOINT, 0.0, 1.0),
    "scissors": (scissors.JOINT, 0.0, 0.9),
    "pliers": (pliers.JOINT, 1.0, 0.0),
    "kettle": None,
}


def _module(category: str) -> ModuleType:
    if category not in GENERATORS:
        raise InvalidInputError(
            f"unknown object category {category!r}; the generators know {sorted(GENERATORS)}"
        )
    return GENERATORS[category]


def _rng(category: str, seed: int) -> np.random.Generator:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InvalidInputError(f"the seed must be a non-negative integer, got {seed!r}")
    # One stream per (category, seed): the categories' draws are independent of each other.
    key = zlib.crc32(category.encode())
    return np.random.default_rng(np.random.SeedSequence([int(seed), key]))


def sample_parameters(category: str, seed: int) -> Any:
    """The shape parameters (the category's ``Params``) of instance ``seed`` of ``category``."""
    module = _module(category)
    return module.sample(_rng(category, seed))


def parameter_ranges(category: str) -> dict[str, tuple[float, float]]:
    """The documented range of each shape parameter of ``category``."""
    return ranges(_module(category).Params)


def generate(category: str, seed: int) -> ArticulatedObject:
    """Instance ``seed`` of ``category``: the same seed always gives identical arrays.

    Raises:
        InvalidInputError: an unknown category or a negative or non-integer seed.
    """
    module = _module(category)
    params = module.sample(_rng(category, seed))
    obj: ArticulatedObject = module.build(params, name=f"{category}_{int(seed)}")
    return obj


def task_joint_range(obj: ArticulatedObject) -> dict[str, tuple[float, float]]:
    """The (start, end) value in radians of the joint ``obj``'s task moves; {} if rigid."""
    spec = _task_spec(obj)
    if spec is None:
        return {}
    name, start, end = spec
    joint = obj.joint(name)
    span = joint.upper - joint.lower
    return {name: (joint.lower + start * span, joint.lower + end * span)}


def task_start(obj: ArticulatedObject) -> dict[str, float]:
    """Joint values at the start of ``obj``'s task (for ``obj.part_poses``)."""
    return {name: start for name, (start, _) in task_joint_range(obj).items()}


def _task_spec(obj: ArticulatedObject) -> tuple[str, float, float] | None:
    _module(obj.category)
    return TASK_JOINT_RANGE[obj.category]
