"""A depth baseline's policy-stage training step with and without the frozen depth cache
(docs/training.md, "The frozen depth cache").

    python benchmarks/frozen_depth_cache.py [--method stereo-depth|mono-depth] [--steps N] [--threads T]

Builds the method as the ``cpu`` preset trains it (336×188, bf16 autocast, batch 8), in its
``policy`` stage, and alternates two optimiser steps on the same random batch: one that runs the
frozen depth network (the first epoch's, or every epoch's without the cache) and one that finds
every frame's depth in the cache (a later epoch's). Prints the median of each and their ratio.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--method", choices=("stereo-depth", "mono-depth"), default="stereo-depth")
    ap.add_argument("--steps", type=int, default=5, help="timed steps of each kind (after one warm-up pair)")
    ap.add_argument("--batch-size", type=int, default=8)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    from stereonav.bench.train import RESOLUTION, random_batch
    from stereonav.configs import get_preset
    from stereonav.configs.recipes import DEFAULT_RECIPE, apply_recipe
    from stereonav.constants import GOAL, WAYPOINT
    from stereonav.geometry.camera import CameraSpec
    from stereonav.geometry.grid import GridSpec
    from stereonav.train.run import build_training_model
    from stereonav.train.stages import stage_keys
    from stereonav.train.trainer import make_optimizer, set_model_stage, train_step

    preset = apply_recipe(get_preset("cpu"), args.method, DEFAULT_RECIPE)
    torch.manual_seed(0)
    model = build_training_model(args.method, preset, CameraSpec(*RESOLUTION), GridSpec(), 64)
    set_model_stage(model, "policy")
    model.train()
    cfg = preset.train
    optimizer = make_optimizer(model, cfg)
    batch = random_batch(stage_keys(args.method, "policy", model), args.batch_size, *RESOLUTION)
    if model.config.guidance == "waypoint":  # the ours recipe's policy reads the guide's waypoint too
        batch[WAYPOINT] = batch[GOAL].clone()
    device = torch.device("cpu")
    times: dict[str, list[float]] = {"computed": [], "cached": []}
    for i in range(args.steps + 1):
        for kind in times:
            model.cache_frozen_outputs(0 if kind == "computed" else 1 << 30)
            if kind == "cached":  # fill it, untimed: a later epoch finds every frame there
                with torch.no_grad():
                    model.frozen_depth(batch)
            t0 = time.perf_counter()
            train_step(model, batch, optimizer, cfg, device)
            if i > 0:
                times[kind].append(time.perf_counter() - t0)
    computed, cached = statistics.median(times["computed"]), statistics.median(times["cached"])
    print(json.dumps({"method": args.method, "resolution": list(RESOLUTION), "batch_size": args.batch_size,
                      "threads": args.threads, "amp": cfg.amp, "steps": args.steps,
                      "computed_step_s": round(computed, 3), "cached_step_s": round(cached, 3),
                      "speedup": round(computed / cached, 2)}))


if __name__ == "__main__":
    main()
