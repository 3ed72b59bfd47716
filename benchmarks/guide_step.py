"""The cost of a guided SNN agent's step by what its guide maps (docs/models.md, "Two maps").

    python benchmarks/guide_step.py [--guide-voxels own|sgbm-fallback|...] [--steps N] [--checkpoint CKPT]

Renders N observations of a fixed drive in apartment_0 first, then times ``agent.act`` over them
(perception, policy and guide; not the simulator) and prints the median and the mean in ms. For a
ratio that holds on a noisy machine, pair two guides with farm-bench:

    farm-bench -n 5 -- python benchmarks/guide_step.py --guide-voxels sgbm-fallback \\
        --vs 'python benchmarks/guide_step.py --guide-voxels own'
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from stereonav.constants import DEPLOYABLE_GUIDE_VOXELS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--guide-voxels", choices=DEPLOYABLE_GUIDE_VOXELS, default="own")
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--checkpoint", default=None, help="an SNN checkpoint (default: the shipped one)")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    from stereonav.envs import PointNavEnv
    from stereonav.envs.episodes import load_episodes
    from stereonav.pipeline.agents import make_agent

    agent = make_agent("snn", args.checkpoint, guide_voxels=args.guide_voxels)
    env = PointNavEnv("apartment_0", resolution=agent.resolution, max_steps=args.steps + 1)
    try:
        obs, info = env.reset(options={"episode": load_episodes("apartment_0")[0]})
        steps = []
        for _ in range(args.steps):
            steps.append((obs, info))
            obs, _, terminated, truncated, info = env.step(np.array([0.2, 0.3], dtype=np.float32))
            if terminated or truncated:
                break
    finally:
        env.close()
    agent.reset(steps[0][1])
    times = []
    for obs, info in steps:
        start = time.perf_counter()
        agent.act(obs, info)
        times.append(1000 * (time.perf_counter() - start))
    print(f"{args.guide_voxels}: {len(times)} steps, median {statistics.median(times):.1f} ms, "
          f"mean {statistics.fmean(times):.1f} ms")


if __name__ == "__main__":
    main()
