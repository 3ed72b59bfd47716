"""Perception quality as the robot needs it: IoU per level, and obstacle precision / recall near it.

Pure NumPy functions on one frame's grids, so each is tested against hand-made grids with known
answers (``tests/test_perception_metrics.py``); :mod:`stereonav.evaluation.perception` runs a
checkpoint over a dataset's frames and sums the counts with :class:`Confusion`.

Regions (grid axes ``[x, y, z]``: x left, y up from the floor, z forward; docs/conventions.md):

* **near** — voxels whose column centre lies within ``max_range`` metres (2 m) of the left camera
  in the floor plane, ``sqrt(x² + z²) ≤ max_range``, and whose bottom face is below the robot's top
  (what the planner and the guide can collide with). Columns and ranges are the planner's own
  :func:`~stereonav.geometry.grid.obstacle_columns` and :func:`~stereonav.geometry.grid.column_ranges`.
* **path** — floor columns within the robot's radius of the robot's next ``path_length`` metres
  (1 m) of travel, taken from the recorded poses of the episode; the column is an obstacle when any
  of its voxels below the robot's top is. The expert's path avoids obstacles, so the ground truth
  there is almost all free: what the region measures is the phantom obstacles a prediction puts
  on the way (``false_obstacle_rate``), which make the guide plan around nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stereonav.geometry.grid import GridSpec, column_ranges, obstacle_columns  # noqa: F401 — re-exported


@dataclass
class Confusion:
    """Counts of a binary prediction against the ground truth, summed over frames."""

    tp: int = 0
    fp: int = 0
    fn: int = 0
    tn: int = 0

    def add(self, pred: np.ndarray, truth: np.ndarray, mask: np.ndarray | None = None) -> Confusion:
        """Count ``pred`` vs ``truth`` (bool arrays of one shape) where ``mask`` (broadcastable) is True."""
        pred = np.asarray(pred, dtype=bool)
        truth = np.asarray(truth, dtype=bool)
        if pred.shape != truth.shape:
            raise ValueError(f"prediction shape {pred.shape} does not match ground-truth shape {truth.shape}")
        if mask is not None:
            mask = np.broadcast_to(np.asarray(mask, dtype=bool), pred.shape)
            pred, truth = pred[mask], truth[mask]
        self.tp += int(np.count_nonzero(pred & truth))
        self.fp += int(np.count_nonzero(pred & ~truth))
        self.fn += int(np.count_nonzero(~pred & truth))
        self.tn += int(np.count_nonzero(~pred & ~truth))
        return self

    @property
    def precision(self) -> float:
        """TP / (TP + FP); NaN when nothing was predicted occupied."""
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else math.nan

    @property
    def recall(self) -> float:
        """TP / (TP + FN); NaN when nothing is occupied."""
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else math.nan

    @property
    def iou(self) -> float:
        """TP / (TP + FP + FN); NaN when both are empty."""
        d = self.tp + self.fp + self.fn
        return self.tp / d if d else math.nan

    @property
    def false_obstacle_rate(self) -> float:
        """FP / (FP + TN): the share of truly free cells predicted occupied."""
        return self.fp / (self.fp + self.tn) if self.fp + self.tn else math.nan

    def to_dict(self) -> dict:
        out: dict[str, int | float | None] = {"tp": self.tp, "fp": self.fp, "fn": self.fn, "tn": self.tn}
        for name in ("precision", "recall", "iou", "false_obstacle_rate"):
            value = getattr(self, name)
            out[name] = None if math.isnan(value) else round(value, 4)
        return out


def low_layers(grid: GridSpec, top: float) -> int:
    """Number of voxel layers whose bottom face is below ``top`` metres (the robot's height band)."""
    n = int(math.ceil(top / grid.voxel_size - 1e-9))
    return max(1, min(grid.n, n))


def near_mask(grid: GridSpec, max_range: float, top: float) -> np.ndarray:
    """(n, n, n) bool: voxels of columns within ``max_range`` whose layer is below ``top``."""
    mask = np.zeros(grid.shape, dtype=bool)
    cols = column_ranges(grid) <= max_range
    mask[:, : low_layers(grid, top), :] = cols[:, None, :]
    return mask


def path_ahead(poses: np.ndarray, t: int, length: float) -> np.ndarray:
    """The robot's positions from frame ``t`` on until ``length`` metres of travel, in frame t's robot frame.

    ``poses`` (T, 3) are ``(x, y, yaw)`` in the world; returns (k, 2) ``(forward, left)`` points,
    starting with (0, 0). The last point is interpolated so the polyline is exactly ``length``
    long, unless the episode ends first.
    """
    poses = np.asarray(poses, dtype=np.float64)
    x, y, yaw = poses[t]
    c, s = math.cos(yaw), math.sin(yaw)
    points = [np.zeros(2)]
    travelled = 0.0
    for k in range(t + 1, len(poses)):
        dx, dy = poses[k, 0] - x, poses[k, 1] - y
        p = np.array([c * dx + s * dy, -s * dx + c * dy])
        step = float(np.linalg.norm(p - points[-1]))
        if travelled + step >= length and step > 0:
            points.append(points[-1] + (p - points[-1]) * (length - travelled) / step)
            break
        travelled += step
        points.append(p)
    return np.stack(points)


def corridor_mask(path: np.ndarray, grid: GridSpec, radius: float, camera_left_offset: float) -> np.ndarray:
    """(n, n) bool over ``[x, z]``: columns whose centre is within ``radius`` of the polyline ``path``.

    ``path`` (k, 2) is ``(forward, left)`` in the robot frame; the grid's x axis is measured from
    the left camera, which sits ``camera_left_offset`` metres left of the robot's axis.
    """
    centres = (np.arange(grid.n) + 0.5) * grid.voxel_size
    left = grid.x_min + centres + camera_left_offset  # (n,) robot-frame left of grid column x
    forward = centres  # (n,) robot-frame forward of grid row z
    q = np.stack(np.meshgrid(forward, left, indexing="xy"), axis=-1)  # (n_x, n_z, 2) as (forward, left)
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    best = np.full(q.shape[:2], np.inf)
    segments = [(path[0], path[0])] if len(path) == 1 else list(zip(path[:-1], path[1:]))
    for a, b in segments:
        ab = b - a
        denom = float(ab @ ab)
        u = np.zeros(q.shape[:2]) if denom == 0 else np.clip(((q - a) @ ab) / denom, 0.0, 1.0)
        d = np.linalg.norm(q - (a + u[..., None] * ab), axis=-1)
        best = np.minimum(best, d)
    return best <= radius
