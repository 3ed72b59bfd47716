"""``stereonav bench``: the performance benchmarks (simulator, environment, dataset, models, training,
the training step's modes, inference runtimes)."""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import sys

SUITES = ("sim", "env", "dataset", "models", "train", "compile", "runtimes")
DEFAULT_SUITES = ("sim", "env", "dataset")  # the quick ones; models and train take minutes


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout and nothing else there")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (noisier numbers)")
    for s in SUITES:
        p.add_argument(f"--{s}", action="store_true",
                       help=f"run the {s} benchmarks" + (" (one of the suites run when none is named)"
                                                         if s in DEFAULT_SUITES else ""))
    p.add_argument("--all", action="store_true", help="run every suite")
    p.add_argument("--methods", nargs="+", default=None, metavar="METHOD",
                   help="models / train suites: only these methods (snn, gt-grid, resnet, mono-depth, "
                        "stereo-depth, sgbm); stereo-depth at 672×376 alone takes minutes on 2 cores")


def machine_info() -> dict:
    import os

    import torch

    from stereonav.cli.allocator import active_allocator

    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        "allocator": active_allocator(),
    }


def run(args: argparse.Namespace) -> int:
    if args.methods:
        from stereonav.evaluation.cost import METHODS

        unknown = [m for m in args.methods if m not in METHODS]
        if unknown:
            raise SystemExit(f"stereonav bench: unknown method(s) {', '.join(unknown)}; choose from {', '.join(METHODS)}")
    chosen = [s for s in SUITES if getattr(args, s) or args.all]
    if not chosen:
        chosen = list(DEFAULT_SUITES)
    results: dict = {"machine": machine_info()}
    log = sys.stderr if args.json else sys.stdout
    for s in chosen:
        mod = importlib.import_module(f"stereonav.bench.{s}")
        print(f"[bench] {s} ...", file=sys.stderr, flush=True)
        kwargs = {}
        if args.methods and s in ("models", "train"):
            kwargs = {"methods": tuple(args.methods)}
        results[s] = mod.run(quick=args.quick, **kwargs)
        if not args.json:
            print(f"\n## {s}\n", file=log)
            print(mod.format_table(results[s]), file=log)
    if args.json:
        json.dump(results, sys.stdout, indent=1, default=float)
        sys.stdout.write("\n")
    return 0
