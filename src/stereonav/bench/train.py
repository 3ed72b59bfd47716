"""Training throughput: samples/s of one optimiser step per stage at 336×188, fp32 vs bf16 autocast.

Random tensors of the dataset's shapes and dtypes (uint8 images and voxels, float goal and
action) stand in for a batch, so the number is the model's cost alone (the loader is measured by
the dataset benchmark). Batch 8 for stages that run the image network, 16 for the policy on
ground-truth grids. The step is exactly the trainer's (:func:`stereonav.train.trainer.train_step`).
"""

from __future__ import annotations

import statistics
import time
from typing import Any

from stereonav.constants import ACTION, DEPTH, GOAL, LEFT, RIGHT, VOXELS

RESOLUTION = (336, 188)
DEFAULT_CASES = (("snn", "perception", 8), ("snn", "policy", 16), ("snn", "joint", 8))
# The stereo-depth network's depth stage is left out: one training step of it at 336×188 takes
# minutes on 2 cores (pass it in ``cases`` to measure it anyway).
EXTRA_CASES = (("resnet", "policy", 16), ("gt-grid", "policy", 16))
PERCEPTION_VARIANTS: dict[str, dict[str, Any]] = {
    "authors": {},
    "half-res": {"input_scale": 2},
    "slim": {"extractor_blocks": [1, 4, 1, 1], "fc_hidden": 128},
    "slim half-res": {"extractor_blocks": [1, 4, 1, 1], "fc_hidden": 128, "input_scale": 2},
}
"""SNN perception designs whose training step the full run also times (docs/training.md): the
authors' network, and the selectable cheaper ones (:class:`~stereonav.policy.snn.configuration.SNNConfig`)."""
VARIANT_CASES = tuple(("snn", "perception", 8, name) for name in PERCEPTION_VARIANTS if name != "authors")


def random_batch(keys, batch_size: int, width: int, height: int, grid_n: int = 64, seed: int = 0) -> dict:
    """A batch of the dataset's layout filled with random values."""
    import torch

    g = torch.Generator().manual_seed(seed)
    shapes = {
        LEFT: ((batch_size, 3, height, width), torch.uint8),
        RIGHT: ((batch_size, 3, height, width), torch.uint8),
        DEPTH: ((batch_size, height, width), torch.float32),
        VOXELS: ((batch_size, grid_n, grid_n, grid_n), torch.uint8),
        GOAL: ((batch_size, 3), torch.float32),
        ACTION: ((batch_size, 2), torch.float32),
    }
    out = {}
    for key in keys:
        shape, dtype = shapes[key]
        if dtype == torch.uint8:
            high = 2 if key == VOXELS else 256
            # sparse occupancy like a real scene (~3 % of voxels), not a coin flip
            t = (torch.rand(shape, generator=g) < 0.03) if key == VOXELS else torch.randint(0, high, shape,
                                                                                            generator=g)
            out[key] = t.to(torch.uint8)
        elif key == DEPTH:
            out[key] = 0.5 + 5.0 * torch.rand(shape, generator=g)
        elif key == GOAL:
            theta = torch.rand(batch_size, generator=g) * 6.283
            out[key] = torch.stack([3 * torch.rand(batch_size, generator=g), theta.cos(), theta.sin()], 1)
        else:
            out[key] = torch.rand(shape, generator=g) * torch.tensor([0.5, 2.0]) - torch.tensor([0.0, 1.0])
    return out


def _setup(method: str, stage: str, batch_size: int, amp: bool, variant: str = "authors"):
    import torch

    from stereonav.configs import TrainConfig, get_preset
    from stereonav.geometry.camera import CameraSpec
    from stereonav.geometry.grid import GridSpec
    from stereonav.train.run import build_training_model
    from stereonav.train.trainer import make_optimizer, set_model_stage

    torch.manual_seed(0)  # the same initial weights for fp32 and bf16
    preset = get_preset("cpu").replace(model={"options": dict(PERCEPTION_VARIANTS[variant])})
    model = build_training_model(method, preset, CameraSpec(*RESOLUTION), GridSpec(), 64)
    set_model_stage(model, stage)
    model.train()
    cfg = TrainConfig(amp=amp, batch_size=batch_size, progress=False)
    return model, cfg, make_optimizer(model, cfg)


