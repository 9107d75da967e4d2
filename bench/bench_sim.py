"""`cams score --sim`'s work on one motion: where the time goes (posing the hand, the convex
decomposition cold and cached, compiling the MuJoCo scene, stepping the replay).

Run: ``python bench/bench_sim.py [MOTION.npz] [--repeat R]``; without a file, a built-in
demonstration of the test-split laptop 392026 (about 100 frames) is generated first (not
timed). The target (issue 13): a 100-frame sequence in under 10 s on 2 cores, the cached
decomposition included.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("motion", nargs="?")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    os.environ["CAMS_CACHE_DIR"] = tempfile.mkdtemp(prefix="cams-bench-sim-")

    from cams.dataset.sequence import SequenceSpec, generate_sequence
    from cams.motion import load_motion
    from cams.simulation import SimSettings, hand_bodies, simulate, simulate_motion
    from cams.simulation.decompose import convex_pieces

    if args.motion:
        motion = load_motion(args.motion)
    else:
        spec = SequenceSpec("laptop", 392026, "test", "thumb_under_edge", 0)
        motion = generate_sequence(spec).motion
    print(f"{motion.object.category}, {motion.frames} frames, {len(motion.object.parts)} parts")

    begin = time.perf_counter()
    for part in motion.object.parts:
        convex_pieces(part.vertices, part.faces, part.name)
    cold = time.perf_counter() - begin
    begin = time.perf_counter()
    driven = hand_bodies(motion)
    posing = time.perf_counter() - begin
    print(f"decomposition, cold cache: {cold:.2f} s; hand segments posed: {posing:.2f} s")
    settings = SimSettings()
    for run in range(args.repeat):
        begin = time.perf_counter()
        result = simulate_motion(motion, settings)
        whole = time.perf_counter() - begin
        begin = time.perf_counter()
        simulate(
            motion.object,
            motion.part_poses,
            motion.joint_values,
            motion.joint_names,
            motion.stage_boundaries,
            driven,
            settings,
        )
        replay = time.perf_counter() - begin
        print(
            f"run {run}: simulate_motion {whole:.2f} s (of which scene + stepping {replay:.2f} s, "
            f"{motion.frames * settings.substeps} steps); success {result.success}"
        )


if __name__ == "__main__":
    main()
