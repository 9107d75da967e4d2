"""The GraspTTA-style test-time adaptation on a built-in test instance: per sample, the
contact pads' mean distance to the surface and the summed penetration depth before and after
(the figures in docs/baselines.md).

Run: ``python tools/tta_figures.py [CATEGORY:SEED ...] [--samples K]`` (default: the test-split
laptop 392026, 6 samples; the shipped networks).
"""

from __future__ import annotations

import argparse

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("objects", nargs="*", default=["laptop:392026"])
    parser.add_argument("--samples", type=int, default=6)
    args = parser.parse_args()
    from cams.baselines.common import reference_parts
    from cams.baselines.grasptta import adapt_grasps, load_grasptta, sample_grasps
    from cams.baselines.run import object_cloud
    from cams.fitting import shared_rig
    from cams.objects.examples import example_goal_document
    from cams.objects.goals import parse_goals
    from cams.objects.resolve import resolve_object
    from cams.objects.trajectory import object_trajectory

    rig = shared_rig()
    for name in args.objects:
        obj = resolve_object(name)
        trajectory = object_trajectory(obj, parse_goals(example_goal_document(obj.category), obj))
        poses, bounds = trajectory.part_poses, trajectory.stage_boundaries
        refs = reference_parts(poses, bounds)
        snapshots = np.array([refs[min(j, len(refs) - 1)] for j in range(1, len(refs) + 1)])
        model, _ = load_grasptta(obj.category)
        cloud = object_cloud(obj, 0)
        grasps = sample_grasps(model, rig, cloud, poses[bounds], snapshots, args.samples, 0)
        before, after = [], []
        for b in range(args.samples):
            a = adapt_grasps(rig, obj, poses[bounds[1:]], *(x[b] for x in grasps))
            before.append(a.penetration_before)
            after.append(a.penetration_after)
            print(
                f"{name} sample {b}: contact {a.contact_before * 1e3:.1f} -> "
                f"{a.contact_after * 1e3:.1f} mm, penetration {a.penetration_before * 1e3:.1f} "
                f"-> {a.penetration_after * 1e3:.1f} mm"
            )
        print(
            f"{name} mean penetration {np.mean(before) * 1e3:.1f} -> {np.mean(after) * 1e3:.1f} mm"
        )


if __name__ == "__main__":
    main()
