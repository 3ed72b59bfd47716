"""How well a lift SNN's matching channels match (docs/training.md, "Teaching the lift to match"):
on every ``--frame-stride``-th frame of a dataset split, each matching-map cell's plane sweep
(:meth:`~stereonav.perception.stereovoxelnet.lift.VoxelLift.plane_sweep`, the correlation its voxels
read) is compared with the cell's ground-truth disparity (from the dataset's depth images, as
``disparity_loss_weight``'s target). Reports the share of cells whose sweep peaks at the target
level, and within one level (half a cell of disparity) of it, overall and by the target's depth.

    python scripts/lift_matching.py DATA CHECKPOINT [--split all|train|val] [--frame-stride K] [--out FILE.json]
"""

from __future__ import annotations

import json

import numpy as np
import torch

from stereonav import constants as K
from stereonav.datasets.reader import DatasetReader
from stereonav.evaluation.perception import _load_model, frame_jobs, frame_script_parser
from stereonav.perception.losses import disparity_level_targets

DEPTH_BINS = (0.0, 1.0, 2.0, 3.0, 100.0)
"""Metres: the cells are also scored by their target level's depth, in these bins."""


def main() -> None:
    ap = frame_script_parser(__doc__)
    ap.add_argument("--batch-size", type=int, default=8)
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
    by_depth = [{"cells": 0, "exact": 0, "within_one": 0} for _ in DEPTH_BINS[:-1]]
    for start in range(0, len(jobs), args.batch_size):
        frames = [reader.frame(e, t, keys=(K.LEFT, K.RIGHT, K.DEPTH)) for e, t in jobs[start:start + args.batch_size]]
        batch = {k: torch.from_numpy(np.stack([f[k] for f in frames])) for k in (K.LEFT, K.RIGHT, K.DEPTH)}
        with torch.inference_mode():
            _, sweep = net.forward_with_cost(*model.stereo(batch), only_finest=True, sweep=True)
            assert sweep is not None
            target = disparity_level_targets(batch[K.DEPTH].float(), camera.fx * camera.baseline, levels, stride,
                                             (int(sweep.shape[-2]), int(sweep.shape[-1])))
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
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
