"""Does the start hand give the grasp mode away, and do prior samples cover the modes?

Run:
``python tools/mode_checks.py start-hand TRAINING.npz [...]`` — a nearest-centroid classifier on
H0 alone (the training file's ``start_hand`` rows, standardised on the training split), fitted
on the training sequences, scored on the test ones, against the share of the largest mode
(chance). ``python tools/mode_checks.py prior TRAINING.npz CATEGORY:SEED [...] [--samples N]``
— the shipped planner's ``N`` prior samples on each instance from the synthesizer's default
start hand, classified by contact pattern (the planner's ``ModeClassifier`` fitted on the
training file), counted per mode.
"""

from __future__ import annotations

import argparse
import collections

import numpy as np


def start_hand(path: str) -> None:
    from cams.planner import load_training_data

    data = load_training_data(path)
    modes = np.array(data.modes)
    hands = data.arrays["start_hand"].numpy().reshape(len(modes), -1)
    train, test = data.train, data.test
    mean, scale = hands[train].mean(0), hands[train].std(0) + 1e-9
    z = (hands - mean) / scale
    centroids = {m: z[train][modes[train] == m].mean(0) for m in sorted(set(modes))}
    guessed = [min(centroids, key=lambda m: np.linalg.norm(z[i] - centroids[m])) for i in test]
    accuracy = float(np.mean(np.array(guessed) == modes[test]))
    chance = max(float(np.mean(modes[test] == m)) for m in centroids)
    print(
        f"{path}: mode named from H0 alone {accuracy:.2f} of test sequences (chance {chance:.2f})"
    )


def prior(path: str, objects: list[str], samples: int) -> None:
    from cams.objects.examples import example_goal_document
    from cams.objects.generators import generate
    from cams.objects.goals import parse_goals
    from cams.objects.resolve import resolve_object
    from cams.objects.trajectory import object_trajectory
    from cams.planner import load_training_data
    from cams.planner.checkpoint import load_planner
    from cams.planner.evaluate import ModeClassifier
    from cams.synthesis.plan import sample_plans
    from cams.synthesis.start import default_start_hand

    classifier = ModeClassifier.fit(load_training_data(path))
    for name in objects:
        obj = resolve_object(name)
        model, _ = load_planner(None, category=obj.category, hand="builtin right")
        obj = obj.aligned_to_rest(generate(obj.category, 0))
        trajectory = object_trajectory(obj, parse_goals(example_goal_document(obj.category), obj))
        start = default_start_hand(obj, trajectory.part_poses[0])
        plans = sample_plans(
            model,
            obj,
            trajectory.part_poses,
            trajectory.stage_boundaries,
            start.pose,
            start.wrist,
            samples,
            0,
        )
        flags = np.stack([p.flags for p in plans])
        npcs = np.stack(
            [
                [
                    [
                        obj.parts[k].normalization.normalize(p.points[t, k])
                        for k in range(len(obj.parts))
                    ]
                    for t in range(p.points.shape[0])
                ]
                for p in plans
            ]
        )
        labels = classifier.classify(flags, np.where(flags[..., None], npcs, 0.0))
        counts = collections.Counter(str(label) for label in labels)
        print(f"{name}: {dict(sorted(counts.items()))} of {samples} prior samples")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    leak = commands.add_parser("start-hand")
    leak.add_argument("training", nargs="+")
    samples = commands.add_parser("prior")
    samples.add_argument("training")
    samples.add_argument("objects", nargs="+")
    samples.add_argument("--samples", type=int, default=20)
    args = parser.parse_args()
    if args.command == "start-hand":
        for path in args.training:
            start_hand(path)
    else:
        prior(args.training, args.objects, args.samples)


if __name__ == "__main__":
    main()
