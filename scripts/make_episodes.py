#!/usr/bin/env python
"""Regenerate the fixed evaluation episodes (src/stereonav/assets/episodes/<VERSION>/<scene>.json).

Deterministic: the same code gives the same files. Bump EPISODES_VERSION in
stereonav/envs/episodes.py when the scenes or the sampler change.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from stereonav.envs.episodes import EPISODES_VERSION, generate_episodes, save_episodes
from stereonav.sim.scenes import SCENE_NAMES
from stereonav.sim.world import World


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--per-scene", type=int, default=10)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "src/stereonav/assets/episodes" / EPISODES_VERSION)
    args = ap.parse_args()
    world = World()
    ratios = []
    for scene in SCENE_NAMES:
        world.load(scene)
        eps = generate_episodes(scene, world.occupancy_map(), args.per_scene)
        save_episodes(args.out / f"{scene}.json", scene, eps)
        r = [e.geodesic_distance / np.hypot(e.goal[0] - e.start[0], e.goal[1] - e.start[1]) for e in eps]
        ratios += r
        print(f"{scene:24s} geodesic {np.mean([e.geodesic_distance for e in eps]):5.2f} m  ratio≥1.2: {np.mean(np.array(r) >= 1.2):.0%}")
    print(f"all: {len(ratios)} episodes, {np.mean(np.array(ratios) >= 1.2):.0%} with geodesic/Euclidean ≥ 1.2")
    world.close()


if __name__ == "__main__":
    main()