def measure_case(method: str, stage: str, batch_size: int, steps: int, warmup: int = 1, variant: str = "authors") -> dict:
    """Median samples/s of ``steps`` optimiser steps in fp32 and in bf16, after ``warmup`` steps.

    The two precisions alternate step by step (fp32, bf16, fp32, ...), so that a load change on a
    shared machine hits both alike; the losses of both are returned to show bf16 tracks fp32.
    """
    import torch

    from stereonav.train.stages import stage_keys
    from stereonav.train.trainer import train_step

    runs = {amp: _setup(method, stage, batch_size, amp, variant) for amp in (False, True)}
    batch = random_batch(stage_keys(method, stage, runs[False][0]), batch_size, *RESOLUTION)
    device = torch.device("cpu")
    times: dict[bool, list[float]] = {False: [], True: []}
    losses: dict[bool, list[float]] = {False: [], True: []}
    for i in range(warmup + steps):
        for amp, (model, cfg, optimizer) in runs.items():
            t0 = time.perf_counter()
            loss, _ = train_step(model, batch, optimizer, cfg, device)
            if i >= warmup:
                times[amp].append(time.perf_counter() - t0)
            losses[amp].append(loss)
    fp32, bf16 = statistics.median(times[False]), statistics.median(times[True])
    return {"method": method, "stage": stage, "batch_size": batch_size, "variant": variant,
            "fp32_samples_per_s": batch_size / fp32, "bf16_samples_per_s": batch_size / bf16,
            "speedup": fp32 / bf16, "fp32_step_s": fp32, "bf16_step_s": bf16,
            "fp32_losses": losses[False], "bf16_losses": losses[True]}


def run(quick: bool = False, cases=None, methods=None) -> dict:
    """Every case in fp32 and bf16; ``speedup`` is bf16 samples/s over fp32's. ``methods``: only those."""
    import sys

    import torch

    cases = cases or (DEFAULT_CASES if quick else DEFAULT_CASES + VARIANT_CASES + EXTRA_CASES)
    if methods:
        cases = tuple(c for c in cases if c[0] in methods)

    steps = 2 if quick else 3
    rows = []
    for case in cases:
        method, stage, bs = case[:3]
        variant = case[3] if len(case) > 3 else "authors"
        print(f"[bench] train: {method} {stage} ({variant}), batch {bs}, fp32 vs bf16 ...", file=sys.stderr, flush=True)
        try:
            rows.append(measure_case(method, stage, bs, steps, variant=variant))
        except (ImportError, ValueError, NotImplementedError) as exc:  # a model not built in this checkout
            rows.append({"method": method, "stage": stage, "batch_size": bs, "variant": variant,
                         "error": f"{type(exc).__name__}: {exc}"})
    return {"resolution": list(RESOLUTION), "steps_per_case": steps, "threads": torch.get_num_threads(),
            "cases": rows}


def format_table(r: dict) -> str:
    w, h = r["resolution"]
    lines = [f"training step at {w}×{h} (random tensors), median of {r['steps_per_case']} steps, fp32 and bf16 "
             f"alternating, {r['threads']} threads",
             "", "| method | stage | batch | fp32 samples/s | bf16 samples/s | bf16 speed-up |", "|---|---|---|---|---|---|"]
    for c in r["cases"]:
        variant = c.get("variant", "authors")
        stage = c["stage"] if variant == "authors" else f"{c['stage']} ({variant})"
        if "error" in c:
            lines.append(f"| {c['method']} | {stage} | {c['batch_size']} | — | — | unavailable: {c['error']} |")
            continue
        lines.append(f"| {c['method']} | {stage} | {c['batch_size']} | {c['fp32_samples_per_s']:.2f} | "
                     f"{c['bf16_samples_per_s']:.2f} | {c['speedup']:.2f}× |")
    return "\n".join(lines)
