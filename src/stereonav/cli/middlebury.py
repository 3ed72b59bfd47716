"""``stereonav middlebury``: OpenCV SGBM on the real Middlebury Motorcycle pair (shipped with scikit-image).

Disparity errors against the pair's ground truth and the voxel IoU of the grids built from both;
a check that the stereo-to-voxel geometry holds on a real camera (docs/models.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--figure", type=Path, default=None, help="also write the figure (images, disparities, voxels) here")
    p.add_argument("--json", action="store_true", help="print the numbers as one JSON object")


def run(args: argparse.Namespace) -> int:
    import json

    from stereonav.evaluation.perception import middlebury_check

    out = middlebury_check(str(args.figure) if args.figure else None)
    if args.json:
        print(json.dumps(out))
    else:
        for key, value in out.items():
            print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
    return 0
