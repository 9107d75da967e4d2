"""The loss terms of hand fitting, as pure functions of tensors.

Each term returns a scalar tensor, a **sum** (not a mean) over frames, fingers and vertices, as
the released CAMS code writes its losses: frames do not compete for a share of one average, so
fitting sequences together equals fitting them apart, and the released weights keep their
meaning. Positions are metres in the world frame, angles radians. Batch dimensions: ``B`` frames
(any flattening of sequences x frames) for per-frame terms; ``(S, T, ...)`` for the temporal
terms, which act along ``T`` only. Fingers are in CAMS order (thumb, index, middle, ring,
little); per-finger weights of 0 switch a finger's target off.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import torch

from cams.constants import FIT_CONTACT_SIGMA, FIT_PENETRATION_MARGIN
from cams.fitting.rig import FINGER_JOINTS_21

if TYPE_CHECKING:
    from cams.geometry import Mesh

__all__ = [
    "acceleration_loss",
    "anchor_loss",
    "box_distances",
    "direction_loss",
    "distance_bounds",
    "finger_directions",
    "normal_alignment_loss",
    "patch_attraction_loss",
    "penetration_loss",
    "point_loss",
    "pose_prior_loss",
    "segment_distances",
    "self_penetration_loss",
    "velocity_loss",
]


def point_loss(points: torch.Tensor, targets: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """Weighted squared distances of points to their targets (fingertips, finger pads).

    ``sum_(b, f) weights[b, f] * |points[b, f] - targets[b, f]|^2``.

    Args:
        points: (B, F, 3) hand points (e.g. the 5 fingertips), metres.
        targets: (B, F, 3) their targets, metres, same frame.
        weights: (B, F) non-negative weights (0: no target).

    Returns:
        Scalar, m^2.
    """
    return (weights * (points - targets).square().sum(-1)).sum()


def finger_directions(joints: torch.Tensor) -> torch.Tensor:
    """Unit vectors from each fingertip to its DIP, PIP and MCP joints and to the wrist.

    Args:
        joints: (B, 21, 3) joints in :data:`cams.hand.JOINT_NAMES_21` order.

    Returns:
        (B, 5, 4, 3) per finger (CAMS order): tip->DIP, tip->PIP, tip->MCP, tip->wrist.
    """
    index = torch.tensor(FINGER_JOINTS_21, device=joints.device)  # (5, 4): MCP, PIP, DIP, tip
    tips = joints[:, index[:, 3]]  # (B, 5, 3)
    others = torch.cat(
        [joints[:, index[:, [2, 1, 0]]], joints[:, None, :1].expand(-1, 5, 1, -1)], 2
    )
    vectors = others - tips[:, :, None]
    return vectors / vectors.norm(dim=-1, keepdim=True).clamp_min(1e-12)


def direction_loss(
    joints: torch.Tensor, targets: torch.Tensor, weights: torch.Tensor
) -> torch.Tensor:
    """The released stage 1's direction term: finger directions against target unit vectors.

    ``sum_(b, f, k) weights[b, f] * |d[b, f, k] - targets[b, f, k]|^2`` with ``d`` from
    :func:`finger_directions`.

    Args:
        joints: (B, 21, 3) joints, metres.
        targets: (B, 5, 4, 3) unit vectors, world frame (tip->DIP, PIP, MCP, wrist).
        weights: (B, 5) per-finger weights.

    Returns:
        Scalar (dimensionless).
    """
    difference = finger_directions(joints) - targets
    return (weights * difference.square().sum((-1, -2))).sum()


def normal_alignment_loss(
    pad_normals: torch.Tensor, surface_normals: torch.Tensor, weights: torch.Tensor
) -> torch.Tensor:
    """Finger pads facing the surface: each pad's outward normal against the surface's inward one.

    ``sum_(b, f) weights[b, f] * (1 + pad_normals[b, f] . surface_normals[b, f])``: 0 when the
    pad faces straight into the surface, 2 when it faces away.

    Args:
        pad_normals: (B, F, 3) outward unit normals of the finger pads (palmar direction).
        surface_normals: (B, F, 3) outward unit normals of the surface at the pads' targets.
        weights: (B, F) per-finger weights.

    Returns:
        Scalar (dimensionless).
    """
    return (weights * (1.0 + (pad_normals * surface_normals).sum(-1))).sum()


def patch_attraction_loss(
    vertices: torch.Tensor,
    vertex_mask: torch.Tensor,
    patch_points: torch.Tensor,
    patch_valid: torch.Tensor,
    weights: torch.Tensor,
    patch_normals: torch.Tensor | None = None,
    sigma: float = FIT_CONTACT_SIGMA,
) -> torch.Tensor:
    """The released stage 2's attraction: tip-segment vertices to their nearest patch points.

    For each (frame, finger) with a weight, every segment vertex ``v`` is matched to its nearest
    valid patch point ``p``; ``d`` is its signed distance along the patch normal, ``(v - p) . n``
    (its distance ``|v - p|`` without normals). The vertices closest to the surface count most:
    ``w = exp(-((d - min d) / sigma)^2)`` (the released 2 mm Gaussian, anchored at the most
    penetrating or closest vertex). Matches and ``w`` are constants of the step (no gradient),
    as the released code rebuilds them between rounds; here they follow every step.

    ``sum_(b, f) weights[b, f] * sum_v w_v |v - p_v|^2``.

    Args:
        vertices: (B, F, M, 3) each finger's tip-segment vertices, metres.
        vertex_mask: (F, M) or (B, F, M) bool, False on padding vertices.
        patch_points: (B, F, K, 3) surface points of each finger's patch, metres.
        patch_valid: (B, F, K) bool, False on padding points; a row without any is skipped.
        weights: (B, F) per-finger weights (0: not in contact).
        patch_normals: (B, F, 3) outward unit normals of the patches, or None.
        sigma: the Gaussian's width, metres.

    Returns:
        Scalar, m^2.
    """
    mask = vertex_mask.expand(vertices.shape[:-1])
    active = (weights > 0) & patch_valid.any(-1)
    if not bool(active.any()):
        return vertices.sum() * 0.0
    v, m = vertices[active], mask[active]  # (A, M, 3), (A, M)
    points, valid = patch_points[active], patch_valid[active]  # (A, K, 3), (A, K)
    with torch.no_grad():
        distance = torch.cdist(v, points).masked_fill(~valid[:, None, :], torch.inf)
        nearest = distance.argmin(-1)  # (A, M)
    matched = torch.gather(points, 1, nearest[..., None].expand(-1, -1, 3))
    offset = v - matched
    with torch.no_grad():
        if patch_normals is None:
            d = offset.norm(dim=-1)
        else:
            d = (offset * patch_normals[active][:, None, :]).sum(-1)
        d_min = d.masked_fill(~m, torch.inf).min(-1, keepdim=True).values
        w = torch.exp(-(((d - d_min) / sigma) ** 2)) * m
    return (weights[active][:, None] * w * offset.square().sum(-1)).sum()


def box_distances(
    vertices: torch.Tensor, meshes: Sequence[Mesh], part_poses: torch.Tensor
) -> torch.Tensor:
    """Distance of every hand vertex from each part's bounding box (0 inside it): a broad phase.

    A vertex's distance from a part's surface is at least its distance from the part's box.

    Args:
        vertices: (B, V, 3) hand vertices, world frame, metres.
        meshes: P engine meshes, part frames.
        part_poses: (B, P, 4, 4) part -> world per frame.

    Returns:
        (P, B * V) distances in metres (no gradient), vertex ``v`` of frame ``b`` at ``b * V + v``.
    """
    with torch.no_grad():
        points = vertices.detach()
        poses = part_poses.detach().to(points)
        found = []
        for part, mesh in enumerate(meshes):
            rotation, translation = poses[:, part, :3, :3], poses[:, part, :3, 3]
            # World -> part frame: (x - t)^T R = x^T R - t^T R, per frame.
            local = torch.bmm(points, rotation) - torch.bmm(translation[:, None], rotation)
            bounds = torch.tensor(mesh.bounds, dtype=local.dtype, device=local.device)
            centre, half = (bounds[1] + bounds[0]) / 2, (bounds[1] - bounds[0]) / 2
            outside = ((local - centre).abs() - half).clamp_min(0.0)
            found.append(outside.norm(dim=-1).flatten())
        return (
            torch.stack(found) if found else points.new_zeros(0, points.shape[0] * points.shape[1])
        )


def _in_part_frame(points: torch.Tensor, frames: torch.Tensor, poses: torch.Tensor) -> torch.Tensor:
    """World points (N, 3), each of frame ``frames`` (N,), in the part's frame: ``R^T (x - t)``
    with the part's pose (B, 4, 4) in that frame."""
    rotation, translation = poses[frames, :3, :3], poses[frames, :3, 3]
    return ((points - translation)[:, :, None] * rotation).sum(1)


