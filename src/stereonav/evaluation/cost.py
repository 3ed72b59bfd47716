"""The computation cost of every method's network (`stereonav bench --models`, the reproduction's cost table): parameters, MACs and CPU latency.

For each method and resolution: parameters (perception / policy / total), MACs of one forward
pass at batch 1 (fvcore's ``FlopCountAnalysis``, which counts one fused multiply-add as one
"flop", i.e. MACs; SGBM's OpenCV matcher is not a network and is not counted), and latency of
perception + policy at batch 1 on the CPU (``torch.set_num_threads(2)``; median and minimum of
``repeats`` timed runs after warm-up) for the :data:`VARIANTS` (eager fp32 / bf16 autocast, and
:func:`stereonav.policy.inference.optimize_for_inference` in fp32 / bf16 / bf16 + torch.compile).
``run(quick=False)`` also measures a training step of SNN (joint stage) at batch 16.

The paper's Table III is kept in ``PAPER_TABLE`` for the side-by-side in docs/models.md.
"""

from __future__ import annotations

import logging
import statistics
import time
from collections.abc import Callable

import torch

from stereonav.constants import ACTION, DEPTH, GOAL, LEFT, RIGHT, VOXELS, WAYPOINT
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import POLICY_GRID_SIZES
from stereonav.methods import learned_methods

METHODS = learned_methods()
PAPER_TABLE = {  # paper Table III: MACs, params (at 672×376 on an RTX 4070)
    "resnet": {"macs_g": 1.82, "params_m": 11.35},
    "mono-depth": {"macs_g": 91.38, "params_m": 35.52, "note": "Depth Anything"},
    "stereo-depth": {"macs_g": 300.34, "params_m": 13.11, "note": "MobileStereoNet"},
    "snn": {"macs_g": 9.53, "params_m": 1.15},
}


def random_inputs(camera: CameraSpec, b: int = 1, n: int = 64) -> dict:
    g = torch.Generator().manual_seed(0)
    h, w = camera.height, camera.width
    return {
        LEFT: torch.randint(0, 256, (b, h, w, 3), dtype=torch.uint8, generator=g),
        RIGHT: torch.randint(0, 256, (b, h, w, 3), dtype=torch.uint8, generator=g),
        DEPTH: torch.rand(b, h, w, generator=g) * 5 + 0.5,
        VOXELS: (torch.rand(b, n, n, n, generator=g) < 0.03).to(torch.uint8),
        GOAL: torch.randn(b, 3, generator=g),
        ACTION: torch.randn(b, 2, generator=g),
        WAYPOINT: torch.randn(b, 3, generator=g),  # read only by waypoint-guided models
    }


def _params(model) -> dict[str, float]:
    total = sum(p.numel() for p in model.parameters())
    policy = sum(p.numel() for p in model.policy.parameters())
    enc = getattr(model, "obstacle_encoder", None)
    if enc is not None:
        policy += sum(p.numel() for p in enc.parameters())
    return {"params_m": total / 1e6, "policy_params_m": policy / 1e6, "perception_params_m": (total - policy) / 1e6}


class _ActionWrapper(torch.nn.Module):
    """fvcore traces modules with tensor inputs: rebuild the batch dict inside."""

    def __init__(self, model, keys):
        super().__init__()
        self.model, self.keys = model, keys

    def forward(self, *tensors):
        return self.model.predict_action(dict(zip(self.keys, tensors)))


def count_macs(model, batch: dict) -> float:
    """MACs (fvcore 'flops') of ``predict_action`` on ``batch``."""
    from fvcore.nn import FlopCountAnalysis

    for name in ("fvcore", "fvcore.nn.jit_analysis"):
        logging.getLogger(name).setLevel(logging.ERROR)
    keys = [k for k in (LEFT, RIGHT, VOXELS, GOAL) if k in batch]
    wrapper = _ActionWrapper(model, keys).eval()
    with torch.no_grad():
        analysis = FlopCountAnalysis(wrapper, tuple(batch[k] for k in keys))
        analysis.unsupported_ops_warnings(False).uncalled_modules_warnings(False)
        return float(analysis.total())


def grid_size_cost(camera: CameraSpec, sizes=POLICY_GRID_SIZES) -> dict[int, dict[str, int]]:
    """``{n: {"params", "macs"}}`` of the whole SNN built on an n³ grid (the columns of paper Table IV).

    The grid-size ablation runs on ground-truth grids, but the paper's MACs / Params there are
    those of the SNN that would decode and read that grid; both are deterministic, so this is
    cheap (about a second per size) and needs no timing.
    """
    from stereonav.policy import build_model

    out = {}
    for n in sizes:
        torch.manual_seed(0)
        model = build_model("snn", camera=camera, policy_grid=n).eval()
        out[n] = {"params": sum(p.numel() for p in model.parameters()),
                  "macs": int(round(count_macs(model, random_inputs(camera, n=n))))}
    return out


def time_call(fn: Callable[[], object], repeats: int, warmup: int = 2) -> dict[str, float]:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    med = statistics.median(times)
    return {"median_ms": med * 1e3, "min_ms": min(times) * 1e3, "hz": 1.0 / med, "repeats": repeats}


VARIANTS = ("fp32", "bf16", "opt_fp32", "opt_bf16", "opt_bf16_compiled")
"""Latency variants: eager fp32; eager under bf16 autocast; ``optimize_for_inference`` (BN folded,
exact rewrites, channels-last) in fp32 and bf16; and the latter compiled with TorchInductor."""


