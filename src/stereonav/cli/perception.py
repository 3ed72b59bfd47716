"""``stereonav perception``: score a perception's voxels against a dataset's ground truth (docs/models.md)."""

from __future__ import annotations

import argparse
from pathlib import Path


def configure(p: argparse.ArgumentParser) -> None:
    from stereonav.evaluation.perception import SOURCES

    p.add_argument("--data", type=Path, required=True, help="a stereo dataset directory (its split.json decides val)")
    p.add_argument("--source", choices=SOURCES, default="snn", help="whose voxels: an snn checkpoint, OpenCV SGBM, or a depth baseline's checkpoint (its "
                   "predicted depth binned into voxels, what its guide maps)")
    p.add_argument("--checkpoint", default=None,
                   help="snn: the checkpoint (default: the shipped one, src/stereonav/assets/checkpoints/snn_cpu.pt); "
                   "depth: a mono-depth or stereo-depth checkpoint (required)")
    p.add_argument("--split", choices=("train", "val", "all"), default="val", help="which episodes")
    p.add_argument("--frame-stride", type=int, default=10, help="every K-th frame of each episode")
    p.add_argument("--max-range", type=float, default=2.0, help="metres: the 'near' region")
    p.add_argument("--path-length", type=float, default=1.0, help="metres of the robot's next travel: the 'path' region")
    p.add_argument("--threshold", type=float, default=0.5, help="occupied when the probability is at least this")
    p.add_argument("--sweep", type=float, nargs="+", default=[], metavar="T",
                   help="also score the obstacle columns at these thresholds (to choose a planner's)")
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--figure-frames", type=int, default=4, help="frames in topview.png (0: no figure)")
    p.add_argument("--out", type=Path, required=True, help="directory for perception.json and topview.png")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from stereonav.errors import StereoNavError
    from stereonav.evaluation.perception import evaluate_perception, plot_topview, write_results

    checkpoint = args.checkpoint
    if args.source == "snn" and checkpoint is None:
        from stereonav.pipeline.agents import shipped_checkpoint

        checkpoint = shipped_checkpoint("snn")
    if not (args.data / "meta.json").is_file():
        raise StereoNavError(f"{args.data} is not a dataset directory (no meta.json)")
    try:
        results, figure = evaluate_perception(args.data, args.source, checkpoint, args.split, args.frame_stride,
                                              args.max_range, args.path_length, args.threshold, args.batch_size,
                                              args.figure_frames, args.progress, tuple(args.sweep))
    except ValueError as exc:
        raise StereoNavError(str(exc)) from exc
    path = write_results(results, args.out)
    if figure:
        plot_topview(figure, args.out / "topview.png", f"{args.source}: {results['model']}")
    levels = "  ".join(f"{s}³ IoU {v['iou']} (soft {v['soft_iou']})" for s, v in results["levels"].items())
    near, on_path = results["near"]["columns"], results["path"]["columns"]
    print(f"{results['frames']} {args.split} frames: {levels}")
    print(f"obstacle columns within {args.max_range} m: precision {near['precision']} recall {near['recall']}; "
          f"on the next {args.path_length} m of path: false-obstacle rate {on_path['false_obstacle_rate']}, "
          f"recall {on_path['recall']}")
    for th, row in results.get("sweep", {}).items():
        near_t, path_t = row["near_columns"], row["path_columns"]
        print(f"  threshold {th}: near precision {near_t['precision']} recall {near_t['recall']}; "
              f"path false-obstacle rate {path_t['false_obstacle_rate']}")
    print(f"wrote {path}")
    return 0
