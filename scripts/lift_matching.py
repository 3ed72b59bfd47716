"""How well a lift SNN's matching channels match (docs/training.md, "Teaching the lift to match"):
on every ``--frame-stride``-th frame of a dataset split, each matching-map cell's plane sweep
(:meth:`~stereonav.perception.stereovoxelnet.lift.VoxelLift.plane_sweep`, the correlation its voxels
read) is compared with the cell's ground-truth disparity (from the dataset's depth images, as
``disparity_loss_weight``'s target). Reports the share of cells whose sweep peaks at the target
level, and within one level (half a cell of disparity) of it, overall and by the target's depth.

With ``--census`` the census sweep of the same frames is scored beside it (``lift_census_evidence``'s
cost, lowest = best match; the checkpoint need not read it), and both sweeps' cross-entropy against
the targets: the learnt one at its ``ray_log_scale`` temperature if it has one, the census one at
each of ``--census-temperatures``. Cells "near" hold a pixel with a surface within 2 m.

    python scripts/lift_matching.py DATA CHECKPOINT [--split all|train|val] [--frame-stride K] [--census] [--out FILE.json]
"""

from __future__ import annotations

import json

import numpy as np
import torch

from stereonav import constants as K
from stereonav.datasets.reader import DatasetReader
from stereonav.evaluation.perception import _load_model, frame_jobs, frame_script_parser
from stereonav.perception.census import census_kernels
from stereonav.perception.losses import disparity_level_targets
from stereonav.perception.stereovoxelnet.lift import CENSUS_RADIUS, census_cost_of, census_geometry

DEPTH_BINS = (0.0, 1.0, 2.0, 3.0, 100.0)
"""Metres: the cells are also scored by their target level's depth, in these bins."""
NEAR = 2.0
"""Metres: a cell is near when one of its pixels sees a surface this close (the ``--census`` scores)."""


def main() -> None:
    ap = frame_script_parser(__doc__)
    ap.add_argument("--batch-size", type=int, default=8)
    ap.add_argument("--census", action="store_true", help="score the census sweep of the same frames beside it")
    ap.add_argument("--census-temperatures", type=float, nargs="+", default=[0.02, 0.03, 0.05, 0.08])
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    reader = DatasetReader(args.data)
    camera = reader.camera
    model, _ = _load_model(args.checkpoint, "snn", camera, reader.grid)
    net = model.perception
    if net.lift is None:
        raise SystemExit(f"{args.checkpoint} has the latent voxel decoder; this scores the lift's matching")
    levels, stride = net.cost_levels()
    level_depth = np.array([camera.fx * camera.baseline / (d * stride) if d > 0 else np.inf for d in levels])
    jobs = frame_jobs(reader, args.split, args.frame_stride)
    counts = {"cells": 0, "exact": 0, "within_one": 0}
    near_counts = {k: {"cells": 0, "exact": 0, "within_one": 0, "ce": 0.0} for k in ("learnt", "census")}
    census_ce = [0.0 for _ in args.census_temperatures]
    lift = net.lift
    learnt_scale = float(lift.ray_log_scale.exp()) if lift.ray_evidence else None
    if args.census:
        cell, shifts = census_geometry(lift.match_stride, lift.sweep_disparities, net.config.input_scale)
        kernels = census_kernels(CENSUS_RADIUS)
    by_depth = [{"cells": 0, "exact": 0, "within_one": 0} for _ in DEPTH_BINS[:-1]]
    for start in range(0, len(jobs), args.batch_size):
        frames = [reader.frame(e, t, keys=(K.LEFT, K.RIGHT, K.DEPTH)) for e, t in jobs[start:start + args.batch_size]]
        batch = {k: torch.from_numpy(np.stack([f[k] for f in frames])) for k in (K.LEFT, K.RIGHT, K.DEPTH)}
        with torch.inference_mode():
            left, right = model.stereo(batch)
            _, sweep = net.forward_with_cost(left, right, only_finest=True, sweep=True)
            assert sweep is not None
            size = (int(sweep.shape[-2]), int(sweep.shape[-1]))
            target = disparity_level_targets(batch[K.DEPTH].float(), camera.fx * camera.baseline, levels, stride, size)
            if args.census:
                census = census_cost_of(*net.gray_images(left, right), kernels, cell, shifts, size)  # (B, L, h, w)
                z = batch[K.DEPTH].float()
                close = ((z > 0) & (z < NEAR)).float()[:, None]  # NaN and inf compare False
                near_cells = torch.nn.functional.adaptive_max_pool2d(close, size)[:, 0] > 0
                for name, scores in (("learnt", sweep), ("census", -census)):
                    c, err = near_counts[name], (scores.argmax(dim=1) - target).abs()
                    c["cells"] += int(near_cells.sum())
                    c["exact"] += int(((err == 0) & near_cells).sum())
                    c["within_one"] += int(((err <= 1) & near_cells).sum())
                if learnt_scale is not None:
                    ce = torch.nn.functional.cross_entropy(sweep * learnt_scale, target, reduction="none")
                    near_counts["learnt"]["ce"] += float(ce[near_cells].sum())
                for i, t in enumerate(args.census_temperatures):
                    ce = torch.nn.functional.cross_entropy(-census / t, target, reduction="none")
                    census_ce[i] += float(ce[near_cells].sum())
        peak, target = sweep.argmax(dim=1).numpy(), target.numpy()  # (B, h, w) each
        exact, near = peak == target, np.abs(peak - target) <= 1
        depth = level_depth[target]
        for c, m in ((counts, np.ones_like(exact)),
                     *((by_depth[i], (depth > lo) & (depth <= hi)) for i, (lo, hi) in enumerate(zip(DEPTH_BINS[:-1], DEPTH_BINS[1:])))):
            c["cells"] += int(m.sum())
            c["exact"] += int((exact & m).sum())
            c["within_one"] += int((near & m).sum())

    def shares(c: dict) -> dict:
        n = max(c["cells"], 1)
        return {"cells": c["cells"], "exact": round(c["exact"] / n, 4), "within_one_level": round(c["within_one"] / n, 4)}

    result = {"data": args.data, "checkpoint": args.checkpoint, "split": args.split, "frames": len(jobs),
              "frame_stride": args.frame_stride, "levels": len(levels), "level_step_px": stride * (levels[1] - levels[0]),
              "all": shares(counts),
              "by_target_depth_m": {f"{lo:g}-{hi:g}": shares(c) for lo, hi, c in zip(DEPTH_BINS[:-1], DEPTH_BINS[1:], by_depth)}}
    if args.census:
        n = max(near_counts["census"]["cells"], 1)
        result["near_cells"] = {
            "learnt": {**shares(near_counts["learnt"]),
                       "cross_entropy": round(near_counts["learnt"]["ce"] / n, 3) if learnt_scale is not None else None},
            "census": {**shares(near_counts["census"]),
                       "cross_entropy_by_temperature": {f"{t:g}": round(v / n, 3)
                                                        for t, v in zip(args.census_temperatures, census_ce)}}}
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