def _latencies(model, method: str, batch: dict, repeats: int, warmup: int, variants=VARIANTS) -> dict[str, dict]:
    from stereonav.policy.inference import optimize_for_inference

    out = {}
    for variant in variants:
        if variant in ("bf16", "opt_bf16", "opt_bf16_compiled") and method in ("sgbm", "gt-grid"):
            continue  # a 15-MMAC policy: nothing for bf16 to win
        if variant == "opt_bf16_compiled" and method != "snn":
            continue
        if variant.startswith("opt"):
            runner = optimize_for_inference(model, bf16="bf16" in variant, compile="compiled" in variant)
            fn = lambda runner=runner: runner.predict_action(batch)  # noqa: E731
            if "compiled" in variant:
                fn()  # compile outside the timing
        else:
            def fn(bf16=variant == "bf16"):
                with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                    return model.predict_action(batch)
        out[variant] = time_call(fn, repeats, warmup)
    return out


def train_step_rate(camera: CameraSpec, batch_size: int = 16, steps: int = 3, bf16: bool = False) -> dict[str, float]:
    """Samples/s of one SNN joint-stage Adam step (forward + backward + update) at ``batch_size``."""
    from stereonav.policy import build_model

    model = build_model("snn", camera=camera, stage="joint").train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    batch = random_inputs(camera, batch_size)

    def step():
        opt.zero_grad(set_to_none=True)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss, _ = model(batch)
        loss.backward()
        opt.step()

    t = time_call(step, steps, warmup=1)
    return {"batch": batch_size, "step_s": t["median_ms"] / 1e3, "samples_per_s": batch_size * t["hz"], "bf16": bf16}


def _loadavg() -> float | None:
    """1-minute load average (the machine is shared: timings are only as good as it was idle)."""
    try:
        with open("/proc/loadavg") as f:
            return float(f.read().split()[0])
    except OSError:
        return None


def run(quick: bool = False, resolutions=((336, 188), (672, 376)), methods=METHODS, progress: bool = True,
        method_options: dict | None = None) -> dict:
    """Benchmark every method at every resolution; ``quick`` = fewer repeats, first resolution only.

    ``method_options`` (``{method: {field: value}}``, a preset's ``model.method_options``) builds a
    method as that preset trains it (e.g. ``stereo-depth`` at ``stereo_scale`` 0.5); each row
    records the options it was built with. Progress lines go to stderr (``progress=False``
    silences them); stdout stays clean for --json.
    """
    import sys

    from stereonav.policy import build_model

    def say(msg: str) -> None:
        if progress:
            print(f"[bench --models] {msg}", file=sys.stderr, flush=True)

    torch.set_num_threads(2)
    if quick:
        resolutions = resolutions[:1]
    results: dict = {"threads": torch.get_num_threads(), "rows": [], "paper": PAPER_TABLE,
                     "load_average_start": _loadavg()}
    for w, h in resolutions:
        camera = CameraSpec(w, h)
        batch = random_inputs(camera)
        for method in methods:
            torch.manual_seed(0)
            options = dict((method_options or {}).get(method, {}))
            model = build_model(method, camera=camera, **options).eval()
            scaled = float(options.get("stereo_scale", 1.0)) < 1.0
            very_slow = method == "stereo-depth" and w >= 600 and not scaled  # ~10–60 s per call on 2 cores
            slow = method == "stereo-depth" or w >= 600
            repeats = 1 if very_slow else 3 if (quick or slow) else 20
            variants = ("fp32", "opt_bf16") if very_slow else VARIANTS
            row = {"method": method, "resolution": f"{w}x{h}", **_params(model)}
            if options:
                row["options"] = options
            row["macs_g"] = count_macs(model, batch) / 1e9
            row["latency"] = _latencies(model, method, batch, repeats, 1 if slow else 2, variants)
            results["rows"].append(row)
            say(f"{method} {w}x{h}: " + ", ".join(f"{k} {v['median_ms']:.0f} ms" for k, v in row["latency"].items()))
    if not quick:
        results["train_step"] = train_step_rate(CameraSpec(*resolutions[0]), 16)
        results["train_step_bf16"] = train_step_rate(CameraSpec(*resolutions[0]), 16, bf16=True)
    results["load_average_end"] = _loadavg()
    return results


def format_table(results: dict) -> str:
    """A Markdown table: one row per method and resolution."""
    head = ("| method | resolution | params (M) | MACs (G) | fp32 ms (Hz) | bf16 ms (Hz) | "
            "optimised fp32 ms (Hz) | optimised bf16 ms (Hz) | + compiled ms (Hz) |")
    lines = [head, "|---|---|---:|---:|---:|---:|---:|---:|---:|"]

    def cell(lat: dict | None) -> str:
        return "–" if lat is None else f"{lat['median_ms']:.1f} ({lat['hz']:.1f})"

    for r in results["rows"]:
        lat = r["latency"]
        cells = " | ".join(cell(lat.get(v)) for v in VARIANTS)
        lines.append(f"| {r['method']} | {r['resolution']} | {r['params_m']:.2f} | {r['macs_g']:.2f} | {cells} |")
    for key in ("train_step", "train_step_bf16"):
        if key in results:
            t = results[key]
            kind = "bf16 autocast" if t["bf16"] else "fp32"
            lines.append("")
            lines.append(f"SNN joint training step ({kind}), batch {t['batch']}: {t['step_s']:.2f} s "
                         f"({t['samples_per_s']:.1f} samples/s)")
    return "\n".join(lines)
