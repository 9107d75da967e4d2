"""The built-in hand: the CC0 MakeHuman hand, rigged onto MANO's 16-joint tree.

The asset ``cams/data/hands/builtin_right_hand.npz`` is made by ``tools/convert_anny_hand.py``
from the MakeHuman base mesh and rig that the ``anny`` wheel ships (CC0; see
``cams/data/hands/SOURCE.md``). Metres, MANO's axes (fingers along -x, palm facing -y, thumb
toward +z for the right hand), flat open hand at zero pose, joint 0 at the origin, wrist closed.
The left hand is its mirror image.

It has one shape coefficient, a uniform scale about the wrist (``shape = s`` scales the hand
by ``1 + 0.1 s``), and no pose blend shapes.
"""

from functools import cache
from importlib import resources

import numpy as np

from cams.errors import InvalidInputError, ModelFileError
from cams.hand.model_file import HandArrays

__all__ = ["BUILTIN_HAND_FILE", "builtin_hand_arrays"]

BUILTIN_HAND_FILE = "builtin_right_hand.npz"

#: Relative size change per unit of the built-in hand's one shape coefficient.
SCALE_PER_UNIT = 0.1


@cache
def _right_hand() -> HandArrays:
    path = resources.files("cams") / "data" / "hands" / BUILTIN_HAND_FILE
    try:
        with resources.as_file(path) as file, np.load(file, allow_pickle=False) as data:
            asset = {k: data[k] for k in data.files}
    except (OSError, ValueError) as err:
        raise ModelFileError(f"the built-in hand asset is missing or damaged: {err}") from None
    v = asset["v_template"]
    root = asset["joints"][0]
    joints = len(asset["parents"])
    return HandArrays(
        name="builtin",
        side="right",
        v_template=v,
        faces=asset["faces"],
        weights=asset["weights"],
        J_regressor=asset["J_regressor"],
        parents=asset["parents"],
        shapedirs=(SCALE_PER_UNIT * (v - root))[:, :, None],
        posedirs=np.zeros((len(v), 3, 9 * (joints - 1))),
        hands_components=np.eye(45),
        hands_mean=np.zeros(45),
        tip_vertex_ids=asset["tip_vertex_ids"],
        vertex_finger=asset["vertex_finger"],
    )


def builtin_hand_arrays(side: str = "right") -> HandArrays:
    """The built-in hand's arrays for ``side`` ("right" or "left")."""
    if side not in ("right", "left"):
        raise InvalidInputError(f"side must be 'right' or 'left', got {side!r}")
    right = _right_hand()
    return right if side == "right" else right.mirrored()
