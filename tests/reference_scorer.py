"""A second scorer, written straight from the definitions in cams/metrics/physics.py with
numpy, scipy (nnls, Rotation) and trimesh (inside tests, point-triangle distances, proximity
for the part-on-part contacts): slow,
plain, and independent of the Rust engine. Used by the tests and bench/bench_score.py.
"""

import math

import numpy as np
import trimesh
from scipy.optimize import nnls
from scipy.spatial.transform import Rotation


def spread_supports(world: np.ndarray, floor: float, distance: float, count: int) -> list[int]:
    """Farthest-point choice of table vertices, one at a time over plain Python loops (each
    vertex's distance to the nearest one picked kept up to date as picks are added)."""
    low = [i for i in range(len(world)) if world[i, 2] < floor + distance]
    if len(low) <= count:
        return low
    points = [(float(world[i, 0]), float(world[i, 1])) for i in low]
    cx, cy = (float(v) for v in world[low, :2].mean(axis=0))
    ranks = range(len(low))
    first = max(ranks, key=lambda k: (math.hypot(points[k][0] - cx, points[k][1] - cy), -low[k]))
    picked = {first}
    nearest = [math.hypot(x - points[first][0], y - points[first][1]) for x, y in points]
    while len(picked) < count:
        new = max((k for k in ranks if k not in picked), key=lambda k: (nearest[k], -low[k]))
        picked.add(new)
        nx, ny = points[new]
        nearest = [
            min(d, math.hypot(x - nx, y - ny)) for d, (x, y) in zip(nearest, points, strict=True)
        ]
    return sorted(low[k] for k in picked)


def _closest(mesh: trimesh.Trimesh, points: np.ndarray):
    """Exact closest surface points (every triangle tried) and the face each lies on."""
    triangles = mesh.triangles
    best_d = np.full(len(points), np.inf)
    best_c = np.zeros_like(points)
    best_f = np.zeros(len(points), dtype=int)
    for i, p in enumerate(points):
        c = trimesh.triangles.closest_point(triangles, np.broadcast_to(p, (len(triangles), 3)))
        d = np.linalg.norm(c - p, axis=1)
        f = int(d.argmin())
        best_d[i], best_c[i], best_f[i] = d[f], c[f], f
    return best_c, best_d, best_f


def _normal_at(mesh: trimesh.Trimesh, point: np.ndarray, face: int) -> np.ndarray:
    """The outward normal at a closest point: the face's, or the angle-weighted vertex or
    edge normal when the point lies on a vertex or an edge."""
    tri = mesh.triangles[face]
    bary = trimesh.triangles.points_to_barycentric(tri[None], point[None])[0]
    corners = mesh.faces[face]
    on = bary > 1e-9
    if on.sum() == 3:
        return mesh.face_normals[face]
    if on.sum() == 1:
        return mesh.vertex_normals[corners[int(np.argmax(bary))]]
    a, b = corners[on]
    faces = [f for f in mesh.vertex_faces[a] if f >= 0 and b in mesh.faces[f]]
    n = mesh.face_normals[faces].sum(axis=0)
    return n / np.linalg.norm(n)


def contacts(part_vertices, part_faces, hand, pose, contact_distance):
    """Per frame: contact mask, depth, world contact points and outward normals."""
    mesh = trimesh.Trimesh(part_vertices, part_faces, process=False)
    frames, count = hand.shape[:2]
    mask = np.zeros((frames, count), dtype=bool)
    depth = np.zeros((frames, count))
    points = np.zeros((frames, count, 3))
    normals = np.zeros((frames, count, 3))
    lo, hi = mesh.bounds
    for t in range(frames):
        r, x = pose[t, :3, :3], pose[t, :3, 3]
        local = (hand[t] - x) @ r
        near = np.flatnonzero(
            np.all((local >= lo - contact_distance) & (local <= hi + contact_distance), axis=1)
        )
        if not len(near):
            continue
        closest, dist, face = _closest(mesh, local[near])
        inside = mesh.contains(local[near])
        signed = np.where(inside, -dist, dist)
        hit = signed <= contact_distance
        ids = near[hit]
        mask[t, ids] = True
        depth[t, ids] = np.maximum(-signed[hit], 0)
        points[t, ids] = closest[hit] @ r.T + x
        for i, c, f in zip(ids, closest[hit], face[hit], strict=True):
            normals[t, i] = r @ _normal_at(mesh, c, f)
    return mask, depth, points, normals


