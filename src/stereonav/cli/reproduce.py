"""``stereonav reproduce``: collect → train every method → eval → report (resumable)."""

from __future__ import annotations

import argparse
from pathlib import Path


def configure(p: argparse.ArgumentParser) -> None:
    from stereonav.configs.presets import PRESET_NAMES
    from stereonav.methods import reproduction_runs

    runs = reproduction_runs()
    trained = ", ".join(r.name for r in runs if r.trained)
    evaluated = ", ".join(r.name for r in runs if not r.trained)
    p.add_argument("--preset", choices=PRESET_NAMES, default="cpu", help="size of the reproduction")
    p.add_argument("--out", type=Path, default=None, help="output directory; re-run the same command to resume")
    p.add_argument("--workers", type=int, default=2, help="collection worker processes")
    p.add_argument("--eval-workers", type=int, default=1, metavar="K",
                   help="evaluation worker processes, one torch thread each (as eval --workers; the records are "
                        "the same for any K): K for K cores, 1 when two reproductions share the cores")
    p.add_argument("--only", nargs="+", default=None, metavar="RUN",
                   help=f"train/evaluate only these runs ({trained}; {evaluated}: evaluated only, "
                        "planner-snn on the snn run's model)")
    p.add_argument("--list-runs", action="store_true",
                   help="print the runs, one a line, and exit (scripts/reproduce_worker.sh): the trained ones, "
                        "then the evaluated-only ones, each followed by the run whose model it reads, if any")
    p.add_argument("--status", action="store_true",
                   help="print where the reproduction in --out stands (each run's epochs and evaluated episodes, "
                        "its SR so far, whether a worker claims it) and exit; runs nothing")
    p.add_argument("--threads", type=int, default=None,
                   help="torch threads per process (speed only; 1 when two reproductions share the cores)")
    from stereonav.configs.recipes import DEFAULT_RECIPE, RECIPE_NAMES

    p.add_argument("--recipe", choices=RECIPE_NAMES, default=DEFAULT_RECIPE,
                   help="the policy recipe of every run (gt-grid-paper-recipe always uses 'paper'; docs/policy.md)")
    p.add_argument("--seeds", type=int, nargs="+", default=None, metavar="S",
                   help="also train and evaluate the cheap runs (gt-grid, its ablations, sgbm) with these "
                        "training seeds, as RUN-seedS; report/seeds.md gives SR mean ± spread over seeds")
    from stereonav.cli.options import add_set_option

    add_set_option(p)
    p.add_argument("--skip-cost", action="store_true", help="skip the computation-cost benchmark")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    from stereonav.errors import StereoNavError
    from stereonav.methods import reproduction_runs
    from stereonav.pipeline.reproduce import reproduce

    all_runs = reproduction_runs()
    if args.list_runs:  # the trained runs, then the evaluated-only ones (each with the run it reads, if any)
        print("\n".join([r.name for r in all_runs if r.trained] +
                        [f"{r.name} {r.checkpoint_from}" if r.checkpoint_from else r.name
                         for r in all_runs if not r.trained]))
        return 0
    if args.out is None:
        raise StereoNavError("--out is required")
    if args.threads is not None and args.threads < 1:
        raise StereoNavError("--threads must be at least 1")
    if args.eval_workers < 1:
        raise StereoNavError(f"--eval-workers must be at least 1, got {args.eval_workers}")
    from stereonav.cli.options import resolve_preset

    preset = resolve_preset(args.preset, args.set)  # a bad --set is a one-line error before anything is written
    runs = all_runs
    if args.only:
        known = {r.name for r in all_runs}
        bad = [n for n in args.only if n not in known]
        if bad:
            raise StereoNavError(f"unknown run(s) {', '.join(bad)}; choose from {', '.join(sorted(known))}")
        runs = tuple(r for r in all_runs if r.name in args.only)
    if args.status:
        return _print_status(args.out, runs, preset, args.seeds)
    paths = reproduce(args.preset, args.out, runs=runs, workers=args.workers, progress=not args.no_progress,
                      skip_cost=args.skip_cost, threads=args.threads, recipe=args.recipe, seeds=args.seeds,
                      overrides=args.set, eval_workers=args.eval_workers)
    print(f"report written: {paths.get('report')}")
    return 0


def _print_status(out: Path, runs, preset, seeds) -> int:
    from stereonav.errors import StereoNavError
    from stereonav.evaluation.runner import resolve_scenes
    from stereonav.pipeline.reproduce import reproduction_status, seeds_on_disk, status_markdown, with_seeds

    if not (out / "reproduce.json").is_file():
        raise StereoNavError(f"{out} holds no reproduction (no reproduce.json)")
    runs = with_seeds(runs, sorted(set(seeds or ()) | set(seeds_on_disk(out))), preset.train.seed)
    episodes = preset.eval.episodes_per_scene * len(resolve_scenes(["seen", "novel"]))
    print(status_markdown(reproduction_status(out, runs, episodes)), end="")
    return 0
