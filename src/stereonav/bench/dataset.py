"""Dataset benchmarks: collection throughput, random-read throughput on one core, bytes per frame.

Collection: ``stereonav collect`` with 2 workers at 336×188 on a seen scene, into a temporary
directory; frames/s is reported both once the workers run (start-up excluded: spawn, imports,
scene build, GL context) and over the whole wall-clock time. Reading: ``DemoDataset`` random
training samples (left, right, 64³ voxels, goal, action) in this process pinned to one CPU core
with ``torch.set_num_threads(1)``; median of repetitions. The dataset is freshly written, so the
files are in the page cache, as they would be after the first epoch of training.
"""

from __future__ import annotations

import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path
from typing import cast

import numpy as np

TARGETS = {"collect_frames_per_s": 30.0, "read_samples_per_s": 500.0, "kb_per_frame": 250.0}


def _pinned_to_one_core():
    """Context: pin this process to one CPU (where the OS allows it), restore afterwards."""
    import contextlib

    @contextlib.contextmanager
    def ctx():
        before = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
        try:
            if before:
                os.sched_setaffinity(0, {min(before)})
            yield
        finally:
            if before:
                os.sched_setaffinity(0, before)

    return ctx()


def read_throughput(root: Path, keys=None, grid_n: int = 64, n: int = 500, reps: int = 3, seed: int = 0) -> dict:
    """Random samples/s of ``DemoDataset(root, "all", keys, grid_n)`` on one core, medians over ``reps``.

    ``wall``: per wall-clock second; ``cpu``: per second of this process's CPU time, which is what
    one core can do even when other processes compete for it (the shared machine's usual state).
    """
    import torch

    from stereonav.datasets import schema as S
    from stereonav.datasets.torch_dataset import DemoDataset

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    rates, cpu_rates = [], []
    try:
        with _pinned_to_one_core():
            ds = DemoDataset(root, split="all", keys=keys or S.TRAINING_KEYS, grid_n=grid_n)
            rng = np.random.default_rng(seed)
            for i in rng.integers(0, len(ds), 20):  # warm-up: open the files
                ds[int(i)]
            for _ in range(reps):
                idx = rng.integers(0, len(ds), n)
                t0, c0 = time.perf_counter(), time.process_time()
                for i in idx:
                    ds[int(i)]
                rates.append(n / (time.perf_counter() - t0))
                cpu_rates.append(n / max(time.process_time() - c0, 1e-9))
            ds.close()
    finally:
        torch.set_num_threads(threads)
    return {"wall": statistics.median(rates), "cpu": statistics.median(cpu_rates)}


def run(
    quick: bool = False,
    scene: str | None = None,
    resolution: tuple[int, int] = (336, 188),
    workers: int = 2,
    agent: str | None = None,
) -> dict:
    """Collect a few episodes, then read them back; returns the numbers of :func:`format_table`."""
    from stereonav import constants as K
    from stereonav.datasets.validate import dataset_info
    from stereonav.pipeline.collect import CollectConfig, collect, resolve_scenes

    scene = scene or resolve_scenes(["seen"])[0]
    episodes = 2 * workers if quick else 4 * workers
    tmp = Path(tempfile.mkdtemp(prefix="stereonav-bench-dataset-"))
    try:
        cfg = CollectConfig(scenes=(scene,), episodes_per_scene=episodes, resolution=cast(tuple[int, int], tuple(resolution)),
                            seed=12345)
        if agent is not None:
            cfg = CollectConfig(**{**cfg.__dict__, "agent": agent})
        result = collect(tmp / "demos", cfg, workers=workers, progress=False)
        info = dataset_info(tmp / "demos")
        n = 300 if quick else 1000
        reps = 3 if quick else 5
        read = read_throughput(tmp / "demos", n=n, reps=reps)
        policy = read_throughput(tmp / "demos", keys=(K.VOXELS, K.GOAL, K.ACTION), grid_n=16, n=n, reps=reps)
        return {
            "scene": scene,
            "resolution": list(resolution),
            "workers": workers,
            "episodes": result.written,
            "frames": result.frames,
            "collect_frames_per_s": result.steady_frames_per_second,
            "collect_frames_per_s_wall": result.frames_per_second,
            "collect_startup_s": result.startup_seconds,
            "read_samples_per_s": read["wall"],
            "read_samples_per_cpu_s": read["cpu"],
            "read_policy_samples_per_s": policy["wall"],
            "read_policy_samples_per_cpu_s": policy["cpu"],
            "load_average": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
            "kb_per_frame": info["bytes_per_frame"] / 1024.0,
            "targets": TARGETS,
        }
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def format_table(r: dict) -> str:
    rows = [
        (
            f"collect, {r['workers']} workers, {r['resolution'][0]}×{r['resolution'][1]} (start-up excluded)",
            f"{r['collect_frames_per_s']:.1f} frames/s",
            f"≥ {TARGETS['collect_frames_per_s']:.0f}",
        ),
        ("collect, wall clock incl. start-up", f"{r['collect_frames_per_s_wall']:.1f} frames/s", "—"),
        ("random training samples (L, R, 64³, goal, action), 1 core", f"{r['read_samples_per_s']:.0f} samples/s "
         f"({r['read_samples_per_cpu_s']:.0f} per CPU-second)", f"≥ {TARGETS['read_samples_per_s']:.0f}"),
        ("random policy samples (16³ voxels, goal, action), 1 core", f"{r['read_policy_samples_per_s']:.0f} samples/s "
         f"({r['read_policy_samples_per_cpu_s']:.0f} per CPU-second)", "—"),
        ("disk per frame (RGB×2, depth, 64³ voxels, goal, action, pose)", f"{r['kb_per_frame']:.1f} KB",
         f"≤ {TARGETS['kb_per_frame']:.0f}"),
    ]
    lines = ["| what | median | target |", "|---|---|---|"] + [f"| {a} | {b} | {c} |" for a, b, c in rows]
    load = r.get("load_average")
    lines.append(
        f"\n({r['episodes']} episodes, {r['frames']} frames collected in {r['scene']}"
        + (f"; load average {load:.1f} during the run" if load is not None else "")
        + ")"
    )
    return "\n".join(lines)
