"""Scoring a 100-frame sequence: CAMS's scorer vs the plain numpy/scipy/trimesh reference.

The sequence: a procedural laptop (seed 0) opening over 100 frames (the example task's two
stages, 40 + 59 frames), and the built-in hand (1,630 vertices), palm up, its finger pads
pressed 2 mm into the underside of the lid's front edge and carried by the lid, jittered by
1 mm. Both scorers get the same hand vertices and parameters; the reference
lives in tests/reference_scorer.py. Run: ``python bench/bench_score.py``.
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from reference_scorer import score as reference_score

from cams.hand import create_hand_model
from cams.metrics import ScoreParams, score_sequence
from cams.objects.examples import example_goal_document
from cams.objects.generators import generate
from cams.objects.goals import parse_goals
from cams.objects.trajectory import object_trajectory


def sequence() -> tuple:
    obj = generate("laptop", 0)
    document = example_goal_document("laptop")
    document["stages"][0]["frames"], document["stages"][1]["frames"] = 40, 59
    traj = object_trajectory(obj, parse_goals(document, obj))
    hand = create_hand_model(dtype=torch.float64)
    with torch.no_grad():
        rest = hand(torch.zeros(1, 48, dtype=torch.float64)).vertices[0].numpy()
    # Palm up (MANO's palm faces -y: turn it to +z), fingers along the lid's front edge, the
    # finger pads 2 mm into the lid's underside, carried by the lid.
    turn = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]).T
    palm_up = rest @ turn.T
    lid = obj.parts[obj.part_names.index("lid")].vertices
    target = np.array([lid[:, 0].mean(), lid[:, 1].min() + 0.03, lid[:, 2].min() + 0.002])
    offset = target - np.array([palm_up[:, 0].mean(), palm_up[:, 1].mean(), palm_up[:, 2].max()])
    local = palm_up + offset
    k = obj.part_names.index("lid")
    world = np.einsum("tij,nj->tni", traj.part_poses[:, k, :3, :3], local)
    world += traj.part_poses[:, k, None, :3, 3]
    jitter = np.random.default_rng(0).normal(scale=0.001, size=world.shape)
    return obj, world + jitter, traj


def main() -> None:
    obj, hand, traj = sequence()
    params = ScoreParams()
    args = (obj, hand, traj.part_poses, traj.joint_values, traj.joint_names, params)
    score_sequence(*args)  # warm-up
    best = min(_timed(lambda: score_sequence(*args)) for _ in range(3))
    ours = score_sequence(*args)
    start = time.perf_counter()
    pen, mov, _, art = reference_score(*args)
    reference = time.perf_counter() - start
    machine = platform.processor() or platform.machine()
    print(f"{machine}, {hand.shape[0]} frames, {hand.shape[1]} hand vertices")
    print(
        f"CAMS      {best:8.3f} s  Pen {ours.pen_percent:.3f}%  Mov {ours.mov:.3f}  Art {ours.art}"
    )
    ref_art = art.mean() if len(art) else None
    print(f"reference {reference:8.3f} s  Pen {pen:.3f}%  Mov {mov.mean():.3f}  Art {ref_art}")
    print(f"speed-up  {reference / best:8.1f}x")
    agree = np.concatenate([ours.mov_frames == mov, ours.art_frames == art]).mean()
    print(f"frames with the same verdict: {100 * agree:.1f}%")


def _timed(call) -> float:
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
