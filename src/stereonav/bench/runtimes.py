"""``stereonav bench --runtimes``: one agent's network (perception + policy, batch 1) under every runtime.

Runtimes (:data:`RUNTIMES`): eager PyTorch fp32 (the reference of every ratio), the optimised
copy in fp32 and in bf16 autocast (:func:`~stereonav.policy.inference.optimize_for_inference`,
what ``stereonav eval`` runs), and ONNX Runtime and OpenVINO on the export
(:mod:`stereonav.policy.export`, fp32). Each runtime is timed in a process of its own (:func:`time_runtimes`), in interleaved
rounds; the median over rounds is reported. Models: the shipped SNN at its 336×188, and an SNN of the same
architecture (random weights) at 672×376.
"""

from __future__ import annotations

import statistics
import tempfile
from pathlib import Path

import torch

RUNTIMES = ("eager_fp32", "opt_fp32", "opt_bf16", "onnx", "openvino")


def build_source(source: dict):
    """The model a source names: ``{"checkpoint": PATH}`` or ``{"method", "width", "height", ...}`` (seed 0)."""
    from stereonav.geometry.camera import CameraSpec
    from stereonav.policy import build_model
    from stereonav.policy.checkpoint import load_checkpoint

    if source.get("checkpoint"):
        model, _, _ = load_checkpoint(source["checkpoint"], expected_method=source["method"])
        return model.eval()
    torch.manual_seed(0)
    options = {k: v for k, v in source.items() if k not in ("method", "width", "height", "checkpoint")}
    return build_model(source["method"], camera=CameraSpec(source["width"], source["height"]), **options).eval()


def _child(runtime: str, source: dict, export_dir: str | None, calls: int, threads: int) -> float:
    """In a fresh process: median seconds of ``calls`` batch-1 ``predict_action`` calls under ``runtime``."""
    from stereonav.evaluation.cost import random_inputs, time_call

    torch.set_num_threads(threads)
    model = build_source(source)
    batch = random_inputs(model.config.camera)  # random images and voxels, a goal and a waypoint
    if runtime == "eager_fp32":
        def fn():
            with torch.inference_mode():
                return model.predict_action(batch)
    elif runtime in ("onnx", "openvino"):
        from stereonav.policy.export import OnnxModel

        if export_dir is None:
            raise ValueError(f"the {runtime} runtime runs an export directory; none given")
        onnx_model = OnnxModel(export_dir, threads=threads, engine="openvino" if runtime == "openvino" else "onnxruntime")
        fn = lambda: onnx_model.predict_action(batch)  # noqa: E731
    else:
        from stereonav.policy.inference import optimize_for_inference

        fast = optimize_for_inference(model, bf16=runtime == "opt_bf16")
        fn = lambda: fast.predict_action(batch)  # noqa: E731
    return time_call(fn, calls, warmup=2)["median_ms"] / 1e3


def time_runtimes(source: dict, rounds: int = 3, calls: int = 10, threads: int = 2) -> dict:
    """``{runtime: {median_ms, hz, ratio_to_eager_fp32, rounds}}`` (or a string saying why not).

    Every (round, runtime) runs in its own process, the runtimes in turn within a round: in one
    process the runtimes' thread pools slow each other down (docs/models.md: the optimised bf16
    path took 104 ms a call beside an ONNX Runtime session and 69 ms alone), and interleaving
    the rounds spreads a load change over all of them. Each child runs its runtime at its fastest
    setting (docs/models.md): OpenMP's default wait policy for torch (the CLI's
    ``OMP_WAIT_POLICY=PASSIVE`` is removed: it made the optimised bf16 SNN ~1.4× slower) and ORT
    without spinning threads (spinning made it ~1.5× slower on a 2-core CPU). The ONNX
    export is made once, here.
    """
    import json
    import os
    import subprocess
    import sys

    from stereonav.policy.export import export_onnx

    out: dict = {}
    with tempfile.TemporaryDirectory(prefix="stereonav-bench-") as tmp:
        export_dir = Path(tmp) / "export"
        live = list(RUNTIMES)
        try:
            export_onnx(build_source(source), source["method"], export_dir)
        except Exception as exc:  # noqa: BLE001 - a runtime that cannot run is reported, not fatal
            for name in ("onnx", "openvino"):
                out[name] = f"unavailable: {str(exc).splitlines()[0]}"
                live.remove(name)
        from stereonav.cpu import has_amx_bf16

        if not has_amx_bf16():  # emulated: ~10× slower than fp32, and LearnedAgent never picks it
            out["opt_bf16"] = "skipped: no AMX-BF16 on this CPU (bf16 is emulated; eval runs fp32 here)"
            live.remove("opt_bf16")
        try:
            import openvino  # noqa: F401
        except ImportError:
            if "openvino" in live:
                out["openvino"] = "unavailable: pip install -e .[openvino]"
                live.remove("openvino")
        samples: dict[str, list[float]] = {k: [] for k in live}
        code = ("import json, sys; from stereonav.bench.runtimes import _child; "
                "a = json.loads(sys.argv[1]); print(json.dumps(_child(**a)))")
        for _ in range(rounds):
            for name in live:
                args = {"runtime": name, "source": source, "export_dir": str(export_dir), "calls": calls,
                        "threads": threads}
                env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
                proc = subprocess.run([sys.executable, "-c", code, json.dumps(args)], capture_output=True, text=True,
                                      env=env)
                if proc.returncode != 0:
                    raise RuntimeError(f"timing {name} failed: {proc.stderr.strip().splitlines()[-1:]}")
                samples[name].append(float(proc.stdout.strip().splitlines()[-1]))
    ref = statistics.median(samples["eager_fp32"])
    for name, times in samples.items():
        med = statistics.median(times)
        out[name] = {"median_ms": med * 1e3, "hz": 1.0 / med, "ratio_to_eager_fp32": ref / med, "rounds": rounds,
                     "calls_per_round": calls}
    return out


def run(quick: bool = False, resolutions=((336, 188), (672, 376))) -> dict:
    from stereonav.evaluation.cost import _loadavg
    from stereonav.pipeline.agents import shipped_checkpoint
    from stereonav.policy.checkpoint import read_checkpoint

    shipped = shipped_checkpoint("snn")
    shipped_config = read_checkpoint(shipped)["config"]
    cam = shipped_config["camera"]
    # the other resolutions get the shipped architecture (random weights): everything but the camera
    architecture = {k: v for k, v in shipped_config.items() if k not in ("camera", "stage")}
    results: dict = {"threads": 2, "load_average_start": _loadavg(), "rows": []}
    for w, h in resolutions[:1] if quick else resolutions:
        if (w, h) == (cam["width"], cam["height"]):
            source, label = {"method": "snn", "checkpoint": str(shipped)}, "shipped snn_cpu.pt"
        else:
            source, label = {"method": "snn", "width": w, "height": h, **architecture}, "snn, random weights"
        rounds, calls = (2, 5) if quick or w >= 600 else (3, 10)
        results["rows"].append({"method": "snn", "resolution": f"{w}x{h}", "model": label,
                                "latency": time_runtimes(source, rounds, calls)})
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
