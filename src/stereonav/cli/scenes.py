"""``stereonav scenes [--json]``: the named scenes with their split, style, size and rooms."""

from __future__ import annotations

import argparse
import json


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object {'scenes': [...]} on stdout")


def run(args: argparse.Namespace) -> int:
    from stereonav.sim.scenes import STYLES, list_scenes

    rows = [s.summary() for s in list_scenes()]
    if args.json:
        print(json.dumps({"scenes": rows, "styles": list(STYLES)}))
        return 0
    header = f"{'name':<13} {'split':<6} {'style':<10} {'size (m)':<11} {'rooms':>5} {'doors':>5} {'objects':>7}"
    print(header)
    print("-" * len(header))
    for r in rows:
        size = f"{r['width_m']:.1f}×{r['depth_m']:.1f}"
        print(f"{r['name']:<13} {r['split']:<6} {r['style']:<10} {size:<11} {r['rooms']:>5} {r['doors']:>5} {r['objects']:>7}")
    print(f"\nalso: procedural:STYLE:SEED with STYLE in {', '.join(STYLES)} (e.g. procedural:office:1234)")
    return 0
