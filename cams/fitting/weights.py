"""Named weights of the fitting terms, with the released CAMS synthesizer's values as presets."""

from __future__ import annotations

from dataclasses import dataclass, fields

from cams.errors import InvalidInputError

__all__ = ["STAGE2_SMOOTHNESS_ROUNDS", "FitWeights"]

#: The released stage 2's outer rounds: the smoothness coefficient of each round (each round
#: rebuilds its targets and runs 500 Adam steps at lr 0.01).
STAGE2_SMOOTHNESS_ROUNDS = (1.0, 1.0, 10.0, 10.0, 500.0, 500.0)


@dataclass(frozen=True)
class FitWeights:
    """One weight per loss term of :func:`cams.fitting.fit`; a weight of 0 skips its term.

    Every term is a sum over frames (see :mod:`cams.fitting.terms`), so a weight means the same
    for one frame or a thousand. The presets :meth:`stage1` and :meth:`stage2` hold the released
    synthesizer's values; the other terms are this project's and start at 0.

    Attributes:
        tip: fingertips to their target points (m^-2).
        direction: tip->DIP/PIP/MCP/wrist unit vectors to their targets.
        pad: finger-pad points to their target points (m^-2).
        pad_normal: pads facing the surface (1 + pad normal . surface normal).
        segment: tip-segment vertices to their nearest patch points, Gaussian-weighted (m^-2).
        penetration: hand vertices out of the parts, ``relu(margin - sd)^2`` (m^-2).
        self_penetration: the fingers' distal segments out of the palm and the other fingers,
            on the rig's capsules (:attr:`HandRig.capsules`), ``relu(r_a + r_b - d)^2`` (m^-2).
        pose_prior: anatomical angles toward the natural (or preset) pose (rad^-2).
        pose_velocity: along time, first differences of the anatomical angles and the global
            rotation matrix (the released stage 1's pose smoothness).
        pose_acceleration: second differences of the same.
        joint_velocity: first differences of the 21 world joints (m^-2).
        joint_acceleration: second differences of the 21 world joints (m^-2).
        wrist_velocity: first differences of the wrist position (m^-2).
        wrist_acceleration: second differences of the wrist position (m^-2).
        wrist_anchor: the wrist to a reference trajectory, e.g. stage 1's (m^-2).
    """

    tip: float = 0.0
    direction: float = 0.0
    pad: float = 0.0
    pad_normal: float = 0.0
    segment: float = 0.0
    penetration: float = 0.0
    self_penetration: float = 0.0
    pose_prior: float = 0.0
    pose_velocity: float = 0.0
    pose_acceleration: float = 0.0
    joint_velocity: float = 0.0
    joint_acceleration: float = 0.0
    wrist_velocity: float = 0.0
    wrist_acceleration: float = 0.0
    wrist_anchor: float = 0.0

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not 0.0 <= value < float("inf")
            ):
                raise InvalidInputError(
                    f"weight {item.name} must be a finite number >= 0, got {value!r}"
                )

    @classmethod
    def stage1(cls) -> FitWeights:
        """The released stage 1 (FitSequence): 50 tip, 1 direction, 0.05 pose smoothness,
        1000 wrist velocity (run with Adam at lr 0.05 for 2000 steps)."""
        return cls(tip=50.0, direction=1.0, pose_velocity=0.05, wrist_velocity=1000.0)

    @classmethod
    def stage2(cls, smoothness: float = 1.0) -> FitWeights:
        """The released stage 2 (FitContact) for one round's smoothness coefficient ``s``:
        80 attraction, 1 wrist anchor, ``5 s`` joint velocity, ``20 s`` joint acceleration (Adam
        at lr 0.01, 500 steps a round; see :data:`STAGE2_SMOOTHNESS_ROUNDS`). The released code
        de-penetrates with the same attraction term; add ``penetration`` for the engine's
        signed-distance push-out."""
        return cls(
            segment=80.0,
            wrist_anchor=1.0,
            joint_velocity=5.0 * smoothness,
            joint_acceleration=20.0 * smoothness,
        )

    def active(self) -> dict[str, float]:
        """The terms with a non-zero weight, name -> weight."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self) if getattr(self, f.name)}
