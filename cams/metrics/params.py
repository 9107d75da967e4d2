"""Every threshold of the scorer, named; the defaults live in :mod:`cams.constants`."""

from __future__ import annotations

from dataclasses import dataclass, fields

from cams import constants
from cams.errors import InvalidInputError

__all__ = ["ScoreParams"]

#: Parameters that divide (a frame rate, gravity): zero is no more valid than a negative value.
_STRICTLY_POSITIVE = frozenset({"fps", "gravity"})


@dataclass(frozen=True)
class ScoreParams:
    """Thresholds and constants of Pen / Mov / Art (metres, radians, frames per second).

    Every default is the paper's value, kept in :mod:`cams.constants` (named in brackets).

    Attributes:
        penetration_depth: a hand vertex deeper than this inside a part penetrates, metres
            (``PENETRATION_DEPTH``).
        contact_distance: a hand vertex inside a part or closer than this touches it, metres
            (``CONTACT_DISTANCE``).
        friction: Coulomb friction coefficient of the 4-edge friction pyramid (``FRICTION``).
        table_distance: object vertices this close above the table rest on it, metres
            (``TABLE_DISTANCE``).
        table_samples: table contacts sampled per part and frame for Mov
            (``MOV_TABLE_SAMPLES``).
        art_table_samples: table pushes sampled per part and frame for Art
            (``ART_TABLE_SAMPLES``).
        hinge_points: points along a hinge carrying the joint's reaction forces
            (``HINGE_POINTS``).
        part_contact_distance: a part's vertex within this of another part's surface (outside
            or inside) rests on it, for Mov, metres (``PART_CONTACT_DISTANCE``).
        part_contact_axis_clearance: part-on-part contacts nearer the joint's axis than this
            fraction of the two parts' smaller mean vertex distance from it are the joint's own
            knuckle or pivot and push only along the axis (``PART_CONTACT_AXIS_CLEARANCE``).
        part_contact_samples: part-on-part contacts sampled per ordered pair of parts and frame
            for Mov (``MOV_PART_CONTACT_SAMPLES``).
        residual_threshold: a Mov frame passes when the NNLS residual of the wrench balance,
            in units of the part's weight, is below this (``MOV_RESIDUAL_THRESHOLD``).
        art_threshold: an Art frame passes when both parts can be driven past this normalised
            torque (``ART_DRIVE_THRESHOLD``).
        moving_angle: a frame counts for Art when its joint moves more than this, radians
            (``ART_MOVING_ANGLE``).
        fps: frames per second of the motion, for velocities and accelerations
            (``MOTION_FPS``).
        gravity: metres per second squared (``GRAVITY``). The paper's script, which has no
            frame rate, uses 1 metre per frame squared: ``gravity=fps**2`` reproduces it.
        seed: seed of the random friction tangents and table samples.
    """

    penetration_depth: float = constants.PENETRATION_DEPTH
    contact_distance: float = constants.CONTACT_DISTANCE
    friction: float = constants.FRICTION
    table_distance: float = constants.TABLE_DISTANCE
    table_samples: int = constants.MOV_TABLE_SAMPLES
    art_table_samples: int = constants.ART_TABLE_SAMPLES
    hinge_points: int = constants.HINGE_POINTS
    part_contact_distance: float = constants.PART_CONTACT_DISTANCE
    part_contact_axis_clearance: float = constants.PART_CONTACT_AXIS_CLEARANCE
    part_contact_samples: int = constants.MOV_PART_CONTACT_SAMPLES
    residual_threshold: float = constants.MOV_RESIDUAL_THRESHOLD
    art_threshold: float = constants.ART_DRIVE_THRESHOLD
    moving_angle: float = constants.ART_MOVING_ANGLE
    fps: float = constants.MOTION_FPS
    gravity: float = constants.GRAVITY
    seed: int = 0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type == "int":
                least = 0 if f.name == "seed" else 1
                # True is an int to Python, not a count to us.
                ok = isinstance(value, int) and not isinstance(value, bool) and value >= least
                want = f"a whole number >= {least}"
            else:
                strict = f.name in _STRICTLY_POSITIVE
                # NaN fails every comparison; inf is no threshold either.
                ok = isinstance(value, int | float) and not isinstance(value, bool)
                ok = ok and (0 < value if strict else 0 <= value) and value < float("inf")
                want = f"a finite number {'>' if strict else '>='} 0"
            if not ok:
                raise InvalidInputError(f"score parameter {f.name} must be {want}, got {value!r}")
