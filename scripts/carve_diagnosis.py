"""What SGBM's free space carves from an SNN checkpoint's voxels (docs/models.md, "Carving the lift's
voxels with SGBM's free space"): per frame, the predicted voxels below the robot's top that
:func:`stereonav.perception.sgbm.seen_through` removes, split into phantoms (no ground-truth voxel
within one voxel) and real ones, and the obstacle columns within 2 m before and after, of SGBM's
voxels alone, and of the carved voxels together with SGBM's (``sgbm-union-fallback``'s map); and
the same columns by range from the camera (``--range-bins``), with SGBM's voxels entering the union
only within ``NEAR_UNION_MAX_RANGE`` (``sgbm-near-union-fallback``'s map).

    python scripts/carve_diagnosis.py DATA CHECKPOINT [--split all|train|val] [--frame-stride K]
        [--min-votes V ...] [--range-bins EDGE ...] [--out FILE.json]
"""

from __future__ import annotations

import json

import numpy as np
from scipy.ndimage import binary_dilation

from stereonav.constants import NEAR_UNION_MAX_RANGE
from stereonav.datasets.reader import DatasetReader
from stereonav.evaluation.perception import _load_predictor, frame_batches, frame_jobs, frame_script_parser
from stereonav.geometry.robot import RobotSpec, robot_top
from stereonav.perception import metrics as M
from stereonav.perception.sgbm import (
    SEEN_THROUGH_MIN_VOTES,
    SGBMParams,
    disparity_voxels,
    seen_through,
    sgbm_disparity,
)

NEAR = 2.0
"""Metres from the camera within which columns are scored (``stereonav perception``'s default)."""


def main() -> None:
    ap = frame_script_parser(__doc__)
    ap.add_argument("--min-votes", type=int, nargs="+", default=[SEEN_THROUGH_MIN_VOTES, 7, 9])
    ap.add_argument("--range-bins", type=float, nargs="+", default=[0.0, 1.0, 1.5, 2.0, 2.5, 3.0],
                    help="edges (metres from the camera) of the range bins the columns are also scored in")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    reader = DatasetReader(args.data)
    camera, grid = reader.camera, reader.grid
    snn, _ = _load_predictor("snn", args.checkpoint, camera, grid)
    params = SGBMParams.for_camera(camera)
    top = robot_top(camera, RobotSpec())
    n_low = int(np.ceil(top / grid.voxel_size - 1e-9))  # layers the robot can hit
    ranges = M.column_ranges(grid)  # (n, n) metres to each [x, z] column
    near = ranges <= NEAR
    sgbm_near = (ranges <= NEAR_UNION_MAX_RANGE)[:, None, :]  # (n, 1, n): the near union's SGBM columns
    edges = args.range_bins
    bins = [(lo, hi, (ranges > lo) & (ranges <= hi)) for lo, hi in zip(edges[:-1], edges[1:])]
    by_range = {name: [M.Confusion() for _ in bins] for name in
                ("lift", "carved", "sgbm", "carved | sgbm", "carved | near sgbm")}
    cube = np.ones((3, 3, 3), dtype=bool)
    jobs = frame_jobs(reader, args.split, args.frame_stride)
    voxels = {"phantom": 0, "real": 0}
    carved = {v: {"phantom": 0, "real": 0} for v in args.min_votes}
    columns = {"lift": M.Confusion(), **{f"carved, {v} of 9 votes": M.Confusion() for v in args.min_votes},
               "sgbm": M.Confusion(), "lift | sgbm": M.Confusion(),
               f"carved ({args.min_votes[0]} votes) | sgbm": M.Confusion()}
    for _, left, right, gt in frame_batches(reader, jobs, 8):
        predicted = snn(left, right)
        finest = predicted[max(predicted)]  # (B, n, n, n) probabilities
        for i in range(len(gt)):
            occupied = finest[i] >= 0.5
            occupied[:, n_low:, :] = False
            real = binary_dilation(gt[i], cube)
            voxels["phantom"] += int((occupied & ~real).sum())
            voxels["real"] += int((occupied & real).sum())
            truth = M.obstacle_columns(gt[i], grid, top)
            columns["lift"].add(M.obstacle_columns(occupied, grid, top), truth, near)
            disparity = sgbm_disparity(left[i], right[i], params)
            sgbm = disparity_voxels(disparity, camera, grid).astype(bool)
            columns["sgbm"].add(M.obstacle_columns(sgbm, grid, top), truth, near)
            columns["lift | sgbm"].add(M.obstacle_columns(occupied | sgbm, grid, top), truth, near)
            for v in args.min_votes:
                cut = seen_through(occupied, disparity, camera, grid, min_votes=v)
                carved[v]["phantom"] += int((cut & ~real).sum())
                carved[v]["real"] += int((cut & real).sum())
                columns[f"carved, {v} of 9 votes"].add(M.obstacle_columns(occupied & ~cut, grid, top), truth, near)
                if v == args.min_votes[0]:
                    columns[f"carved ({v} votes) | sgbm"].add(M.obstacle_columns((occupied & ~cut) | sgbm, grid, top),
                                                             truth, near)
                    maps = {"lift": occupied, "carved": occupied & ~cut, "sgbm": sgbm,
                            "carved | sgbm": (occupied & ~cut) | sgbm,
                            "carved | near sgbm": (occupied & ~cut) | (sgbm & sgbm_near)}
                    for name, m in maps.items():
                        cols = M.obstacle_columns(m, grid, top)
                        for k, (_, _, in_bin) in enumerate(bins):
                            by_range[name][k].add(cols, truth, in_bin)
    reader.close()
    results = {"data": args.data, "checkpoint": args.checkpoint, "split": args.split, "frames": len(jobs),
               "frame_stride": args.frame_stride, "max_range_m": NEAR, "voxels_below_top": voxels,
               "carved": {str(v): c for v, c in carved.items()},
               "columns": {name: c.to_dict() for name, c in columns.items()},
               "near_union_max_range_m": NEAR_UNION_MAX_RANGE,
               "columns_by_range": {f"{lo}-{hi} m": {name: cs[k].to_dict() for name, cs in by_range.items()}
                                    for k, (lo, hi, _) in enumerate(bins)}}
    print(f"{len(jobs)} frames; predicted voxels below the robot's top: {voxels['phantom']} phantom, "
          f"{voxels['real']} real")
    for v, c in carved.items():
        print(f"carved with {v} of 9 votes: {c['phantom'] / max(1, voxels['phantom']):.3f} of the phantoms, "
              f"{c['real'] / max(1, voxels['real']):.3f} of the real ones")
    for name, c in columns.items():
        print(f"columns ≤ {NEAR} m, {name:26s} precision {c.precision:.3f}  recall {c.recall:.3f}")
    print(f"columns by range, precision / recall (carving at {args.min_votes[0]} votes):")
    for k, (lo, hi, _) in enumerate(bins):
        row = "  ".join(f"{name} {cs[k].precision:.2f}/{cs[k].recall:.2f}" for name, cs in by_range.items())
        print(f"  {lo:.1f}-{hi:.1f} m: {row}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
