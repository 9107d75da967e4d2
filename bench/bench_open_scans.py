"""Winding-number signed distance on open, many-shell real meshes: CAMS against warp-lang.

Meshes (``bench/meshes.py``): the open parts of the object fixtures (SH3D scissors halves,
Meta-World laptop keys, top, screen and base, the Franka-kitchen kettle), a slab of 150 open
boxes, and eight YCB scans side by side with their bottoms cut away; for comparison the closed
torus and YCB mug of ``bench_sdf.py``. Query points as in ``bench_sdf.py`` (half in the grown
bounding box, half within 2 cm of the surface).

Timing: single-threaded signed distance with the winding-number sign (``cams_winding``,
``warp_winding`` from ``bench_sdf.py``; ``cams_pseudonormal`` for scale), each peer's
structure built outside the clock. Every round runs each engine in a fresh process, the
engines one after the other, so a before/after pair (``--baseline DIR``: a folder holding an
older build's ``cams`` package) shares the machine's state; the table keeps the fastest of the
rounds. The load average is printed at the start and the end.

Accuracy, against libigl's exact winding number (``igl.winding_number``): the largest
``|w - w_exact|`` of CAMS's fast winding number, and the sign errors of each winding peer on
the points whose exact winding number is farther than 0.02 from 1/2 (closer, the point is on
an open sheet, where either side is right).

Run ``python bench/bench_open_scans.py [--baseline DIR]`` (about two minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

try:  # run as a script or imported as bench.bench_open_scans
    from . import meshes
except ImportError:
    import meshes  # type: ignore[no-redef]

REPO_ROOT = Path(__file__).resolve().parents[1]
AMBIGUOUS_BAND = 0.02  # |w_exact - 1/2| below this: on a sheet, no sign is wrong
PEERS = ["cams_winding", "warp_winding", "cams_pseudonormal"]


def bench_meshes() -> dict[str, meshes.Mesh]:
    out = meshes.open_scans()
    out["torus (closed)"] = meshes.torus()
    out["mug (closed)"] = meshes.ycb("025_mug")
    return out


def worker(peers: list[str], n: int, accuracy: bool) -> list[dict[str, Any]]:
    """One timed call of each peer on each mesh (one thread); with ``accuracy``, the errors."""
    try:
        from . import bench_sdf
    except ImportError:
        import bench_sdf  # type: ignore[no-redef]

    records = []
    for name, (V, F) in bench_meshes().items():
        P = meshes.queries(V, F, n=n, seed=0)
        exact = None
        if accuracy:
            import igl

            exact = igl.winding_number(V, F, P)
        for peer in peers:
            d, seconds = bench_sdf.PEERS[peer](V, F, P, threads=1, repeats=1)
            record: dict[str, Any] = {
                "mesh": name,
                "faces": len(F),
                "peer": peer,
                "rate": len(P) / seconds,
            }
            if exact is not None and peer != "cams_pseudonormal":
                clear = np.abs(exact - 0.5) > AMBIGUOUS_BAND
                wrong = (d < 0)[clear] != (exact > 0.5)[clear]
                record["sign_errors"] = int(np.count_nonzero(wrong))
                record["clear_points"] = int(clear.sum())
                if peer == "cams_winding":
                    from cams.geometry import Mesh

                    w = Mesh(V, F).winding_number(P)
                    record["max_winding_error"] = float(np.abs(w - exact).max())
            records.append(record)
    return records


def _spawn(peers: list[str], n: int, accuracy: bool, pythonpath: str) -> list[dict[str, Any]]:
    cmd = [sys.executable, __file__, "--worker", "--peers", ",".join(peers), "--n", str(n)]
    if accuracy:
        cmd.append("--accuracy")
    env = dict(os.environ, PYTHONPATH=pythonpath, CAMS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=REPO_ROOT)
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    if done.returncode != 0 or not lines:
        sys.stderr.write(done.stdout + done.stderr)
        raise SystemExit(f"worker {peers} failed ({done.returncode})")
    return json.loads(lines[-1][len("RESULT ") :])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20_000, help="query points per mesh")
    parser.add_argument("--repeats", type=int, default=3, help="rounds (the fastest is kept)")
    parser.add_argument("--baseline", default=None, help="folder with an older cams package")
    parser.add_argument("--peers", default=",".join(PEERS), help=argparse.SUPPRESS)
    parser.add_argument("--accuracy", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        records = worker(args.peers.split(","), args.n, args.accuracy)
        print("RESULT " + json.dumps(records), flush=True)
        return

    ours = os.pathsep.join([str(REPO_ROOT), os.environ.get("PYTHONPATH", "")])
    engines = [("", PEERS, ours)]
    if args.baseline:
        base = os.pathsep.join([str(Path(args.baseline).resolve()), ours])
        engines.append((" (before)", ["cams_winding", "cams_pseudonormal"], base))
    print(f"load average at start: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} CPUs")
    best: dict[tuple[str, str], dict[str, Any]] = {}
    for round_ in range(args.repeats):
        for suffix, peers, path in engines:
            for r in _spawn(peers, args.n, round_ == 0, path):
                key = (r["mesh"], r["peer"] + suffix)
                if key not in best:
                    best[key] = r
                else:
                    best[key]["rate"] = max(best[key]["rate"], r["rate"])
    print(f"load average at end: {os.getloadavg()[0]:.2f} (1 min)")

    labels = list(dict.fromkeys(peer for _, peer in best))
    mesh_names = list(dict.fromkeys(mesh for mesh, _ in best))
    print(f"\npoints/s, one thread, fastest of {args.repeats} rounds ({args.n:,} points per mesh)")
    print(f"{'mesh':18}{'faces':>8}" + "".join(f"{label:>26}" for label in labels))
    for mesh in mesh_names:
        cells = "".join(f"{best[(mesh, label)]['rate']:>26,.0f}" for label in labels)
        print(f"{mesh:18}{best[(mesh, labels[0])]['faces']:>8,}{cells}")

    ratios = [("cams_winding", "warp_winding")]
    if args.baseline:
        ratios.append(("cams_winding", "cams_winding (before)"))
    print("\nratios (same rounds)")
    print(f"{'mesh':18}" + "".join(f"{f'{a} / {b}':>46}" for a, b in ratios))
    for mesh in mesh_names:
        cells = "".join(
            f"{best[(mesh, a)]['rate'] / best[(mesh, b)]['rate']:>45.2f}x" for a, b in ratios
        )
        print(f"{mesh:18}{cells}")

    print(
        f"\naccuracy against libigl's exact winding number (sign errors among the points with "
        f"|w_exact - 1/2| > {AMBIGUOUS_BAND})"
    )
    winding = [label for label in labels if "pseudonormal" not in label]
    print(f"{'mesh':18}{'points':>8}" + "".join(f"{label:>26}" for label in winding))
    for mesh in mesh_names:
        cells = ""
        for label in winding:
            r = best[(mesh, label)]
            err = r.get("max_winding_error")
            extra = f" (max |dw| {err:.4f})" if err is not None else ""
            cells += f"{str(r['sign_errors']) + extra:>26}"
        print(f"{mesh:18}{best[(mesh, winding[0])]['clear_points']:>8,}{cells}")


if __name__ == "__main__":
    main()
