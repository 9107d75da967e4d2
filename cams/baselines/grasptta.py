"""The GraspTTA-style baseline (Jiang et al. 2021, as the CAMS paper adapted it): a static-grasp
CVAE generates the hand at each key snapshot (every stage transition but the start), in the
frame of the part the hand rides with; test-time adaptation refines each grasp (the network is
not refined); the motion is the interpolation between the snapshots, riding with the parts.

- **Network** (:class:`GraspCvae`): a PointNet over the whole object's surface points (xyz,
  normal and part one-hot, in the reference part's frame at the snapshot) -> ``point_dim``;
  with the snapshot's one-hot, an MLP -> the condition; the encoder maps [hand ; condition]
  to mu, log-variance; the decoder [z ; condition] to the hand vector
  (:func:`cams.baselines.common.hand_vectors`, in the reference part's frame). Loss: the 21
  joints' squared distance (cm^2, GraspTTA's vertex loss on joints), the hand vector's L2 and
  ``kl`` times the KL divergence. One z is drawn per sample and shared by its snapshots, so a
  sample keeps one way of grasping.
- **Test-time adaptation** (:func:`adapt_grasps`): GraspTTA's contact-consistency and
  penetration losses on the engine: the finger pads that the generated grasp brings within
  ``TTA_CONTACT_DISTANCE`` of the object are drawn onto their nearest surface point and turned
  to face it, every hand vertex is pushed out of the parts along the signed distance, the
  wrist is kept near the generated one (:func:`cams.fitting.fit`, frames independent).
- **Motion** (:func:`snapshot_motion`): in each stage, the hand's pose relative to the stage's
  reference part goes from the stage's first snapshot (H0 for the approach, with a
  minimum-jerk profile) to its last, and rides with the part.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import Tensor, nn

from cams.baselines.common import (
    HAND_SIZE,
    PointCloud,
    hand_vectors,
    posed_hands,
    reference_parts,
    unpack_hands,
    whole_motions,
)
from cams.baselines.train import BaselineSettings, fit_and_save, load_baseline
from cams.errors import InvalidInputError
from cams.planner.data import TrainingData
from cams.planner.model import PointNet, mlp

if TYPE_CHECKING:
    from cams.fitting import HandRig
    from cams.objects.model import ArticulatedObject

__all__ = [
    "GraspConfig",
    "GraspCvae",
    "adapt_grasps",
    "load_grasptta",
    "sample_grasps",
    "snapshot_examples",
    "snapshot_motion",
    "train_grasptta",
]

#: Points per part in a training step's cloud (all of them when sampling).
TRAIN_POINTS = 512
#: Pads this close to the object (metres) in a generated grasp are its contacts for the TTA.
TTA_CONTACT_DISTANCE = 0.02
#: The TTA draws a contact pad this far (metres) above its nearest surface point.
TTA_PAD_LIFT = 0.001
#: Loss weights: joints (cm^2), hand vector, KL.
_JOINTS, _VECTOR, _KL = 1.0, 1.0, 0.5


@dataclass(frozen=True)
class GraspConfig:
    """The network's shape (on the card)."""

    stages: int
    parts: int
    latent_dim: int = 16
    point_dim: int = 128
    condition_dim: int = 64
    width: int = 256


