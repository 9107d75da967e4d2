"""What the fitting layer needs of a :class:`~cams.hand.HandModel`, precomputed once.

:class:`HandRig` poses the hand from what the optimisers vary: the global rotation (a matrix,
from its 6D form) and the finger joints' anatomical angles, turned into local rotation matrices
here and posed by the model's own lean pass, :meth:`~cams.hand.HandModel.pose_rotations` (no
rotation goes through axis-angle and back at every step; the shaped rest hand is computed once
per fit; only the vertices a fit needs are skinned: the tips and pads for target terms, every
vertex only when penetration is checked).

It also holds what the loss terms need to know about the hand: each finger's tip vertex, its
tip segment's vertices, its pad (the palmar side of the distal phalanx) and the pad's normal.
Fingers are in CAMS order (thumb, index, middle, ring, little); positions in metres.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass

import torch

from cams.constants import FIT_CAPSULE_SCALE, FIT_PAD_BAND, FIT_PAD_VERTICES
from cams.errors import InvalidInputError
from cams.hand.anatomy import anatomical_frames, anatomical_rotations, joint_limits
from cams.hand.model import FINGER_JOINTS, FINGERS, HandModel, RestHand

__all__ = [
    "FINGER_JOINTS_21",
    "HandRig",
    "RestHand",
    "RigOutput",
    "anatomical_rotations",
    "shared_rig",
]

#: Per finger (CAMS order), its MCP, PIP, DIP and tip indices in the 21-joint order.
FINGER_JOINTS_21 = tuple(tuple(1 + 4 * f + k for k in range(4)) for f in range(len(FINGERS)))


@dataclass(frozen=True)
class RigOutput:
    """A posed hand, as much of it as was asked for.

    Attributes:
        joints: (B, 21, 3) world positions, :data:`cams.hand.JOINT_NAMES_21` order.
        vertices: (B, N, 3) world positions of the vertices asked for (all V by default).
        rotations: (B, 16, 3, 3) world rotation of each joint's frame (MANO joint order).
        positions: (B, 16, 3) world position of each of those joints.
    """

    joints: torch.Tensor
    vertices: torch.Tensor
    rotations: torch.Tensor
    positions: torch.Tensor


class HandRig:
    """What the fitting layer needs of a hand model, precomputed once.

    Args:
        model: a :class:`~cams.hand.HandModel` with a 48-value pose (no PCA) whose pose 0 is the
            flat hand (``flat_hand_mean=True``, the default), as the anatomical frames assume.

    Attributes:
        model: the model.
        frames: (15, 3, 3) anatomical frames of joints 1..15.
        lower, upper: (15, 3) joint limits (twist, spread, bend), radians.
        tip_ids: (5,) fingertip vertex per finger.
        pad_ids: (5, FIT_PAD_VERTICES) vertices whose mean is each finger's pad point.
        pad_rest_normals: (5, 3) the pads' outward (palmar) normal at rest, model frame: the
            distal joint's palmar axis, which its world rotation carries along.
        segment_ids: (5, M) each finger's tip-segment vertices, padded by repeating the first.
        segment_mask: (5, M) bool, False on the padding.
        capsules: (19, 2) the hand's collision capsules as end joints (indices into the 21
            joints): the palm as four rays from the wrist to the index..little MCPs, then each
            finger's three segments (CAMS order, proximal first).
        capsule_radii: (19,) their radii: ``FIT_CAPSULE_SCALE`` of the median distance from
            the axis of the rest skin nearest to it (metres, the mean shape).
        capsule_pairs: (K, 2) capsules that must not overlap: each finger's two distal
            segments against the palm and against every segment of the other fingers, its tip
            segment against its own first segment (the thumb's metacarpal), less the
            pairs that overlap already in the flat or relaxed hand (neighbours by construction,
            such as the thumb's base over the palm).
    """

    def __init__(self, model: HandModel) -> None:
        if model.use_pca or not model.flat_hand_mean:
            raise InvalidInputError(
                "fitting needs a hand model with a 48-value pose whose zero is the flat hand "
                "(use_pca=False, flat_hand_mean=True)"
            )
        self.model = model
        self.side = model.side
        device = model.v_template.device
        self.frames = anatomical_frames(model)
        self.lower, self.upper = joint_limits(model)
        self.tip_ids = model.tip_vertex_ids.clone()
        distal = [FINGER_JOINTS[f][2] for f in FINGERS]
        self._distal = torch.tensor(distal, device=device)
        self.pad_rest_normals = self.frames[self._distal - 1][..., 1]
        segments = [model.tip_segment_vertices(f) for f in FINGERS]
        width = max(len(s) for s in segments)
        self.segment_ids = torch.stack(
            [torch.cat([s, s[:1].expand(width - len(s))]) for s in segments]
        )
        self.segment_mask = torch.stack(
            [torch.arange(width, device=device) < len(s) for s in segments]
        )
        self.pad_ids = self._pad_vertices(segments)
        self.capsules, self.capsule_radii, self.capsule_pairs = self._capsules()

    def _pad_vertices(self, segments: list[torch.Tensor]) -> torch.Tensor:
        rest = self.model.rest()  # the flat hand (pose 0, as flat_hand_mean is required)
        joints, vertices = rest.joints, rest.vertices
        pads = []
        for k, finger in enumerate(FINGERS):
            ids = segments[k]
            base = joints[FINGER_JOINTS[finger][2]]
            bone = vertices[self.tip_ids[k]] - base
            along = (vertices[ids] - base) @ bone / (bone @ bone)
            palmar = (vertices[ids] - base) @ self.pad_rest_normals[k]
            low, high = FIT_PAD_BAND
            band = (along >= low) & (along <= high)
            if int(band.sum()) < FIT_PAD_VERTICES:
                raise InvalidInputError(
                    f"the {self.model.label} hand's {finger} tip segment has fewer than "
                    f"{FIT_PAD_VERTICES} vertices between {low} and {high} of its length"
                )
            score = torch.where(band, palmar, torch.full_like(palmar, -torch.inf))
            pads.append(ids[torch.topk(score, FIT_PAD_VERTICES).indices])
        return torch.stack(pads)

    def _capsules(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        from cams.fitting.bounded import relaxed_angles
        from cams.fitting.terms import segment_distances

        device = self.model.v_template.device
        palm = [(0, 1 + 4 * f) for f in range(1, len(FINGERS))]
        fingers = [(1 + 4 * f + k, 2 + 4 * f + k) for f in range(len(FINGERS)) for k in range(3)]
        capsules = torch.tensor(palm + fingers, device=device)
        rest = self.model(torch.zeros(1, 48, dtype=self.model.v_template.dtype))
        ends = rest.joints[0][capsules]  # (C, 2, 3)
        vertices = rest.vertices[0]
        count = len(capsules)
        axis_distance = segment_distances(
            vertices[:, None].expand(-1, count, -1),
            vertices[:, None].expand(-1, count, -1),
            ends[None, :, 0].expand(len(vertices), -1, -1),
            ends[None, :, 1].expand(len(vertices), -1, -1),
        )  # (V, C): each vertex's distance from each axis
        nearest = axis_distance.argmin(-1)
        radii = (
            torch.stack([axis_distance[nearest == c, c].median() for c in range(count)])
            * FIT_CAPSULE_SCALE
        )
        candidates = []
        for f in range(len(FINGERS)):
            distal = [len(palm) + 3 * f + 1, len(palm) + 3 * f + 2]
            others = [
                len(palm) + 3 * g + k for g in range(len(FINGERS)) if g != f for k in range(3)
            ]
            candidates += [(a, b) for a in distal for b in [*range(len(palm)), *others]]
            # The tip segment against the finger's own first segment (the thumb's: the
            # metacarpal, which holds the thenar): a tip curled back onto its own base.
            candidates.append((distal[1], len(palm) + 3 * f))
        pairs = torch.tensor(candidates, device=device)
        # Drop the pairs that overlap in the flat hand or the relaxed one.
        flat_joints = rest.joints
        relaxed = self.pose(
            self.rest(),
            torch.eye(3, dtype=flat_joints.dtype, device=device)[None],
            relaxed_angles(flat_joints.dtype, device)[None],
            torch.zeros(1, 3, dtype=flat_joints.dtype, device=device),
            self.tip_ids[:0],
        ).joints
        self._mean_span = float(self._span(rest.joints16[0]))
        keep = torch.ones(len(pairs), dtype=torch.bool, device=device)
        for joints in (flat_joints, relaxed):
            points = joints[0][capsules]
            a, b = points[pairs[:, 0]], points[pairs[:, 1]]
            gap = segment_distances(a[:, 0], a[:, 1], b[:, 0], b[:, 1])
            keep &= gap > radii[pairs[:, 0]] + radii[pairs[:, 1]]
        return capsules, radii, pairs[keep]

    @staticmethod
    def _span(joints16: torch.Tensor) -> torch.Tensor:
        """The wrist to middle-MCP distance of rest joints (..., 16, 3) (MANO order)."""
        return (joints16[..., 4, :] - joints16[..., 0, :]).norm(dim=-1)

    def scaled_capsule_radii(self, rest: RestHand) -> torch.Tensor:
        """(C,) or (B, C) the capsule radii for a shaped hand: scaled with its size (the wrist
        to middle-MCP distance against the mean shape's)."""
        scale = self._span(rest.joints) / self._mean_span
        return self.capsule_radii * scale[..., None] if scale.dim() else self.capsule_radii * scale

    # -- posing --------------------------------------------------------------------------
    def rest(self, shape: torch.Tensor | None = None) -> RestHand:
        """The shaped rest hand for ``shape`` ((num_betas,) or (B, num_betas); None: mean)."""
        return self.model.rest(shape)

    def pose(
        self,
        rest: RestHand,
        rotation: torch.Tensor,
        angles: torch.Tensor,
        wrist: torch.Tensor,
        vertex_ids: torch.Tensor | None = None,
    ) -> RigOutput:
        """Pose the hand.

        Args:
            rest: :meth:`rest` of the shape to pose.
            rotation: (B, 3, 3) global rotation (about joint 0), model to world.
            angles: (B, 15, 3) anatomical angles of joints 1..15, radians.
            wrist: (B, 3) world position of joint 0, metres.
            vertex_ids: (N,) vertices to skin; every vertex if None.

        Returns:
            :class:`RigOutput` (its vertices are the ``vertex_ids`` rows).
        """
        local = torch.cat(
            [rotation[:, None], anatomical_rotations(angles, self.frames, self.side)], dim=1
        )
        out = self.model.pose_rotations(local, wrist, rest, vertex_ids)
        return RigOutput(out.joints, out.vertices, out.rotations, out.joints16)

    def pad_normals(self, rotations: torch.Tensor) -> torch.Tensor:
        """(B, 5, 3) outward unit pad normals from :attr:`RigOutput.rotations` (B, 16, 3, 3)."""
        distal = rotations[:, self._distal]
        return (distal @ self.pad_rest_normals[..., None])[..., 0]


@functools.cache
def _cached_rig(kind: str, mano_dir: str | None) -> HandRig:
    from cams.hand import create_hand_model

    return HandRig(create_hand_model(kind, mano_dir=mano_dir))


def shared_rig(kind: str = "builtin", mano_dir: str | os.PathLike[str] | None = None) -> HandRig:
    """The right hand's rig of model ``kind`` ("builtin" or "mano"), built once per process
    (its model is :attr:`HandRig.model`; do not change either)."""
    return _cached_rig(kind, None if mano_dir is None else os.fspath(mano_dir))