def part_contacts(obj, poses, joint, i, j, p):
    """Per frame: part i's vertices within part_contact_distance of part j's surface (either
    side), as (points, normals, thrust flags) in the world; near the joint's axis the normal is
    replaced by its component along the axis and the contact is a thrust."""
    mesh = trimesh.Trimesh(obj.parts[j].vertices, obj.parts[j].faces, process=False)
    names = obj.part_names
    lo, hi = mesh.bounds
    out = []
    for t in range(poses.shape[0]):
        r, x = poses[t, j, :3, :3], poses[t, j, :3, 3]
        world_i = obj.parts[i].vertices @ poses[t, i, :3, :3].T + poses[t, i, :3, 3]
        world_j = obj.parts[j].vertices @ r.T + x
        local = (world_i - x) @ r
        d = p.part_contact_distance
        near = np.flatnonzero(np.all((local >= lo - d) & (local <= hi + d), axis=1))
        frame = poses[t, names.index(joint.parent)] @ joint.origin
        origin, axis = frame[:3, 3], frame[:3, :3] @ joint.axis

        def radial(v, origin=origin, axis=axis):
            rel = v - origin
            return np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)

        lever = min(radial(world_i).mean(), radial(world_j).mean())
        points, normals, thrust = [], [], []
        if len(near):
            closest, dist, face = trimesh.proximity.closest_point(mesh, local[near])
            for c, f in zip(closest[dist <= d], face[dist <= d], strict=True):
                point, n = c @ r.T + x, r @ _normal_at(mesh, c, f)
                on_axis = radial(point[None])[0] <= p.part_contact_axis_clearance * lever
                points.append(point)
                normals.append((n @ axis) * axis if on_axis else n)
                thrust.append(on_axis)
        out.append((np.array(points).reshape(-1, 3), np.array(normals).reshape(-1, 3), thrust))
    return out


def pyramid(n, ref, mu):
    t1 = np.cross(n, ref)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    return [-n + mu * t1, -n - mu * t1, -n + mu * t2, -n - mu * t2]


