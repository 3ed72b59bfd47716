"""``stereonav drive``: a trained agent drives through a folder of real (or exported) rectified stereo pairs.

The folder holds ``left/NNNNNN.png`` + ``right/NNNNNN.png`` (or ``NNNNNN_left.png`` +
``NNNNNN_right.png`` side by side), taken in sorted order, and optionally ``odometry.csv``
(``frame,x,y,yaw``, the robot's pose in the frame of the first one). The actions go to
``OUT/actions.csv`` (``frame,v,omega``), or to stdout without ``--out``. docs/deploy.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
ODOMETRY_FILE = "odometry.csv"
ACTIONS_FILE = "actions.csv"


def configure(p: argparse.ArgumentParser) -> None:
    from stereonav.pipeline.agents import RUNTIMES

    p.add_argument("--pairs", type=Path, required=True, metavar="DIR",
                   help="rectified pairs: DIR/left/NNNNNN.png + DIR/right/NNNNNN.png, or DIR/*_left.png + *_right.png; "
                        "optional DIR/odometry.csv (frame,x,y,yaw in the start frame)")
    p.add_argument("--calib", type=Path, required=True, metavar="FILE",
                   help="the camera's calibration, an OpenCV / ROS camera_info YAML (docs/deploy.md)")
    p.add_argument("--goal", type=float, nargs=2, required=True, metavar=("X", "Y"),
                   help="the goal in metres in the frame of the start pose (x forward, y left)")
    p.add_argument("--checkpoint", default="shipped", metavar="CKPT",
                   help="a checkpoint (its method is read from it), or an ONNX export directory for --runtime onnx/openvino; "
                        "default: the SNN shipped in the package")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="write DIR/actions.csv (frame,v,omega); without it the actions are printed")
    p.add_argument("--runtime", choices=RUNTIMES, default="torch", help="how the network runs")
    p.add_argument("--rerun", type=Path, default=None, metavar="FILE.rrd",
                   help="also log every pair to a Rerun recording: images, predicted voxels, the odometry path, the "
                        "goal, the commands (docs/rerun.md; needs pip install -e .[rerun])")


def find_pairs(folder: Path) -> list[tuple[str, Path, Path]]:
    """``(frame, left, right)`` in sorted frame order, or a clear error."""
    from stereonav.errors import StereoNavError

    def images(d: Path) -> dict[str, Path]:
        return {p.stem: p for p in d.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES}

    if not folder.is_dir():
        raise StereoNavError(f"--pairs {folder}: not a directory")
    if (folder / "left").is_dir() or (folder / "right").is_dir():
        if not ((folder / "left").is_dir() and (folder / "right").is_dir()):
            raise StereoNavError(f"{folder} has {'left/' if (folder / 'left').is_dir() else 'right/'} but not the other")
        left, right = images(folder / "left"), images(folder / "right")
    else:
        found = images(folder)
        left = {s[: -len("_left")]: p for s, p in found.items() if s.endswith("_left")}
        right = {s[: -len("_right")]: p for s, p in found.items() if s.endswith("_right")}
    if not left and not right:
        raise StereoNavError(f"{folder} holds no stereo pairs: expected left/NNNNNN.png + right/NNNNNN.png, "
                             "or NNNNNN_left.png + NNNNNN_right.png")
    unpaired = sorted(set(left) ^ set(right))
    if unpaired:
        raise StereoNavError(f"{folder}: {len(unpaired)} frame(s) without both images, e.g. {', '.join(unpaired[:3])}")
    return [(frame, left[frame], right[frame]) for frame in sorted(left)]


def read_odometry(path: Path) -> dict[str, tuple[float, float, float]]:
    """``frame -> (x, y, yaw)`` of an odometry.csv, or a clear error."""
    import csv

    from stereonav.errors import StereoNavError

    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in ("frame", "x", "y", "yaw") if c not in (reader.fieldnames or [])]
        if missing:
            raise StereoNavError(f"{path} lacks the column(s) {', '.join(missing)} (expected frame,x,y,yaw)")
        out = {}
        for i, row in enumerate(reader, start=2):
            try:
                out[row["frame"].strip()] = (float(row["x"]), float(row["y"]), float(row["yaw"]))
            except (TypeError, ValueError) as exc:
                raise StereoNavError(f"{path}, line {i}: x, y, yaw must be numbers, got {row}") from exc
    return out


def _odometry_for(odometry: dict[str, tuple[float, float, float]], frame: str, path: Path):
    from stereonav.errors import StereoNavError

    if frame in odometry:
        return odometry[frame]
    if frame.isdigit():  # 000007 in the file names, 7 in the CSV
        for key, pose in odometry.items():
            if key.isdigit() and int(key) == int(frame):
                return pose
    raise StereoNavError(f"{path} has no row for frame {frame}")


def run(args: argparse.Namespace) -> int:
    import time

    import cv2
    import numpy as np

    from stereonav.atomic import write_lines
    from stereonav.errors import StereoNavError
    from stereonav.pipeline.calibration import load_calibration
    from stereonav.pipeline.navigator import Navigator

    logger = None
    if args.rerun is not None:  # before the model loads: a missing SDK is said at once
        from stereonav.evaluation.rerun_log import import_rerun

        import_rerun()
    pairs = find_pairs(args.pairs)
    calibration = load_calibration(args.calib)
    odo_path = args.pairs / ODOMETRY_FILE
    odometry = read_odometry(odo_path) if odo_path.is_file() else None
    if odometry is None:
        print(f"stereonav drive: no {ODOMETRY_FILE} in {args.pairs}: the robot is taken as standing still "
              "at the start pose", file=sys.stderr)
    nav = Navigator.from_checkpoint(args.checkpoint, calibration=calibration, runtime=args.runtime)
    start = _odometry_for(odometry, pairs[0][0], odo_path) if odometry is not None else (0.0, 0.0, 0.0)
    nav.reset(start)
    if args.rerun is not None:
        from stereonav.evaluation.rerun_log import RerunLogger

        logger = RerunLogger(args.rerun, grid=getattr(nav.agent, "grid", None), baseline=nav.camera.baseline)
        logger.text(f"stereonav drive: {len(pairs)} pairs from {args.pairs}, {nav.method} on {args.runtime}")
    last_pose = start

    def read(path: Path):
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is None:
            raise StereoNavError(f"cannot read the image {path}")
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)

    rows, times = [], []
    try:
        for frame, left_path, right_path in pairs:
            pose = _odometry_for(odometry, frame, odo_path) if odometry is not None else None
            left, right = read(left_path), read(right_path)
            t0 = time.perf_counter()
            v, omega = nav.step(left, right, tuple(args.goal), odometry=pose)
            times.append(time.perf_counter() - t0)
            rows.append(f"{frame},{v:.9g},{omega:.9g}")
            if logger is not None:  # after the timing: the voxels are computed for the log only
                last_pose = pose if pose is not None else last_pose
                logger.advance()
                logger.images(left, right)
                logger.voxels(nav.last_voxels, "predicted")
                logger.pose(last_pose, tuple(args.goal))
                logger.command((v, omega))
    finally:
        if logger is not None:
            logger.close()
    lines = ["frame,v,omega", *rows]
    if args.out is None:
        print("\n".join(lines))
    else:
        write_lines(args.out / ACTIONS_FILE, lines)
    where = f" -> {args.out / ACTIONS_FILE}" if args.out is not None else ""
    print(f"stereonav drive: {len(pairs)} pairs from {args.pairs}, goal ({args.goal[0]:g}, {args.goal[1]:g}) m, "
          f"{nav.method} on {args.runtime}, {1000 * float(np.median(times)):.0f} ms/step (median){where}",
          file=sys.stderr if args.out is None else sys.stdout)
    return 0
