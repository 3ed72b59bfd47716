"""Pack a training run, or a whole reproduction's progress, so that it can continue on another machine.

    python scripts/carry_run.py RUN_DIR DEST        one `stereonav train` run
    python scripts/carry_run.py OUT DEST            a `stereonav reproduce` folder (holds reproduce.json)

A run is packed as what ``--resume`` reads: ``config.json``, ``metrics.jsonl`` and
``checkpoints/last.pt``, the last one without its optimiser when it was saved at the end of a stage
(``stereonav.train.trainer.portable_train_state``), the weights of each finished stage
(``checkpoints/stage-NAME.pt``, for scoring a stage later), and ``model.pt`` once the run has finished.
A reproduction is packed as ``DEST/train/RUN/`` for each of its runs and ``DEST/eval/RUN/`` for
each evaluation begun (``episodes.jsonl``, which ``stereonav eval`` resumes, and ``summary.json``);
its demonstrations are left behind, as collection is a pure function of its seeds.

On the other machine copy ``DEST`` over a new ``OUT`` at the same path (a run's config names its
data folder) and run the same ``stereonav reproduce`` command again: it collects the demonstrations
anew, then resumes each run and each evaluation. The resumed run gives the same curve as one that
was never stopped (tests/test_train.py). docs/training.md, "Resuming on another machine".
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from stereonav.train.trainer import portable_train_state


def carry_run(run_dir: Path, dest: Path) -> str:
    """Pack one training run into ``dest``; returns a line saying what was written."""
    last = run_dir / "checkpoints" / "last.pt"
    if not (run_dir / "config.json").is_file() or not last.is_file():
        raise SystemExit(f"{run_dir} is not a resumable run: it needs config.json and checkpoints/last.pt")
    (dest / "checkpoints").mkdir(parents=True, exist_ok=True)
    for name in ("config.json", "metrics.jsonl", "model.pt"):
        if (run_dir / name).is_file():
            shutil.copyfile(run_dir / name, dest / name)
    for stage_ckpt in sorted((run_dir / "checkpoints").glob("stage-*.pt")):  # what `stereonav perception` scores
        shutil.copyfile(stage_ckpt, dest / "checkpoints" / stage_ckpt.name)
    slim = portable_train_state(last, dest / "checkpoints" / "last.pt")
    size = (dest / "checkpoints" / "last.pt").stat().st_size / 2**20
    kept = "without the finished stage's optimiser" if slim else "whole: saved mid-stage"
    done = ", finished (model.pt)" if (run_dir / "model.pt").is_file() else ""
    return f"{dest}: last.pt {size:.1f} MiB ({kept}){done}"


def carry_reproduction(out: Path, dest: Path) -> list[str]:
    """Pack every training run and every begun evaluation of the reproduction in ``out``."""
    lines = []
    for run_dir in sorted(p for p in (out / "train").glob("*") if (p / "checkpoints" / "last.pt").is_file()):
        lines.append(carry_run(run_dir, dest / "train" / run_dir.name))
    for eval_dir in sorted(p for p in (out / "eval").glob("*") if (p / "episodes.jsonl").is_file()):
        (dest / "eval" / eval_dir.name).mkdir(parents=True, exist_ok=True)
        for name in ("episodes.jsonl", "summary.json"):
            if (eval_dir / name).is_file():
                shutil.copyfile(eval_dir / name, dest / "eval" / eval_dir.name / name)
        episodes = sum(1 for line in (eval_dir / "episodes.jsonl").open() if line.strip())
        lines.append(f"{dest / 'eval' / eval_dir.name}: {episodes} episodes")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("src", type=Path, help="a training run (config.json, checkpoints/last.pt) or a reproduction's OUT")
    p.add_argument("dest", type=Path, help="the folder to write (created; its files are replaced)")
    args = p.parse_args(argv)
    if (args.src / "reproduce.json").is_file():
        lines = carry_reproduction(args.src, args.dest)
    else:
        lines = [carry_run(args.src, args.dest)]
    print("\n".join(lines) or f"{args.src}: nothing to carry yet")
    return 0


if __name__ == "__main__":
    sys.exit(main())
