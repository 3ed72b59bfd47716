"""``stereonav bench --runtimes``: one agent's network (perception + policy, batch 1) under every runtime.

Runtimes (:data:`RUNTIMES`): eager PyTorch fp32 (the reference of every ratio), the optimised
copy in fp32 and in bf16 autocast (:func:`~stereonav.policy.inference.optimize_for_inference`,
what ``stereonav eval`` runs), and ONNX Runtime on the export (:mod:`stereonav.policy.export`,
fp32). The runtimes are timed in interleaved rounds (each round times every runtime once, several
calls each), and the median over rounds is reported, so that a load change on a shared machine
falls on all of them alike. Models: the shipped SNN at its 336×188, and an SNN of the same
architecture (random weights) at 672×376.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import torch

RUNTIMES = ("eager_fp32", "opt_fp32", "opt_bf16", "onnx")


def _batch(camera, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {"left": torch.randint(0, 255, (1, camera.height, camera.width, 3), dtype=torch.uint8, generator=g),
            "right": torch.randint(0, 255, (1, camera.height, camera.width, 3), dtype=torch.uint8, generator=g),
            "goal": torch.tensor([[2.0, 1.0, 0.0]])}


def _runners(model, method: str, workdir: Path) -> dict:
    from stereonav.policy.export import OnnxModel, export_onnx
    from stereonav.policy.inference import optimize_for_inference

    out = {}
    for name in RUNTIMES:
        if name == "eager_fp32":
            def fn(batch, m=model):
                with torch.inference_mode():
                    return m.predict_action(batch)
        elif name == "onnx":
            try:
                export_onnx(model, method, workdir / f"{method}_{id(model)}")
            except Exception as exc:  # noqa: BLE001 - a runtime that cannot run is reported, not fatal
                out[name] = f"unavailable: {exc}"
                continue
            onnx_model = OnnxModel(workdir / f"{method}_{id(model)}", threads=torch.get_num_threads())
            fn = onnx_model.predict_action
        else:
            fn = optimize_for_inference(model, bf16=name == "opt_bf16").predict_action
        out[name] = fn
    return out


def time_runtimes(model, method: str, batch: dict, rounds: int = 5, calls: int = 5) -> dict:
    """``{runtime: {median_ms, hz, ratio_to_eager_fp32, rounds}}`` (or a string saying why not)."""
    with tempfile.TemporaryDirectory(prefix="stereonav-bench-") as tmp:
        runners = _runners(model, method, Path(tmp))
        live = {k: v for k, v in runners.items() if callable(v)}
        for fn in live.values():  # warm-up: first-call allocations and kernel selection
            fn(batch)
        samples: dict[str, list[float]] = {k: [] for k in live}
        for _ in range(rounds):
            for name, fn in live.items():
                t = time.perf_counter()
                for _ in range(calls):
                    fn(batch)
                samples[name].append((time.perf_counter() - t) / calls)
    out: dict = {k: v for k, v in runners.items() if not callable(v)}
    ref = statistics.median(samples["eager_fp32"])
    for name, times in samples.items():
        med = statistics.median(times)
        out[name] = {"median_ms": med * 1e3, "hz": 1.0 / med, "ratio_to_eager_fp32": ref / med, "rounds": rounds,
                     "calls_per_round": calls}
    return out


def run(quick: bool = False, resolutions=((336, 188), (672, 376))) -> dict:
    from stereonav.bench.models import _loadavg
    from stereonav.evaluation.agents import shipped_checkpoint
    from stereonav.geometry.camera import CameraSpec
    from stereonav.policy import build_model
    from stereonav.policy.checkpoint import load_checkpoint

    torch.set_num_threads(2)
    results: dict = {"threads": torch.get_num_threads(), "load_average_start": _loadavg(), "rows": []}
    shipped, _, _ = load_checkpoint(shipped_checkpoint("snn"), expected_method="snn")
    for w, h in resolutions[:1] if quick else resolutions:
        camera = CameraSpec(w, h)
        if camera.resolution == shipped.config.camera.resolution:
            model, source = shipped.eval(), "shipped snn_cpu.pt"
        else:
            torch.manual_seed(0)
            model, source = build_model("snn", camera=camera).eval(), "snn, random weights"
        rounds, calls = (3, 2) if quick or w >= 600 else (5, 5)
        row = {"method": "snn", "resolution": f"{w}x{h}", "model": source,
               "latency": time_runtimes(model, "snn", _batch(camera), rounds, calls)}
        results["rows"].append(row)
    results["load_average_end"] = _loadavg()
    return results


def format_table(results: dict) -> str:
    lines = ["| model | resolution | " + " | ".join(f"{r} ms (Hz, × eager fp32)" for r in RUNTIMES) + " |",
             "|---|---|" + "---:|" * len(RUNTIMES)]
    for row in results["rows"]:
        cells = []
        for r in RUNTIMES:
            lat = row["latency"].get(r)
            cells.append(lat if isinstance(lat, str) or lat is None else
                         f"{lat['median_ms']:.1f} ({lat['hz']:.1f} Hz, ×{lat['ratio_to_eager_fp32']:.2f})")
        lines.append(f"| {row['model']} | {row['resolution']} | " + " | ".join(map(str, cells)) + " |")
    lines.append("")
    lines.append(f"{results['threads']} torch / ONNX Runtime threads; load average {results['load_average_start']} "
                 f"at the start, {results['load_average_end']} at the end")
    return "\n".join(lines)
