"""``HandModel``: one torch module for every skinned hand (MANO, the built-in hand).

Shape:
    pose: (B, 48) axis-angle, radians: 3 global (about joint 0) + 15 x 3 finger joints in
        MANO's joint order; (B, 3 + n) PCA coefficients instead when ``use_pca``.
    wrist: (B, 3) world position of joint 0, metres (CAMS's convention, not MANO's ``transl``).
    shape: (B, S) shape coefficients (MANO's betas), or None for the mean shape.
    output: vertices (B, V, 3), joints (B, 21, 3) in :data:`JOINT_NAMES_21` order.

``forward`` takes axis-angles; :meth:`HandModel.pose_rotations` is the same pass from rotation
matrices, for a shape computed once (:meth:`HandModel.rest`) and, if asked, a subset of the
vertices: what the optimisers call at every step.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch
from torch import nn

from cams.checks import check_shape
from cams.errors import InvalidInputError, ShapeError
from cams.hand.kinematics import blend_shapes, forward_kinematics, linear_blend_skinning
from cams.hand.model_file import HandArrays
from cams.rotations import axis_angle_to_matrix

__all__ = [
    "FINGERS",
    "JOINT_NAMES_16",
    "JOINT_NAMES_21",
    "JOINT_ORDER_21",
    "HandModel",
    "HandOutput",
    "RestHand",
]

#: MANO's 16 joints, in MANO's order (little before ring).
JOINT_NAMES_16 = (
    "wrist",
    "index1", "index2", "index3",
    "middle1", "middle2", "middle3",
    "little1", "little2", "little3",
    "ring1", "ring2", "ring3",
    "thumb1", "thumb2", "thumb3",
)  # fmt: skip

#: Fingers in CAMS's order; per-vertex finger labels are 0 (palm) and 1 + this index.
FINGERS = ("thumb", "index", "middle", "ring", "little")

#: 21 joints: the wrist, then per finger (thumb, index, middle, ring, little) its three joints
#: and its tip (manopth / manotorch's order).
JOINT_NAMES_21 = (
    "wrist",
    *(f"{finger}{k}" if k else f"{finger}_tip" for finger in FINGERS for k in (1, 2, 3, 0)),
)

#: Where each of the :data:`JOINT_NAMES_21` comes from, as indices into the 16 joints (0..15,
#: :data:`JOINT_NAMES_16` order) followed by the 5 fingertips (16..20, :data:`FINGERS` order).
JOINT_ORDER_21 = (0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20)

#: The three joints of each finger (MANO indices), in FINGERS order.
FINGER_JOINTS = {
    "thumb": (13, 14, 15),
    "index": (1, 2, 3),
    "middle": (4, 5, 6),
    "ring": (10, 11, 12),
    "little": (7, 8, 9),
}


@dataclass(frozen=True)
class HandOutput:
    """A posed hand.

    Attributes:
        vertices: (B, V, 3) world positions, metres.
        joints: (B, 21, 3) world positions in :data:`JOINT_NAMES_21` order.
        joints16: (B, 16, 3) the skeleton's joints in MANO order.
        transforms: (B, 16, 4, 4) world pose of each joint's frame.
    """

    vertices: torch.Tensor
    joints: torch.Tensor
    joints16: torch.Tensor
    transforms: torch.Tensor

    @property
    def rotations(self) -> torch.Tensor:
        """(B, 16, 3, 3) world rotation of each joint's frame (a view of :attr:`transforms`)."""
        return self.transforms[..., :3, :3]


@dataclass(frozen=True)
class RestHand:
    """A shaped hand at rest, computed once and posed many times (:meth:`HandModel.rest`).

    Attributes:
        vertices: (V, 3), or (B, V, 3) for one shape per frame, model frame, metres.
        joints: (16, 3), or (B, 16, 3), rest positions of the skeleton's joints.
    """

    vertices: torch.Tensor
    joints: torch.Tensor


