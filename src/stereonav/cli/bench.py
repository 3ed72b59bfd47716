"""``stereonav bench``: the performance benchmarks (simulator, environment, dataset, models, training)."""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import sys

SUITES = ("sim", "env", "dataset", "models", "train")


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout and nothing else there")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (noisier numbers)")
    for s in SUITES:
        p.add_argument(f"--{s}", action="store_true", help=f"run the {s} benchmarks (default: sim, env, dataset)")
    p.add_argument("--all", action="store_true", help="run every suite")


def machine_info() -> dict:
    import os

    import torch

    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
    }


def run(args: argparse.Namespace) -> int:
    chosen = [s for s in SUITES if getattr(args, s) or args.all]
    if not chosen:
        chosen = ["sim", "env", "dataset"]
    results: dict = {"machine": machine_info()}
    log = sys.stderr if args.json else sys.stdout
    for s in chosen:
        mod = importlib.import_module(f"stereonav.bench.{s}")
        print(f"[bench] {s} ...", file=sys.stderr, flush=True)
        results[s] = mod.run(quick=args.quick)
        if not args.json:
            print(f"\n## {s}\n", file=log)
            print(mod.format_table(results[s]), file=log)
    if args.json:
        json.dump(results, sys.stdout, indent=1, default=float)
        sys.stdout.write("\n")
    return 0
