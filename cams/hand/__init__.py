"""Hand models behind one interface: MANO (when the user has it) and the built-in CC0 hand.

>>> hand = create_hand_model()            # the built-in right hand
>>> out = hand(torch.zeros(1, 48), torch.zeros(1, 3))
>>> out.vertices.shape[-1], out.joints.shape[1]
(3, 21)
"""

import os

import torch

from cams.errors import InvalidInputError
from cams.hand.builtin import builtin_hand_arrays
from cams.hand.model import (
    FINGERS,
    JOINT_NAMES_16,
    JOINT_NAMES_21,
    JOINT_ORDER_21,
    HandModel,
    HandOutput,
    RestHand,
)
from cams.hand.model_file import (
    HAND_MODEL_LABELS,
    MANO_ENV_VAR,
    HandArrays,
    find_mano_file,
    read_mano_file,
    with_fixed_left_shapedirs,
)

__all__ = [
    "FINGERS",
    "HAND_MODEL_LABELS",
    "JOINT_NAMES_16",
    "JOINT_NAMES_21",
    "JOINT_ORDER_21",
    "MANO_ENV_VAR",
    "HandArrays",
    "HandModel",
    "HandOutput",
    "RestHand",
    "create_hand_model",
    "load_mano",
]


def load_mano(
    side: str = "right",
    mano_dir: str | os.PathLike[str] | None = None,
    fix_left_shapedirs: bool = True,
) -> HandArrays:
    """MANO's arrays for ``side``, from ``mano_dir`` or ``$CAMS_MANO_DIR``.

    With ``fix_left_shapedirs`` the left model's known shapedirs error is fixed when the right
    model sits beside it (see :func:`cams.hand.model_file.with_fixed_left_shapedirs`).
    """
    arrays = read_mano_file(find_mano_file(side, mano_dir), side=side)
    if side == "left" and fix_left_shapedirs:
        try:
            right = read_mano_file(find_mano_file("right", mano_dir), side="right")
        except FileNotFoundError:
            return arrays
        arrays = with_fixed_left_shapedirs(arrays, right)
    return arrays


def create_hand_model(
    kind: str = "builtin",
    side: str = "right",
    mano_dir: str | os.PathLike[str] | None = None,
    flat_hand_mean: bool = True,
    use_pca: bool = False,
    num_pca_comps: int = 45,
    dtype: torch.dtype = torch.float32,
) -> HandModel:
    """A :class:`HandModel`: ``kind`` "builtin" (the default) or "mano" (see :class:`HandModel`
    for the options; ``mano_dir`` or ``$CAMS_MANO_DIR`` locates MANO)."""

    if kind == "builtin":
        arrays = builtin_hand_arrays(side)
    elif kind == "mano":
        arrays = load_mano(side, mano_dir)
    else:
        raise InvalidInputError(f"kind must be 'builtin' or 'mano', got {kind!r}")
    return HandModel(
        arrays,
        flat_hand_mean=flat_hand_mean,
        use_pca=use_pca,
        num_pca_comps=num_pca_comps,
        dtype=dtype,
    )
