"""Signed distance: the CAMS engine and its peer libraries, timed in one run.

The CAMS engine is registered first (``cams_pseudonormal``, ``cams_winding``); every other
entry is a peer. The report ends with CAMS's speed ratio to each peer, class against class
(pseudo-normal vs pseudo-normal, winding vs winding; unsigned and ray-cast peers are
compared with CAMS's default pseudo-normal mode, which also gives the sign).

Every peer is ``fn(V, F, P, threads=ALL_THREADS, repeats=3) -> (distance, seconds)``:
``V`` float64 ``(n, 3)``, ``F`` int64 ``(m, 3)``, ``P`` float64 ``(k, 3)``; ``distance``
is a float64 array, signed NEGATIVE INSIDE (converted where a library uses +inside)
or unsigned for the "unsigned" class; ``seconds`` is the fastest of ``repeats``
timed query calls. Acceleration structures are built (and kernels compiled, lazy
builds triggered) before the timed region wherever the library allows it; the
exceptions are noted at each peer.

Sign classes (``SIGN_CLASS``, also each function's ``sign_class`` attribute):
"pseudonormal" (angle-weighted pseudo-normal at the closest feature), "winding"
(generalised winding number), "raycast" (ray-crossing parity), "unsigned".

Thread control (``THREAD_CONTROL`` says it per peer). Where a library has no thread
knob, ``threads=1`` is obtained by restricting the CPU affinity of the calling thread
to one CPU for the timed call (``os.sched_setaffinity``, which threads spawned by
the call inherit), so any worker threads it starts share one core; ``threads`` equal
to ``ALL_THREADS`` runs it as it is. libigl's knob is the ``IGL_NUM_THREADS``
environment variable, which libigl reads once per process: the first libigl call of
a process fixes it, and asking for another count later raises ``RuntimeError``
(``__main__`` therefore runs every thread count in a fresh worker process).

Run ``python bench/bench_sdf.py`` for the points/s table (with the CPU time / wall time
of each timed call: the cores it kept busy), the distance error against libigl's
exact float64 distance, and the sign-agreement check.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import resource
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

try:  # run as a script (python bench/bench_sdf.py) or imported as bench.peers
    from . import meshes
except ImportError:
    import meshes  # type: ignore[no-redef]

Peer = Callable[..., tuple[np.ndarray, float]]

ALL_THREADS = len(os.sched_getaffinity(0))
TRIMESH_POINTS = 10_000  # trimesh is pure Python/numpy: only a strided subset is queried
SURFACE_EPS = 1e-4  # sign agreement is checked only farther than this from the surface

PEERS: dict[str, Peer] = {}  # installed peers only
SIGN_CLASS: dict[str, str] = {}  # every known peer, installed or not
THREAD_CONTROL: dict[str, str] = {}
MISSING: dict[str, str] = {}  # known peer -> module that is not installed

# CPU seconds (all threads of the process) of the best timed call of the last peer run,
# so that cpu / wall tells how many cores the call kept busy.
last_cpu_seconds = 0.0


def _register(name: str, sign_class: str, module: str, threads: str) -> Callable[[Peer], Peer]:
    def register(fn: Peer) -> Peer:
        fn.sign_class = sign_class  # type: ignore[attr-defined]
        SIGN_CLASS[name] = sign_class
        THREAD_CONTROL[name] = threads
        if importlib.util.find_spec(module) is None:
            MISSING[name] = module
        else:
            PEERS[name] = fn
        return fn

    return register


def _best_of(call: Callable[[], Any], repeats: int) -> tuple[Any, float]:
    """Run ``call`` ``repeats`` times; return its last result and the fastest wall time."""
    global last_cpu_seconds
    best, best_cpu, result = float("inf"), 0.0, None
    for _ in range(max(1, repeats)):
        cpu, wall = time.process_time(), time.perf_counter()
        result = call()
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        if wall < best:
            best, best_cpu = wall, cpu
    last_cpu_seconds = best_cpu
    return result, best


@contextmanager
def _cpus(threads: int) -> Iterator[None]:
    """Restrict the calling thread (and threads it spawns) to ``threads`` CPUs."""
    before = os.sched_getaffinity(0)
    if threads >= len(before):
        yield
        return
    os.sched_setaffinity(0, sorted(before)[: max(1, threads)])
    try:
        yield
    finally:
        os.sched_setaffinity(0, before)


def strided_subset(n: int, k: int) -> np.ndarray:
    """Indices of ``min(n, k)`` points spread over ``range(n)`` (queries are ordered)."""
    return np.linspace(0, n - 1, min(n, k)).round().astype(np.int64)


def _f32(a: np.ndarray, order: str = "C") -> np.ndarray:
    return np.asarray(a, dtype=np.float32, order=order)  # type: ignore[call-overload]


# --------------------------------------------------------------------------- cams
_CAMS_THREADS = "cams.geometry.set_num_threads (its rayon pool)"


def _cams(
    sign: str, V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int, repeats: int
) -> tuple[np.ndarray, float]:
    from cams.geometry import Mesh, set_num_threads

    set_num_threads(threads)
    mesh = Mesh(V, F)  # built once, outside the timed region (BVH, normals, winding tree)
    mesh.signed_distance(P[:1000], sign=sign)
    sd, seconds = _best_of(lambda: mesh.signed_distance(P, sign=sign), repeats)
    return sd.distance, seconds


@_register("cams_pseudonormal", "pseudonormal", "cams", _CAMS_THREADS)
def cams_pseudonormal(
    V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int = ALL_THREADS, repeats: int = 3
) -> tuple[np.ndarray, float]:
    """CAMS engine, ``sign="pseudonormal"`` (float64)."""
    return _cams("pseudonormal", V, F, P, threads, repeats)


@_register("cams_winding", "winding", "cams", _CAMS_THREADS)
def cams_winding(
    V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int = ALL_THREADS, repeats: int = 3
) -> tuple[np.ndarray, float]:
    """CAMS engine, ``sign="winding"`` (fast winding number, float64)."""
    return _cams("winding", V, F, P, threads, repeats)


# --------------------------------------------------------------------------- warp
# Warp's CPU backend runs a launch as one serial loop over the launch dimension
# (warp/_src/codegen.py: `for (task_index = 0; task_index < dim->size; ...)`), with no
# thread option; it also holds the GIL, so launching chunks from several Python
# threads does not overlap either (measured: no speed-up). Single-threaded, float32.
_WARP: dict[str, Any] = {}


def _warp() -> dict[str, Any]:
    if _WARP:
        return _WARP
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING  # no greeting or per-module compile lines
    wp.init()

    @wp.kernel
    def sign_normal(
        mesh: wp.uint64,
        points: wp.array(dtype=wp.vec3),  # type: ignore[valid-type]
        max_dist: float,
        out: wp.array(dtype=float),  # type: ignore[valid-type]
    ) -> None:
        tid = wp.tid()
        p = points[tid]
        q = wp.mesh_query_point_sign_normal(mesh, p, max_dist)
        if q.result:
            out[tid] = q.sign * wp.length(p - wp.mesh_eval_position(mesh, q.face, q.u, q.v))

    @wp.kernel
    def sign_winding(
        mesh: wp.uint64,
        points: wp.array(dtype=wp.vec3),  # type: ignore[valid-type]
        max_dist: float,
        out: wp.array(dtype=float),  # type: ignore[valid-type]
    ) -> None:
        tid = wp.tid()
        p = points[tid]
        q = wp.mesh_query_point_sign_winding_number(mesh, p, max_dist)
        if q.result:
            out[tid] = q.sign * wp.length(p - wp.mesh_eval_position(mesh, q.face, q.u, q.v))

    _WARP.update(wp=wp, normal=sign_normal, winding=sign_winding)
    return _WARP


def _warp_signed(
    kind: str, V: np.ndarray, F: np.ndarray, P: np.ndarray, repeats: int
) -> tuple[np.ndarray, float]:
    w = _warp()
    wp, kernel = w["wp"], w[kind]
    device = "cpu"
    mesh = wp.Mesh(
        points=wp.array(_f32(V), dtype=wp.vec3, device=device),
        indices=wp.array(np.asarray(F, dtype=np.int32).ravel(), dtype=wp.int32, device=device),
        support_winding_number=kind == "winding",
    )
    points = wp.array(_f32(P), dtype=wp.vec3, device=device)
    out = wp.zeros(len(P), dtype=float, device=device)
    max_dist = 1e6  # larger than any query's distance: never clips

    def run() -> None:
        wp.launch(
            kernel, dim=len(P), inputs=[mesh.id, points, max_dist], outputs=[out], device=device
        )
        wp.synchronize_device(device)

    # JIT-compile (or load from the kernel cache) before timing
    wp.launch(kernel, dim=1, inputs=[mesh.id, points, max_dist], outputs=[out], device=device)
    _, seconds = _best_of(run, repeats)
    return out.numpy().astype(np.float64), seconds  # warp's sign is already < 0 inside


_WARP_THREADS = "none: the CPU backend is serial; threads=1 pins to one CPU, no effect"


@_register("warp_normal", "pseudonormal", "warp", _WARP_THREADS)
def warp_normal(
    V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int = ALL_THREADS, repeats: int = 3
) -> tuple[np.ndarray, float]:
    """warp-lang on device "cpu", ``wp.mesh_query_point_sign_normal`` (pseudo-normal)."""
    with _cpus(threads):
        return _warp_signed("normal", V, F, P, repeats)


@_register("warp_winding", "winding", "warp", _WARP_THREADS)
def warp_winding(
    V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int = ALL_THREADS, repeats: int = 3
) -> tuple[np.ndarray, float]:
    """warp-lang on device "cpu", ``wp.mesh_query_point_sign_winding_number``."""
    with _cpus(threads):
        return _warp_signed("winding", V, F, P, repeats)


# --------------------------------------------------------------------------- fcpw
@_register(
    "fcpw_unsigned",
    "unsigned",
    "fcpw",
    "none: the batch query splits over std::thread::hardware_concurrency() threads; "
    "threads=1 pins them to one CPU",
)
def fcpw_unsigned(
    V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int = ALL_THREADS, repeats: int = 3
) -> tuple[np.ndarray, float]:
    """fcpw ``scene_3D.find_closest_points`` (SAH BVH, float32).

    The PyPI wheel is built without Enoki (no MBVH symbols), so ``vectorize=True``
    falls back to the scalar BVH.

    UNSIGNED only: fcpw's Python API has closest points and a separate ``contains``
    (ray parity) test, but no signed-distance query.
    """
    import fcpw

    scene = fcpw.scene_3D()
    scene.set_object_count(1)
    scene.set_object_vertices(_f32(V, "F"), 0)
    scene.set_object_triangles(np.asarray(F, dtype=np.int32, order="F"), 0)
    scene.build(fcpw.aggregate_type.bvh_surface_area, True)
    points = _f32(P, "F")
    radii2 = np.full(len(P), np.finfo(np.float32).max, dtype=np.float32)

    def run() -> Any:
        hits = fcpw.interaction_3D_list()
        scene.find_closest_points(points, radii2, hits)
        return hits

    with _cpus(threads):
        hits, seconds = _best_of(run, repeats)
    return np.fromiter((h.d for h in hits), dtype=np.float64, count=len(P)), seconds


# --------------------------------------------------------------------------- libigl
# libigl's igl::parallel_for uses std::threads, as many as igl::default_num_threads():
# IGL_NUM_THREADS if set, else std::thread::hardware_concurrency(); the value is
# cached on the first call in the process. OMP_NUM_THREADS has no effect on it.
_igl_threads: int | None = None
_IGL_THREADS = "IGL_NUM_THREADS, read once per process (set here before the first call)"


def _igl(threads: int) -> Any:
    global _igl_threads
    if _igl_threads is None:
        os.environ["IGL_NUM_THREADS"] = str(threads)
        _igl_threads = threads
    elif threads != _igl_threads:
        raise RuntimeError(
            f"libigl already runs with IGL_NUM_THREADS={_igl_threads} in this process "
            f"(it is read once); use a new process for threads={threads}"
        )
    import igl

    return igl


def _igl_signed(
    sign_type: str, V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int, repeats: int
) -> tuple[np.ndarray, float]:
    # NOT query-only: igl.signed_distance rebuilds its AABB tree (and the pseudo-normals
    # or the fast-winding-number expansion) on every call, and the Python binding
    # offers no way to keep them. The build is ~15-25 ms of the measured time (a
    # one-point call) for these ~10-16k-triangle meshes.
    igl = _igl(threads)
    kind = getattr(igl, f"SIGNED_DISTANCE_TYPE_{sign_type}")
    P, V, F = (
        np.ascontiguousarray(P),
        np.ascontiguousarray(V),
        np.ascontiguousarray(F, dtype=np.int64),
    )
    (s, _, closest, _), seconds = _best_of(
        lambda: igl.signed_distance(P, V, F, sign_type=kind), repeats
    )
    s = np.asarray(s, dtype=np.float64)  # libigl: negative inside
    if sign_type == "FAST_WINDING_NUMBER":
        # libigl returns (1 - 2|w|) * distance here: the winding number w is used as a
        # continuous factor, not just a sign (|s| is ~1% short of the distance even far
        # away). Keep its sign, take the magnitude from the closest point it returns.
        s = np.where(s < 0, -1.0, 1.0) * np.linalg.norm(P - np.asarray(closest), axis=1)
    return s, seconds


@_register("igl_pseudonormal", "pseudonormal", "igl", _IGL_THREADS)
def igl_pseudonormal(
    V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int = ALL_THREADS, repeats: int = 3
) -> tuple[np.ndarray, float]:
    """libigl ``signed_distance``, SIGNED_DISTANCE_TYPE_PSEUDONORMAL (float64)."""
    return _igl_signed("PSEUDONORMAL", V, F, P, threads, repeats)


@_register("igl_fwn", "winding", "igl", _IGL_THREADS)
def igl_fwn(
    V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int = ALL_THREADS, repeats: int = 3
) -> tuple[np.ndarray, float]:
    """libigl ``signed_distance``, SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER (float64)."""
    return _igl_signed("FAST_WINDING_NUMBER", V, F, P, threads, repeats)


@_register("igl_unsigned", "unsigned", "igl", _IGL_THREADS)
def igl_unsigned(
    V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int = ALL_THREADS, repeats: int = 3
) -> tuple[np.ndarray, float]:
    """libigl ``AABB.squared_distance`` on a prebuilt tree (query-only, float64)."""
    igl = _igl(threads)
    P, V, F = (
        np.ascontiguousarray(P),
        np.ascontiguousarray(V),
        np.ascontiguousarray(F, dtype=np.int64),
    )
    tree = igl.AABB()
    tree.init(V, F)
    (d2, *_), seconds = _best_of(lambda: tree.squared_distance(V, F, P), repeats)
    return np.sqrt(np.asarray(d2, dtype=np.float64)), seconds


# --------------------------------------------------------------------------- open3d
_O3D_THREADS = "nthreads argument of the query (1, or 0 = automatic for all threads)"


def _open3d(
    signed: bool, V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int, repeats: int
) -> tuple[np.ndarray, float]:
    import open3d as o3d

    nthreads = 0 if threads >= ALL_THREADS else threads
    scene = o3d.t.geometry.RaycastingScene(nthreads=nthreads)
    # from_numpy shares memory: keep the arrays referenced while the tensors are used
    v32, f32, p32 = _f32(V), np.asarray(F, dtype=np.uint32), _f32(P)
    tensor = o3d.core.Tensor.from_numpy
    scene.add_triangles(tensor(v32), tensor(f32))
    points = tensor(p32)
    query = scene.compute_signed_distance if signed else scene.compute_distance
    query(points[:1], nthreads=nthreads)  # the Embree BVH is committed lazily, on the first query
    d, seconds = _best_of(lambda: query(points, nthreads=nthreads), repeats)
    return d.numpy().astype(np.float64), seconds  # open3d: negative inside


@_register("open3d_signed", "raycast", "open3d", _O3D_THREADS)
def open3d_signed(
    V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int = ALL_THREADS, repeats: int = 3
) -> tuple[np.ndarray, float]:
    """open3d ``RaycastingScene.compute_signed_distance`` (Embree, float32, 1 ray parity)."""
    return _open3d(True, V, F, P, threads, repeats)


@_register("open3d_unsigned", "unsigned", "open3d", _O3D_THREADS)
def open3d_unsigned(
    V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int = ALL_THREADS, repeats: int = 3
) -> tuple[np.ndarray, float]:
    """open3d ``RaycastingScene.compute_distance`` (Embree, float32)."""
    return _open3d(False, V, F, P, threads, repeats)


# --------------------------------------------------------------------------- trimesh
@_register(
    "trimesh",
    "raycast",
    "trimesh",
    "none: Python/numpy (rtree), single-threaded; threads=1 pins to one CPU",
)
def trimesh_signed(
    V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int = ALL_THREADS, repeats: int = 1
) -> tuple[np.ndarray, float]:
    """``trimesh.proximity.signed_distance`` on ``strided_subset(len(P), TRIMESH_POINTS)``.

    Returns distances for that subset only (it is slow). The sign comes from
    ``mesh.contains`` (ray tests; Embree is not installed, so trimesh's numpy ray
    code is used). trimesh uses +inside; converted. The mesh's caches (rtree of
    triangles, ray intersector) are warmed on one point before timing.
    """
    import trimesh

    mesh = trimesh.Trimesh(V, F, process=False)
    points = np.ascontiguousarray(P[strided_subset(len(P), TRIMESH_POINTS)])
    trimesh.proximity.signed_distance(mesh, points[:1])
    with _cpus(threads):
        d, seconds = _best_of(lambda: trimesh.proximity.signed_distance(mesh, points), repeats)
    return -np.asarray(d, dtype=np.float64), seconds


trimesh_signed.max_points = TRIMESH_POINTS  # type: ignore[attr-defined]


# --------------------------------------------------------------------------- pysdf
@_register("pysdf", "raycast", "pysdf", "n_threads argument of SDF.calc")
def pysdf_signed(
    V: np.ndarray, F: np.ndarray, P: np.ndarray, threads: int = ALL_THREADS, repeats: int = 3
) -> tuple[np.ndarray, float]:
    """pysdf ``SDF(robust=True).calc`` (float32; +inside, converted).

    Sign by ray parity along axes of a random rotation drawn at construction (seeded
    from the clock, so not reproducible run to run). The distance is NOT exact: it is
    the minimum over the triangles around the nearest *vertex* (nanoflann KD-tree on
    vertices), so it overestimates where the closest triangle does not touch that
    vertex (on 025_mug ~2.4% of the queries are off by more than 10 um, up to 2 mm).
    """
    import pysdf

    sdf = pysdf.SDF(_f32(V), np.asarray(F, dtype=np.uint32), robust=True)
    points = _f32(P)
    sdf.calc(points[:1], n_threads=threads)
    d, seconds = _best_of(lambda: sdf.calc(points, n_threads=threads), repeats)
    return -np.asarray(d, dtype=np.float64).ravel(), seconds


# --------------------------------------------------------------------------- benchmark
def bench_meshes() -> dict[str, meshes.Mesh]:
    return {"torus": meshes.torus(), "025_mug": meshes.ycb("025_mug")}


def _torus_analytic(P: np.ndarray) -> np.ndarray:
    ring = np.hypot(P[:, 0], P[:, 1]) - meshes.TORUS_MAJOR_RADIUS
    return np.hypot(ring, P[:, 2]) - meshes.TORUS_MINOR_RADIUS


def _answered(d: np.ndarray, n: int) -> np.ndarray:
    """Indices into the ``n`` queries of the points a peer answered (all, or a subset)."""
    return np.arange(n) if len(d) == n else strided_subset(n, len(d))


def sign_report(
    P: np.ndarray,
    results: dict[str, np.ndarray],
    reference: np.ndarray,
    analytic: np.ndarray | None,
) -> dict[str, Any]:
    """Sign agreement of the signed peers for points farther than SURFACE_EPS.

    ``reference`` is the exact (float64) unsigned distance. The consensus is the
    majority inside/outside vote of the signed peers that answered every point; tied
    points (possible with an even number of voters) are counted and left out.
    """
    n = len(P)
    far = reference > SURFACE_EPS
    signed = {k: v for k, v in results.items() if SIGN_CLASS[k] != "unsigned"}
    full = [v < 0 for k, v in signed.items() if len(v) == n]
    report: dict[str, Any] = {"far_points": int(far.sum()), "peers": {}}
    if not full:
        return report
    votes = np.mean(full, axis=0)
    consensus = votes > 0.5
    unanimous = (votes == 0) | (votes == 1)
    report["all_agree_pct"] = 100.0 * float(unanimous[far].mean())
    report["tied"] = int((far & (votes == 0.5)).sum())
    decided = far & (votes != 0.5)
    for name, d in signed.items():
        idx = _answered(d, n)
        m = decided[idx]
        report["peers"][name] = {
            "agree_pct": 100.0 * float(((d < 0) == consensus[idx])[m].mean()),
            "disagree": int(((d < 0) != consensus[idx])[m].sum()),
            "points": int(m.sum()),
        }
    if analytic is not None:
        clear = decided & (np.abs(analytic) > 1e-3)  # the polygonal torus is within ~1.5e-4
        report["consensus_vs_analytic_pct"] = 100.0 * float(
            (consensus == (analytic < 0))[clear].mean()
        )
    return report


def worker(threads: int, n: int, names: list[str], repeats: int | None) -> list[dict[str, Any]]:
    """Run the peers on every benchmark mesh with ``threads``; JSON-able records."""
    records: list[dict[str, Any]] = []
    for mesh_name, (V, F) in bench_meshes().items():
        P = meshes.queries(V, F, n=n, seed=0)
        results: dict[str, np.ndarray] = {}
        for name in names:
            extra = {"repeats": repeats} if repeats else {}
            d, seconds = PEERS[name](V, F, P, threads=threads, **extra)
            results[name] = d
            records.append(
                {
                    "kind": "timing",
                    "mesh": mesh_name,
                    "peer": name,
                    "threads": threads,
                    "points": len(d),
                    "seconds": seconds,
                    "cpu_per_wall": last_cpu_seconds / seconds,
                }
            )
        reference = results.get("igl_unsigned")
        if reference is None:
            reference = igl_unsigned(V, F, P, threads=threads, repeats=1)[0]
        for name, d in results.items():
            idx = _answered(d, n)
            records.append(
                {
                    "kind": "error",
                    "mesh": mesh_name,
                    "peer": name,
                    "max_abs_err": float(np.max(np.abs(np.abs(d) - reference[idx]))),
                }
            )
        analytic = _torus_analytic(P) if mesh_name == "torus" else None
        records.append(
            {
                "kind": "signs",
                "mesh": mesh_name,
                "threads": threads,
                **sign_report(P, results, reference, analytic),
            }
        )
    return records


def _busy_cpu_seconds() -> float:
    """CPU seconds this machine has spent busy (all processes), from /proc/stat."""
    with open("/proc/stat") as f:
        user, nice, system, _idle, _iowait, irq, softirq, steal = map(
            int, f.readline().split()[1:9]
        )
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def _spawn_worker(
    threads: int, n: int, names: list[str], repeats: int | None
) -> list[dict[str, Any]]:
    """Run ``worker`` in a fresh process; also record how busy the rest of the machine was."""
    env = dict(os.environ, IGL_NUM_THREADS=str(threads), OMP_NUM_THREADS=str(threads))
    cmd = [
        sys.executable,
        __file__,
        "--worker",
        "--threads",
        str(threads),
        "--n",
        str(n),
        "--peers",
        ",".join(names),
        *(["--repeats", str(repeats)] if repeats else []),
    ]
    busy, wall = _busy_cpu_seconds(), time.perf_counter()
    ours = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = time.perf_counter() - wall
    ours_s = after.ru_utime + after.ru_stime - ours.ru_utime - ours.ru_stime
    others = max(0.0, _busy_cpu_seconds() - busy - ours_s) / (wall * ALL_THREADS)
    if done.returncode != 0:
        sys.stderr.write(done.stdout + done.stderr)
        raise SystemExit(f"worker for threads={threads} failed ({done.returncode})")
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    load = {"kind": "load", "threads": threads, "others": others, "seconds": wall}
    return [*json.loads(lines[-1][len("RESULT ") :]), load]


def _print_report(
    records: list[dict[str, Any]], names: list[str], thread_counts: list[int]
) -> None:
    timing = {(r["mesh"], r["peer"], r["threads"]): r for r in records if r["kind"] == "timing"}
    errors = {(r["mesh"], r["peer"]): r["max_abs_err"] for r in records if r["kind"] == "error"}
    mesh_names = list(dict.fromkeys(r["mesh"] for r in records if r["kind"] == "timing"))

    for r in records:
        if r["kind"] == "load":
            print(
                f"threads={r['threads']} worker: {r['seconds']:.0f} s; other processes kept "
                f"{100 * r['others']:.0f}% of the {ALL_THREADS} CPUs busy meanwhile"
            )
    cols = [(m, t) for m in mesh_names for t in thread_counts]
    print("\npoints/s, best of the repeats; after each, cpu/wall = cores kept busy")
    print(f"{'peer':18}{'class':14}" + "".join(f"{f'{m} {t}T':>18}" for m, t in cols))
    for name in names:
        cells = []
        for mesh, threads in cols:
            r = timing.get((mesh, name, threads))
            rate = f"{r['points'] / r['seconds']:,.0f} {r['cpu_per_wall']:.1f}x" if r else "-"
            cells.append(f"{rate:>18}")
        print(f"{name:18}{SIGN_CLASS[name]:14}" + "".join(cells))
    print("igl_pseudonormal and igl_fwn include their per-call tree build;")
    print(f"trimesh answers a strided subset of {TRIMESH_POINTS:,} points.")

    print("\nmax | |d| - exact unsigned distance (libigl AABB, float64) |  [m]")
    print(f"{'peer':18}" + "".join(f"{m:>14}" for m in mesh_names))
    for name in names:
        errs = [errors.get((m, name), float("nan")) for m in mesh_names]
        print(f"{name:18}" + "".join(f"{e:>14.2e}" for e in errs))

    print("\nCAMS speed ratio to each peer (CAMS points/s / peer points/s), same class:")
    print(f"{'peer':18}{'class':14}" + "".join(f"{f'{m} {t}T':>18}" for m, t in cols))
    for name in names:
        if name.startswith("cams_"):
            continue
        ours = "cams_winding" if SIGN_CLASS[name] == "winding" else "cams_pseudonormal"
        cells = []
        for mesh, threads in cols:
            a, b = timing.get((mesh, ours, threads)), timing.get((mesh, name, threads))
            ratio = (a["points"] / a["seconds"]) / (b["points"] / b["seconds"]) if a and b else None
            cells.append(f"{f'{ratio:.2f}x' if ratio else '-':>18}")
        print(f"{name:18}{SIGN_CLASS[name]:14}" + "".join(cells))

    last = thread_counts[-1]
    for r in records:
        if r["kind"] != "signs" or r["threads"] != last:
            continue
        far = f"{r['far_points']:,} points farther than {SURFACE_EPS:g} m from the surface"
        print(f"\nsign agreement on {r['mesh']} ({far}; threads={last})")
        if "all_agree_pct" in r:
            print(f"  all full-set signed peers agree: {r['all_agree_pct']:.3f}%")
            if r["tied"]:
                print(f"  {r['tied']} points with a tied vote are left out below")
        if "consensus_vs_analytic_pct" in r:
            pct = r["consensus_vs_analytic_pct"]
            print(f"  majority vs analytic torus (|sdf| > 1 mm): {pct:.3f}%")
        for name, p in r["peers"].items():
            against = f"{p['disagree']} of {p['points']:,} disagree with the majority"
            print(f"  {name:18}{p['agree_pct']:8.3f}%  ({against})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000, help="query points per mesh")
    parser.add_argument("--peers", default=",".join(PEERS), help="comma-separated peer names")
    parser.add_argument(
        "--threads", type=int, default=None, help="one thread count (default: 1 and all)"
    )
    parser.add_argument(
        "--repeats", type=int, default=None, help="timed calls per peer (default: 3, trimesh 1)"
    )
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    names = [p for p in args.peers.split(",") if p]
    unknown = [p for p in names if p not in PEERS]
    if unknown:
        parser.error(f"unknown or not installed peers: {unknown}; installed: {list(PEERS)}")

    if args.worker:
        records = worker(args.threads, args.n, names, args.repeats)
        print("RESULT " + json.dumps(records), flush=True)
        return

    thread_counts = [args.threads] if args.threads else sorted({1, ALL_THREADS})
    for name, module in MISSING.items():
        print(f"peer {name}: module {module!r} not installed, skipped")
    print(
        f"{len(names)} peers, {args.n:,} queries per mesh, thread counts {thread_counts} "
        f"(this machine: {ALL_THREADS} CPUs)"
    )
    for name in names:
        print(f"  {name:18}threads: {THREAD_CONTROL[name]}")
    records: list[dict[str, Any]] = []
    for threads in thread_counts:
        records += _spawn_worker(threads, args.n, names, args.repeats)
    _print_report(records, names, thread_counts)


if __name__ == "__main__":
    main()