def distance_bounds(
    vertices: torch.Tensor, meshes: Sequence[Mesh], part_poses: torch.Tensor, reach: float
) -> torch.Tensor:
    """Lower bounds of every hand vertex's signed distance from each part: a broad phase.

    A vertex within ``reach`` of a part's bounding box gets its exact signed distance (the
    engine, no gradient); any other its distance from the box, which a point outside the box
    is at least from the part.

    Args:
        vertices: (B, V, 3) hand vertices, world frame, metres.
        meshes: P engine meshes, part frames.
        part_poses: (B, P, 4, 4) part -> world per frame.
        reach: metres from a box within which the exact distance is taken.

    Returns:
        (P, B * V) bounds in metres, vertex ``v`` of frame ``b`` at ``b * V + v``.
    """
    bounds = box_distances(vertices, meshes, part_poses)
    with torch.no_grad():
        count = vertices.shape[1]
        flat = vertices.detach().reshape(-1, 3)
        poses = part_poses.detach().to(flat)
        for part, mesh in enumerate(meshes):
            ids = torch.nonzero(bounds[part] <= reach).flatten()
            if ids.numel() == 0:
                continue
            local = _in_part_frame(flat[ids], ids // count, poses[:, part])
            found = mesh.signed_distance(local.cpu().double().numpy(), max_distance=reach)
            # Beyond ``reach`` the engine answers +inf outside: reach is the bound there.
            exact = np.minimum(found.distance, reach)
            bounds[part, ids] = torch.as_tensor(exact, dtype=bounds.dtype, device=bounds.device)
    return bounds


def penetration_loss(
    vertices: torch.Tensor,
    meshes: Sequence[Mesh],
    part_poses: torch.Tensor,
    margin: float = FIT_PENETRATION_MARGIN,
    candidates: Sequence[torch.Tensor] | None = None,
) -> torch.Tensor:
    """Push hand vertices out of the object's parts: ``sum relu(margin - sd)^2`` over parts.

    ``sd`` is the engine's signed distance (negative inside,
    :func:`cams.geometry.signed_distance_torch`); its gradient points out of the part, so a
    descent step moves a penetrating vertex out along it. Only vertices within ``margin`` of a
    part's bounding box can contribute, so only those are sent to the engine, in one call per
    part over all frames.

    Args:
        vertices: (B, V, 3) hand vertices, world frame, metres.
        meshes: P engine meshes, each in its part's frame (``ArticulatedObject.engine_meshes()``).
        part_poses: (B, P, 4, 4) part -> world per frame (constants; no gradient).
        margin: the distance outside the surface to push to, metres (>= 0).
        candidates: per part, flat indices (``b * V + v``) of the vertices to query: a superset
            of those within ``margin`` of the part's box (a caller's cached broad phase, see
            :func:`box_distances`). None: every vertex within ``margin`` of the box.

    Returns:
        Scalar, m^2.
    """
    from cams.geometry import signed_distance_torch

    if candidates is None:
        near = box_distances(vertices, meshes, part_poses) <= margin
        candidates = [torch.nonzero(row).flatten() for row in near]
    count = vertices.shape[1]
    flat = vertices.reshape(-1, 3)
    poses = part_poses.detach().to(vertices)
    total = vertices.sum() * 0.0
    for part, (mesh, ids) in enumerate(zip(meshes, candidates, strict=True)):
        if ids.numel() == 0:
            continue
        points = torch.index_select(flat, 0, ids)  # its backward is an index_add, not a sort
        local = _in_part_frame(points, ids // count, poses[:, part])  # differentiable in x
        distance = signed_distance_torch(mesh, local)
        total = total + torch.relu(margin - distance).square().sum()
    return total


def segment_distances(
    a0: torch.Tensor, a1: torch.Tensor, b0: torch.Tensor, b1: torch.Tensor
) -> torch.Tensor:
    """Distances between segments ``a0-a1`` and ``b0-b1`` (..., 3) -> (...): the closest points
    clamped onto both segments (Ericson, Real-Time Collision Detection, 5.1.9). ``a`` may be a
    point (``a0 == a1``); ``b`` has a length."""
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    a, e = (d1 * d1).sum(-1), (d2 * d2).sum(-1)
    b, c, f = (d1 * d2).sum(-1), (d1 * r).sum(-1), (d2 * r).sum(-1)
    point = a <= 1e-18
    safe_a = torch.where(point, torch.ones_like(a), a)
    denominator = a * e - b * b
    general = denominator > 1e-12 * safe_a * e  # not parallel, and a is a segment
    s = torch.where(general, (b * f - c * e) / torch.where(general, denominator, e), 0.0)
    s = s.clamp(0.0, 1.0)
    t = (b * s + f) / e
    # t outside [0, 1]: clamp it and take s again for that end of b.
    s_low = torch.where(point, 0.0, (-c / safe_a).clamp(0.0, 1.0))
    s_high = torch.where(point, 0.0, ((b - c) / safe_a).clamp(0.0, 1.0))
    s = torch.where(t < 0, s_low, torch.where(t > 1, s_high, s))
    t = t.clamp(0.0, 1.0)
    gap = (a0 + s[..., None] * d1) - (b0 + t[..., None] * d2)
    return gap.square().sum(-1).clamp_min(1e-18).sqrt()


def self_penetration_loss(
    joints: torch.Tensor, pairs: torch.Tensor, capsules: torch.Tensor, radii: torch.Tensor
) -> torch.Tensor:
    """Keep the hand's capsules apart: ``sum relu(r_a + r_b - d_ab)^2`` over capsule pairs.

    Args:
        joints: (B, 21, 3) world joints, :data:`cams.hand.JOINT_NAMES_21` order.
        pairs: (K, 2) capsule pairs that must not overlap.
        capsules: (C, 2) each capsule's end joints (indices into the 21).
        radii: (C,) or (B, C) each capsule's radius, metres.

    Returns:
        Scalar, m^2.
    """
    ends = joints[:, capsules]  # (B, C, 2, 3)
    a, b = ends[:, pairs[:, 0]], ends[:, pairs[:, 1]]  # (B, K, 2, 3)
    distance = segment_distances(a[..., 0, :], a[..., 1, :], b[..., 0, :], b[..., 1, :])
    overlap = radii[..., pairs[:, 0]] + radii[..., pairs[:, 1]] - distance
    return torch.relu(overlap).square().sum()


def pose_prior_loss(
    angles: torch.Tensor, prior: torch.Tensor, weights: torch.Tensor | None = None
) -> torch.Tensor:
    """Squared anatomical-angle distance from a natural pose: ``sum w (angles - prior)^2``.

    Args:
        angles: (B, 15, 3) anatomical angles (twist, spread, bend) of joints 1..15, radians.
        prior: (15, 3) or (B, 15, 3) the natural pose's angles
            (:func:`cams.fitting.relaxed_angles`, or a grasp's curl preset).
        weights: (15, 3) or (B, 15, 3) per-angle weights; 1 if None.

    Returns:
        Scalar, rad^2.
    """
    squared = (angles - prior).square()
    return (squared if weights is None else weights * squared).sum()


def velocity_loss(values: torch.Tensor) -> torch.Tensor:
    """First differences along time: ``sum_t |x[:, t + 1] - x[:, t]|^2``.

    Args:
        values: (S, T, ...) a quantity per sequence and frame (joints, wrist, angles).

    Returns:
        Scalar, in the quantity's units squared per frame squared.
    """
    return (values[:, 1:] - values[:, :-1]).square().sum()


def acceleration_loss(values: torch.Tensor) -> torch.Tensor:
    """Second differences along time: ``sum_t |x[:, t] - 2 x[:, t + 1] + x[:, t + 2]|^2``.

    Args:
        values: (S, T, ...) a quantity per sequence and frame.

    Returns:
        Scalar, in the quantity's units squared per frame^4.
    """
    return (values[:, 2:] - 2.0 * values[:, 1:-1] + values[:, :-2]).square().sum()


def anchor_loss(
    values: torch.Tensor, reference: torch.Tensor, weights: torch.Tensor | None = None
) -> torch.Tensor:
    """Squared distance from a reference (the wrist's stage-1 trajectory): ``sum w |x - ref|^2``.

    Args:
        values: (B, D) e.g. wrist positions, metres.
        reference: (B, D) the reference values.
        weights: (B,) per-frame weights; 1 if None.

    Returns:
        Scalar, in the values' units squared.
    """
    squared = (values - reference).square().sum(-1)
    return (squared if weights is None else weights * squared).sum()
