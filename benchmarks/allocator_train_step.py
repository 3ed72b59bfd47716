"""The SNN perception training step under each memory allocator (docs/training.md, "The memory allocator").

    python benchmarks/allocator_train_step.py [--steps N] [--threads T]

Builds the `cpu` preset's SNN, runs one warm-up and N perception-stage optimiser steps (fp32,
batch 8, random tensors of the dataset's shapes at 336×188) and prints the median step time, the
page faults per step and the allocator this process runs under. Run from Python, not through the
`stereonav` command, so the allocator is whatever the environment preloads; pair the two with
farm-bench for a ratio that holds on a noisy machine:

    farm-bench -n 3 --timeout 900 -- env LD_PRELOAD=/usr/lib/x86_64-linux-gnu/libjemalloc.so.2 \\
        MALLOC_CONF=oversize_threshold:0,dirty_decay_ms:-1,muzzy_decay_ms:-1 \\
        python benchmarks/allocator_train_step.py --vs 'python benchmarks/allocator_train_step.py'
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

import torch

from stereonav.bench.train import RESOLUTION, random_batch
from stereonav.cli.allocator import active_allocator
from stereonav.configs import TrainConfig, get_preset
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec
from stereonav.train.run import build_training_model
from stereonav.train.stages import stage_keys
from stereonav.train.trainer import make_optimizer, set_model_stage, train_step

BATCH = 8  # the `cpu` preset's perception batch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=4)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    model = build_training_model("snn", get_preset("cpu"), CameraSpec(*RESOLUTION), GridSpec(), 64)
    set_model_stage(model, "perception")
    model.train()
    cfg = TrainConfig(amp=False, batch_size=BATCH, progress=False)
    optimizer = make_optimizer(model, cfg)
    batch = random_batch(stage_keys("snn", "perception", model), BATCH, *RESOLUTION)
    times, faults = [], []
    for i in range(1 + args.steps):
        f0, t0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt, time.perf_counter()
        train_step(model, batch, optimizer, cfg, torch.device("cpu"))
        if i:  # the first step allocates everything for the first time under either allocator
            times.append(time.perf_counter() - t0)
            faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)
    print(f"allocator {active_allocator()}: median step {statistics.median(times):.2f} s, "
          f"{statistics.median(faults):,.0f} page faults a step ({args.steps} steps, batch {BATCH}, "
          f"{args.threads} thread(s))")


if __name__ == "__main__":
    main()
