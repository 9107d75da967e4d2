"""Pen, Mov and Art of one hand-object sequence (definitions of CAMS's Table 2, made exact).

All quantities are in the world frame, metres, seconds (frame ``t`` is at ``t / fps``).

**Contacts.** A hand vertex touches a part when it is inside it (by the generalized winding
number, which stays right on open scans) or within ``contact_distance`` of its surface (the
engine's kernels); the contact point is its closest surface point and ``n`` the outward normal
there (the pseudo-normal of the face, edge or vertex it lies on).

**Pen** is the share (%) of hand vertices deeper than ``penetration_depth`` inside a part, over
all frames and parts (a vertex inside two parts counts twice), also max depth (mm) and the
contact ratio (share of frames with any contact).

**Mov** asks, for every frame 1..T-2, whether non-negative forces can produce the motion of
every part: required force ``m (a + g z)`` at the part's centre of mass (unit mass per mesh
vertex, centre = vertex mean, ``a`` by central differences) and required torque
``I (w+ - w-) fps + w x I w`` (``w+-`` the angular velocities of the next and previous frame
steps, ``I`` the vertex inertia tensor, ``w`` their mean). Available forces: at each hand contact a
4-edge friction pyramid ``-n +- mu t1``, ``-n +- mu t2`` (``t1 = unit(n x r)`` for a random
``r``, ``t2 = n x t1``); at up to ``table_samples`` part vertices lower than the table plus
``table_distance`` (spread over the footprint: see **Table supports**), the same pyramid
about ``+z`` (tangents along x and y); the table is
z = 0 (CAMS's convention), or the object's lowest point at frame 0 if that is lower — the
paper takes the lowest point at frame 0 alone, which gives an object held in the air from
frame 0 a table to stand on; for each revolute joint, at ``hinge_points`` points along the
axis (spanning the parent part), equal and opposite forces along the two directions
perpendicular to the axis, on both parts; and *part-on-part contacts* (see below). Each
part's force rows are divided by its weight ``m g`` and torque rows by ``m g l`` (``l`` the
mean vertex distance to the centre), so the balance is dimensionless; the frame passes when the
non-negative least-squares residual is below ``residual_threshold``. Mov = passing frames /
(T - 2).

**Part-on-part contacts** (Mov only; Pen and Art are unchanged). Parts rest on each other: a
closed lid on its base, a bail against its bucket, one half of pliers on the other; the hinge
carries no torque about its axis, so without these no such object could stand still. For the
two parts of each revolute joint, both ways round (``i`` on ``j``: parent on child, then child
on parent), every vertex of ``i`` within ``part_contact_distance`` of ``j``'s surface (outside
or inside; the engine's signed distance in ``j``'s frame) touches ``j`` at its closest point
``c``, with ``j``'s outward normal ``n`` there. A contact nearer the joint's axis than
``part_contact_axis_clearance`` times the smaller of the two parts' mean vertex distances from
the axis is the joint's own knuckle, lug or pivot face, touching at every angle; a large force
at its short lever would hold any torque about the axis (a friction hinge, which this scorer
does not model), so it keeps only ``n``'s component along the axis, as a thrust without
friction. Per ordered pair and frame, up to ``part_contact_samples`` resting contacts (the
4-edge pyramid about ``n``, tangents from a random ``r``) and, apart, up to as many thrust
contacts are sampled; each force acts at ``c``, pushing ``j`` into its surface and ``i``
equally the other way (two parts' rows in one column, like the hinge's reactions). So a closed
laptop, bucket or pair of pliers at rest passes, and a laptop lid or bucket bail standing open
with no hand fails.

**Art** (objects with a revolute joint) takes the frames where the joint moves more than
``moving_angle`` to the next frame, in direction ``s = sign(dq)``. About the joint's axis
(origin ``o``, direction ``a``), each candidate push on a part gives a torque
``((c - o) x f) . a``: unit pushes ``f = -n`` at its hand contacts, gravity ``(0, 0, -1)`` at
its centre, and ``+z`` at up to ``art_table_samples`` of its table vertices (spread likewise).
The child's drive is ``max(0, max s tau) / l1`` and the parent's ``max(0, max -s tau) / l0``,
``l`` each part's mean vertex distance to the axis; the frame passes when both exceed
``art_threshold``. Art = passing / moving frames; ``None`` for rigid objects (or when the
joint never moves).

**Table supports.** Of a part's vertices lower than the table plus ``table_distance``, the
first chosen is the one farthest (in the table's plane) from their centroid, each next the one
farthest from those chosen, ties to the lower index (farthest-point sampling; no randomness).

**Randomness.** Frame ``t`` draws from ``numpy.random.default_rng([seed, t])``: first one
normal 3-vector per hand contact (parts in order, vertices in index order) for the tangents,
then for each revolute joint in order and each ordered pair
(parent on child, child on parent) the resting sample (``choice`` among its resting contacts,
in vertex order), one normal 3-vector per chosen one for the tangents, and the thrust sample
(``choice`` likewise). Art draws nothing. Same seed, same score.

**Against the paper's released metric script.** Checked on 50 motions, the scores match the
script's wherever the script is right. They differ on purpose in these ways:

1. *Units of the balance.* The script balances raw forces (unit mass per vertex), so its
   residual threshold tightens or loosens with the mesh resolution; here each part's rows are
   divided by its weight (see **Mov**), and the threshold is a relative tolerance.
2. *The table.* The script stands the object on its lowest point at frame 0, which gives an
   object held in the air from frame 0 a table; here it is z = 0 unless the object starts lower.
3. *The contact model.* The script snaps each contact to the nearest mesh vertex, takes that
   vertex's normal, and takes the depth from an approximate distance; on coarse meshes this
   moves contacts by 10-120 mm from where the hand touches. Here a contact is the exact closest
   surface point, with the pseudo-normal of the face, edge or vertex it lies on, and the depth
   is the exact distance (inside decided by the winding number).
4. *Gravity units.* The script has no frame rate: its accelerations are in metres per frame
   squared and its gravity is 1 metre per frame squared. Here time is in seconds (``fps``) and
   ``gravity`` is in m/s^2; ``ScoreParams(gravity=fps**2)`` reproduces the script's gravity.
5. *Hinge precision.* The script builds the hinge-reaction columns in float32, and with them a
   hand far away from an articulated object passes Mov; here every column is float64 and such
   frames fail, as a lid moving with no hand near it should.
6. *Parts resting on each other.* The script has no part-on-part contacts: a closed laptop or
   bucket standing still with no hand passes there only by that float32 round-off; here it
   passes by the contacts between its parts (see **Part-on-part contacts**).
7. *Table supports.* The script draws its table contacts at random; a thin part resting on the
   table (an open pair of pliers) then fails whenever the draw misses one end of its footprint
   (one frame in ten on the built-in pliers). Here they are spread over the footprint (see
   **Table supports**), and an object at rest passes in every frame where all of its table
   vertices would hold it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cams.checks import as_float_array
from cams.geometry.solvers import nnls_batch
from cams.metrics.params import ScoreParams
from cams.objects.model import ArticulatedObject, Joint
from cams.rotations import angular_displacement

__all__ = ["SequenceScore", "friction_pyramid", "score_sequence"]

#: Frames handed to the engine (contacts) and to the NNLS solver at a time: bounds the memory
#: of long motions; the scores do not depend on it (every frame is computed on its own).
_FRAME_CHUNK = 256


@dataclass(frozen=True)
class SequenceScore:
    """The scores of one sequence, with the per-frame verdicts behind them."""

    pen_percent: float
    max_depth_mm: float
    contact_ratio: float
    mov: float
    art: float | None
    mov_frames: np.ndarray
    art_frames: np.ndarray
    art_frame_ids: np.ndarray


@dataclass(frozen=True)
class _Contacts:
    """The hand's contacts with each part, kept sparse (a long motion has few per frame).

    Per part ``k``: ``mask[k]`` (T, V) bool, which vertices touch; ``points[k]`` and
    ``normals[k]`` (N_k, 3), world contact points and outward normals of those vertices, frame
    by frame and in vertex order, frame ``t``'s at ``offsets[k][t]:offsets[k][t + 1]``. Also
    Pen's counts over every part: ``penetrating`` vertex-part pairs and ``max_depth`` (metres).
    """

    mask: list[np.ndarray]
    points: list[np.ndarray]
    normals: list[np.ndarray]
    offsets: list[np.ndarray]
    penetrating: int
    max_depth: float

    def at(self, k: int, t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Part ``k``'s contacts at frame ``t``: vertex ids (n,), points (n, 3), normals (n, 3)."""
        span = slice(self.offsets[k][t], self.offsets[k][t + 1])
        return np.flatnonzero(self.mask[k][t]), self.points[k][span], self.normals[k][span]