def score(obj, hand, poses, joint_values, joint_names, p):
    """(pen_percent, mov per frame 1..T-2, art frame ids, art verdicts)."""
    parts = obj.parts
    frames, count = hand.shape[:2]
    found = [
        contacts(part.vertices, part.faces, hand, poses[:, k], p.contact_distance)
        for k, part in enumerate(parts)
    ]
    pen = 100.0 * sum((c[1] > p.penetration_depth).sum() for c in found) / (frames * count)

    def world(k, t):
        return parts[k].vertices @ poses[t, k, :3, :3].T + poses[t, k, :3, 3]

    floor = min(0.0, min(world(k, 0)[:, 2].min() for k in range(len(parts))))
    revolute = [j for j in obj.joints if j.kind == "revolute"]
    names = obj.part_names

    def axis_at(joint, t):
        frame = poses[t, names.index(joint.parent)] @ joint.origin
        return frame[:3, 3], frame[:3, :3] @ joint.axis

    resting = []  # ((i, j), per-frame contacts of part i on part j), parent on child first
    for joint in revolute:
        a, c = names.index(joint.parent), names.index(joint.child)
        for i, j in ((a, c), (c, a)):
            resting.append(((i, j), part_contacts(obj, poses, joint, i, j, p)))

    mov = []
    for t in range(1, frames - 1):
        rng = np.random.default_rng([p.seed, t])
        rows = 6 * len(parts)
        cols, b, scale, coms = [], np.zeros(rows), np.zeros(rows), []
        for k, part in enumerate(parts):
            m = len(part.vertices)
            c = [world(k, s).mean(axis=0) for s in (t - 1, t, t + 1)]
            coms.append(c[1])
            rel = part.vertices - part.vertices.mean(axis=0)
            inertia_body = np.eye(3) * (rel**2).sum() - rel.T @ rel
            rot = poses[t, k, :3, :3]
            inertia = rot @ inertia_body @ rot.T
            w1 = Rotation.from_matrix(poses[t + 1, k, :3, :3] @ rot.T).as_rotvec() * p.fps
            w0 = Rotation.from_matrix(rot @ poses[t - 1, k, :3, :3].T).as_rotvec() * p.fps
            wm = (w0 + w1) / 2
            b[6 * k : 6 * k + 3] = m * ((c[2] - 2 * c[1] + c[0]) * p.fps**2 + [0, 0, p.gravity])
            b[6 * k + 3 : 6 * k + 6] = inertia @ (w1 - w0) * p.fps + np.cross(wm, inertia @ wm)
            size = np.linalg.norm(rel, axis=1).mean()
            scale[6 * k : 6 * k + 3] = 1 / (m * p.gravity)
            scale[6 * k + 3 : 6 * k + 6] = 1 / (m * p.gravity * size)

        def column(k, point, force, rows=rows, coms=coms):
            col = np.zeros(rows)
            col[6 * k : 6 * k + 3] = force
            col[6 * k + 3 : 6 * k + 6] = np.cross(point - coms[k], force)
            return col

        hits = [np.flatnonzero(found[k][0][t]) for k in range(len(parts))]
        refs = rng.normal(size=(sum(len(h) for h in hits), 3))
        r = 0
        for k, ids in enumerate(hits):
            for i in ids:
                for f in pyramid(found[k][3][t, i], refs[r], p.friction):
                    cols.append(column(k, found[k][2][t, i], f))
                r += 1
        for k in range(len(parts)):
            w = world(k, t)
            for i in spread_supports(w, floor, p.table_distance, p.table_samples):
                for f in pyramid(np.array([0.0, 0, -1]), np.array([1.0, 0, 0]), p.friction):
                    cols.append(column(k, w[i], f))
        for (ti, tj), touches in resting:
            points, normals, thrust = touches[t]
            rest = [n for n, th in enumerate(thrust) if not th]
            axial = [n for n, th in enumerate(thrust) if th]
            for group in (rest, axial):
                if not group:
                    continue
                pick = np.sort(
                    rng.choice(group, size=min(p.part_contact_samples, len(group)), replace=False)
                )
                refs = rng.normal(size=(len(pick), 3)) if group is rest else None
                for m, n in enumerate(pick):
                    forces = (
                        pyramid(normals[n], refs[m], p.friction)
                        if refs is not None
                        else [-normals[n]]
                    )
                    for f in forces:
                        cols.append(column(tj, points[n], f) + column(ti, points[n], -f))
        for joint in revolute:
            a, c = names.index(joint.parent), names.index(joint.child)
            origin, axis = axis_at(joint, t)
            along = (world(a, t) - origin) @ axis
            helper = np.array([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.array([0, 1.0, 0])
            e1 = np.cross(axis, helper)
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(axis, e1)
            for s in np.linspace(along.min(), along.max(), p.hinge_points):
                point = origin + s * axis
                for f in (e1, -e1, e2, -e2):
                    cols.append(column(a, point, f) + column(c, point, -f))
        matrix = np.array(cols).T if cols else np.zeros((rows, 0))
        if matrix.shape[1]:
            _, residual = nnls(matrix * scale[:, None], b * scale)
        else:
            residual = np.linalg.norm(b * scale)
        mov.append(residual < p.residual_threshold)

    art_ids, art = [], []
    if revolute and joint_values is not None and joint_values.shape[1]:
        joint = revolute[0]
        q = joint_values[:, joint_names.index(joint.name)]
        pa, ch = names.index(joint.parent), names.index(joint.child)
        for t in range(frames - 1):
            if abs(q[t + 1] - q[t]) <= p.moving_angle:
                continue
            s = np.sign(q[t + 1] - q[t])
            origin, axis = axis_at(joint, t)
            drive = {}
            for k, sign in ((pa, -s), (ch, s)):
                w = world(k, t)
                radial = (w - origin) - np.outer((w - origin) @ axis, axis)
                lever = np.linalg.norm(radial, axis=1).mean()
                torques = [0.0]
                for i in np.flatnonzero(found[k][0][t]):
                    torques.append(
                        sign * np.cross(found[k][2][t, i] - origin, -found[k][3][t, i]) @ axis
                    )
                torques.append(sign * np.cross(w.mean(axis=0) - origin, [0, 0, -1.0]) @ axis)
                for i in spread_supports(w, floor, p.table_distance, p.art_table_samples):
                    torques.append(sign * np.cross(w[i] - origin, [0, 0, 1.0]) @ axis)
                drive[k] = max(torques) / lever
            art_ids.append(t)
            art.append(drive[pa] > p.art_threshold and drive[ch] > p.art_threshold)
    return pen, np.array(mov, dtype=bool), np.array(art_ids), np.array(art, dtype=bool)
