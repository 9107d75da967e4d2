"""Hand models: forward pass of 1024 poses on the CPU (vertices + 21 joints).

The built-in hand is the real asset. MANO is licensed and not in the repository, so it is timed
on a MANO-format model with random arrays of MANO's exact sizes (778 vertices, 1538 faces, 16
joints, 10 betas, 135 pose blend shapes): the cost depends on the sizes only. With a real
``MANO_RIGHT.pkl`` in ``$CAMS_MANO_DIR`` that file is timed too.

Run: ``python bench/bench_hand.py`` (threads: torch's default; ``--threads N`` to set).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import torch

from cams.hand import HandArrays, HandModel, builtin_hand_arrays, load_mano

BATCH = 1024


def mano_sized(seed: int = 0) -> HandArrays:
    rng = np.random.default_rng(seed)
    v, j = 778, 16
    return HandArrays(
        name="MANO-sized (random arrays)",
        side="right",
        v_template=rng.normal(scale=0.04, size=(v, 3)),
        faces=rng.integers(0, v, size=(1538, 3)),
        weights=rng.dirichlet(np.full(j, 0.3), size=v),
        J_regressor=rng.dirichlet(np.ones(v), size=j),
        parents=np.array([-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14]),
        shapedirs=rng.normal(scale=0.01, size=(v, 3, 10)),
        posedirs=rng.normal(scale=0.01, size=(v, 3, 135)),
        hands_components=np.eye(45),
        hands_mean=np.zeros(45),
        tip_vertex_ids=np.array([745, 317, 444, 556, 673]),
    )


def time_forward(arrays: HandArrays, dtype: torch.dtype, repeats: int = 5) -> float:
    model = HandModel(arrays, dtype=dtype)
    gen = torch.Generator().manual_seed(0)
    pose = torch.randn(BATCH, 48, generator=gen, dtype=dtype) * 0.5
    wrist = torch.randn(BATCH, 3, generator=gen, dtype=dtype) * 0.1
    shape = torch.randn(BATCH, model.num_betas, generator=gen, dtype=dtype)
    best = float("inf")
    with torch.no_grad():
        model(pose[:8], wrist[:8], shape[:8])
        for _ in range(repeats):
            start = time.perf_counter()
            model(pose, wrist, shape)
            best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    models = {"built-in": builtin_hand_arrays("right"), "MANO-sized": mano_sized()}
    if os.environ.get("CAMS_MANO_DIR"):
        models["MANO"] = load_mano("right")
    print(
        f"{platform.processor() or platform.machine()}, torch {torch.__version__}, "
        f"{torch.get_num_threads()} threads, batch {BATCH}"
    )
    print(f"{'model':28}{'vertices':>10}{'float32 ms':>12}{'float64 ms':>12}{'poses/s f32':>14}")
    for name, arrays in models.items():
        t32 = time_forward(arrays, torch.float32)
        t64 = time_forward(arrays, torch.float64)
        print(
            f"{name:28}{len(arrays.v_template):>10}{t32 * 1e3:>12.1f}{t64 * 1e3:>12.1f}"
            f"{BATCH / t32:>14,.0f}"
        )


if __name__ == "__main__":
    main()
