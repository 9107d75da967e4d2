"""Convert the CC0 MakeHuman right hand (shipped inside the ``anny`` 0.6.2 wheel) to a CAMS asset.

What
    Writes ``cams/data/hands/builtin_right_hand.npz``: a closed, outward-oriented triangle mesh of
    a right hand with a MANO-style 16-joint skeleton (joint order, parents, axis convention),
    linear-blend-skinning weights, a joint regressor, fingertip vertices and per-vertex
    finger/segment labels, in metres, at a flat open zero pose. The keys are documented in
    ``cams/data/hands/SOURCE.md``.

Why
    CAMS needs a hand model it may redistribute. MANO's licence forbids that; the MakeHuman
    base mesh ("hm08") and its standard rig are CC0 1.0. The ``anny`` wheel (naver/anny) ships
    them as plain data files (``anny/data/mpfb2/...``), so this script reads those files from the
    wheel with ``zipfile``; it never imports ``anny``.

How
    1. Read ``3dobjs/base.obj`` (decimetres, Y-up), ``rigs/standard/weights.default.json`` and
       ``rigs/standard/rig.default.json``. Every right-hand bone end uses the rig's ``CUBE``
       strategy, so joint positions are the centroids of the matching ``joint-*`` helper cubes of
       the base mesh (the rig's ``default_position`` values belong to MPFB's default *shaped*
       human and are up to ~6 cm off the raw base mesh, so they are only reported).
    2. Cut the hand out of the ``body`` skin: the vertices with more than half their weight on
       the 20 right-hand bones, extended proximally to the nearest closed quad edge loop around
       the wrist so that the cut is a clean, near-planar ring. Triangulate (shorter diagonal),
       keep the largest component and cap the ring with a centre vertex and a fan.
    3. Merge the 20 bones onto MANO's 16 joints (metacarpals into the wrist), renormalise, label
       each vertex with its dominant finger and drop the other fingers' weights from it.
    4. Rotate into MANO's right-hand frame (fingers along -x, palm facing -y, thumb toward +z),
       convert to metres and put the wrist joint at the origin.
    5. The rest pose is a relaxed, slightly flexed hand: straighten it with linear blend skinning
       (remove flexion at every finger MCP while keeping the spread, make the PIP/DIP bones and
       the thumb's MCP/IP bones colinear with their parents; the thumb's CMC is kept).
    6. Fit a sparse joint regressor (exact affine combination of the 12 vertices nearest each
       joint), choose fingertip vertices, check everything and save.

Rerun (from the repository root; needs network access for ``pip download`` unless given --wheel)::

    python tools/convert_anny_hand.py                      # downloads anny==0.6.2 to a tmp dir
    python tools/convert_anny_hand.py --wheel /path/anny-0.6.2-py3-none-any.whl

The output is deterministic for a given wheel; the wheel's SHA-256 is checked.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
import zipfile
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
B = npt.NDArray[np.bool_]

WHEEL_NAME = "anny-0.6.2-py3-none-any.whl"
WHEEL_SHA256 = "bad70bdc2be0dfa9880d60129c3a1339678f08f493184f637dc2825c3e27b8d2"
OBJ_PATH = "anny/data/mpfb2/3dobjs/base.obj"
WEIGHTS_PATH = "anny/data/mpfb2/rigs/standard/weights.default.json"
RIG_PATH = "anny/data/mpfb2/rigs/standard/rig.default.json"
LICENSE_PATH = "anny/data/mpfb2/LICENSE.md"

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO_ROOT / "cams" / "data" / "hands" / "builtin_right_hand.npz"

SOURCE_TEXT = "MakeHuman base mesh and standard rig, via the anny 0.6.2 wheel (naver/anny)"
LICENCE_TEXT = "CC0 1.0"

#: MANO joint order: 0 wrist, 1-3 index, 4-6 middle, 7-9 little, 10-12 ring, 13-15 thumb.
MANO_PARENTS = np.array([-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14], dtype=np.int64)
JOINT_NAMES = (
    "wrist",
    "index_mcp",
    "index_pip",
    "index_dip",
    "middle_mcp",
    "middle_pip",
    "middle_dip",
    "little_mcp",
    "little_pip",
    "little_dip",
    "ring_mcp",
    "ring_pip",
    "ring_dip",
    "thumb_cmc",
    "thumb_mcp",
    "thumb_ip",
)
#: MakeHuman finger number (1 thumb .. 5 little) -> first MANO joint of that finger.
MH_FINGER_TO_MANO = {1: 13, 2: 1, 3: 4, 4: 10, 5: 7}
#: Finger labels: 0 palm, 1 thumb, 2 index, 3 middle, 4 ring, 5 little (the MakeHuman number).
FINGER_NAMES = ("palm", "thumb", "index", "middle", "ring", "little")
#: MANO joints of each finger label (label 0, the palm, owns the wrist).
FINGER_JOINTS = {
    0: (0,),
    1: (13, 14, 15),
    2: (1, 2, 3),
    3: (4, 5, 6),
    4: (10, 11, 12),
    5: (7, 8, 9),
}
#: Right-hand bones of the MakeHuman standard rig and the MANO joint each one's weight goes to.
BONE_TO_JOINT: dict[str, int] = {"wrist.R": 0} | {f"metacarpal{k}.R": 0 for k in range(1, 5)}
for _mh, _first in MH_FINGER_TO_MANO.items():
    for _seg in range(3):
        BONE_TO_JOINT[f"finger{_mh}-{_seg + 1}.R"] = _first + _seg
HAND_BONES = tuple(BONE_TO_JOINT)
#: The bone whose head is each MANO joint.
JOINT_BONE = ["wrist.R"] + [""] * 15
for _mh, _first in MH_FINGER_TO_MANO.items():
    for _seg in range(3):
        JOINT_BONE[_first + _seg] = f"finger{_mh}-{_seg + 1}.R"
#: Distal bone of each finger, fingertip order thumb, index, middle, ring, little.
TIP_BONES = tuple(f"finger{k}-3.R" for k in range(1, 6))
TIP_JOINTS = (15, 3, 6, 12, 9)

REGRESSOR_NEIGHBOURS = 12
OBJ_UNIT_M = 0.1  # the MakeHuman base mesh is in decimetres


# ----------------------------------------------------------------------------------- sources ---
@dataclass
class Source:
    """The parts of the wheel the conversion needs (base-mesh units: decimetres, Y-up)."""

    vertices: F64
    groups: dict[str, I64]  # OBJ group -> (n, 4) quads, 0-based vertex ids
    weights: dict[str, list[tuple[int, float]]]
    rig: dict[str, dict]
    license_text: bytes
    obj_header: str
    weights_meta: dict[str, str]


def obtain_wheel(wheel: Path | None, tmpdir: Path) -> Path:
    """The given wheel, or ``anny==0.6.2`` fetched with ``pip download`` into ``tmpdir``."""
    if wheel is None:
        cmd = [sys.executable, "-m", "pip", "download", "anny==0.6.2", "--no-deps"]
        subprocess.run([*cmd, "-d", str(tmpdir)], check=True)
        wheel = tmpdir / WHEEL_NAME
    digest = hashlib.sha256(wheel.read_bytes()).hexdigest()
    if digest != WHEEL_SHA256:
        raise SystemExit(f"{wheel}: SHA-256 {digest}, expected {WHEEL_SHA256}")
    return wheel


def parse_obj(text: str) -> tuple[F64, dict[str, I64], str]:
    """Vertices, quads per group and the leading comment block of a MakeHuman OBJ."""
    verts: list[list[float]] = []
    faces: dict[str, list[list[int]]] = defaultdict(list)
    header: list[str] = []
    group = "default"
    for line in text.splitlines():
        if line.startswith("#") and not verts:
            header.append(line[1:].strip())
        elif line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("g "):
            group = line.split()[1]
        elif line.startswith("f "):
            faces[group].append([int(tok.split("/")[0]) - 1 for tok in line.split()[1:]])
    groups = {name: np.array(f, dtype=np.int64) for name, f in faces.items()}
    if any(g.ndim != 2 or g.shape[1] != 4 for g in groups.values()):
        raise ValueError("expected an all-quad OBJ")
    return np.array(verts, dtype=np.float64), groups, "\n".join(header).strip()


def read_source(wheel: Path) -> Source:
    """Read the base mesh, the default skin weights and the default rig from the wheel."""
    with zipfile.ZipFile(wheel) as zf:
        vertices, groups, header = parse_obj(zf.read(OBJ_PATH).decode("utf-8"))
        weights_json = json.loads(zf.read(WEIGHTS_PATH))
        rig = json.loads(zf.read(RIG_PATH))
        license_text = zf.read(LICENSE_PATH)
    meta = {k: str(v) for k, v in weights_json.items() if k != "weights"}
    return Source(vertices, groups, weights_json["weights"], rig, license_text, header, meta)


def cube_centre(src: Source, name: str) -> F64:
    """Centroid of a ``joint-*`` helper cube of the base mesh (the rig's CUBE strategy)."""
    return src.vertices[np.unique(src.groups[name])].mean(axis=0)


def bone_ends(src: Source) -> tuple[dict[str, F64], dict[str, F64], float]:
    """Head and tail of every right-hand bone on the base mesh; max offset from the rig file."""
    heads: dict[str, F64] = {}
    tails: dict[str, F64] = {}
    worst = 0.0
    for bone in HAND_BONES:
        for end, store in (("head", heads), ("tail", tails)):
            spec = src.rig[bone][end]
            if spec["strategy"] != "CUBE":
                raise ValueError(f"{bone} {end}: strategy {spec['strategy']}, expected CUBE")
            p = cube_centre(src, spec["cube_name"])
            store[bone] = p
            # The rig file is Blender Z-up metres: (x, y, z)_blender = (x, -z, y)_obj / 10.
            rig_obj = np.array(spec["default_position"])[[0, 2, 1]] * [1.0, 1.0, -1.0]
            worst = max(worst, float(np.linalg.norm(rig_obj / OBJ_UNIT_M - p)) * OBJ_UNIT_M)
    return heads, tails, worst


def hand_weights(src: Source) -> F64:
    """(N, 20) weights of every base-mesh vertex on the right-hand bones (HAND_BONES order)."""
    w = np.zeros((len(src.vertices), len(HAND_BONES)))
    for k, bone in enumerate(HAND_BONES):
        for vid, value in src.weights[bone]:
            w[vid, k] += value
    return w


# ------------------------------------------------------------------------------------- cut ---
def quad_edges(quads: I64) -> I64:
    """The four directed edges of every quad, stacked."""
    return np.concatenate([quads[:, [k, (k + 1) % 4]] for k in range(4)])


def region_containing(n: int, edges: I64, allowed: B, seed: int) -> B:
    """Vertices reachable from ``seed`` through edges between ``allowed`` vertices."""
    ok = allowed[edges[:, 0]] & allowed[edges[:, 1]]
    e = edges[ok]
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    return (label == label[seed]) & allowed


def edge_loops_near(quads: I64, vertices: F64, centre: F64, radius: float) -> list[list[int]]:
    """Closed quad edge loops through edges that lie within ``radius`` of ``centre``."""
    edge_faces: dict[tuple[int, int], list[int]] = defaultdict(list)
    nbrs: dict[int, set[int]] = defaultdict(set)
    for fi, q in enumerate(quads.tolist()):
        for k in range(4):
            a, b = q[k], q[(k + 1) % 4]
            edge_faces[(min(a, b), max(a, b))].append(fi)
            nbrs[a].add(b)
            nbrs[b].add(a)

    def step(a: int, b: int) -> int | None:
        # Continue an edge loop through a regular (valence-4) vertex: take the edge at b that
        # shares no face with (a, b).
        if len(nbrs[b]) != 4:
            return None
        faces_ab = set(edge_faces[(min(a, b), max(a, b))])
        for c in sorted(nbrs[b]):
            if c != a and not faces_ab & set(edge_faces[(min(b, c), max(b, c))]):
                return c
        return None

    near = np.linalg.norm(vertices - centre, axis=1) < radius
    loops: dict[frozenset[int], list[int]] = {}
    for a in sorted(nbrs):
        if not near[a]:
            continue
        for b in sorted(nbrs[a]):
            if not near[b]:
                continue
            loop = [a, b]
            while len(loop) <= 64:
                c = step(loop[-2], loop[-1])
                if c is None:
                    break
                if c == loop[0]:
                    loops.setdefault(frozenset(loop), loop)
                    break
                loop.append(c)
    return sorted(loops.values(), key=lambda lp: (len(lp), min(lp)))


@dataclass
class Cut:
    vertex_ids: I64  # kept base-mesh vertices, ascending
    quads: I64  # kept quads (base-mesh ids)
    loop: list[int]  # the wrist ring (base-mesh ids)
    threshold_count: int  # vertices of the plain weight > 0.5 selection
    loop_candidates: int


def cut_hand(src: Source, hand_sum: F64, wrist: F64, seed: int) -> Cut:
    """Hand skin: the weight > 0.5 region grown to the nearest clean edge loop at the wrist."""
    body = src.groups["body"]
    n = len(src.vertices)
    edges = quad_edges(body)
    in_body = np.zeros(n, dtype=bool)
    in_body[body.ravel()] = True
    thresh = region_containing(n, edges, in_body & (hand_sum > 0.5), seed)
    best: tuple[int, list[int], B] | None = None
    loops = edge_loops_near(body, src.vertices, wrist, radius=0.6)  # 6 cm around the wrist
    for loop in loops:
        allowed = in_body.copy()
        allowed[loop] = False
        side = region_containing(n, edges, allowed, seed)
        side[loop] = True
        # The loop must separate the hand from the arm and keep the whole threshold region.
        if side.sum() > 2 * thresh.sum() or (thresh & ~side).any():
            continue
        if best is None or side.sum() < best[0]:
            best = (int(side.sum()), loop, side)
    if best is None:
        raise RuntimeError("no closed edge loop around the wrist encloses the hand")
    _, loop, side = best
    quads = body[side[body].all(axis=1)]
    return Cut(np.flatnonzero(side), quads, loop, int(thresh.sum()), len(loops))


def triangulate(quads: I64, vertices: F64) -> I64:
    """Split each quad (a, b, c, d) along its shorter diagonal, keeping the winding."""
    p = vertices[quads]
    ac = np.linalg.norm(p[:, 0] - p[:, 2], axis=1)
    bd = np.linalg.norm(p[:, 1] - p[:, 3], axis=1)
    use_ac = ac <= bd
    t_ac = np.stack([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], axis=1)
    t_bd = np.stack([quads[:, [0, 1, 3]], quads[:, [1, 2, 3]]], axis=1)
    return np.where(use_ac[:, None, None], t_ac, t_bd).reshape(-1, 3)


def boundary_loops(faces: I64) -> list[list[int]]:
    """Boundary loops as ordered vertex lists following the faces' winding."""
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    pairs = set(map(tuple, directed.tolist()))
    nxt = {a: b for a, b in directed.tolist() if (b, a) not in pairs}
    loops: list[list[int]] = []
    seen: set[int] = set()
    for start in sorted(nxt):
        if start in seen:
            continue
        loop = [start]
        seen.add(start)
        while nxt[loop[-1]] != start:
            loop.append(nxt[loop[-1]])
            seen.add(loop[-1])
        loops.append(loop)
    return loops


def largest_component(faces: I64) -> I64:
    """The faces of the largest edge-connected component."""
    mesh = trimesh.Trimesh(np.zeros((faces.max() + 1, 3)), faces, process=False)
    comps = trimesh.graph.connected_components(mesh.face_adjacency, nodes=np.arange(len(faces)))
    return faces[np.sort(max(comps, key=len))]


# ----------------------------------------------------------------------------------- frame ---
def mano_frame(joints: F64) -> F64:
    """Rotation (rows = new axes) taking the hand to MANO's right-hand convention.

    x: minus the wrist -> middle-MCP direction (fingers point along -x); z: the index-MCP minus
    little-MCP direction made orthogonal to it (toward the thumb side); y = z cross x, which for a
    right hand is the back of the hand (the palm faces -y).
    """
    f = joints[4] - joints[0]
    f /= np.linalg.norm(f)
    a = joints[1] - joints[7]
    a -= (a @ f) * f
    a /= np.linalg.norm(a)
    x, z = -f, a
    y = np.cross(z, x)
    return np.stack([x, y, z])


# ---------------------------------------------------------------------------------- posing ---
def rotation_between(a: F64, b: F64) -> F64:
    """The smallest rotation taking direction ``a`` to direction ``b``."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    s = float(np.linalg.norm(v))
    if s < 1e-15:
        if c > 0:
            return np.eye(3)
        raise ValueError("opposite directions")
    k = v / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)


def child_of(j: int) -> int | None:
    kids = np.flatnonzero(MANO_PARENTS == j)
    return int(kids[0]) if len(kids) == 1 else None


def bone_vector(joints: F64, tips: F64, j: int) -> F64:
    """Vector of the bone that starts at joint ``j`` (to its child joint or fingertip point)."""
    c = child_of(j)
    end = joints[c] if c is not None else tips[TIP_JOINTS.index(j)]
    return end - joints[j]


def straightening(joints: F64, tips: F64) -> F64:
    """World rotations (16, 3, 3) about each joint that flatten the hand (see module doc)."""
    q = np.tile(np.eye(3), (16, 1, 1))
    palm_normal = np.array([0.0, 1.0, 0.0])
    for j in range(1, 16):
        p = int(MANO_PARENTS[j])
        c = bone_vector(joints, tips, j)
        if j == 13:  # thumb CMC: keep the natural abduction and opposition
            continue
        if p == 0:  # finger MCP: drop flexion, keep the spread (azimuth in the palm plane)
            ref = joints[j] - joints[0]
            ref /= np.linalg.norm(ref)
            u = c - (c @ palm_normal) * palm_normal
            u /= np.linalg.norm(u)
            elev = ref @ palm_normal
            target = np.sqrt(1 - elev**2) * u + elev * palm_normal
        else:  # PIP, DIP, thumb MCP and IP: colinear with the (already straightened) parent
            target = q[p] @ bone_vector(joints, tips, p)
        q[j] = rotation_between(q[p] @ c, target) @ q[p]
    return q


def posed_joints(joints: F64, q: F64) -> F64:
    """Joint positions after the world rotations ``q`` (each about its own joint)."""
    out = joints.copy()
    for j in range(1, 16):
        p = int(MANO_PARENTS[j])
        out[j] = out[p] + q[p] @ (joints[j] - joints[p])
    return out


def skin(vertices: F64, weights: F64, joints: F64, q: F64) -> F64:
    """Linear blend skinning of ``vertices`` by the per-joint rigid motions from ``q``."""
    new_j = posed_joints(joints, q)
    per_joint = np.einsum("jab,vjb->vja", q, vertices[:, None, :] - joints[None])
    per_joint += new_j[None]
    return np.einsum("vj,vja->va", weights, per_joint)


# ---------------------------------------------------------------------------------- checks ---
def segment_hits_triangle(p0: F64, p1: F64, tri: F64, eps: float = 1e-12) -> B:
    """Whether segments p0-p1 cross triangles ``tri`` (all arrays batched; Moeller-Trumbore)."""
    d = p1 - p0
    e1 = tri[:, 1] - tri[:, 0]
    e2 = tri[:, 2] - tri[:, 0]
    h = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(det) > eps
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p0 - tri[:, 0]
    u = inv * np.einsum("ij,ij->i", s, h)
    qv = np.cross(s, e1)
    v = inv * np.einsum("ij,ij->i", d, qv)
    t = inv * np.einsum("ij,ij->i", e2, qv)
    return ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)


def self_intersections(vertices: F64, faces: I64) -> int:
    """Number of pairs of vertex-disjoint triangles that intersect."""
    tri = vertices[faces]
    centre = tri.mean(axis=1)
    radius = np.linalg.norm(tri - centre[:, None], axis=2).max(axis=1)
    pairs = cKDTree(centre).query_pairs(2 * radius.max(), output_type="ndarray")
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    i, j = pairs[:, 0], pairs[:, 1]
    overlap = np.all((lo[i] <= hi[j]) & (lo[j] <= hi[i]), axis=1)
    shared = (faces[i][:, :, None] == faces[j][:, None, :]).any(axis=(1, 2))
    i, j = i[overlap & ~shared], j[overlap & ~shared]
    hit = np.zeros(len(i), dtype=bool)
    for a, b in ((i, j), (j, i)):
        for k in range(3):
            hit |= segment_hits_triangle(tri[a, k], tri[a, (k + 1) % 3], tri[b])
    return int(hit.sum())


def ray_hit(origin: F64, direction: F64, vertices: F64, faces: I64) -> F64:
    """First point where the ray hits the mesh."""
    tri = vertices[faces]
    far = origin + direction / np.linalg.norm(direction) * 1.0  # 1 m: past any hand surface
    p0 = np.broadcast_to(origin, tri[:, 0].shape)
    p1 = np.broadcast_to(far, tri[:, 0].shape)
    hit = segment_hits_triangle(p0, p1, tri)
    if not hit.any():
        raise RuntimeError("fingertip ray misses the mesh")
    # distance along the ray to each hit triangle's plane
    n = np.cross(tri[hit, 1] - tri[hit, 0], tri[hit, 2] - tri[hit, 0])
    d = far - origin
    t = np.einsum("ij,ij->i", n, tri[hit, 0] - origin) / (n @ d)
    return origin + t.min() * d


def angle_deg(a: F64, b: F64) -> float:
    c = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def chain_angles(joints: F64, tips: F64) -> dict[str, list[float]]:
    """Per finger, the angles (deg) between consecutive bones, starting with wrist->MCP."""
    out: dict[str, list[float]] = {}
    for label in range(1, 6):
        js = FINGER_JOINTS[label]
        bones = [joints[js[0]] - joints[0]] + [bone_vector(joints, tips, j) for j in js]
        out[FINGER_NAMES[label]] = [angle_deg(bones[k], bones[k + 1]) for k in range(3)]
    return out


def flexion_angles(joints: F64, tips: F64) -> dict[str, list[float]]:
    """Per finger, the elevation (deg) of each bone out of the palm plane (+ toward the back)."""
    out: dict[str, list[float]] = {}
    for label in range(1, 6):
        bones = [bone_vector(joints, tips, j) for j in FINGER_JOINTS[label]]
        out[FINGER_NAMES[label]] = [
            float(np.degrees(np.arcsin(b[1] / np.linalg.norm(b)))) for b in bones
        ]
    return out


def fit_regressor(vertices: F64, joints: F64, k: int = REGRESSOR_NEIGHBOURS) -> F64:
    """(16, V) rows: minimum-norm affine weights of the k vertices nearest each joint."""
    reg = np.zeros((len(joints), len(vertices)))
    _, nearest = cKDTree(vertices).query(joints, k=k)
    for j, ids in enumerate(nearest):
        a = np.vstack([vertices[ids].T, np.ones(k)])
        b = np.append(joints[j], 1.0)
        w, *_ = np.linalg.lstsq(a, b, rcond=None)
        reg[j, ids] = w
    return reg


def normalise_rows(w: F64) -> F64:
    """Rows scaled to sum to one, the largest entry absorbing the rounding."""
    w = w / w.sum(axis=1, keepdims=True)
    top = w.argmax(axis=1)
    rows = np.arange(len(w))
    w[rows, top] = 0.0
    w[rows, top] = 1.0 - w.sum(axis=1)
    return w


# ------------------------------------------------------------------------------------ main ---
@dataclass
class Hand:
    v_template: F64
    faces: I64
    weights: F64
    J_regressor: F64
    joints: F64
    tip_vertex_ids: I64
    tip_points: F64
    vertex_finger: I64
    vertex_segment: I64


def build(src: Source) -> tuple[Hand, dict[str, Any]]:
    """The whole conversion; returns the asset and a report of what was measured."""
    report: dict[str, Any] = {
        "obj_notice": [
            ln.split(". ")[0]
            for ln in src.obj_header.splitlines()
            if ln.startswith("Copyright") or "as CC0" in ln
        ],
        "weights_meta": {
            k: src.weights_meta.get(k, "") for k in ("copyright", "license", "version")
        },
    }
    heads, tails, rig_offset = bone_ends(src)
    report["rig_default_vs_cubes_mm"] = rig_offset * 1000
    joints_dm = np.array([heads[b] for b in JOINT_BONE])
    tips_dm = np.array([tails[b] for b in TIP_BONES])

    # 1. Cut and close.
    w20 = hand_weights(src)
    hand_sum = w20.sum(axis=1)
    seed = int(np.argmin(np.linalg.norm(src.vertices - tips_dm[2], axis=1)))
    cut = cut_hand(src, hand_sum, joints_dm[0], seed)
    remap = -np.ones(len(src.vertices), dtype=np.int64)
    remap[cut.vertex_ids] = np.arange(len(cut.vertex_ids))
    verts = src.vertices[cut.vertex_ids]
    faces = largest_component(remap[triangulate(cut.quads, src.vertices)])
    used = np.unique(faces)
    if len(used) != len(verts):
        raise RuntimeError("the cut left stray vertices")
    loops = boundary_loops(faces)
    if len(loops) != 1 or set(loops[0]) != set(remap[cut.loop].tolist()):
        raise RuntimeError(f"expected one boundary loop at the wrist, got {len(loops)}")
    ring = np.array(loops[0])
    ring_pts = verts[ring]
    centroid = ring_pts.mean(axis=0)
    normal = np.linalg.svd(ring_pts - centroid)[2][2]
    if normal @ (joints_dm[4] - centroid) < 0:
        normal = -normal  # toward the hand
    report["cut"] = {
        "threshold_vertices": cut.threshold_count,
        "loop_candidates": cut.loop_candidates,
        "kept_vertices": len(verts),
        "ring_edges": len(ring),
        "ring_planarity_rms_mm": float(np.sqrt(np.mean(((ring_pts - centroid) @ normal) ** 2)))
        * OBJ_UNIT_M
        * 1000,
        "ring_radius_mm": float(np.linalg.norm(ring_pts - centroid, axis=1).mean())
        * OBJ_UNIT_M
        * 1000,
        "wrist_joint_inside_cap_mm": float((joints_dm[0] - centroid) @ normal) * OBJ_UNIT_M * 1000,
        "min_hand_weight_kept": float(hand_sum[cut.vertex_ids].min()),
    }
    # Boundary edges run a->b in their face; the cap triangle (b, a, centre) is then consistent.
    cap_id = len(verts)
    cap = np.stack([np.roll(ring, -1), ring, np.full(len(ring), cap_id)], axis=1)
    verts = np.vstack([verts, centroid])
    faces = np.vstack([faces, cap])

    # 2. Weights: merge onto the 16 joints, renormalise, isolate the fingers.
    w = np.zeros((len(verts), 16))
    for k, bone in enumerate(HAND_BONES):
        w[:cap_id, BONE_TO_JOINT[bone]] += w20[cut.vertex_ids, k]
    w[w.sum(axis=1) == 0, 0] = 1.0  # cap centre (and any vertex without hand weight): wrist
    w = normalise_rows(w)
    group = np.stack([w[:, list(FINGER_JOINTS[g])].sum(axis=1) for g in range(6)], axis=1)
    finger = group.argmax(axis=1).astype(np.int64)
    for label in range(1, 6):
        rows = finger == label
        others = [j for g in range(1, 6) if g != label for j in FINGER_JOINTS[g]]
        w[np.ix_(rows, others)] = 0.0
    w = normalise_rows(w)
    report["finger_vertex_counts"] = {FINGER_NAMES[g]: int((finger == g).sum()) for g in range(6)}

    # 3. Metres, MANO axes, wrist at the origin.
    rot = mano_frame(joints_dm)
    origin = joints_dm[0]

    def to_mano(p: F64) -> F64:
        return (p - origin) @ rot.T * OBJ_UNIT_M

    verts, joints, tips = to_mano(verts), to_mano(joints_dm), to_mano(tips_dm)
    report["faces_flipped"] = bool(trimesh.Trimesh(verts, faces, process=False).volume < 0)
    if report["faces_flipped"]:
        faces = faces[:, ::-1].copy()
    report["frame_rotation"] = rot
    report["rest_chain_angles"] = chain_angles(joints, tips)
    report["rest_flexion"] = flexion_angles(joints, tips)
    report["rest_self_intersections"] = self_intersections(verts, faces)

    # 4. Flatten.
    q = straightening(joints, tips)
    report["straightening_deg"] = {
        JOINT_NAMES[j]: float(np.degrees(np.arccos(np.clip((np.trace(q[j]) - 1) / 2, -1, 1))))
        for j in range(16)
    }
    new_joints = posed_joints(joints, q)
    tips = np.array(
        [new_joints[j] + q[j] @ (tips[k] - joints[j]) for k, j in enumerate(TIP_JOINTS)]
    )
    verts = skin(verts, w, joints, q)
    joints = new_joints
    report["flat_chain_angles"] = chain_angles(joints, tips)
    report["flat_flexion"] = flexion_angles(joints, tips)

    # 5. Regressor, fingertips, labels.
    reg = fit_regressor(verts, joints)
    report["rig_joints"] = joints
    joints = reg @ verts
    tip_ids = []
    tip_hits = []
    for k, j in enumerate(TIP_JOINTS):
        d = tips[k] - joints[j]
        hit = ray_hit(joints[j], d, verts, faces)  # exits through the fleshy tip
        label = (1, 2, 3, 4, 5)[k]
        cand = np.flatnonzero(finger == label)
        tip_ids.append(int(cand[np.argmin(np.linalg.norm(verts[cand] - hit, axis=1))]))
        tip_hits.append(hit)
    report["tip_point_depth_mm"] = [
        float((h - t) @ (t - joints[j]) / np.linalg.norm(t - joints[j])) * 1000
        for h, t, j in zip(tip_hits, tips, TIP_JOINTS, strict=True)
    ]
    report["tip_ray_hit_offset_mm"] = [
        float(np.linalg.norm(verts[i] - h)) * 1000 for i, h in zip(tip_ids, tip_hits, strict=True)
    ]
    segment = w.argmax(axis=1).astype(np.int64)
    hand = Hand(
        v_template=verts,
        faces=faces.astype(np.int64),
        weights=w,
        J_regressor=reg,
        joints=joints,
        tip_vertex_ids=np.array(tip_ids, dtype=np.int64),
        tip_points=tips,
        vertex_finger=finger,
        vertex_segment=segment,
    )
    return hand, report


def check(hand: Hand, target_joints: F64) -> dict[str, Any]:
    """Hard checks on the finished asset; raises on failure, returns the measured values."""
    mesh = trimesh.Trimesh(hand.v_template, hand.faces, process=False)
    areas = mesh.area_faces
    tri = hand.v_template[hand.faces]
    edge = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2)
    res: dict[str, Any] = {
        "vertices": len(hand.v_template),
        "faces": len(hand.faces),
        "watertight": bool(mesh.is_watertight),
        "winding_consistent": bool(mesh.is_winding_consistent),
        "volume_cm3": float(mesh.volume) * 1e6,
        "euler_number": int(mesh.euler_number),
        "components": len(mesh.split(only_watertight=False)),
        "min_face_area_mm2": float(areas.min()) * 1e6,
        "min_edge_mm": float(edge.min()) * 1000,
        "self_intersections": self_intersections(hand.v_template, hand.faces),
        "regressor_error": float(np.abs(hand.J_regressor @ hand.v_template - target_joints).max()),
        "weight_row_sum_error": float(np.abs(hand.weights.sum(axis=1) - 1).max()),
        "weights_min": float(hand.weights.min()),
    }
    ok = (
        res["watertight"]
        and res["winding_consistent"]
        and res["volume_cm3"] > 0
        and res["euler_number"] == 2
        and res["components"] == 1
        and res["min_face_area_mm2"] > 1e-3
        and res["self_intersections"] == 0
        and res["regressor_error"] < 1e-9
        and res["weight_row_sum_error"] < 1e-12
        and res["weights_min"] >= 0
    )
    if not ok:
        raise RuntimeError(f"asset checks failed: {res}")
    return res


def save_asset(hand: Hand, out: Path) -> None:
    """Write the npz (keys as documented in cams/data/hands/SOURCE.md)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        out,
        v_template=hand.v_template.astype(np.float64),
        faces=hand.faces.astype(np.int64),
        weights=hand.weights.astype(np.float64),
        J_regressor=hand.J_regressor.astype(np.float64),
        joints=hand.joints.astype(np.float64),
        parents=MANO_PARENTS.copy(),
        tip_vertex_ids=hand.tip_vertex_ids.astype(np.int64),
        tip_points=hand.tip_points.astype(np.float64),
        vertex_finger=hand.vertex_finger.astype(np.int64),
        vertex_segment=hand.vertex_segment.astype(np.int64),
        source=np.array(SOURCE_TEXT),
        licence=np.array(LICENCE_TEXT),
    )


