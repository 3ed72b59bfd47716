"""``stereonav report``: the tables and figures of a directory of evaluations (``episodes.jsonl`` files)."""

from __future__ import annotations

import argparse
from pathlib import Path


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("results", type=Path, help="a directory of episodes.jsonl files (searched recursively), or one .jsonl")
    p.add_argument("--out", type=Path, required=True, help="report directory (report.md, tables, figures)")
    p.add_argument("--cost", type=Path, default=None, help="a cost table (stereonav bench --models --json)")
    p.add_argument("--no-paper", action="store_true", help="leave the paper's numbers out of the tables")


def run(args: argparse.Namespace) -> int:
    import json

    from stereonav.errors import StereoNavError
    from stereonav.evaluation.report import write_report

    if not args.results.exists():
        raise StereoNavError(f"no such results: {args.results}")
    cost = json.loads(args.cost.read_text()) if args.cost else None
    paths = write_report(args.results, args.out, cost_table=cost, paper_compare=not args.no_paper)
    print(paths["report"])
    return 0
