"""The SNN perception training step in eager mode, channels-last, and under ``torch.compile`` (fp32).

``stereonav bench --compile``. One optimiser step of the perception stage at batch 8 of 336×188
random tensors, for one perception design (default the slim half-resolution one the shipped SNN
uses, docs/training.md). The modes:

* ``eager`` — the trainer's step as it runs (:func:`stereonav.train.trainer.train_step`);
* ``channels-last`` — the same with every 2-D convolution's weight in ``channels_last`` and every
  3-D one's in ``channels_last_3d`` (oneDNN then picks its blocked NHWC kernels);
* ``compile`` — the model under ``torch.compile`` (Inductor: forward and loss fused, the backward
  traced by AOTAutograd). Its first step compiles; that time is reported apart (``compile_s``).

Each mode gets the same initial weights and the same batch, and the modes alternate step by step
so that a load change on a shared machine hits them alike; the losses are returned to show the
modes compute the same thing.
"""

from __future__ import annotations

import statistics
import sys
import time

from stereonav.bench.train import PERCEPTION_VARIANTS, RESOLUTION, _setup, random_batch

MODES = ("eager", "channels-last", "compile")
BATCH_SIZE = 8


def to_channels_last(model) -> None:
    """Every 2-D conv weight to ``channels_last``, every 3-D one to ``channels_last_3d`` (in place)."""
    import torch
    from torch import nn

    for m in model.modules():
        if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
            m.weight.data = m.weight.data.contiguous(memory_format=torch.channels_last)
        elif isinstance(m, (nn.Conv3d, nn.ConvTranspose3d)):
            m.weight.data = m.weight.data.contiguous(memory_format=torch.channels_last_3d)


def _prepare(mode: str, variant: str, batch_size: int):
    import torch

    model, cfg, optimizer = _setup("snn", "perception", batch_size, amp=False, variant=variant)
    if mode == "channels-last":
        to_channels_last(model)
    elif mode == "compile":
        model = torch.compile(model, dynamic=False)
    return model, cfg, optimizer


def measure(variant: str = "slim half-res", batch_size: int = BATCH_SIZE, steps: int = 3,
            modes=MODES) -> dict:
    """Median samples/s of ``steps`` steps per mode after one warm-up step (the compile, for ``compile``)."""
    import torch

    from stereonav.train.stages import stage_keys
    from stereonav.train.trainer import train_step

    runs, rows = {}, {}
    for mode in modes:
        try:
            runs[mode] = _prepare(mode, variant, batch_size)
        except Exception as exc:  # noqa: BLE001 — a mode this torch build cannot set up is reported, not fatal
            rows[mode] = {"mode": mode, "error": f"{type(exc).__name__}: {exc}"}
    if not runs:
        return {"variant": variant, "batch_size": batch_size, "modes": list(rows.values())}
    first = next(iter(runs.values()))[0]
    batch = random_batch(stage_keys("snn", "perception", getattr(first, "_orig_mod", first)), batch_size, *RESOLUTION)
    device = torch.device("cpu")
    times: dict[str, list[float]] = {m: [] for m in runs}
    losses: dict[str, list[float]] = {m: [] for m in runs}
    warm: dict[str, float] = {}
    for i in range(1 + steps):
        for mode in list(runs):
            model, cfg, optimizer = runs[mode]
            t0 = time.perf_counter()
            try:
                loss, _ = train_step(model, batch, optimizer, cfg, device)
            except Exception as exc:  # noqa: BLE001 — e.g. Inductor without a C++ compiler
                rows[mode] = {"mode": mode, "error": f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}"}
                del runs[mode]
                continue
            dt = time.perf_counter() - t0
            if i == 0:
                warm[mode] = dt
            else:
                times[mode].append(dt)
            losses[mode].append(loss)
    eager = statistics.median(times["eager"]) if "eager" in runs else None
    for mode in runs:
        step = statistics.median(times[mode])
        rows[mode] = {"mode": mode, "step_s": step, "samples_per_s": batch_size / step,
                      "vs_eager": (eager / step) if eager else None, "first_step_s": warm[mode],
                      "losses": losses[mode]}
    return {"variant": variant, "options": PERCEPTION_VARIANTS[variant], "batch_size": batch_size,
            "steps": steps, "modes": [rows[m] for m in modes if m in rows]}


def run(quick: bool = False) -> dict:
    import torch

    print("[bench] compile: SNN perception step, eager vs channels-last vs torch.compile ...", file=sys.stderr,
          flush=True)
    r = measure(steps=2 if quick else 3)
    return {"resolution": list(RESOLUTION), "threads": torch.get_num_threads(), **r}


def format_table(r: dict) -> str:
    w, h = r["resolution"]
    lines = [f"SNN perception training step ({r['variant']}), batch {r['batch_size']} at {w}×{h}, fp32, "
             f"median of {r.get('steps', '?')} steps after one warm-up, modes alternating, {r['threads']} threads",
             "", "| mode | step (s) | samples/s | × eager | first step (s) |", "|---|---:|---:|---:|---:|"]
    for m in r["modes"]:
        if "error" in m:
            lines.append(f"| {m['mode']} | — | — | — | unavailable: {m['error']} |")
            continue
        ratio = f"{m['vs_eager']:.2f}" if m.get("vs_eager") else "—"
        lines.append(f"| {m['mode']} | {m['step_s']:.2f} | {m['samples_per_s']:.2f} | {ratio} | "
                     f"{m['first_step_s']:.1f} |")
    return "\n".join(lines)