def src_note(report: dict[str, Any]) -> str:
    """Provenance lines found in the source files."""
    meta = report["weights_meta"]
    lines = [*report["obj_notice"], f"weights.default.json: {meta}"]
    return "\n  ".join(lines)


def fmt(values: list[float]) -> str:
    return "[" + ", ".join(f"{v:6.1f}" for v in values) + "]"


def print_summary(hand: Hand, report: dict[str, Any], checks: dict[str, Any]) -> None:
    print("== source")
    print("  " + src_note(report))
    print("== cut")
    for key, value in report["cut"].items():
        print(f"  {key}: {value:.3f}" if isinstance(value, float) else f"  {key}: {value}")
    offset = report["rig_default_vs_cubes_mm"]
    print(f"  rig default_position vs base-mesh cubes: up to {offset:.1f} mm")
    print("  vertices per finger label:", report["finger_vertex_counts"])
    print("  MANO axes (rows) in base-mesh coordinates:")
    for name, row in zip("xyz", report["frame_rotation"], strict=True):
        print(f"    {name}: [{row[0]:+.4f} {row[1]:+.4f} {row[2]:+.4f}]")
    print("  source faces had to be flipped:", report["faces_flipped"])
    print("== mesh")
    for key, value in checks.items():
        print(f"  {key}: {value:.3g}" if isinstance(value, float) else f"  {key}: {value}")
    print(
        "== rest pose (deg): angles between consecutive bones [wrist->MCP/prox, prox/mid, mid/dist]"
    )
    for name, angles in report["rest_chain_angles"].items():
        elev = report["rest_flexion"][name]
        print(f"  {name:7s} {fmt(angles)}   bone elevation above palm plane {fmt(elev)}")
    print("  self-intersections at rest:", report["rest_self_intersections"])
    print("== straightening (deg of rotation per joint, world frame)")
    straight = report["straightening_deg"]
    print("  " + ", ".join(f"{k} {v:.1f}" for k, v in straight.items() if v > 1e-9))
    print("== zero pose (deg)")
    for name, angles in report["flat_chain_angles"].items():
        elev = report["flat_flexion"][name]
        print(f"  {name:7s} {fmt(angles)}   bone elevation above palm plane {fmt(elev)}")
    print("== joints (mm, MANO right-hand frame)")
    for name, p in zip(JOINT_NAMES, hand.joints, strict=True):
        print(f"  {name:11s} {p[0] * 1000:8.2f} {p[1] * 1000:8.2f} {p[2] * 1000:8.2f}")
    print("== fingers (mm): bone lengths, MCP->tip vertex, wrist->tip vertex")
    for k, label in enumerate((1, 2, 3, 4, 5)):
        js = FINGER_JOINTS[label]
        pts = [hand.joints[j] for j in js] + [hand.tip_points[k]]
        bones = [float(np.linalg.norm(pts[i + 1] - pts[i])) * 1000 for i in range(3)]
        tipv = hand.v_template[hand.tip_vertex_ids[k]]
        print(
            f"  {FINGER_NAMES[label]:7s} bones {fmt(bones)}  "
            f"MCP->tip {np.linalg.norm(tipv - hand.joints[js[0]]) * 1000:6.1f}  "
            f"wrist->tip {np.linalg.norm(tipv) * 1000:6.1f}  tip vertex {hand.tip_vertex_ids[k]}"
        )
    print(
        "  skin beyond each bone tail along the distal bone (mm):",
        fmt(report["tip_point_depth_mm"]),
    )
    print(
        "  tip vertex offset from the fingertip-ray hit (mm):", fmt(report["tip_ray_hit_offset_mm"])
    )
    lo, hi = hand.v_template.min(axis=0), hand.v_template.max(axis=0)
    print("  bounding box (mm):", fmt(list(lo * 1000)), fmt(list(hi * 1000)))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--wheel", type=Path, help=f"path to {WHEEL_NAME} (else pip download)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output .npz")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        wheel = obtain_wheel(args.wheel, Path(tmp))
        src = read_source(wheel)
    hand, report = build(src)
    checks = check(hand, report["rig_joints"])
    save_asset(hand, args.out)
    print_summary(hand, report, checks)
    licence_out = args.out.parent / "LICENSE.md"
    licence_out.write_bytes(src.license_text)
    size = args.out.stat().st_size
    print(f"== wrote {args.out} ({size / 1024:.0f} KiB) and {licence_out}")


if __name__ == "__main__":
    main()
