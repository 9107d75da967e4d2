"""Every threshold of the scorer, named, with the paper's value as its default."""

from __future__ import annotations

from dataclasses import dataclass, fields

from cams.errors import InvalidInputError

__all__ = ["ScoreParams"]


@dataclass(frozen=True)
class ScoreParams:
    """Thresholds and constants of Pen / Mov / Art (metres, radians, frames per second).

    Attributes:
        penetration_depth: a hand vertex deeper than this inside a part penetrates (5 mm).
        contact_distance: a hand vertex inside a part or closer than this touches it (2 mm).
        friction: Coulomb friction coefficient of the 4-edge friction pyramid (0.35).
        table_distance: object vertices this close above the object's lowest point at frame 0
            rest on the table (5 mm).
        table_samples: table contacts sampled per part and frame for Mov (20).
        art_table_samples: table pushes sampled per part and frame for Art (50).
        hinge_points: points along a hinge carrying the joint's reaction forces (11).
        residual_threshold: a Mov frame passes when the NNLS residual of the wrench balance,
            in units of the part's weight, is below this (0.01).
        art_threshold: an Art frame passes when both parts can be driven past this normalised
            torque (0.3).
        moving_angle: a frame counts for Art when its joint moves more than this (1e-6 rad).
        fps: frames per second of the motion, for velocities and accelerations (30).
        gravity: m/s^2 (9.81).
        seed: seed of the random friction tangents and table samples.
    """

    penetration_depth: float = 0.005
    contact_distance: float = 0.002
    friction: float = 0.35
    table_distance: float = 0.005
    table_samples: int = 20
    art_table_samples: int = 50
    hinge_points: int = 11
    residual_threshold: float = 0.01
    art_threshold: float = 0.3
    moving_angle: float = 1e-6
    fps: float = 30.0
    gravity: float = 9.81
    seed: int = 0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "seed":
                ok = isinstance(value, int) and value >= 0
            elif f.type == "int":
                ok = isinstance(value, int) and value >= 1
            else:
                ok = isinstance(value, int | float) and value >= 0 and value == value
            if not ok:
                raise InvalidInputError(f"score parameter {f.name} must be positive, got {value!r}")
