"""Pure tensor kernels of a skinned hand: blend shapes, forward kinematics, LBS.

Stateless functions on batched tensors (SMPL-style linear blend skinning, as in MANO), so the
same code drives MANO and the built-in hand, for :meth:`cams.hand.HandModel.forward` and the
optimisers alike. Nothing here knows a vertex count. Rotations (axis-angle to matrix and back)
live in :mod:`cams.rotations`.

Written for thousands of optimiser steps: the kinematic chain takes one batched matmul per tree
level (4 levels for MANO's 16 joints) instead of one per joint, and skinning a single rest shape
is one matmul whatever the batch.

Convention: rotation matrices map a joint's local axes to its parent's (MANO's joints have no
local orientation at rest); positions in metres.
"""

from collections.abc import Sequence
from functools import cache

import torch

__all__ = [
    "blend_shapes",
    "forward_kinematics",
    "linear_blend_skinning",
    "tree_levels",
]

#: Per tree level: the joints at that depth, their parents, and where each parent sits in the
#: joints of the levels above it (root first, then level by level).
_Level = tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]


def blend_shapes(coefficients: torch.Tensor, directions: torch.Tensor) -> torch.Tensor:
    """(B, K) coefficients times (V, 3, K) directions -> (B, V, 3) offsets."""
    return torch.einsum("bk,vdk->bvd", coefficients, directions)


@cache
def tree_levels(parents: tuple[int, ...]) -> tuple[tuple[_Level, ...], tuple[int, ...]]:
    """The joints below the root of a tree, grouped by depth.

    Args:
        parents: parent of each joint, -1 for the root (joint 0); a parent precedes its
            children.

    Returns:
        per level (joints, their parents, each parent's place in the joints above), and the
        permutation that puts the joints, listed root first then level by level, back in
        joint order.
    """
    depth = [0] * len(parents)
    for joint in range(1, len(parents)):
        depth[joint] = depth[parents[joint]] + 1
    order = [0]
    levels = []
    for level in range(1, max(depth, default=0) + 1):
        joints = tuple(j for j in range(len(parents)) if depth[j] == level)
        above = tuple(parents[j] for j in joints)
        levels.append((joints, above, tuple(order.index(p) for p in above)))
        order += joints
    return tuple(levels), tuple(order.index(j) for j in range(len(parents)))


def forward_kinematics(
    local_rotations: torch.Tensor,
    rest_joints: torch.Tensor,
    parents: Sequence[int],
    root_position: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """World rotations and positions of a joint tree's joints, one tree level at a time.

    Args:
        local_rotations: (B, J, 3, 3) rotation of each joint relative to its parent (the root's
            relative to the world).
        rest_joints: (J, 3) or (B, J, 3) rest positions of the joints.
        parents: parent of each joint, -1 for the root (joint 0); a parent precedes its
            children.
        root_position: (B, 3) world position of the root; its rest position if None.

    Returns:
        world rotations (B, J, 3, 3) and world positions (B, J, 3) of the joints.
    """
    batch = local_rotations.shape[0]
    levels, inverse = tree_levels(tuple(parents))
    rest_joints = rest_joints.expand(batch, -1, -1)
    root = rest_joints[:, 0] if root_position is None else root_position
    done_r, done_t = [local_rotations[:, :1]], [root[:, None]]
    for joints, above, slots in levels:
        all_r, all_t = torch.cat(done_r, dim=1), torch.cat(done_t, dim=1)
        parent_r, parent_t = all_r[:, slots], all_t[:, slots]
        bone = rest_joints[:, joints] - rest_joints[:, above]
        done_r.append(parent_r @ local_rotations[:, joints])
        done_t.append((parent_r @ bone[..., None])[..., 0] + parent_t)
    return torch.cat(done_r, dim=1)[:, inverse], torch.cat(done_t, dim=1)[:, inverse]


def linear_blend_skinning(
    rest_vertices: torch.Tensor,
    weights: torch.Tensor,
    rotations: torch.Tensor,
    translations: torch.Tensor,
) -> torch.Tensor:
    """Blend per-joint rigid transforms ``x -> R_j x + t_j`` over each vertex's weights.

    Args:
        rest_vertices: (N, 3) rest positions shared by the batch, or (B, N, 3) per item.
        weights: (N, J) skinning weights of those vertices.
        rotations: (B, J, 3, 3) rotation ``R_j`` of each joint's skinning transform.
        translations: (B, J, 3) translation ``t_j`` (the posed joint minus ``R_j`` times its
            rest position, for a vertex bound rigidly to joint ``j``).

    Returns:
        (B, N, 3) posed vertices (for a shared rest shape, a transposed view of a (N, B, 3)
        product: copying it would cost the optimisers 10 % of a step).
    """
    batch, joints = rotations.shape[:2]
    if rest_vertices.dim() == 2:
        # One matmul: x'_i = sum_(j,k) (w_j x_k) R_j[i, k] + sum_j w_j t_j, with the
        # (N, 4 J) coefficients built from the rest positions (3 J) and the weights (J).
        coefficients = (weights[:, :, None] * rest_vertices[:, None, :]).reshape(-1, 3 * joints)
        stacked = torch.cat(
            [rotations.transpose(-1, -2).reshape(batch, 3 * joints, 3), translations], dim=1
        )
        # As one (N, 4 J) x (4 J, 3 B) product: a batched matmul of thin matrices is slower.
        product = torch.cat([coefficients, weights], dim=1) @ stacked.permute(1, 0, 2).reshape(
            4 * joints, 3 * batch
        )
        return product.reshape(-1, batch, 3).transpose(0, 1)
    blended = (weights @ rotations.reshape(batch, joints, 9)).reshape(batch, -1, 3, 3)
    # einsum (a batched matmul) is twice as fast as a broadcast product summed over its last axis.
    return torch.einsum("bnij,bnj->bni", blended, rest_vertices) + weights @ translations
