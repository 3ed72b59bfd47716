"""Environment speed: ``env.step`` with stereo RGB (and with depth + 64³ voxels), and ``env.reset``."""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np

TARGETS = {"step_rgb_336": 50.0, "step_rgb_depth_voxels_336": 35.0, "reset_ms": 50.0}


def _steps_per_s(env, n_steps: int, rng) -> float:
    env.reset(seed=0)
    t0 = time.perf_counter()
    done = 0
    while done < n_steps:
        a = np.array([rng.uniform(0.0, 0.5), rng.uniform(-1, 1)], np.float32)
        _, _, term, trunc, _ = env.step(a)
        done += 1
        if term or trunc:
            env.reset()
    return done / (time.perf_counter() - t0)


def run(quick: bool = False, scene: str = "apartment_0") -> dict:
    from stereonav.envs import PointNavEnv

    reps = 3 if quick else 5
    n = 60 if quick else 150
    rng = np.random.default_rng(0)
    out: dict = {"scene": scene, "repetitions": reps, "steps_per_rep": n}
    for res in ((336, 188), (672, 376)):
        tag = f"{res[0]}"
        variants: tuple[tuple[str, dict[str, Any]], ...] = (
            ("rgb", {}), ("rgb_depth_voxels", {"with_depth": True, "with_voxels": True}))
        for name, kw in variants:
            env = PointNavEnv(scene=scene, resolution=res, end_on_collision=False, **kw)
            _steps_per_s(env, 5, rng)  # warm-up: scene build, GL context, distance field
            rates = [_steps_per_s(env, n, rng) for _ in range(reps)]
            out[f"step_{name}_{tag}"] = statistics.median(rates)
            if res == (336, 188) and name == "rgb":
                from stereonav.envs.episodes import generate_episodes

                eps = generate_episodes(scene, env.occupancy_map, 5, stream="bench")
                times = []
                for ep in eps * (2 if quick else 4):
                    t0 = time.perf_counter()
                    env.reset(options={"episode": ep})
                    times.append(1000 * (time.perf_counter() - t0))
                out["reset_ms"] = statistics.median(times)
            env.close()
    return out


def format_table(r: dict) -> str:
    rows = [
        ("env.step, stereo RGB, 336×188", f"{r['step_rgb_336']:.1f} steps/s", "≥ 50"),
        ("env.step, RGB + depth + 64³ voxels, 336×188", f"{r['step_rgb_depth_voxels_336']:.1f} steps/s", "≥ 35"),
        ("env.step, stereo RGB, 672×376", f"{r['step_rgb_672']:.1f} steps/s", "—"),
        ("env.step, RGB + depth + 64³ voxels, 672×376", f"{r['step_rgb_depth_voxels_672']:.1f} steps/s", "—"),
        ("env.reset into a new episode (scene built)", f"{r['reset_ms']:.1f} ms", "≤ 50"),
    ]
    lines = ["| what | median | target |", "|---|---|---|"] + [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines)
