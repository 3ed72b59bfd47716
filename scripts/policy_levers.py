#!/usr/bin/env python3
"""The policy lever study of docs/policy.md: each row is a recipe, trained with several seeds on
ground-truth grids and judged in closed loop on the validation episodes (never the test episodes).

    python scripts/policy_levers.py --out runs/levers --rows paper bn-recal ... --seeds 0 1 2

Per (row, seed): ``stereonav train`` into OUT/ROW/seed_S, then ``stereonav eval --episode-set val
--scenes val`` into OUT/ROW/seed_S/val. Resumable: a finished train or eval is skipped. The table
(OUT/levers.json and OUT/levers.md) is rebuilt from every finished eval after each run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

# The data each row trains on, keyed by name; paths given on the command line (--data NAME=DIR).
# Row = (data name, train arguments). Every row reads 16³ grids (--grid 16): the 64³ encoder costs
# ~4× more per sample on this CPU, and the lever study has to fit in a session (docs/policy.md).
PAPER = ["--batch-size", "8", "--frame-stride", "10", "--epochs", "policy=20", "--no-amp"]
OPT = ["--batch-size", "128", "--frame-stride", "1", "--lr-schedule", "cosine", "--weight-decay", "1e-4", "--no-amp"]
ROWS: dict[str, tuple[str, list[str]]] = {
    "paper": ("demos", PAPER),
    "paper+bn-recal": ("demos", PAPER + ["--bn-recalibration", "2000"]),
    "opt": ("demos", OPT + ["--epochs", "policy=8", "--model-option", "norm=layer"]),
    "opt+cls": ("demos", OPT + ["--epochs", "policy=8", "--model-option", "norm=layer",
                                "--model-option", "head=classification"]),
    "opt+cls+mem": ("demos", OPT + ["--epochs", "policy=8", "--model-option", "norm=layer",
                                    "--model-option", "head=classification", "--model-option", "memory=fused"]),
    "opt+cls+mem+1000demos": ("demos1000", OPT + ["--epochs", "policy=3", "--model-option", "norm=layer",
                                                  "--model-option", "head=classification",
                                                  "--model-option", "memory=fused"]),
    "opt+cls+1000demos": ("demos1000", OPT + ["--epochs", "policy=3", "--model-option", "norm=layer",
                                              "--model-option", "head=classification"]),
    "opt+cls+guide": ("demos", OPT + ["--epochs", "policy=8", "--model-option", "norm=layer",
                                      "--model-option", "head=classification", "--model-option", "guidance=waypoint"]),
    "opt+cls+guide+1000demos": ("demos1000", OPT + ["--epochs", "policy=3", "--model-option", "norm=layer",
                                                    "--model-option", "head=classification",
                                                    "--model-option", "guidance=waypoint"]),
}


THREADS = 1


def run(cmd: list[str], log: Path) -> None:
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a") as f:
        f.write(f"$ {' '.join(cmd)}\n")
        f.flush()
        env = dict(os.environ, OMP_NUM_THREADS=str(THREADS), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        rc = subprocess.call(cmd, stdout=f, stderr=subprocess.STDOUT, env=env)
    if rc:
        raise SystemExit(f"failed (rc {rc}): {' '.join(cmd)}; see {log}")


def table(out: Path) -> list[dict]:
    from stereonav.envs.metrics import record_difficulty

    rows = []
    for row_dir in sorted(p for p in out.iterdir() if p.is_dir()):
        per_seed = []
        for seed_dir in sorted(row_dir.glob("seed_*")):
            summary = seed_dir / "val" / "summary.json"
            if not summary.exists():
                continue
            recs = [json.loads(line) for line in (seed_dir / "val" / "episodes.jsonl").read_text().splitlines()]
            sr = float(np.mean([r["success"] for r in recs]))
            buckets = {}
            for r in recs:
                buckets.setdefault(record_difficulty(r), []).append(r["success"])
            metrics_path = seed_dir / "metrics.jsonl"  # none for an untrained reference (the planner)
            metrics = sorted(metrics_path.read_text().splitlines()) if metrics_path.exists() else []
            seconds = sum(json.loads(m)["seconds"] for m in metrics) if metrics else None
            per_seed.append({"seed": int(seed_dir.name.split("_")[1]), "sr": sr, "n": len(recs),
                             "spl": float(np.mean([r["spl"] for r in recs])),
                             "collision_ended": int(sum(r["collisions"] > 0 and not r["success"] for r in recs)),
                             "sr_by_bucket": {k: float(np.mean(v)) for k, v in sorted(buckets.items())},
                             "train_seconds": seconds})
        if per_seed:
            srs = [s["sr"] for s in per_seed]
            rows.append({"row": row_dir.name, "seeds": per_seed, "sr_mean": float(np.mean(srs)),
                         "sr_spread": float(np.std(srs, ddof=1)) if len(srs) > 1 else None})
    return rows


def write_table(out: Path) -> None:
    rows = table(out)
    (out / "levers.json").write_text(json.dumps(rows, indent=1) + "\n")
    lines = ["| row | SR val (mean ± sd over seeds) | per seed | SPL | ended by a collision | SR < 1.05 / 1.05–1.3 / ≥ 1.3 | train min / seed |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        seeds = r["seeds"]
        spread = f" ± {r['sr_spread']:.2f}" if r["sr_spread"] is not None else ""
        per = " / ".join(f"{s['sr']:.2f}" for s in seeds)
        spl = np.mean([s["spl"] for s in seeds])
        coll = np.mean([s["collision_ended"] / s["n"] for s in seeds])
        bk = []
        for b in ("<1.05", "1.05-1.3", ">=1.3"):
            vals = [s["sr_by_bucket"][b] for s in seeds if b in s["sr_by_bucket"]]
            bk.append(f"{np.mean(vals):.2f}" if vals else "–")
        mins = [s["train_seconds"] / 60 for s in seeds if s["train_seconds"]]
        lines.append(f"| {r['row']} | {r['sr_mean']:.2f}{spread} | {per} | {spl:.2f} | {coll:.0%} | {' / '.join(bk)} | "
                     f"{f'{np.mean(mins):.1f}' if mins else '–'} |")
    (out / "levers.md").write_text("\n".join(lines) + "\n")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--rows", nargs="+", default=list(ROWS), choices=list(ROWS))
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--data", action="append", default=[], metavar="NAME=DIR", help="the datasets the rows name")
    p.add_argument("--episodes-per-scene", type=int, default=4, help="validation episodes per validation scene")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--table-only", action="store_true")
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.table_only:
        write_table(args.out)
        return 0
    global THREADS
    THREADS = args.threads
    data = dict(d.split("=", 1) for d in args.data)
    exe = [sys.executable, "-m", "stereonav.cli.main"]
    for seed in args.seeds:
        for name in args.rows:
            source, train_args = ROWS[name]
            if source not in data:
                raise SystemExit(f"row {name!r} needs --data {source}=DIR")
            run_dir = args.out / name / f"seed_{seed}"
            t0 = time.time()
            if not (run_dir / "model.pt").exists():
                resume = ["--resume"] if (run_dir / "checkpoints" / "last.pt").exists() else []
                run(exe + ["train", "--method", "gt-grid", "--grid", "16", "--data", data[source], "--out", str(run_dir),
                           "--seed", str(seed), "--threads", str(args.threads), "--no-progress", *train_args, *resume],
                    run_dir.parent / f"seed_{seed}.log")
            if not (run_dir / "val" / "summary.json").exists():
                run(exe + ["eval", "--method", "gt-grid", "--checkpoint", str(run_dir / "model.pt"), "--episode-set", "val",
                           "--scenes", "val", "--episodes-per-scene", str(args.episodes_per_scene),
                           "--out", str(run_dir / "val"), "--no-progress"],
                    run_dir.parent / f"seed_{seed}.log")
            write_table(args.out)
            print(f"[levers] {name} seed {seed} done in {time.time() - t0:.0f}s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
