"""Physics-simulated validation of a motion (optional extra ``cams[sim]``: MuJoCo, CoACD).

:func:`simulate_motion` replays a motion's hand, kinematically driven, in MuJoCo with the
object free to move, and reports whether the object followed (:class:`SimResult`). Importing
this package imports neither MuJoCo nor CoACD; a replay does, and says how to install them when
they are missing (:class:`SimulationUnavailableError`).
"""

from cams.simulation.extra import SimulationUnavailableError
from cams.simulation.replay import (
    DrivenBodies,
    SimResult,
    SimSettings,
    build_scene,
    hand_bodies,
    simulate,
    simulate_motion,
)

__all__ = [
    "DrivenBodies",
    "SimResult",
    "SimSettings",
    "SimulationUnavailableError",
    "build_scene",
    "hand_bodies",
    "simulate",
    "simulate_motion",
]