class HandModel(nn.Module):
    """A skinned hand: shape blend shapes, pose blend shapes, linear blend skinning.

    Args:
        arrays: the model's arrays (:func:`cams.hand.load_mano`, :func:`cams.hand.builtin_hand`).
        flat_hand_mean: if True (the default), pose 0 is the flat hand; if False, pose 0 is
            the model's mean finger pose (``hands_mean`` is added to the finger pose).
        use_pca: take the finger pose as ``num_pca_comps`` PCA coefficients.
        num_pca_comps: number of PCA components (1..45) when ``use_pca``.
        dtype: float dtype of the buffers and outputs.
    """

    v_template: torch.Tensor
    shapedirs: torch.Tensor
    posedirs: torch.Tensor
    J_regressor: torch.Tensor
    weights: torch.Tensor
    hands_components: torch.Tensor
    hands_mean: torch.Tensor
    faces: torch.Tensor
    tip_vertex_ids: torch.Tensor
    vertex_segment: torch.Tensor
    vertex_finger: torch.Tensor

    def __init__(
        self,
        arrays: HandArrays,
        flat_hand_mean: bool = True,
        use_pca: bool = False,
        num_pca_comps: int = 45,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        super().__init__()
        if use_pca and not 1 <= num_pca_comps <= 45:
            raise InvalidInputError(f"num_pca_comps must be 1..45, got {num_pca_comps}")
        self.name = arrays.name  # "builtin" or "mano", as motion files and --model name it
        self.label = arrays.label  # "built-in" or "MANO", for messages
        self.side = arrays.side
        self.flat_hand_mean = flat_hand_mean
        self.use_pca = use_pca
        self.num_pca_comps = num_pca_comps if use_pca else 45
        self.parents = [int(p) for p in arrays.parents]

        def buffer(name: str, value: np.ndarray, kind: torch.dtype = dtype) -> None:
            self.register_buffer(name, torch.as_tensor(np.ascontiguousarray(value), dtype=kind))

        buffer("v_template", arrays.v_template)
        buffer("shapedirs", arrays.shapedirs)
        # (V, 3, 135) -> (135, V * 3), as the 135 pose features multiply it.
        buffer("posedirs", arrays.posedirs.reshape(-1, arrays.posedirs.shape[-1]).T)
        buffer("J_regressor", arrays.J_regressor)
        buffer("weights", arrays.weights)
        buffer("hands_components", arrays.hands_components[: self.num_pca_comps])
        mean = np.zeros(45) if flat_hand_mean else arrays.hands_mean
        buffer("hands_mean", mean)
        # The built-in hand has none; skip a (B, 135) x (135, 3V) product of zeros.
        self.has_pose_blend_shapes = bool(np.any(arrays.posedirs))
        buffer("faces", arrays.faces, torch.long)
        buffer("tip_vertex_ids", arrays.tip_vertex_ids, torch.long)
        segment = arrays.weights.argmax(axis=1)
        buffer("vertex_segment", segment, torch.long)
        finger = arrays.vertex_finger
        if finger is None:  # the finger holding most of each vertex's weight
            per_finger = np.stack(
                [arrays.weights[:, _finger_of_joint() == k].sum(axis=1) for k in range(6)], axis=1
            )
            finger = per_finger.argmax(axis=1)
        buffer("vertex_finger", finger, torch.long)

    # -- properties ----------------------------------------------------------------------
    @property
    def num_vertices(self) -> int:
        return int(self.v_template.shape[0])

    @property
    def num_betas(self) -> int:
        return int(self.shapedirs.shape[-1])

    @property
    def pose_dim(self) -> int:
        """Length of the pose vector: 48, or 3 + num_pca_comps with PCA."""
        return 3 + self.num_pca_comps

    def tip_segment_vertices(self, finger: str) -> torch.Tensor:
        """Vertex ids of a finger's distal segment (the fingertip's skin)."""
        if finger not in FINGER_JOINTS:
            raise InvalidInputError(f"finger must be one of {FINGERS}, got {finger!r}")
        return torch.nonzero(self.vertex_segment == FINGER_JOINTS[finger][2]).flatten()

    # -- forward -------------------------------------------------------------------------
    def finger_pose(self, pose: torch.Tensor) -> torch.Tensor:
        """(B, 48) full axis-angle pose from the model's pose input (PCA expanded, mean added)."""
        fingers = pose[:, 3:]
        if self.use_pca:
            fingers = fingers @ self.hands_components
        return torch.cat([pose[:, :3], fingers + self.hands_mean], dim=1)

    def forward(
        self,
        pose: torch.Tensor,
        wrist: torch.Tensor | None = None,
        shape: torch.Tensor | None = None,
    ) -> HandOutput:
        """Pose the hand.

        Args:
            pose: (B, 48) axis-angle (or (B, 3 + num_pca_comps) with PCA). Inputs are cast to
                the model's dtype and must be on its device.
            wrist: (B, 3) world position of joint 0; the rest position of joint 0 if None.
            shape: (B, num_betas) shape coefficients; the mean shape if None.
        """
        batch = self._check(pose, wrist, shape)
        full = self.finger_pose(pose.to(self.v_template.dtype))
        rotations = axis_angle_to_matrix(full.reshape(batch, -1, 3))
        out = self.pose_rotations(rotations, wrist, self.rest(shape))
        # The lean pass may hand back a transposed view; forward has always returned C order.
        return replace(out, vertices=out.vertices.contiguous())

    def rest(self, shape: torch.Tensor | None = None) -> RestHand:
        """The shaped hand at rest, to pose with :meth:`pose_rotations`.

        Args:
            shape: (num_betas,) shape coefficients for every frame, (B, num_betas) one row per
                frame, or None for the mean shape. Cast to the model's dtype and device.

        Returns:
            :class:`RestHand`: (V, 3) vertices and (16, 3) joints, or (B, V, 3) and (B, 16, 3)
            for a (B, num_betas) shape.
        """
        if shape is None:
            vertices = self.v_template
        else:
            if not isinstance(shape, torch.Tensor):
                raise InvalidInputError(f"shape must be a torch.Tensor, got {type(shape).__name__}")
            if shape.dim() == 1:
                check_shape(shape, (self.num_betas,), "shape")
            else:
                check_shape(shape, ("B", self.num_betas), "shape")
            if not torch.isfinite(shape).all():
                raise InvalidInputError("shape holds NaN or inf values")
            shape = shape.to(self.v_template)
            rows = blend_shapes(shape.reshape(-1, self.num_betas), self.shapedirs)
            vertices = self.v_template + (rows[0] if shape.dim() == 1 else rows)
        joints = torch.einsum("jv,...vd->...jd", self.J_regressor, vertices)
        return RestHand(vertices=vertices, joints=joints)

    def pose_rotations(
        self,
        rotations: torch.Tensor,
        wrist: torch.Tensor | None = None,
        rest: RestHand | None = None,
        vertex_ids: torch.Tensor | None = None,
    ) -> HandOutput:
        """Pose the hand from joint rotation matrices: :meth:`forward` without the axis-angles.

        The lean pass the optimisers call at every step: the shape's rest hand comes in
        precomputed, and only the vertices asked for are skinned. Values are not checked for
        finiteness (NaN propagates); shapes are.

        Args:
            rotations: (B, 16, 3, 3) local rotation of each joint relative to its parent, MANO
                joint order (joint 0: the global rotation about joint 0), on the model's
                device (cast to its dtype). The pose blend shapes (MANO's) read joints 1..15
                as they are: pass the full finger pose (:meth:`finger_pose`), mean included.
            wrist: (B, 3) world position of joint 0, metres; its rest position if None.
            rest: :meth:`rest` of the shape to pose; the mean shape if None.
            vertex_ids: (N,) ids of the vertices to skin; every vertex if None.

        Returns:
            :class:`HandOutput` whose ``vertices`` are the (B, N, 3) rows of ``vertex_ids``
            (all V if None; possibly a non-contiguous view); ``joints`` always hold all 21,
            the tips skinned on their own.
        """
        joints = len(self.parents)
        check_shape(rotations, ("B", joints, 3, 3), "rotations")
        batch = rotations.shape[0]
        rotations = rotations.to(self.v_template.dtype)
        if wrist is not None:
            check_shape(wrist, (batch, 3), "wrist")
            wrist = wrist.to(self.v_template.dtype)
        rest = self.rest() if rest is None else rest
        if rest.vertices.dim() == 3 and rest.vertices.shape[0] not in (1, batch):
            raise ShapeError(
                f"rest holds {rest.vertices.shape[0]} shapes for {batch} sets of rotations",
                expected=(batch, self.num_vertices, 3),
                actual=tuple(rest.vertices.shape),
            )
        if vertex_ids is not None:
            self._check_vertex_ids(vertex_ids)
        world_r, world_t = forward_kinematics(rotations, rest.joints, self.parents, wrist)
        # Skinning transform of joint j: x -> R_j x + (t_j - R_j J_j), J_j its rest position.
        rest_joints = rest.joints.expand(batch, -1, -1)
        translations = world_t - (world_r @ rest_joints[..., None])[..., 0]
        features = None
        if self.has_pose_blend_shapes:
            eye = torch.eye(3, dtype=rotations.dtype, device=rotations.device)
            features = (rotations[:, 1:] - eye).reshape(batch, -1)
        vertices = self._skin(rest, vertex_ids, features, world_r, translations)
        if vertex_ids is None:
            tips = vertices[:, self.tip_vertex_ids]
        else:
            tips = self._skin(rest, self.tip_vertex_ids, features, world_r, translations)
        corner = world_t.new_tensor([0.0, 0.0, 0.0, 1.0]).expand(batch, joints, 1, 4)
        transforms = torch.cat([torch.cat([world_r, world_t[..., None]], dim=-1), corner], dim=-2)
        return HandOutput(
            vertices=vertices,
            joints=torch.cat([world_t, tips], dim=1)[:, list(JOINT_ORDER_21)],
            joints16=world_t,
            transforms=transforms,
        )

    def _skin(
        self,
        rest: RestHand,
        vertex_ids: torch.Tensor | None,
        features: torch.Tensor | None,
        world_r: torch.Tensor,
        translations: torch.Tensor,
    ) -> torch.Tensor:
        """(B, N, 3) posed vertices ``vertex_ids`` (all if None), pose blend shapes included."""
        rest_vertices = rest.vertices if vertex_ids is None else rest.vertices[..., vertex_ids, :]
        weights = self.weights if vertex_ids is None else self.weights[vertex_ids]
        if features is not None:  # pose blend shapes (MANO): (B, 135) x (135, N * 3)
            directions = self.posedirs
            if vertex_ids is not None:
                count = features.shape[1]
                directions = directions.reshape(count, -1, 3)[:, vertex_ids].reshape(count, -1)
            shift = (features @ directions).reshape(features.shape[0], -1, 3)
            rest_vertices = rest_vertices + shift
        return linear_blend_skinning(rest_vertices, weights, world_r, translations)

    def _check_vertex_ids(self, vertex_ids: torch.Tensor) -> None:
        if (
            not isinstance(vertex_ids, torch.Tensor)
            or vertex_ids.dim() != 1
            or vertex_ids.dtype not in (torch.int64, torch.int32)
        ):
            raise InvalidInputError("vertex_ids must be a 1-D integer tensor of vertex ids")
        if len(vertex_ids) and (
            int(vertex_ids.min()) < 0 or int(vertex_ids.max()) >= self.num_vertices
        ):
            raise InvalidInputError(
                f"vertex_ids must lie in 0..{self.num_vertices - 1} (the "
                f"{self.label} hand's vertices)"
            )

    def _check(
        self, pose: torch.Tensor, wrist: torch.Tensor | None, shape: torch.Tensor | None
    ) -> int:
        for name, value in (("pose", pose), ("wrist", wrist), ("shape", shape)):
            if value is not None and not isinstance(value, torch.Tensor):
                raise InvalidInputError(
                    f"{name} must be a torch.Tensor, got {type(value).__name__}"
                )
        check_shape(pose, ("B", self.pose_dim), "pose")
        batch = pose.shape[0]
        if wrist is not None:
            check_shape(wrist, (batch, 3), "wrist")
        if shape is not None:
            check_shape(shape, (batch, self.num_betas), "shape")
        for name, value in (("pose", pose), ("wrist", wrist), ("shape", shape)):
            if value is not None and not torch.isfinite(value).all():
                raise InvalidInputError(f"{name} holds NaN or inf values")
        return batch

    def extra_repr(self) -> str:
        return (
            f"name={self.name!r}, side={self.side!r}, vertices={self.num_vertices}, "
            f"betas={self.num_betas}, use_pca={self.use_pca}, flat_hand_mean={self.flat_hand_mean}"
        )


def _finger_of_joint() -> np.ndarray:
    """Finger label (0 palm, 1 thumb .. 5 little) of each of the 16 joints."""
    labels = np.zeros(16, dtype=np.int64)
    for k, finger in enumerate(FINGERS, start=1):
        labels[list(FINGER_JOINTS[finger])] = k
    return labels
