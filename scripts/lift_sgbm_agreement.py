"""Where an SNN checkpoint and SGBM agree (docs/models.md, "Two maps"): precision and recall of the
obstacle columns within 2 m, per frame, for the SNN's voxels, SGBM's, and their combinations.

    python scripts/lift_sgbm_agreement.py DATA CHECKPOINT [--split all|train|val] [--frame-stride K]
        [--out FILE.json]

Prints one line per combination and writes the confusion counts to ``--out``.
"""

from __future__ import annotations

import json

import numpy as np
from scipy.ndimage import binary_dilation

from stereonav.datasets.reader import DatasetReader
from stereonav.evaluation.perception import _load_predictor, frame_batches, frame_jobs, frame_script_parser
from stereonav.geometry.robot import RobotSpec, robot_top
from stereonav.perception import metrics as M

NEAR = 2.0
"""Metres from the camera within which columns are scored (``stereonav perception``'s default)."""


def combinations(snn: np.ndarray, sgbm: np.ndarray) -> dict[str, np.ndarray]:
    """Per combination, the (n, n, n) bool voxels it keeps: ``snn`` probabilities, ``sgbm`` bool."""
    cube = np.ones((3, 3, 3), dtype=bool)
    return {
        "snn >= 0.5": snn >= 0.5,
        "snn >= 0.7": snn >= 0.7,
        "sgbm": sgbm,
        "both (snn >= 0.5 and sgbm)": (snn >= 0.5) & sgbm,
        "snn >= 0.5 with an sgbm voxel within one voxel": (snn >= 0.5) & binary_dilation(sgbm, cube),
    }


def main() -> None:
    ap = frame_script_parser(__doc__)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    reader = DatasetReader(args.data)
    camera, grid = reader.camera, reader.grid
    snn, _ = _load_predictor("snn", args.checkpoint, camera, grid)
    sgbm, _ = _load_predictor("sgbm", None, camera, grid)
    top = robot_top(camera, RobotSpec())
    near = M.column_ranges(grid) <= NEAR
    jobs = frame_jobs(reader, args.split, args.frame_stride)
    scores: dict[str, M.Confusion] = {}
    for _, left, right, gt in frame_batches(reader, jobs, 8):
        predicted = snn(left, right)
        finest = predicted[max(predicted)]  # (B, n, n, n) probabilities
        stereo = sgbm(left, right)[grid.n] > 0.5
        for i in range(len(gt)):
            truth = M.obstacle_columns(gt[i], grid, top)
            for name, voxels in combinations(finest[i], stereo[i]).items():
                scores.setdefault(name, M.Confusion()).add(M.obstacle_columns(voxels, grid, top), truth, near)
    reader.close()
    results = {"data": args.data, "checkpoint": args.checkpoint, "split": args.split, "frames": len(jobs),
               "frame_stride": args.frame_stride, "max_range_m": NEAR,
               "columns": {name: c.to_dict() for name, c in scores.items()}}
    for name, c in scores.items():
        print(f"{name:50s} precision {c.precision:.3f}  recall {c.recall:.3f}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
