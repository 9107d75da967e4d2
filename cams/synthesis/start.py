"""The start hand H0 of a synthesis: read from a file, or a default placed by the category.

A start-hand file is JSON, ``{"pose": [48 numbers], "wrist": [x, y, z]}`` (MANO axis-angle:
3 global + 45 finger values, radians; the wrist, joint 0, in metres, world frame), or a motion
file (``.npz``), whose first frame is taken. The finger pose must lie within the hand's joint
limits (:data:`cams.hand.anatomy.JOINT_LIMITS_DEG`, with a degree of slack).

The default start hand is the middle of where the built-in demonstrations start from
(:func:`cams.dataset.grasp_modes.reach_frame`, the same whatever grasp mode follows): fingers
relaxed, the hand turned like the category's modes' mean palm, its palm centre 30 cm from their
mean contact point on the side the palm faces away from and above it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cams.constants import MAX_COORDINATE
from cams.errors import InvalidInputError
from cams.objects.model import ArticulatedObject

__all__ = ["START_DISTANCE", "StartHand", "default_start_hand", "load_start_hand"]

#: How far (metres) the default start hand's palm centre is from the modes' mean contact point.
START_DISTANCE = 0.30
#: Slack (degrees) on the joint limits when a start hand is read: a pose written with rounded
#: angles at a limit is still inside.
_LIMIT_SLACK_DEG = 1.0


@dataclass(frozen=True)
class StartHand:
    """H0: the hand's pose and wrist in the first frame.

    Attributes:
        pose: (48,) MANO axis-angle, radians (3 global + 45 finger).
        wrist: (3,) world position of joint 0, metres.
    """

    pose: np.ndarray
    wrist: np.ndarray


def _checked(pose: object, wrist: object, where: str) -> StartHand:
    try:
        p = np.asarray(pose, dtype=np.float64)
        w = np.asarray(wrist, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{where}: the pose and wrist must be lists of numbers") from None
    if p.shape != (48,) or w.shape != (3,):
        raise InvalidInputError(
            f"{where}: the pose must hold 48 numbers and the wrist 3, got shapes "
            f"{p.shape} and {w.shape}"
        )
    if not (np.isfinite(p).all() and np.isfinite(w).all()):
        raise InvalidInputError(f"{where}: the start hand holds NaN or infinite values")
    if np.abs(w).max() > MAX_COORDINATE:
        raise InvalidInputError(
            f"{where}: the wrist lies {np.abs(w).max():.3g} m out, past {MAX_COORDINATE} m"
        )
    _check_limits(p, where)
    return StartHand(p, w)


def finger_angles(pose: np.ndarray) -> np.ndarray:
    """(15, 3) anatomical (twist, spread, bend) angles, radians, of a (48,) pose's fingers (the
    built-in right hand's anatomical frames)."""
    import torch

    from cams.fitting import shared_rig
    from cams.fitting.bounded import axis_angle_to_angles
    from cams.hand.anatomy import anatomical_frames

    angles = axis_angle_to_angles(
        torch.as_tensor(pose[3:], dtype=torch.float64)[None],
        anatomical_frames(shared_rig().model).double(),
        "right",
    )
    result: np.ndarray = angles[0].numpy()
    return result


def _check_limits(pose: np.ndarray, where: str) -> None:
    """Refuse a finger pose outside the anatomical joint limits (with the slack)."""
    from cams.hand.anatomy import JOINT_LIMITS_DEG
    from cams.hand.model import JOINT_NAMES_16

    degrees = np.degrees(finger_angles(pose))
    limits = np.array(JOINT_LIMITS_DEG)
    low = degrees < limits[..., 0] - _LIMIT_SLACK_DEG
    high = degrees > limits[..., 1] + _LIMIT_SLACK_DEG
    if low.any() or high.any():
        joint, axis = np.argwhere(low | high)[0]
        names = ("twist", "spread", "bend")
        raise InvalidInputError(
            f"{where}: the start hand's {JOINT_NAMES_16[joint + 1]} {names[axis]} is "
            f"{degrees[joint, axis]:.1f} degrees, outside its limits "
            f"[{limits[joint, axis, 0]:.0f}, {limits[joint, axis, 1]:.0f}]"
        )


def load_start_hand(path: str | os.PathLike[str]) -> StartHand:
    """The start hand in a JSON file or a motion file's first frame (module docstring).

    Raises:
        FileNotFoundError: no file.
        InvalidInputError: the file is not a start hand, or the hand is outside the limits.
        MotionFileError: a ``.npz`` that is not a valid motion file.
    """
    where = os.fspath(path)
    if Path(path).suffix.lower() == ".npz":
        from cams.motion import load_motion

        motion = load_motion(path)
        return _checked(motion.hand_pose[0], motion.wrist[0], where)
    with open(path, encoding="utf-8") as f:
        try:
            data = json.load(f)
        except (ValueError, UnicodeDecodeError) as err:
            raise InvalidInputError(f"{where} is not JSON: {err}") from None
    if not isinstance(data, dict) or set(data) != {"pose", "wrist"}:
        raise InvalidInputError(
            f'{where}: a start hand is {{"pose": [48 numbers], "wrist": [3 numbers]}}'
        )
    return _checked(data["pose"], data["wrist"], where)


def default_start_hand(obj: ArticulatedObject, part_poses: np.ndarray) -> StartHand:
    """The default H0 for ``obj`` with its parts at ``part_poses`` (P, 4, 4) (module docstring).

    Objects none of whose category's grasp modes land on them get the hand above the parts,
    the palm down.
    """
    import torch

    from cams.dataset.grasp_modes import load_grasp_modes, reach_frame
    from cams.fitting import shared_rig
    from cams.fitting.bounded import relaxed_angles
    from cams.hand.anatomy import anatomical_frames, angles_to_axis_angle, palm_rotation
    from cams.rotations import matrix_to_axis_angle

    up = np.array([0.0, 0.0, 1.0])
    reach = reach_frame(load_grasp_modes(obj.category), _with_category_part_names(obj), part_poses)
    rotation = palm_rotation(reach.palm, reach.fingers)
    # The middle of the demonstrations' start region (cams.dataset.sequence._plan_approach).
    away = -reach.palm + 0.55 * up
    away /= np.linalg.norm(away)
    model = shared_rig().model
    relaxed = relaxed_angles(torch.float64)[None]
    finger_pose = angles_to_axis_angle(relaxed, anatomical_frames(model).double(), "right")[0]
    pose = np.concatenate([matrix_to_axis_angle(rotation), finger_pose.numpy()])
    return StartHand(pose, reach.wrist(START_DISTANCE * away))


def _with_category_part_names(obj: ArticulatedObject) -> ArticulatedObject:
    """``obj`` with its parts named as the category's procedural instances name them, part by
    part in order (a URDF's kettle body may be "body" where the grasp modes say "kettle"); as
    it is when the counts differ."""
    from dataclasses import replace

    from cams.objects.generators import generate
    from cams.objects.model import Part

    canonical = generate(obj.category, 0).part_names
    names = obj.part_names
    if names == canonical or len(names) != len(canonical):
        return obj
    rename = dict(zip(names, canonical, strict=True))
    parts = tuple(Part(rename[p.name], p.vertices, p.faces) for p in obj.parts)
    joints = tuple(replace(j, parent=rename[j.parent], child=rename[j.child]) for j in obj.joints)
    return replace(obj, parts=parts, joints=joints)