def friction_pyramid(normals: np.ndarray, references: np.ndarray, mu: float) -> np.ndarray:
    """(N, 4, 3) pushing edges ``-n +- mu t1``, ``-n +- mu t2`` for outward normals (N, 3).

    ``t1 = unit(n x r)`` with the reference vectors ``r`` (N, 3); ``t2 = n x t1``.
    """
    t1 = np.cross(normals, references)
    norm = np.linalg.norm(t1, axis=1, keepdims=True)
    # A reference parallel to n (measure zero) falls back to a fixed perpendicular.
    fallback = np.cross(
        normals, np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    )
    t1 = np.where(
        norm > 1e-12,
        t1 / np.maximum(norm, 1e-300),
        fallback / np.linalg.norm(fallback, axis=1, keepdims=True),
    )
    t2 = np.cross(normals, t1)
    push = -normals[:, None, :]
    signs = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    return push + mu * (signs[None, :, :1] * t1[:, None, :] + signs[None, :, 1:] * t2[:, None, :])


def _contacts(
    obj: ArticulatedObject, hand: np.ndarray, part_poses: np.ndarray, p: ScoreParams
) -> _Contacts:
    masks, points, normals, offsets = [], [], [], []
    penetrating, max_depth = 0, 0.0
    frames = hand.shape[0]
    for k, part in enumerate(obj.parts):
        mesh = part.engine_mesh()  # built once per part, BVH included, then cached
        mask = np.zeros(hand.shape[:2], dtype=bool)
        part_points, part_normals = [], []
        # In chunks of frames: the engine's dense (t, V, 3) outputs stay small on long motions.
        for start in range(0, frames, _FRAME_CHUNK):
            stop = min(start + _FRAME_CHUNK, frames)
            chunk = mesh.hand_part_frames(
                hand[start:stop],
                part_poses[start:stop, k],
                penetration_depth=p.penetration_depth,
                contact_distance=p.contact_distance,
                sign="winding",
            )
            mask[start:stop] = chunk.contact
            part_points.append(chunk.contact_points[chunk.contact])  # frame-major, vertex order
            part_normals.append(chunk.contact_normals[chunk.contact])
            penetrating += int((chunk.depth > p.penetration_depth).sum())
            max_depth = max(max_depth, float(chunk.depth.max(initial=0.0)))
        masks.append(mask)
        points.append(np.concatenate(part_points) if part_points else np.zeros((0, 3)))
        normals.append(np.concatenate(part_normals) if part_normals else np.zeros((0, 3)))
        offsets.append(np.concatenate([[0], np.cumsum(mask.sum(axis=1))]))
    return _Contacts(masks, points, normals, offsets, penetrating, max_depth)