class GraspCvae(nn.Module):
    """The static-grasp CVAE (module docstring)."""

    def __init__(self, config: GraspConfig) -> None:
        super().__init__()
        c = self.config = config
        self.point_net = PointNet(c.point_dim, inputs=6 + c.parts)
        self.condition = mlp([c.point_dim + c.stages, c.width, c.condition_dim])
        self.encoder = mlp([HAND_SIZE + c.condition_dim, c.width, c.width, 2 * c.latent_dim])
        self.decoder = mlp([c.latent_dim + c.condition_dim, c.width, c.width, HAND_SIZE])

    def encode_condition(self, cloud: Tensor, snapshot: Tensor) -> Tensor:
        """(B, condition_dim) from clouds (B, N, 6 + P) and snapshot indices (B,) in [0, S)."""
        which = nn.functional.one_hot(snapshot, self.config.stages).to(cloud.dtype)
        return self.condition(torch.cat([self.point_net(cloud), which], dim=-1))

    def decode(self, z: Tensor, condition: Tensor) -> Tensor:
        return self.decoder(torch.cat([z, condition], dim=-1))

    def forward(
        self, cloud: Tensor, snapshot: Tensor, hand: Tensor, noise: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        """The reconstructed hand vectors, mu and the log-variance."""
        condition = self.encode_condition(cloud, snapshot)
        mu, log_variance = self.encoder(torch.cat([hand, condition], dim=-1)).chunk(2, dim=-1)
        z = mu + noise * torch.exp(0.5 * log_variance)
        return self.decode(z, condition), mu, log_variance


def _metric_clouds(data: TrainingData) -> Tensor:
    """(I, P, M, 6) each instance's surface points (metres, part frames) and normals."""
    points = data.arrays["points"].double()
    lower, upper = data.arrays["npcs_lower"].double(), data.arrays["npcs_upper"].double()
    xyz = lower[:, :, None] + points[..., :3] * (upper - lower)[:, :, None]
    return torch.cat([xyz, points[..., 3:]], dim=-1).float()


def posed_cloud(clouds: Tensor, relative: Tensor) -> Tensor:
    """(B, P * M, 6 + P): clouds (B, P, M, 6) moved by ``relative`` (B, P, 4, 4), part one-hot."""
    b, parts, m, _ = clouds.shape
    rotation, shift = relative[:, :, None, :3, :3], relative[:, :, None, :3, 3]
    xyz = (rotation @ clouds[..., :3, None])[..., 0] + shift
    normal = (rotation @ clouds[..., 3:, None])[..., 0]
    which = torch.eye(parts, dtype=clouds.dtype)[None, :, None].expand(b, parts, m, parts)
    return torch.cat([xyz, normal, which], dim=-1).reshape(b, parts * m, 6 + parts)


def _snapshot_frames(poses: np.ndarray, bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The snapshot frames (S,) (each transition after the start) and their reference parts."""
    refs = reference_parts(poses, bounds)
    stages = len(bounds) - 1
    return bounds[1:], np.array([refs[min(j, stages - 1)] for j in range(1, stages + 1)])


def snapshot_examples(data: TrainingData, rig: HandRig, rows: np.ndarray) -> dict[str, Tensor]:
    """The grasps at the snapshots of the sequences ``rows``: per example the hand vector in
    the reference part's frame, the parts' poses relative to it, the snapshot and instance."""
    from cams.fitting import axis_angle_to_angles
    from cams.rotations import rotation_6d_to_matrix

    motions = whole_motions(data)
    hands, relative, snapshot, instance = [], [], [], []
    for n in rows.tolist():
        frames, refs = _snapshot_frames(motions.parts[n], motions.bounds[n])
        for j, (f, r) in enumerate(zip(frames.tolist(), refs.tolist(), strict=True)):
            inverse = np.linalg.inv(motions.parts[n, f, r])
            stored = motions.hands[n, f]
            rotation = inverse[:3, :3] @ rotation_6d_to_matrix(stored[:6])
            wrist = inverse[:3, :3] @ stored[6:9] + inverse[:3, 3]
            angles = axis_angle_to_angles(
                torch.as_tensor(stored[9:], dtype=torch.float32), rig.frames, rig.side
            )
            hands.append(
                hand_vectors(
                    rig,
                    torch.as_tensor(rotation, dtype=torch.float32),
                    torch.as_tensor(wrist, dtype=torch.float32),
                    angles,
                )
            )
            relative.append(inverse @ motions.parts[n, f])
            snapshot.append(j)
            instance.append(int(data.instance[n]))
    stacked = torch.stack(hands)
    with torch.no_grad():
        joints = _joints(rig, stacked)
    return {
        "hand": stacked,
        "joints": joints,
        "relative": torch.as_tensor(np.stack(relative), dtype=torch.float32),
        "snapshot": torch.as_tensor(snapshot),
        "instance": torch.as_tensor(instance),
    }


def _joints(rig: HandRig, vectors: Tensor) -> Tensor:
    rotation, wrist, angles = unpack_hands(rig, vectors)
    return rig.pose(rig.rest(), rotation, angles, wrist, rig.tip_ids[:0]).joints


def _loss_function(rig: HandRig, clouds: Tensor) -> Any:
    def loss(
        model: nn.Module, batch: dict[str, Tensor], generator: torch.Generator
    ) -> dict[str, Tensor]:
        assert isinstance(model, GraspCvae)
        picked = clouds[batch["instance"]]
        if model.training:  # a fresh subset of each part's points per step
            ids = torch.randperm(clouds.shape[2], generator=generator)[:TRAIN_POINTS]
            picked = picked[:, :, ids]
        cloud = posed_cloud(picked, batch["relative"])
        noise = torch.randn(len(cloud), model.config.latent_dim, generator=generator)
        if not model.training:
            noise = torch.zeros_like(noise)
        out, mu, log_variance = model(cloud, batch["snapshot"], batch["hand"], noise)
        gap = _joints(rig, out) - batch["joints"]
        joints = (gap * 100).pow(2).sum(-1).mean(-1)
        vector = (out - batch["hand"]).pow(2).sum(-1)
        kl = -0.5 * (1 + log_variance - mu.pow(2) - log_variance.exp()).sum(-1)
        total = _JOINTS * joints + _VECTOR * vector + _KL * kl
        return {
            "loss": total.mean(),
            "joints_cm2": joints.mean(),
            "vector": vector.mean(),
            "kl": kl.mean(),
            "joint_error_m": gap.norm(dim=-1).mean(),
        }

    return loss


def train_grasptta(
    data: TrainingData,
    out: str | os.PathLike[str],
    settings: BaselineSettings,
    report: Any = None,
) -> dict[str, Any]:
    """Train the GraspTTA-style CVAE of ``data``'s category; write its checkpoint and card
    (``<category>-grasptta``) in ``out``; return the card."""
    clouds = _metric_clouds(data)
    config = GraspConfig(data.stages, data.parts)
    return fit_and_save(
        "grasptta", data, out, settings,
        examples=lambda rig, rows: snapshot_examples(data, rig, rows),
        build=lambda: (GraspCvae(config), config),
        loss=lambda rig: _loss_function(rig, clouds),
        report=report,
    )  # fmt: skip


def load_grasptta(
    category: str, path: str | os.PathLike[str] | None = None, hand: str | None = None
) -> tuple[GraspCvae, dict[str, Any]]:
    """The GraspTTA-style network of ``category`` (the package's if ``path`` is None)."""
    model, card = load_baseline(
        "grasptta", category, lambda c: GraspCvae(GraspConfig(**c)), path, hand
    )
    assert isinstance(model, GraspCvae)
    return model, card


@torch.no_grad()
def sample_grasps(
    model: GraspCvae,
    rig: HandRig,
    cloud: PointCloud,
    transition_poses: np.ndarray,
    refs: np.ndarray,
    samples: int,
    seed: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``samples`` grasps at each snapshot, in the world: (B, S, 3, 3) rotations, (B, S, 3)
    wrists and (B, S, 15, 3) angles. ``transition_poses`` (S + 1, P, 4, 4) are the parts at
    the transitions, ``refs`` (S,) each snapshot's reference part."""
    stages = len(refs)
    if stages != model.config.stages or transition_poses.shape[1] != model.config.parts:
        raise InvalidInputError(
            f"this GraspTTA-style network grasps {model.config.stages} snapshots of "
            f"{model.config.parts} parts; the goals give {stages} and {transition_poses.shape[1]}"
        )
    clouds = torch.as_tensor(
        np.stack(
            [np.concatenate([p, n], 1) for p, n in zip(cloud.points, cloud.normals, strict=True)]
        ),
        dtype=torch.float32,
    )
    frames = [transition_poses[j + 1, refs[j]] for j in range(stages)]
    relative = np.stack([np.linalg.inv(frames[j]) @ transition_poses[j + 1] for j in range(stages)])
    condition = model.encode_condition(
        posed_cloud(
            clouds[None].expand(stages, -1, -1, -1), torch.as_tensor(relative, dtype=torch.float32)
        ),
        torch.arange(stages),
    )
    generator = torch.Generator().manual_seed(seed)
    z = torch.randn(samples, model.config.latent_dim, generator=generator)
    vectors = model.decode(
        z[:, None].expand(samples, stages, -1).reshape(samples * stages, -1),
        condition.repeat(samples, 1),
    )
    rotation, wrist, angles = (t.double().numpy() for t in unpack_hands(rig, vectors))
    world = np.stack(frames)[None].repeat(samples, 0).reshape(samples * stages, 4, 4)
    rotation = world[:, :3, :3] @ rotation
    wrist = np.einsum("bij,bj->bi", world[:, :3, :3], wrist) + world[:, :3, 3]
    return (
        rotation.reshape(samples, stages, 3, 3),
        wrist.reshape(samples, stages, 3),
        angles.reshape(samples, stages, 15, 3),
    )


def surface_query(
    obj: ArticulatedObject, part_poses: np.ndarray, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The object's nearest surface to world points (B, Q, 3), parts at ``part_poses``
    (B, P, 4, 4): signed distance (B, Q; negative inside), closest point and outward normal
    (B, Q, 3, world), from the engine."""
    best = np.full(points.shape[:2], np.inf)
    closest = np.zeros(points.shape)
    normal = np.zeros(points.shape)
    for k, mesh in enumerate(obj.engine_meshes()):
        rotation, shift = part_poses[:, k, :3, :3], part_poses[:, k, :3, 3]
        local = np.einsum("bji,bqj->bqi", rotation, points - shift[:, None])
        found = mesh.signed_distance(local.reshape(-1, 3))
        distance = found.distance.reshape(best.shape)
        nearer = np.abs(distance) < np.abs(best)
        world = (
            np.einsum("bij,bqj->bqi", rotation, found.closest.reshape(points.shape))
            + shift[:, None]
        )
        turned = np.einsum("bij,bqj->bqi", rotation, found.normal.reshape(points.shape))
        best = np.where(nearer, distance, best)
        closest = np.where(nearer[..., None], world, closest)
        normal = np.where(nearer[..., None], turned, normal)
    return best, closest, normal


@dataclass(frozen=True)
class Adapted:
    """Grasps after the test-time adaptation, with the losses it lowered.

    Attributes:
        rotation, wrist, angles: (S, 3, 3), (S, 3), (S, 15, 3), world.
        contact_before, contact_after: mean distance (m) of the contact pads to the surface.
        penetration_before, penetration_after: the hand's intersection with the object: the
            sum over hand vertices of their depth inside it (m; GraspTTA's intersection
            volume, on the skin's vertices).
    """

    rotation: np.ndarray
    wrist: np.ndarray
    angles: np.ndarray
    contact_before: float
    contact_after: float
    penetration_before: float
    penetration_after: float


def _posed(
    rig: HandRig, rotation: np.ndarray, wrist: np.ndarray, angles: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(S, 5, 3) pad points and (S, V, 3) vertices of hands in the world."""
    _, vertices = posed_hands(rig, rotation, wrist, angles)
    return vertices[:, rig.pad_ids.numpy()].mean(axis=2), vertices


def _contact_and_depth(
    obj: ArticulatedObject,
    poses: np.ndarray,
    pads: np.ndarray,
    vertices: np.ndarray,
    touching: np.ndarray,
) -> tuple[float, float]:
    """The contact pads' mean distance to the surface and the summed penetration depth."""
    pad_distance = np.abs(surface_query(obj, poses, pads)[0])
    depth = np.maximum(-surface_query(obj, poses, vertices)[0], 0.0)
    contact = float(pad_distance[touching].mean()) if touching.any() else 0.0
    return contact, float(depth.sum(axis=1).mean())


def adapt_grasps(
    rig: HandRig,
    obj: ArticulatedObject,
    poses: np.ndarray,
    rotation: np.ndarray,
    wrist: np.ndarray,
    angles: np.ndarray,
    steps: int = 100,
    lr: float = 0.01,
) -> Adapted:
    """GraspTTA's test-time adaptation of grasps (module docstring); ``poses`` (S, P, 4, 4)
    are the parts at the snapshots."""
    from cams.fitting import FitTargets, FitWeights, fit, track_variables, variables_to_pose
    from cams.fitting.bounded import axis_angle_to_angles
    from cams.rotations import axis_angle_to_matrix

    pads, vertices = _posed(rig, rotation, wrist, angles)
    distance, closest, normal = surface_query(obj, poses, pads)
    touching = np.abs(distance) < TTA_CONTACT_DISTANCE
    before = _contact_and_depth(obj, poses, pads, vertices, touching)
    variables = track_variables(rig, rotation[None], wrist[None], angles[None])
    targets = FitTargets(
        # The pad point is the mean of the pad's skin: on the surface, its rim would sink in.
        pads=(closest + TTA_PAD_LIFT * normal)[None],
        pad_weights=touching[None].astype(float),
        pad_normals=normal[None],
        meshes=list(obj.engine_meshes()),
        part_poses=poses[None],
        wrist_reference=wrist[None],
    )
    weights = FitWeights(
        pad=3000.0, pad_normal=0.5, penetration=1e4, self_penetration=1e5, wrist_anchor=100.0
    )
    result = fit(rig, variables, targets, weights, steps=steps, lr=lr)
    pose, moved = variables_to_pose(rig, result.variables)
    pose = pose[0].detach().double()
    new_rotation = axis_angle_to_matrix(pose[:, :3]).numpy()
    new_angles = axis_angle_to_angles(pose[:, 3:].float(), rig.frames, rig.side).double().numpy()
    new_wrist = moved[0].detach().double().numpy()
    after = _contact_and_depth(
        obj, poses, *_posed(rig, new_rotation, new_wrist, new_angles), touching
    )
    return Adapted(new_rotation, new_wrist, new_angles, before[0], after[0], before[1], after[1])


def snapshot_motion(
    start: tuple[np.ndarray, np.ndarray, np.ndarray],
    snapshots: tuple[np.ndarray, np.ndarray, np.ndarray],
    part_poses: np.ndarray,
    bounds: np.ndarray,
    refs: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The hand at every frame (module docstring: Motion) from the start hand and the
    snapshots (each a (rotation, wrist, angles) triple; the snapshots' with a first axis S):
    (F, 3, 3) rotations, (F, 3) wrists, (F, 15, 3) angles."""
    from cams.dataset.sequence import minimum_jerk
    from cams.rotations import interpolate_rotation

    frames = len(part_poses)
    rotation = np.zeros((frames, 3, 3))
    wrist = np.zeros((frames, 3))
    angles = np.zeros((frames, 15, 3))
    keys = [tuple(x[None] for x in start)] + [
        tuple(x[j : j + 1] for x in snapshots) for j in range(len(refs))
    ]
    for s, ref in enumerate(refs.tolist()):
        a, b = int(bounds[s]), int(bounds[s + 1])
        ends = []
        for key, frame in ((keys[s], a), (keys[s + 1], b)):
            inverse = np.linalg.inv(part_poses[frame, ref])
            ends.append(
                (
                    inverse[:3, :3] @ key[0][0],
                    inverse[:3, :3] @ key[1][0] + inverse[:3, 3],
                    key[2][0],
                )
            )
        span = np.arange(a, b + 1)
        tau = (span - a) / max(b - a, 1)
        weight = minimum_jerk(tau) if s == 0 else tau
        for f, w in zip(span.tolist(), weight.tolist(), strict=True):
            turn = interpolate_rotation(ends[0][0], ends[1][0], w)
            at = (1 - w) * ends[0][1] + w * ends[1][1]
            pose = part_poses[f, ref]
            rotation[f] = pose[:3, :3] @ turn
            wrist[f] = pose[:3, :3] @ at + pose[:3, 3]
            angles[f] = (1 - w) * ends[0][2] + w * ends[1][2]
    return rotation, wrist, angles
