"""Simulator speed: scene build + compile, stereo RGB + depth renders, collision checks, the
occupancy map and light randomisation. Medians over repetitions (the machine is shared and the
VM varies: read them as ±25 %)."""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

TARGETS = {"render_336_pairs_per_s": 65.0, "render_672_pairs_per_s": 26.0, "collide_us": 20.0, "build_ms": 100.0}


def _median_time(fn, reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def run(quick: bool = False, scene: str = "apartment_0") -> dict:
    from stereonav.geometry.camera import CameraSpec
    from stereonav.sim import gl
    from stereonav.sim.builder import compile_scene
    from stereonav.sim.scenes import _generate, get_scene
    from stereonav.sim.world import World, default_view_pose

    reps = 3 if quick else 7
    frames = 20 if quick else 60
    spec = get_scene(scene)
    out: dict = {"scene": scene, "repetitions": reps, "frames_per_rep": frames}

    # layout generation (uncached) and MjSpec build + compile
    split, style, seed = spec.split, spec.style, spec.seed
    out["generate_ms"] = 1000 * _median_time(lambda: _generate.__wrapped__(scene, split, style, seed, split), reps)
    out["build_ms"] = 1000 * _median_time(lambda: compile_scene(spec), reps)

    t0 = time.perf_counter()
    world = World(camera=CameraSpec(336, 188))
    world.load(scene)
    first_gl = gl.backend() is None
    world.render()
    out["first_render_s"] = time.perf_counter() - t0  # build + GL context (if new) + texture upload
    out["gl_context_was_new"] = first_gl
    pose = default_view_pose(world)

    for w, h in ((336, 188), (672, 376)):
        wd = World(camera=CameraSpec(w, h))
        wd.load(scene)
        wd.set_pose(pose)
        wd.render()  # warm-up: texture upload
        rates = []
        for _ in range(reps):
            rng = np.random.default_rng(0)
            t0 = time.perf_counter()
            for _ in range(frames):
                wd.set_pose(pose + [0.0, 0.0, rng.uniform(-0.3, 0.3)])
                wd.render(depth=True)
            rates.append(frames / (time.perf_counter() - t0))
        out[f"render_{w}_pairs_per_s"] = statistics.median(rates)
        wd.close()

    # collisions at random poses over the scene
    rng = np.random.default_rng(0)
    x0, x1, y0, y1 = spec.bounds
    poses = np.stack([rng.uniform(x0, x1, 2000), rng.uniform(y0, y1, 2000), rng.uniform(-math.pi, math.pi, 2000)], axis=1)
    per = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for p in poses:
            world.collides(p)
        per.append((time.perf_counter() - t0) / len(poses))
    out["collide_us"] = 1e6 * statistics.median(per)

    def fresh_map():
        world._maps.clear()
        world.occupancy_map(0.05)

    out["occupancy_map_ms"] = 1000 * _median_time(fresh_map, reps)
    seeds = iter(range(10_000))
    out["randomize_lights_ms"] = 1000 * _median_time(lambda: world.randomize_lights(next(seeds)), max(reps, 20))
    out["gl_backend"] = gl.backend()
    world.close()
    return out


def format_table(r: dict) -> str:
    rows = [
        (f"scene layout generation ({r['scene']})", f"{r['generate_ms']:.1f} ms", "—"),
        ("MjSpec build + compile", f"{r['build_ms']:.1f} ms", "≤ 100"),
        ("first render (compile + GL context + textures)", f"{r['first_render_s']:.2f} s", "—"),
        ("stereo RGB + depth, 336×188", f"{r['render_336_pairs_per_s']:.1f} pairs/s", "≥ 65"),
        ("stereo RGB + depth, 672×376", f"{r['render_672_pairs_per_s']:.1f} pairs/s", "≥ 26"),
        ("footprint collision check", f"{r['collide_us']:.1f} µs", "≤ 20"),
        ("occupancy map, 5 cm", f"{r['occupancy_map_ms']:.1f} ms", "—"),
        ("light randomisation", f"{r['randomize_lights_ms']:.3f} ms", "≤ 2"),
    ]
    lines = ["| what | median | target |", "|---|---|---|"] + [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines)
