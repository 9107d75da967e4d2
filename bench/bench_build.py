"""Build time and memory of the CAMS engine's mesh structure and of its peers' structures.

For each torus size (``bench/meshes.py``), each structure is built in a fresh Python process
(so that one build's memory cannot hide in another's free lists), the structures interleaved,
``--repeats`` rounds (5: on a loaded 2-core machine the best of 3 still varied by 1.5x). The
table reports the fastest build and the smallest resident-set growth of the rounds, both per
triangle. What each structure is:

- ``cams``: ``cams._geom.Mesh(V, F)``: weld, normals, edge adjacency, BVH. Enough for the
  pseudo-normal sign, the closest point and contact queries.
- ``cams+winding``: the same, then the winding-number tree (which the engine builds on the
  first winding query); the time column is the sum of both builds.
- ``warp`` / ``warp+winding``: ``wp.Mesh`` on the CPU device (SAH BVH, float32), without and
  with ``support_winding_number``.
- ``fcpw``: ``scene.build(bvh_surface_area)`` (float32).
- ``igl``: ``igl.AABB().init(V, F)`` (float64; libigl's signed distance builds this tree).
- ``open3d``: ``RaycastingScene.add_triangles`` plus the first query, which commits Embree's BVH.

Inputs are converted to each library's dtype before the clock and the memory baseline start;
copies a library makes of them count as its structure. RSS is read from ``/proc/self/statm``.

``--baseline DIR`` adds ``cams (before)``: the engine found in ``DIR`` (a folder holding an older
build's ``cams`` package), built the same way, so before/after ratios come from the same run.

Run ``python bench/bench_build.py`` (sizes 100k and 1M; a few minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

try:  # run as a script (python bench/bench_build.py) or imported as bench.bench_build
    from . import meshes
except ImportError:
    import meshes  # type: ignore[no-redef]

STRUCTURES = ["cams", "cams+winding", "warp", "warp+winding", "fcpw", "igl", "open3d"]
REPO_ROOT = Path(__file__).resolve().parents[1]


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _builder(name: str, V: np.ndarray, F: np.ndarray) -> Any:
    """A no-argument function that builds structure ``name`` (imports and conversions done)."""
    if name.startswith("cams"):
        from cams import _geom

        winding = name.endswith("+winding")

        def build_cams() -> Any:
            mesh = _geom.Mesh(V, F)
            if winding:
                if hasattr(mesh, "prepare_winding"):
                    mesh.prepare_winding()
                else:  # an engine from before the lazy tree builds it in Mesh()
                    mesh.winding_number(V[:1])
            return mesh

        return build_cams
    if name.startswith("warp"):
        import warp as wp

        wp.config.log_level = wp.LOG_WARNING
        wp.config.quiet = True
        wp.init()
        points = np.ascontiguousarray(V, dtype=np.float32)
        indices = np.ascontiguousarray(F, dtype=np.int32).ravel()
        winding = name.endswith("+winding")

        def build_warp() -> Any:
            return wp.Mesh(
                points=wp.array(points, dtype=wp.vec3, device="cpu"),
                indices=wp.array(indices, dtype=wp.int32, device="cpu"),
                support_winding_number=winding,
            )

        return build_warp
    if name == "fcpw":
        import fcpw

        v32 = np.asarray(V, dtype=np.float32, order="F")
        f32 = np.asarray(F, dtype=np.int32, order="F")

        def build_fcpw() -> Any:
            scene = fcpw.scene_3D()
            scene.set_object_count(1)
            scene.set_object_vertices(v32, 0)
            scene.set_object_triangles(f32, 0)
            scene.build(fcpw.aggregate_type.bvh_surface_area, True)
            return scene

        return build_fcpw
    if name == "igl":
        import igl

        v64, f64 = np.ascontiguousarray(V), np.ascontiguousarray(F, dtype=np.int64)

        def build_igl() -> Any:
            tree = igl.AABB()
            tree.init(v64, f64)
            return tree

        return build_igl
    if name == "open3d":
        import open3d as o3d

        v32 = np.ascontiguousarray(V, dtype=np.float32)
        f32 = np.ascontiguousarray(F, dtype=np.uint32)
        probe = o3d.core.Tensor(np.zeros((1, 3), dtype=np.float32))

        def build_open3d() -> Any:
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(o3d.core.Tensor.from_numpy(v32), o3d.core.Tensor.from_numpy(f32))
            scene.compute_distance(probe)  # Embree commits its BVH on the first query
            return scene, v32, f32

        return build_open3d
    raise SystemExit(f"unknown structure {name!r}")


def worker(name: str, n: int) -> dict[str, Any]:
    """Build ``name`` over an ``n``-triangle torus once; time and RSS growth."""
    V, F = meshes.torus(n)
    build = _builder(name, V, F)
    if name.startswith("cams"):
        from cams import _geom

        _geom.Mesh(*meshes.torus(100))  # load and warm the extension
    gc.collect()
    before = _rss_bytes()
    start = time.perf_counter()
    structure = build()
    seconds = time.perf_counter() - start
    gc.collect()
    grown = _rss_bytes() - before
    record: dict[str, Any] = {"faces": len(F), "seconds": seconds, "rss_bytes": grown}
    if name.startswith("cams") and hasattr(structure, "heap_bytes"):
        record["heap_bytes"] = structure.heap_bytes
    return record


def _run(name: str, n: int, pythonpath: str) -> dict[str, Any]:
    env = dict(os.environ, PYTHONPATH=pythonpath, OMP_NUM_THREADS="1")
    cmd = [sys.executable, __file__, "--worker", name, "--n", str(n)]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=REPO_ROOT)
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    if done.returncode != 0 or not lines:
        sys.stderr.write(done.stdout + done.stderr)
        raise SystemExit(f"{name} at {n:,} triangles failed ({done.returncode})")
    return json.loads(lines[-1][len("RESULT ") :])


def _installed(name: str) -> bool:
    import importlib.util

    module = {"warp": "warp", "fcpw": "fcpw", "igl": "igl", "open3d": "open3d"}
    key = name.split("+")[0]
    return key == "cams" or importlib.util.find_spec(module[key]) is not None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="100000,1000000", help="torus triangle counts")
    parser.add_argument("--repeats", type=int, default=5, help="rounds (best of them is kept)")
    parser.add_argument("--structures", default=",".join(STRUCTURES))
    parser.add_argument("--baseline", default=None, help="folder with an older cams package")
    parser.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--n", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print("RESULT " + json.dumps(worker(args.worker, args.n)), flush=True)
        return

    ours = os.pathsep.join([str(REPO_ROOT), os.environ.get("PYTHONPATH", "")])
    runs = [(s, s, ours) for s in args.structures.split(",") if _installed(s)]
    if args.baseline:
        base = os.pathsep.join([str(Path(args.baseline).resolve()), ours])
        runs[:0] = [
            ("cams (before)", "cams", base),
            ("cams+winding (before)", "cams+winding", base),
        ]
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"load average at start: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} CPUs")
    best: dict[tuple[str, int], dict[str, Any]] = {}
    for n in sizes:
        for _ in range(args.repeats):
            for label, name, path in runs:
                r = _run(name, n, path)
                key = (label, n)
                if key not in best:
                    best[key] = dict(r)
                else:
                    best[key]["seconds"] = min(best[key]["seconds"], r["seconds"])
                    best[key]["rss_bytes"] = min(best[key]["rss_bytes"], r["rss_bytes"])
    print(f"load average at end: {os.getloadavg()[0]:.2f} (1 min)")

    header = f"{'structure':24}" + "".join(
        f"{f'{n // 1000}k s':>10}{f'{n // 1000}k B/tri':>12}" for n in sizes
    )
    if len(sizes) > 1:
        header += f"{'growth':>9}"
    print("\nbuild time (best of the rounds) and RSS growth per triangle (smallest)")
    print(header)
    for label, _, _ in runs:
        cells = ""
        for n in sizes:
            r = best[(label, n)]
            cells += f"{r['seconds']:>10.3f}{r['rss_bytes'] / r['faces']:>12.0f}"
        if len(sizes) > 1:
            growth = best[(label, sizes[-1])]["seconds"] / best[(label, sizes[0])]["seconds"]
            cells += f"{growth:>8.1f}x"
        print(f"{label:24}{cells}")
    for label, _, _ in runs:
        heap = best[(label, sizes[-1])].get("heap_bytes")
        if heap:
            faces = best[(label, sizes[-1])]["faces"]
            print(
                f"{label}: engine heap at {faces:,} triangles: {heap[0] / faces:.0f} B/tri "
                f"(mesh) + {heap[1] / faces:.0f} B/tri (winding tree)"
            )
    n = sizes[-1]
    peers = [lbl for lbl, name, _ in runs if not name.startswith("cams")]
    if peers:
        fastest = min(peers, key=lambda lbl: best[(lbl, n)]["seconds"])
        t = best[(fastest, n)]["seconds"]
        print(f"\nat {n:,} triangles, the fastest peer structure is {fastest} ({t:.3f} s):")
        for label, name, _ in runs:
            if name.startswith("cams"):
                print(f"  {label:24}{best[(label, n)]['seconds'] / t:.2f}x its build time")


if __name__ == "__main__":
    main()