@dataclass(frozen=True)
class _PartTouch:
    """Part ``i`` resting on part ``j``: ``contacts`` holds ``i``'s vertices whose signed
    distance to ``j``'s surface is within ``+-part_contact_distance``, with their closest points
    and ``j``'s outward normals there (world frame), in the layout of the hand's contacts
    (``contacts.at(0, t)``); ``thrust`` (N,) marks those near the joint's axis, whose normal is
    its component along the axis."""

    i: int
    j: int
    contacts: _Contacts
    thrust: np.ndarray

    def at(self, t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Frame ``t``'s contact points (n, 3), normals (n, 3) and thrust flags (n,)."""
        _, points, normals = self.contacts.at(0, t)
        span = slice(self.contacts.offsets[0][t], self.contacts.offsets[0][t + 1])
        return points, normals, self.thrust[span]


def _part_contacts(
    obj: ArticulatedObject, part_poses: np.ndarray, p: ScoreParams
) -> list[_PartTouch]:
    """Part-on-part contacts across every revolute joint, both ways (parent on child first)."""
    names = obj.part_names
    out = []
    frames = part_poses.shape[0]
    for joint in obj.revolute_joints:
        a, b = names.index(joint.parent), names.index(joint.child)
        for i, j in ((a, b), (b, a)):
            out.append(_touching_pair(obj, joint, a, i, j, part_poses, frames, p))
    return out


def _touching_pair(
    obj: ArticulatedObject,
    joint: Joint,
    parent: int,
    i: int,
    j: int,
    part_poses: np.ndarray,
    frames: int,
    p: ScoreParams,
) -> _PartTouch:
    """Part ``i`` on part ``j`` across ``joint`` (``parent`` its parent's index)."""
    mesh = obj.parts[j].engine_mesh()
    mask = np.zeros((frames, len(obj.parts[i].vertices)), dtype=bool)
    points, normals, thrust = [], [], []
    for start in range(0, frames, _FRAME_CHUNK):
        stop = min(start + _FRAME_CHUNK, frames)
        world = [
            np.einsum("tab,vb->tva", part_poses[start:stop, k, :3, :3], obj.parts[k].vertices)
            + part_poses[start:stop, k, None, :3, 3]
            for k in (i, j)
        ]
        chunk = mesh.hand_part_frames(
            world[0],
            part_poses[start:stop, j],
            penetration_depth=p.part_contact_distance,
            contact_distance=p.part_contact_distance,
            sign="winding",
        )
        # (t, 4, 4) axis frames: origin (t, 3), direction (t, 3), per frame.
        frame = part_poses[start:stop, parent] @ joint.origin
        origin, direction = frame[:, :3, 3], np.einsum("tab,b->ta", frame[:, :3, :3], joint.axis)

        def radial(
            x: np.ndarray, origin: np.ndarray = origin, d: np.ndarray = direction
        ) -> np.ndarray:
            rel = x - origin[:, None]
            along = np.einsum("tva,ta->tv", rel, d)
            return np.linalg.norm(rel - along[..., None] * d[:, None], axis=-1)

        lever = np.minimum(radial(world[0]).mean(axis=1), radial(world[1]).mean(axis=1))
        touch = chunk.contact & (chunk.depth <= p.part_contact_distance)
        mask[start:stop] = touch
        points.append(chunk.contact_points[touch])
        # Near the axis the parts touch through the joint itself (knuckle, lug, pivot face),
        # touching at every angle: a large force at a short lever there would hold any torque
        # about the axis, a friction hinge the scorer does not model. Such a contact keeps only
        # its push along the axis (a thrust, no friction): no torque about the axis.
        near = radial(chunk.contact_points) <= p.part_contact_axis_clearance * lever[:, None]
        n = chunk.contact_normals
        axial = np.einsum("tva,ta->tv", n, direction)[..., None] * direction[:, None]
        normals.append(np.where(near[..., None], axial, n)[touch])
        thrust.append(near[touch])
    offsets = np.concatenate([[0], np.cumsum(mask.sum(axis=1))])
    contacts = _Contacts(
        [mask],
        [np.concatenate(points) if points else np.zeros((0, 3))],
        [np.concatenate(normals) if normals else np.zeros((0, 3))],
        [offsets],
        0,
        0.0,
    )
    return _PartTouch(i, j, contacts, np.concatenate(thrust) if thrust else np.zeros(0, bool))


def _world(vertices: np.ndarray, pose: np.ndarray) -> np.ndarray:
    return vertices @ pose[:3, :3].T + pose[:3, 3]


def _joint_axis(
    obj: ArticulatedObject, joint: Joint, parent_pose: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    frame = parent_pose @ joint.origin
    return frame[:3, 3], frame[:3, :3] @ joint.axis


def _perpendicular(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def _table_height(obj: ArticulatedObject, poses: np.ndarray) -> float:
    lowest = min(_world(part.vertices, poses[0, k])[:, 2].min() for k, part in enumerate(obj.parts))
    return min(0.0, float(lowest))


def _table_supports(
    vertices_world: np.ndarray, floor: float, p: ScoreParams, count: int
) -> np.ndarray:
    """Up to ``count`` of a part's table vertices, spread over its footprint, in index order.

    Farthest-point choice in the table's plane: the first is the vertex farthest from the
    candidates' centroid, each next the one farthest from those chosen (ties to the lower
    index). A random choice can leave the footprint's far ends out and a thin part resting
    on the table then fails; the spread choice keeps its extent.
    """
    candidates = np.flatnonzero(vertices_world[:, 2] < floor + p.table_distance)
    if len(candidates) <= count:
        return candidates
    xy = vertices_world[candidates, :2]
    gap = np.linalg.norm(xy - xy.mean(axis=0), axis=1)
    chosen: list[int] = []
    for _ in range(count):
        chosen.append(int(np.argmax(gap)))
        gap = np.minimum(gap, np.linalg.norm(xy - xy[chosen[-1]], axis=1))
        gap[chosen] = -1.0  # a vertex above one already chosen is not chosen again
    return candidates[np.sort(chosen)]


def score_sequence(
    obj: ArticulatedObject,
    hand: np.ndarray,
    part_poses: np.ndarray,
    joint_values: np.ndarray | None = None,
    joint_names: tuple[str, ...] = (),
    params: ScoreParams | None = None,
) -> SequenceScore:
    """Pen / Mov / Art of a hand sequence (T, V, 3) moving an object (T, P, 4, 4)."""
    p = params or ScoreParams()
    hand = as_float_array(hand, ("T", "V", 3), "hand")
    frames, vertices = hand.shape[:2]
    part_poses = as_float_array(part_poses, (frames, len(obj.parts), 4, 4), "part_poses")
    if joint_values is not None:
        joint_values = as_float_array(joint_values, (frames, "J"), "joint_values")
    contacts = _contacts(obj, hand, part_poses, p)
    pen_percent = 100.0 * contacts.penetrating / max(frames * vertices, 1)
    touching = np.any(np.stack(contacts.mask), axis=(0, 2))
    floor = _table_height(obj, part_poses)
    mov_frames = _mov(obj, part_poses, contacts, _part_contacts(obj, part_poses, p), floor, p)
    art_ids, art_frames = _art(obj, part_poses, contacts, floor, joint_values, joint_names, p)
    return SequenceScore(
        pen_percent=pen_percent,
        max_depth_mm=1e3 * contacts.max_depth,
        contact_ratio=float(touching.mean()) if frames else 0.0,
        mov=float(mov_frames.mean()) if len(mov_frames) else 0.0,
        art=float(art_frames.mean()) if len(art_frames) else None,
        mov_frames=mov_frames,
        art_frames=art_frames,
        art_frame_ids=art_ids,
    )


# --------------------------------------------------------------------------- Mov
def _mov(
    obj: ArticulatedObject,
    poses: np.ndarray,
    contacts: _Contacts,
    part_contacts: list[_PartTouch],
    floor: float,
    p: ScoreParams,
) -> np.ndarray:
    frames = poses.shape[0]
    if frames < 3:
        return np.zeros(0, dtype=bool)
    parts = obj.parts
    mass = np.array([len(part.vertices) for part in parts], dtype=float)
    local_com = [part.vertices.mean(axis=0) for part in parts]
    inertia_body, size = [], []
    for part, com in zip(parts, local_com, strict=True):
        r = part.vertices - com
        inertia_body.append(np.eye(3) * (r * r).sum() - r.T @ r)
        size.append(float(np.linalg.norm(r, axis=1).mean()))
    revolute = [j for j in obj.joints if j.kind == "revolute"]
    names = obj.part_names
    # (T - 1, P, 3) world angular velocity of each part from frame s to s + 1 (rad/s).
    spin = angular_displacement(poses[:-1, :, :3, :3], poses[1:, :, :3, :3]) * p.fps
    matrices, targets, residuals = [], [], []
    for t in range(1, frames - 1):
        rng = np.random.default_rng([p.seed, t])
        columns: list[np.ndarray] = []
        target = np.zeros(6 * len(parts))
        scale = np.empty(6 * len(parts))
        coms = []
        for k in range(len(parts)):
            com = [
                poses[s, k, :3, :3] @ local_com[k] + poses[s, k, :3, 3] for s in (t - 1, t, t + 1)
            ]
            coms.append(com[1])
            accel = (com[2] - 2 * com[1] + com[0]) * p.fps**2
            rotation = poses[t, k, :3, :3]
            inertia = rotation @ inertia_body[k] @ rotation.T
            w_next, w_prev = spin[t, k], spin[t - 1, k]
            w_mean = 0.5 * (w_next + w_prev)
            torque = inertia @ (w_next - w_prev) * p.fps + np.cross(w_mean, inertia @ w_mean)
            target[6 * k : 6 * k + 3] = mass[k] * (accel + np.array([0.0, 0.0, p.gravity]))
            target[6 * k + 3 : 6 * k + 6] = torque
            scale[6 * k : 6 * k + 3] = 1.0 / (mass[k] * p.gravity)
            scale[6 * k + 3 : 6 * k + 6] = 1.0 / (mass[k] * p.gravity * max(size[k], 1e-9))
        # Hand contacts: tangents drawn for every contact, parts in order, vertices in order.
        hits = [contacts.at(k, t) for k in range(len(parts))]
        references = rng.normal(size=(sum(len(ids) for ids, _, _ in hits), 3))
        start = 0
        for k, (ids, points, normals) in enumerate(hits):
            if len(ids):
                edges = friction_pyramid(normals, references[start : start + len(ids)], p.friction)
                columns.append(_wrench_columns(k, len(parts), points, edges, coms[k]))
            start += len(ids)
        for k, part in enumerate(parts):
            world = _world(part.vertices, poses[t, k])
            chosen = _table_supports(world, floor, p, p.table_samples)
            if len(chosen):
                up = np.tile([0.0, 0.0, -1.0], (len(chosen), 1))  # outward normal of the bottom
                edges = friction_pyramid(up, np.tile([1.0, 0.0, 0.0], (len(chosen), 1)), p.friction)
                columns.append(_wrench_columns(k, len(parts), world[chosen], edges, coms[k]))
        for touch in part_contacts:
            columns += _part_contact_columns(touch, t, rng, coms, len(parts), p)
        for joint in revolute:
            a, b = names.index(joint.parent), names.index(joint.child)
            columns.append(_hinge_columns(obj, joint, poses[t], a, b, coms, len(parts), p))
        matrix = np.concatenate(columns, axis=1) if columns else np.zeros((6 * len(parts), 0))
        matrices.append(matrix * scale[:, None])
        targets.append(target * scale)
        if len(matrices) == _FRAME_CHUNK or t == frames - 2:
            # Solved in chunks: nnls_batch pads every problem to the widest one.
            residuals.append(nnls_batch(matrices, np.array(targets))[1])
            matrices, targets = [], []
    return np.concatenate(residuals) < p.residual_threshold


def _wrench_columns(
    k: int, parts: int, points: np.ndarray, edges: np.ndarray, com: np.ndarray
) -> np.ndarray:
    """(6 P, E N) columns: each of the (N, E, 3) edges' force and torque about the part's
    centre, applied at its point (N, 3)."""
    forces = edges.reshape(-1, 3)
    arms = np.repeat(points - com, edges.shape[1], axis=0)
    out = np.zeros((6 * parts, len(forces)))
    out[6 * k : 6 * k + 3] = forces.T
    out[6 * k + 3 : 6 * k + 6] = np.cross(arms, forces).T
    return out


def _part_contact_columns(
    touch: _PartTouch,
    t: int,
    rng: np.random.Generator,
    coms: list[np.ndarray],
    parts: int,
    p: ScoreParams,
) -> list[np.ndarray]:
    """Columns of frame ``t``'s part-on-part contacts: ``j`` is pushed into its surface and
    ``i``, resting on it, equally the other way. Resting contacts and the joint's thrust
    contacts are sampled apart (each up to ``part_contact_samples``): a knuckle's many contacts
    would otherwise crowd out the few a lid rests on."""
    points, normals, thrust = touch.at(t)
    out = []
    for is_thrust in (False, True):
        group = np.flatnonzero(thrust == is_thrust)
        if not len(group):
            continue
        size = min(p.part_contact_samples, len(group))
        chosen = np.sort(rng.choice(group, size=size, replace=False))
        if is_thrust:
            edges = -normals[chosen][:, None, :]  # the push along the axis alone, no friction
        else:
            edges = friction_pyramid(normals[chosen], rng.normal(size=(size, 3)), p.friction)
        out.append(
            _wrench_columns(touch.j, parts, points[chosen], edges, coms[touch.j])
            + _wrench_columns(touch.i, parts, points[chosen], -edges, coms[touch.i])
        )
    return out


def _hinge_columns(
    obj: ArticulatedObject,
    joint: Joint,
    poses: np.ndarray,
    a: int,
    b: int,
    coms: list[np.ndarray],
    parts: int,
    p: ScoreParams,
) -> np.ndarray:
    origin, axis = _joint_axis(obj, joint, poses[a])
    parent_world = _world(obj.parts[a].vertices, poses[a])
    along = (parent_world - origin) @ axis
    points = origin + np.linspace(along.min(), along.max(), p.hinge_points)[:, None] * axis
    e1, e2 = _perpendicular(axis)
    # Every point carries the four perpendicular directions: the parent feels f, the child -f.
    forces = np.tile(np.stack([e1, -e1, e2, -e2]), (p.hinge_points, 1))
    at = np.repeat(points, 4, axis=0)
    out = np.zeros((6 * parts, len(forces)))
    out[6 * a : 6 * a + 3] = forces.T
    out[6 * a + 3 : 6 * a + 6] = np.cross(at - coms[a], forces).T
    out[6 * b : 6 * b + 3] = -forces.T
    out[6 * b + 3 : 6 * b + 6] = np.cross(at - coms[b], -forces).T
    return out


# --------------------------------------------------------------------------- Art
def _art(
    obj: ArticulatedObject,
    poses: np.ndarray,
    contacts: _Contacts,
    floor: float,
    joint_values: np.ndarray | None,
    joint_names: tuple[str, ...],
    p: ScoreParams,
) -> tuple[np.ndarray, np.ndarray]:
    revolute = [j for j in obj.joints if j.kind == "revolute"]
    if not revolute or joint_values is None or joint_values.shape[1] == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool)
    joint = revolute[0]  # the task's joint
    q = (
        joint_values[:, joint_names.index(joint.name)]
        if joint.name in joint_names
        else joint_values[:, 0]
    )
    names = obj.part_names
    parent, child = names.index(joint.parent), names.index(joint.child)
    moving = np.flatnonzero(np.abs(np.diff(q)) > p.moving_angle)
    verdicts = []
    for t in moving:
        direction = np.sign(q[t + 1] - q[t])
        origin, axis = _joint_axis(obj, joint, poses[t, parent])
        drive = {}
        for k, sign in ((parent, -direction), (child, direction)):
            world = _world(obj.parts[k].vertices, poses[t, k])
            radial = (world - origin) - np.outer((world - origin) @ axis, axis)
            lever = float(np.linalg.norm(radial, axis=1).mean())
            _, touch_points, touch_normals = contacts.at(k, int(t))
            points = [touch_points, world.mean(axis=0)[None]]
            forces = [-touch_normals, np.array([[0.0, 0.0, -1.0]])]
            chosen = _table_supports(world, floor, p, p.art_table_samples)
            if len(chosen):
                points.append(world[chosen])
                forces.append(np.tile([0.0, 0.0, 1.0], (len(chosen), 1)))
            torque = np.cross(np.concatenate(points) - origin, np.concatenate(forces)) @ axis
            drive[k] = max(0.0, float((sign * torque).max())) / max(lever, 1e-9)
        verdicts.append(drive[parent] > p.art_threshold and drive[child] > p.art_threshold)
    return moving, np.array(verdicts, dtype=bool)
