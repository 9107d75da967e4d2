"""Fit a hand to targets: the variables, the targets, and the Adam loop.

The variables of a fit are, per sequence and frame, the global rotation (6D), the wrist
position and the unbounded finger parameters of :class:`cams.hand.anatomy.BoundedHandPose`, so
every joint stays inside its anatomical limits whatever the optimiser does. The loss is a
weighted sum of the terms of :mod:`cams.fitting.terms`; a term whose weight is 0 is not
computed. Shapes: ``(S, T, ...)``, S sequences of T frames (the temporal terms act along T);
fingers in CAMS order (thumb, index, middle, ring, little); metres, radians, world frame.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from cams.checks import check_shape
from cams.constants import (
    FIT_ADAM_BETAS,
    FIT_BROAD_PHASE_SLACK,
    FIT_CONTACT_SIGMA,
    FIT_LIMIT_INSET,
    FIT_PENETRATION_MARGIN,
)
from cams.errors import InvalidInputError
from cams.fitting import terms
from cams.fitting.bounded import angles_to_raw, axis_angle_to_angles, relaxed_angles
from cams.fitting.rig import HandRig
from cams.fitting.weights import FitWeights
from cams.hand.anatomy import angles_to_axis_angle
from cams.hand.model import FINGERS, HandModel
from cams.rotations import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_rotation_6d,
    rotation_6d_to_matrix,
)

if TYPE_CHECKING:
    from cams.geometry import Mesh

__all__ = [
    "FitResult",
    "FitTargets",
    "FitVariables",
    "Progress",
    "fit",
    "initial_variables",
    "variables_to_pose",
]

#: ``progress(done_steps, total_steps)``, called after every step.
Progress = Callable[[int, int], None]

_FINGERS = len(FINGERS)


@dataclass(frozen=True)
class FitVariables:
    """The optimised variables of a fit (pass a result's to the next fit to warm-start it).

    Attributes:
        rotation: (S, T, 6) global rotation, 6D (first two columns of the matrix).
        wrist: (S, T, 3) world position of joint 0, metres.
        raw: (S, T, 15, 3) unbounded finger parameters of
            :class:`~cams.hand.anatomy.BoundedHandPose` (MANO joint order 1..15; twist,
            spread, bend).
    """

    rotation: torch.Tensor
    wrist: torch.Tensor
    raw: torch.Tensor

    @property
    def sequences(self) -> int:
        return int(self.wrist.shape[0])

    @property
    def frames(self) -> int:
        return int(self.wrist.shape[1])


@dataclass(frozen=True)
class FitTargets:
    """What the hand is fitted to. Every field is optional; a term needs its fields.

    Arrays may be numpy or torch; they are moved to the hand model's dtype and device. Leading
    dimensions (S, T) match the variables'. Per-finger weights default to 1 where a target is
    given and multiply the term's :class:`FitWeights` weight (0 switches a finger off).

    Attributes:
        tips: (S, T, 5, 3) target points of the fingertips (the model's tip vertices).
        tip_weights: (S, T, 5).
        directions: (S, T, 5, 4, 3) target unit vectors tip->DIP, tip->PIP, tip->MCP,
            tip->wrist (the released stage 1).
        direction_weights: (S, T, 5).
        pads: (S, T, 5, 3) target points of the finger pads (:attr:`HandRig.pad_ids`).
        pad_weights: (S, T, 5).
        pad_normals: (S, T, 5, 3) outward unit surface normals at the pads' targets; the
            pads' palmar normals are turned against them.
        pad_normal_weights: (S, T, 5); ``pad_weights`` if None.
        patch_points: (S, T, 5, K, 3) points of each finger's matched surface patch (pad a
            patch shorter than K with any points and mark them in ``patch_valid``).
        patch_valid: (S, T, 5, K) bool; all True if None.
        patch_normals: (S, T, 5, 3) outward unit normals of the patches, or None.
        patch_weights: (S, T, 5) (e.g. the planner's contact flag ``f_c >= 0.8``).
        meshes: the parts' engine meshes (``ArticulatedObject.engine_meshes()``), part frames.
        part_poses: (S, T, P, 4, 4) part -> world pose per frame.
        prior_angles: (15, 3) or (S, T, 15, 3) the natural pose's anatomical angles, radians;
            :func:`~cams.fitting.relaxed_angles` if None.
        prior_weights: (15, 3) or (S, T, 15, 3) per-angle weights of the prior; 1 if None.
        wrist_reference: (S, T, 3) the wrist's anchor trajectory, metres.
        fixed_frames: (S, T) bool, frames held at their start values (the released code keeps
            frame 0, the given start hand, fixed).
    """

    tips: Any = None
    tip_weights: Any = None
    directions: Any = None
    direction_weights: Any = None
    pads: Any = None
    pad_weights: Any = None
    pad_normals: Any = None
    pad_normal_weights: Any = None
    patch_points: Any = None
    patch_valid: Any = None
    patch_normals: Any = None
    patch_weights: Any = None
    meshes: Sequence[Mesh] | None = None
    part_poses: Any = None
    prior_angles: Any = None
    prior_weights: Any = None
    wrist_reference: Any = None
    fixed_frames: Any = None


@dataclass(frozen=True)
class FitResult:
    """The outcome of :func:`fit`.

    Attributes:
        pose: (S, T, 48) MANO axis-angle (3 global + 45 finger), the hand model's convention.
        wrist: (S, T, 3) world position of joint 0, metres.
        variables: the optimised :class:`FitVariables` (to warm-start another fit).
        losses: final value of each evaluated term, unweighted (name -> value).
        total: final weighted loss.
    """

    pose: torch.Tensor
    wrist: torch.Tensor
    variables: FitVariables
    losses: dict[str, float]
    total: float


def _rig(hand: HandModel | HandRig) -> HandRig:
    return hand if isinstance(hand, HandRig) else HandRig(hand)


def initial_variables(
    hand: HandModel | HandRig,
    pose: Any,
    wrist: Any,
    inset: float = FIT_LIMIT_INSET,
) -> FitVariables:
    """Fit variables that start at a given hand: the inverse of the bounded pose mapping.

    The finger axis-angles are read as anatomical angles in the model's anatomical frames and
    clamped ``inset`` (a fraction of each joint's range) inside the limits, so a pose outside
    the limits starts at the nearest pose inside them.

    Args:
        hand: the hand model (or its :class:`HandRig`).
        pose: (S, T, 48) MANO axis-angle (3 global + 45 finger), radians.
        wrist: (S, T, 3) world position of joint 0, metres.
        inset: see :func:`~cams.fitting.bounded.angles_to_raw`.

    Returns:
        :class:`FitVariables` in the model's dtype and on its device.
    """
    rig = _rig(hand)
    pose_t = _tensor(rig, pose, "pose")
    check_shape(pose_t, ("S", "T", 48), "pose")
    wrist_t = _tensor(rig, wrist, "wrist")
    check_shape(wrist_t, (pose_t.shape[0], pose_t.shape[1], 3), "wrist")
    angles = axis_angle_to_angles(pose_t[..., 3:], rig.frames, rig.side)
    return FitVariables(
        rotation=matrix_to_rotation_6d(axis_angle_to_matrix(pose_t[..., :3])),
        wrist=wrist_t.clone(),
        raw=angles_to_raw(angles, rig.lower, rig.upper, inset),
    )


def track_variables(
    hand: HandModel | HandRig, rotation: Any, wrist: Any, angles: Any
) -> FitVariables:
    """Fit variables of hands given in the fits' own terms: (S, T, 3, 3) global rotation
    matrices, (S, T, 3) wrists and (S, T, 15, 3) anatomical finger angles (radians, inside the
    limits; clamped a hair inside as :func:`~cams.fitting.bounded.angles_to_raw` does)."""
    rig = _rig(hand)
    dtype = rig.model.v_template.dtype
    return FitVariables(
        rotation=matrix_to_rotation_6d(torch.as_tensor(rotation, dtype=dtype)),
        wrist=torch.as_tensor(wrist, dtype=dtype),
        raw=angles_to_raw(torch.as_tensor(angles, dtype=dtype), rig.lower, rig.upper),
    )


def variables_to_pose(
    hand: HandModel | HandRig, variables: FitVariables
) -> tuple[torch.Tensor, torch.Tensor]:
    """(S, T, 48) MANO axis-angle and (S, T, 3) wrist positions of fit variables."""
    rig = _rig(hand)
    s, t = variables.sequences, variables.frames
    rotation = rotation_6d_to_matrix(variables.rotation)
    angles = rig.lower + (rig.upper - rig.lower) * torch.sigmoid(variables.raw)
    fingers = angles_to_axis_angle(angles.reshape(s * t, 15, 3), rig.frames, rig.side)
    pose = torch.cat([matrix_to_axis_angle(rotation), fingers.reshape(s, t, 45)], dim=-1)
    return pose, variables.wrist


def _tensor(rig: HandRig, value: Any, name: str, dtype: torch.dtype | None = None) -> torch.Tensor:
    reference = rig.model.v_template
    try:
        if not isinstance(value, torch.Tensor):
            value = np.array(value)  # a copy: torch cannot wrap read-only (broadcast) arrays
        tensor = torch.as_tensor(
            value,
            dtype=dtype or reference.dtype,
            device=reference.device,
        )
    except (TypeError, ValueError, RuntimeError) as err:
        raise InvalidInputError(f"{name} cannot be read as an array of numbers: {err}") from None
    if tensor.is_floating_point() and not torch.isfinite(tensor).all():
        raise InvalidInputError(f"{name} holds NaN or inf values")
    return tensor


class _Problem:
    """The targets of one fit, checked, as tensors flattened to B = S * T frames."""

    def __init__(
        self, rig: HandRig, targets: FitTargets, weights: FitWeights, s: int, t: int
    ) -> None:
        self.rig, self.s, self.t = rig, s, t
        self.active = weights.active()
        self.meshes = tuple(targets.meshes) if targets.meshes is not None else ()
        self.data: dict[str, torch.Tensor] = {}
        needs = {
            "tip": ("tips",),
            "direction": ("directions",),
            "pad": ("pads",),
            "pad_normal": ("pad_normals",),
            "segment": ("patch_points",),
            "penetration": ("part_poses",),
            "wrist_anchor": ("wrist_reference",),
        }
        for term, names in needs.items():
            if term in self.active:
                for name in names:
                    if getattr(targets, name) is None:
                        raise InvalidInputError(
                            f"the {term} term has weight {self.active[term]} but targets.{name} "
                            "is None"
                        )
        if "penetration" in self.active and not self.meshes:
            raise InvalidInputError("the penetration term needs targets.meshes (the parts)")
        shapes: dict[str, tuple[int | str, ...]] = {
            "tips": (_FINGERS, 3),
            "tip_weights": (_FINGERS,),
            "directions": (_FINGERS, 4, 3),
            "direction_weights": (_FINGERS,),
            "pads": (_FINGERS, 3),
            "pad_weights": (_FINGERS,),
            "pad_normals": (_FINGERS, 3),
            "pad_normal_weights": (_FINGERS,),
            "patch_points": (_FINGERS, "K", 3),
            "patch_valid": (_FINGERS, "K"),
            "patch_normals": (_FINGERS, 3),
            "patch_weights": (_FINGERS,),
            "part_poses": (len(self.meshes), 4, 4),
            "wrist_reference": (3,),
            "fixed_frames": (),
        }
        for name, trailing in shapes.items():
            value = getattr(targets, name)
            if value is None:
                continue
            kind = torch.bool if name in ("patch_valid", "fixed_frames") else None
            tensor = _tensor(rig, value, f"targets.{name}", kind)
            check_shape(tensor, (s, t, *trailing), f"targets.{name}")
            if name.endswith("_weights") and bool((tensor < 0).any()):
                raise InvalidInputError(f"targets.{name} holds negative weights")
            self.data[name] = tensor.reshape(s * t, *tensor.shape[2:])
        self._defaults()
        # The broad phase's state (see _candidates): (P, B * V) distance bounds, and the
        # vertices and joints (rotations, positions) when they were taken.
        self._box: torch.Tensor | None = None
        self._measured_at = torch.zeros(())
        self._at_rotations = self._at_positions = torch.zeros(())
        self._reach_of: torch.Tensor | None = None
        self._no_vertices = rig.tip_ids[:0]
        for name in ("prior_angles", "prior_weights"):
            value = getattr(targets, name)
            if value is not None:
                tensor = _tensor(rig, value, f"targets.{name}")
                if tuple(tensor.shape) != (15, 3):
                    check_shape(tensor, (s, t, 15, 3), f"targets.{name}")
                    tensor = tensor.reshape(s * t, 15, 3)
                self.data[name] = tensor
        if "prior_angles" not in self.data:
            reference = rig.model.v_template
            self.data["prior_angles"] = relaxed_angles(reference.dtype, reference.device)
        # The vertices the active terms read: the groups, posed one after the other (``slices``
        # index into them). With penetration, each step also poses the candidates of the broad
        # phase (_candidates), with the groups (``losses``): the backward pass of skinning every
        # vertex of every frame was most of a step's cost, and few vertices are near a surface.
        self.groups = {
            name: ids
            for name, ids in (("pad", rig.pad_ids), ("segment", rig.segment_ids))
            if name in self.active
        }
        flat = [ids.flatten() for ids in self.groups.values()]
        self.vertex_ids = torch.cat(flat) if flat else rig.tip_ids[:0]
        offsets = np.cumsum([0] + [ids.numel() for ids in flat])
        self.slices = {
            name: torch.arange(int(start), int(start) + ids.numel(), device=ids.device).reshape(
                ids.shape
            )
            for (name, ids), start in zip(self.groups.items(), offsets, strict=False)
        }

    def _candidates(
        self, rest: Any, rotation: torch.Tensor, angles: torch.Tensor, wrist: torch.Tensor
    ) -> list[torch.Tensor]:
        """The penetration term's broad phase, with lower bounds of the distances kept between
        steps: per part, the flat ids (``b * V + v``) of the vertices that may be within the
        margin.

        When the bounds are taken, a vertex within the slack of a part's box gets its exact
        signed distance from the engine, any other its distance from the box (which its signed
        distance is at least). Signed distance changes no faster than the vertex moves, so a
        vertex that has moved by ``d`` since is still at least its bound minus ``d`` from the
        part: the candidates stay a superset of the vertices within the margin and the term is
        exact. The bounds are taken again once some vertex may have moved more than the slack.
        In a grasp only the skin near the surface is then sent to the engine at each step,
        where the box alone (a kettle's body holds its handle) would send most of the hand.

        How far a vertex has moved is bounded without skinning it: a skinned vertex is a
        weighted mean of its joints' rigid motions ``R_j (x - J_j) + p_j``, so it has moved by
        at most ``max_j |R_j - R_j'|_F r_j + |p_j - p_j'|`` over the joints that move it, ``r_j``
        the farthest rest vertex joint ``j`` moves. Only the joints are posed at each step. A
        model with pose blend shapes (MANO) moves its rest vertices with the pose, so its
        vertices are all posed and measured at each step.
        """
        with torch.no_grad():
            if self.rig.model.has_pose_blend_shapes:
                current = self.rig.pose(rest, rotation, angles, wrist).vertices
                moved = (current - self._measured_at).square().sum(-1).sqrt().flatten()
            else:
                joints = self.rig.pose(rest, rotation, angles, wrist, self._no_vertices)
                turn = (joints.rotations - self._at_rotations).flatten(2).norm(dim=-1)
                shift = (joints.positions - self._at_positions).norm(dim=-1)
                frame_moved = (turn * self._reach(rest) + shift).amax(-1)
                moved = frame_moved.repeat_interleave(self.rig.model.num_vertices)
            if self._box is None or float(moved.max()) > FIT_BROAD_PHASE_SLACK:
                out = self.rig.pose(rest, rotation, angles, wrist)
                self._box = terms.distance_bounds(
                    out.vertices,
                    self.meshes,
                    self.data["part_poses"],
                    FIT_PENETRATION_MARGIN + FIT_BROAD_PHASE_SLACK,
                )
                self._measured_at = out.vertices.clone()
                self._at_rotations, self._at_positions = out.rotations, out.positions
                moved = torch.zeros_like(moved)
            near = self._box - moved <= FIT_PENETRATION_MARGIN
            return [torch.nonzero(row).flatten() for row in near]

    def _reach(self, rest: Any) -> torch.Tensor:
        """(B or 1, 16) the farthest rest vertex each joint moves (skinning weight > 0) from
        the joint, per shape (computed once: the shape is fixed in a fit)."""
        if self._reach_of is None:
            weights = self.rig.model.weights
            vertices = rest.vertices if rest.vertices.dim() == 3 else rest.vertices[None]
            joints = rest.joints if rest.joints.dim() == 3 else rest.joints[None]
            columns = []
            for j in range(weights.shape[1]):
                moved_by = weights[:, j] > 0
                gap = (vertices[:, moved_by] - joints[:, j : j + 1]).norm(dim=-1)
                columns.append(gap.amax(-1) if gap.shape[1] else gap.new_zeros(gap.shape[0]))
            self._reach_of = torch.stack(columns, dim=-1)
        return self._reach_of

    def _defaults(self) -> None:
        ones = torch.ones(
            self.s * self.t,
            _FINGERS,
            dtype=self.rig.model.v_template.dtype,
            device=self.rig.model.v_template.device,
        )
        for points, weights in (
            ("tips", "tip_weights"),
            ("directions", "direction_weights"),
            ("pads", "pad_weights"),
            ("patch_points", "patch_weights"),
        ):
            if points in self.data and weights not in self.data:
                self.data[weights] = ones
        if "pad_normals" in self.data and "pad_normal_weights" not in self.data:
            self.data["pad_normal_weights"] = self.data.get("pad_weights", ones)
        if "patch_points" in self.data and "patch_valid" not in self.data:
            self.data["patch_valid"] = torch.ones(
                self.data["patch_points"].shape[:-1], dtype=torch.bool, device=ones.device
            )

    def losses(
        self, rotation6d: torch.Tensor, wrist: torch.Tensor, raw: torch.Tensor, rest: Any
    ) -> dict[str, torch.Tensor]:
        """Unweighted value of each active term at these (S, T, ...) variables."""
        rig, data, active, s, t = self.rig, self.data, self.active, self.s, self.t
        b = s * t
        rotation = rotation_6d_to_matrix(rotation6d.reshape(b, 6))
        angles = rig.lower + (rig.upper - rig.lower) * torch.sigmoid(raw.reshape(b, 15, 3))
        flat_wrist = wrist.reshape(b, 3)
        candidates: list[torch.Tensor] = []
        slices = self.slices
        if "penetration" in active:
            count = rig.model.num_vertices
            near = self._candidates(rest, rotation, angles, flat_wrist)
            used = torch.unique(torch.cat([self.vertex_ids, *[ids % count for ids in near]]))
            lookup = torch.full((count,), -1, dtype=torch.long, device=used.device)
            lookup[used] = torch.arange(len(used), device=used.device)
            out = rig.pose(rest, rotation, angles, flat_wrist, used)
            candidates = [(ids // count) * len(used) + lookup[ids % count] for ids in near]
            slices = {name: lookup[ids] for name, ids in self.groups.items()}
        else:
            out = rig.pose(rest, rotation, angles, flat_wrist, self.vertex_ids)
        found: dict[str, torch.Tensor] = {}
        if "tip" in active:
            tips = out.joints[:, [4 * f + 4 for f in range(_FINGERS)]]
            found["tip"] = terms.point_loss(tips, data["tips"], data["tip_weights"])
        if "direction" in active:
            found["direction"] = terms.direction_loss(
                out.joints, data["directions"], data["direction_weights"]
            )
        if "pad" in active:
            pads = out.vertices[:, slices["pad"]].mean(-2)
            found["pad"] = terms.point_loss(pads, data["pads"], data["pad_weights"])
        if "pad_normal" in active:
            found["pad_normal"] = terms.normal_alignment_loss(
                rig.pad_normals(out.rotations), data["pad_normals"], data["pad_normal_weights"]
            )
        if "segment" in active:
            found["segment"] = terms.patch_attraction_loss(
                out.vertices[:, slices["segment"]],
                rig.segment_mask,
                data["patch_points"],
                data["patch_valid"],
                data["patch_weights"],
                data.get("patch_normals"),
                FIT_CONTACT_SIGMA,
            )
        if "penetration" in active:
            found["penetration"] = terms.penetration_loss(
                out.vertices,
                self.meshes,
                data["part_poses"],
                FIT_PENETRATION_MARGIN,
                candidates,
            )
        if "self_penetration" in active:
            found["self_penetration"] = terms.self_penetration_loss(
                out.joints, rig.capsule_pairs, rig.capsules, rig.scaled_capsule_radii(rest)
            )
        if "pose_prior" in active:
            found["pose_prior"] = terms.pose_prior_loss(
                angles, data["prior_angles"], data.get("prior_weights")
            )
        if "pose_velocity" in active or "pose_acceleration" in active:
            pose_track = torch.cat([angles.reshape(s, t, 45), rotation.reshape(s, t, 9)], -1)
            if "pose_velocity" in active:
                found["pose_velocity"] = terms.velocity_loss(pose_track)
            if "pose_acceleration" in active:
                found["pose_acceleration"] = terms.acceleration_loss(pose_track)
        joints = out.joints.reshape(s, t, 21, 3)
        if "joint_velocity" in active:
            found["joint_velocity"] = terms.velocity_loss(joints)
        if "joint_acceleration" in active:
            found["joint_acceleration"] = terms.acceleration_loss(joints)
        if "wrist_velocity" in active:
            found["wrist_velocity"] = terms.velocity_loss(wrist)
        if "wrist_acceleration" in active:
            found["wrist_acceleration"] = terms.acceleration_loss(wrist)
        if "wrist_anchor" in active:
            found["wrist_anchor"] = terms.anchor_loss(flat_wrist, data["wrist_reference"])
        return found


def fit(
    hand: HandModel | HandRig,
    start: FitVariables,
    targets: FitTargets,
    weights: FitWeights,
    *,
    steps: int = 300,
    lr: float = 0.01,
    wrist_lr: float | None = None,
    final_lr: float = 1.0,
    betas: tuple[float, float] = FIT_ADAM_BETAS,
    seed: int = 0,
    init_noise: float = 0.0,
    shape: Any = None,
    progress: Progress | None = None,
) -> FitResult:
    """Fit the hand to ``targets`` with Adam: minimise ``sum_k weights.k * term_k``.

    Deterministic on the CPU: the same inputs (and seed) give the same result, bit for bit.
    There is no randomness but the optional jitter of the start (``init_noise``), drawn from
    a generator seeded with ``seed``.

    Args:
        hand: the hand model (or a :class:`HandRig` of it, built once for many fits).
        start: the starting variables (:func:`initial_variables`, or a previous result's).
        targets: the targets (:class:`FitTargets`); each active term needs its fields.
        weights: the term weights (:class:`FitWeights`); a zero weight skips its term.
        steps: Adam steps (>= 0).
        lr: Adam's learning rate for the rotation and finger parameters.
        wrist_lr: Adam's learning rate for the wrist (metres per step, roughly); ``lr`` if None.
        final_lr: the learning rates decay geometrically to this fraction of their start by the
            last step (1: constant, as the released code runs).
        betas: Adam's averaging factors of the gradient and of its square (see
            :data:`cams.constants.FIT_ADAM_BETAS`; the released code ran torch's (0.9, 0.999)).
        seed: seeds the start's jitter.
        init_noise: standard deviation of a Gaussian jitter added to the finger parameters at
            the start (0: none).
        shape: (num_betas,) shape coefficients of the hand, or (S, T, num_betas) per frame
            (None: the mean shape).
        progress: called as ``progress(done, steps)`` after each step.

    Returns:
        :class:`FitResult`.
    """
    rig = _rig(hand)
    if steps < 0 or not lr > 0 or (wrist_lr is not None and not wrist_lr > 0):
        raise InvalidInputError(
            f"steps must be >= 0 and learning rates > 0, got steps={steps}, lr={lr}, "
            f"wrist_lr={wrist_lr}"
        )
    if len(betas) != 2 or not all(0.0 <= beta < 1.0 for beta in betas):
        raise InvalidInputError(f"betas must be two numbers in [0, 1), got {betas}")
    if not 0 < final_lr <= 1:
        raise InvalidInputError(f"final_lr must lie in (0, 1], got {final_lr}")
    if not init_noise >= 0:
        raise InvalidInputError(f"init_noise must be >= 0, got {init_noise}")
    check_shape(start.wrist, ("S", "T", 3), "start.wrist")
    s, t = start.sequences, start.frames
    check_shape(start.rotation, (s, t, 6), "start.rotation")
    check_shape(start.raw, (s, t, 15, 3), "start.raw")
    problem = _Problem(rig, targets, weights, s, t)
    betas_shape = None
    if shape is not None:
        betas_shape = _tensor(rig, shape, "shape")
        if betas_shape.dim() == 3:  # (S, T, num_betas): one shape per frame
            check_shape(betas_shape, (s, t, rig.model.num_betas), "shape")
            betas_shape = betas_shape.reshape(s * t, -1)
        elif betas_shape.shape != (rig.model.num_betas,):
            raise InvalidInputError(
                f"shape must have shape ({rig.model.num_betas},) or (S, T, "
                f"{rig.model.num_betas}), got {tuple(betas_shape.shape)}"
            )
    rest = rig.rest(betas_shape)
    initial = [
        _tensor(rig, v, f"start.{name}").detach().clone()
        for name, v in (("rotation", start.rotation), ("wrist", start.wrist), ("raw", start.raw))
    ]
    if init_noise > 0:
        generator = torch.Generator().manual_seed(seed)
        jitter = torch.randn(initial[2].shape, generator=generator, dtype=initial[2].dtype)
        initial[2] = initial[2] + init_noise * jitter.to(initial[2].device)
    fixed = problem.data.get("fixed_frames")
    params = [value.clone().requires_grad_(True) for value in initial]

    def current() -> list[torch.Tensor]:
        if fixed is None:
            return params
        mask = fixed.reshape(s, t)
        return [
            torch.where(mask.reshape(s, t, *([1] * (p.dim() - 2))), init, p)
            for p, init in zip(params, initial, strict=True)
        ]

    groups: list[dict[str, Any]] = [
        {"params": [params[0], params[2]], "lr": lr},
        {"params": [params[1]], "lr": lr if wrist_lr is None else wrist_lr},
    ]
    optimizer = torch.optim.Adam(groups, betas=betas)
    # Geometric decay from lr to final_lr * lr over the steps (none by default).
    decay = final_lr ** (1.0 / max(steps - 1, 1))
    scheduler = torch.optim.lr_scheduler.ExponentialLR(optimizer, decay)
    active = problem.active
    for step in range(steps):
        optimizer.zero_grad(set_to_none=True)
        rotation, wrist, raw = current()
        found = problem.losses(rotation, wrist, raw, rest)
        total = sum(active[name] * value for name, value in found.items())
        if isinstance(total, torch.Tensor) and total.requires_grad:
            total.backward()
            optimizer.step()
        scheduler.step()
        if progress is not None:
            progress(step + 1, steps)
    with torch.no_grad():
        rotation, wrist, raw = current()
        found = problem.losses(rotation, wrist, raw, rest)
    variables = FitVariables(
        rotation.detach().clone(), wrist.detach().clone(), raw.detach().clone()
    )
    pose, final_wrist = variables_to_pose(rig, variables)
    losses = {name: float(value) for name, value in found.items()}
    return FitResult(
        pose=pose.detach(),
        wrist=final_wrist,
        variables=variables,
        losses=losses,
        total=sum(active[name] * value for name, value in losses.items()),
    )
