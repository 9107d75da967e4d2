"""`cams synthesize`'s work on one object: where the time goes (planner, contact matching,
the start, stage 1, each stage-2 round, the previews), for a built-in test instance.

Run: ``python bench/bench_synthesize.py [CATEGORY[:SEED]] [--threads N] [--repeat R]``. The
target (issue 11): a 2-stage, ~100-frame sequence in under 30 s on 2 CPU cores with the
built-in hand (the released code runs ~5,000 Adam steps on a GPU).
"""

from __future__ import annotations

import argparse
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("object", nargs="?", default="laptop:392026")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    import torch

    from cams.objects.examples import example_goal_document
    from cams.objects.goals import parse_goals
    from cams.objects.resolve import resolve_object
    from cams.synthesis import SynthesisSettings, synthesize
    from cams.viz.preview import preview_files

    torch.set_num_threads(args.threads)
    obj = resolve_object(args.object)
    goals = parse_goals(example_goal_document(obj.category), obj)
    settings = SynthesisSettings()
    marks: list[tuple[int, float]] = []
    synthesize(obj, goals, settings=settings.scaled(0.01))  # imports, caches, torch warm-up
    for run in range(args.repeat):
        marks.clear()
        begin = time.perf_counter()

        def progress(sample: int, done: int, total: int, begin: float = begin) -> None:
            marks.append((done, time.perf_counter() - begin))

        (result,) = synthesize(obj, goals, seed=run, settings=settings, progress=progress)
        fitted = time.perf_counter() - begin
        previews = time.perf_counter()
        preview_files(result.motion)
        previews = time.perf_counter() - previews
        first_step = marks[0][1]
        stage1_end = dict(marks)[settings.stage1_steps]
        rounds = [
            dict(marks)[settings.stage1_steps + settings.stage2_steps * (r + 1)]
            for r in range(len(settings.stage2_rounds))
        ]
        starts = [stage1_end, *rounds[:-1]]
        print(
            f"{args.object} ({result.motion.frames} frames, {len(goals.stages)} stages), run "
            f"{run}: synthesis {fitted:.1f} s = planner, matching and start {first_step:.1f} s"
            f" + stage 1 ({settings.stage1_steps} steps) {stage1_end - first_step:.1f} s + "
            "stage 2 rounds "
            + " / ".join(f"{b - a:.1f}" for a, b in zip(starts, rounds, strict=True))
            + f" s; previews (GLB, PNG, GIF) {previews:.1f} s"
        )


if __name__ == "__main__":
    main()
