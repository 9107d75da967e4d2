"""Pure tensor kernels of a skinned hand: blend shapes, forward kinematics, LBS.

Stateless functions on batched tensors (SMPL-style linear blend skinning, as in MANO), so the
same code drives MANO and the built-in hand. Nothing here knows a vertex count. Rotations
(axis-angle to matrix and back) live in :mod:`cams.rotations`.

Convention: axis-angle vectors in radians, in the rest frame's axes (MANO's joints have no local
orientation at rest); positions in metres.
"""

import torch

__all__ = [
    "blend_shapes",
    "linear_blend_skinning",
    "rigid_transforms",
]


def blend_shapes(coefficients: torch.Tensor, directions: torch.Tensor) -> torch.Tensor:
    """(B, K) coefficients times (V, 3, K) directions -> (B, V, 3) offsets."""
    return torch.einsum("bk,vdk->bvd", coefficients, directions)


def rigid_transforms(
    rotations: torch.Tensor, joints: torch.Tensor, parents: list[int]
) -> tuple[torch.Tensor, torch.Tensor]:
    """Forward kinematics of a joint tree.

    Args:
        rotations: (B, J, 3, 3) local rotation of each joint.
        joints: (B, J, 3) rest positions of the joints.
        parents: parent of each joint, -1 for the root; a parent precedes its children.

    Returns:
        posed joints (B, J, 3) and the skinning transforms (B, J, 4, 4) that map a rest
        position to its posed position for a vertex bound rigidly to each joint.
    """
    batch, count = joints.shape[:2]
    relative = joints.clone()
    relative[:, 1:] = joints[:, 1:] - joints[:, [p for p in parents[1:]]]
    local = torch.zeros(batch, count, 4, 4, dtype=joints.dtype, device=joints.device)
    local[..., :3, :3] = rotations
    local[..., :3, 3] = relative
    local[..., 3, 3] = 1.0
    world = [local[:, 0]]
    for j in range(1, count):
        world.append(world[parents[j]] @ local[:, j])
    chain = torch.stack(world, dim=1)
    posed_joints = chain[..., :3, 3]
    # Remove the rest position so the transform applies to rest-pose vertices.
    skinning = chain.clone()
    skinning[..., :3, 3] = posed_joints - (chain[..., :3, :3] @ joints[..., None])[..., 0]
    return posed_joints, skinning


def linear_blend_skinning(
    vertices: torch.Tensor, weights: torch.Tensor, transforms: torch.Tensor
) -> torch.Tensor:
    """(B, V, 3) rest vertices, (V, J) weights, (B, J, 4, 4) transforms -> (B, V, 3)."""
    batch, joints = transforms.shape[:2]
    # Blend only the top 3 x 4 block (the last row is constant): one (V, J) x (J, 12) matmul.
    top = transforms[..., :3, :].reshape(batch, joints, 12)
    blended = torch.matmul(weights, top).reshape(batch, -1, 3, 4)
    return torch.einsum("bvij,bvj->bvi", blended[..., :3], vertices) + blended[..., 3]
