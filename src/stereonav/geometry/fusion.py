"""Occupancy memory: robot-centric grids fused over an episode with odometry.

A reactive policy sees only what the camera sees now: a wall beside the robot while it turns at a
corner, or one it is too close to see whole, is gone from its grid. :class:`GridFusion` keeps every
occupied voxel seen so far as a point in the *odometry frame* (the episode's start pose), and at
each step draws the points back into the current robot-centric grid (the layout of
:class:`~stereonav.geometry.grid.GridSpec`, docs/conventions.md). Because the memory is a set of
odometry-frame cells and the output is a pure function of that set and the current pose, the
fused grid of a static scene does not depend on the path taken to a pose, only on what was seen.

Odometry is the robot's pose relative to its episode start: in simulation the integrated command
of the kinematic robot, exact unless ``odometry_noise`` adds drift (docs/policy.md). Only
obstacles are remembered (the scenes are static), never free space.

Frames: grid coordinates are (x left of the left camera's axis, y up from the floor, z forward);
the left camera sits ``camera_left_offset`` (baseline / 2) left of the robot centre, its optical
centre above it, so a grid point maps to the robot frame as ``forward = z``, ``left = x + offset``.
"""

from __future__ import annotations

import math

import numpy as np

from stereonav.geometry.grid import GridSpec

MEMORIES = ("none", "fused")
"""What the obstacle encoder may read: this step's grid alone, or the grids fused over the episode."""

# A memory cell's key packs (ix, iy, ih) in the odometry frame into one int64 (21 bits each, offset
# so negative indices fit): ±100 km at 0.1 m cells, far more than any scene.
_BITS = 21
_OFFSET = 1 << (_BITS - 1)
_MASK = (1 << _BITS) - 1


def grid_to_robot(idx: np.ndarray, grid: GridSpec, camera_left_offset: float) -> np.ndarray:
    """Voxel indices (N, 3) ``[x, y, z]`` → centres (N, 3) in the robot frame: (forward, left, height)."""
    centres = (np.asarray(idx, dtype=np.float64) + 0.5) * grid.voxel_size
    left = centres[:, 0] + grid.x_min + camera_left_offset
    return np.stack([centres[:, 2], left, centres[:, 1]], axis=1)


def robot_to_world(points: np.ndarray, pose) -> np.ndarray:
    """Robot-frame (forward, left, height) points (N, 3) → odometry/world-frame (x, y, height)."""
    x, y, yaw = (float(p) for p in pose)
    c, s = math.cos(yaw), math.sin(yaw)
    fwd, left = points[:, 0], points[:, 1]
    return np.stack([x + c * fwd - s * left, y + s * fwd + c * left, points[:, 2]], axis=1)


def world_to_robot3(points: np.ndarray, pose) -> np.ndarray:
    """Inverse of :func:`robot_to_world`."""
    x, y, yaw = (float(p) for p in pose)
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = points[:, 0] - x, points[:, 1] - y
    return np.stack([c * dx + s * dy, -s * dx + c * dy, points[:, 2]], axis=1)


def robot_to_grid_indices(points: np.ndarray, grid: GridSpec, camera_left_offset: float) -> np.ndarray:
    """Robot-frame points (N, 3) → the voxel indices (M, 3) of those inside the grid."""
    s = grid.voxel_size
    ix = np.floor((points[:, 1] - camera_left_offset - grid.x_min) / s)
    iy = np.floor(points[:, 2] / s)
    iz = np.floor(points[:, 0] / s)
    idx = np.stack([ix, iy, iz], axis=1).astype(np.int64)
    keep = np.all((idx >= 0) & (idx < grid.n), axis=1)
    return idx[keep]


def _pack(cells: np.ndarray) -> np.ndarray:
    c = cells.astype(np.int64) + _OFFSET
    return (c[:, 0] << (2 * _BITS)) | (c[:, 1] << _BITS) | c[:, 2]


def _unpack(keys: np.ndarray) -> np.ndarray:
    return np.stack([(keys >> (2 * _BITS)) & _MASK, (keys >> _BITS) & _MASK, keys & _MASK], axis=1) - _OFFSET


class GridFusion:
    """Fuses the robot-centric grids of one episode; :meth:`update` returns the fused (n, n, n) grid.

    ``horizon``: remember only the last ``horizon`` steps' obstacles (None = the whole episode).
    """

    def __init__(self, grid: GridSpec = GridSpec(), camera_left_offset: float = 0.06, horizon: int | None = None):
        if horizon is not None and horizon < 1:
            raise ValueError(f"horizon must be >= 1 step or None, got {horizon}")
        self.grid = grid
        self.camera_left_offset = float(camera_left_offset)
        self.horizon = horizon
        self.reset()

    def reset(self) -> None:
        self._keys = np.zeros(0, dtype=np.int64)  # odometry-frame cells, unique
        self._seen = np.zeros(0, dtype=np.int64)  # the last step each cell was observed
        self._step = 0

    def __len__(self) -> int:
        return int(self._keys.size)

    def add(self, voxels: np.ndarray, pose) -> None:
        """Remember the occupied voxels of a grid observed at odometry pose ``pose`` = (x, y, yaw)."""
        voxels = np.asarray(voxels)
        if voxels.shape != self.grid.shape:
            raise ValueError(f"voxels must be {self.grid.shape}, got {voxels.shape}")
        world = robot_to_world(grid_to_robot(np.argwhere(voxels), self.grid, self.camera_left_offset), pose)
        keys = np.unique(_pack(np.floor(world / self.grid.voxel_size).astype(np.int64)))
        keys_all = np.concatenate([self._keys, keys])
        seen_all = np.concatenate([self._seen, np.full(keys.size, self._step, dtype=np.int64)])
        order = np.lexsort((-seen_all, keys_all))  # by key, the most recent sighting first
        keys_all, seen_all = keys_all[order], seen_all[order]
        first = np.ones(keys_all.size, dtype=bool)
        first[1:] = keys_all[1:] != keys_all[:-1]
        self._keys, self._seen = keys_all[first], seen_all[first]
        if self.horizon is not None:
            keep = self._seen > self._step - self.horizon
            self._keys, self._seen = self._keys[keep], self._seen[keep]
        self._step += 1

    def render(self, pose) -> np.ndarray:
        """The remembered obstacles drawn into the robot-centric grid at ``pose``: (n, n, n) uint8."""
        out = np.zeros(self.grid.shape, dtype=np.uint8)
        if self._keys.size:
            centres = (_unpack(self._keys) + 0.5) * self.grid.voxel_size
            idx = robot_to_grid_indices(world_to_robot3(centres, pose), self.grid, self.camera_left_offset)
            out[idx[:, 0], idx[:, 1], idx[:, 2]] = 1
        return out

    def update(self, voxels: np.ndarray, pose) -> np.ndarray:
        """Add this step's grid, then return the fused grid at ``pose`` (this step's voxels included exactly)."""
        self.add(voxels, pose)
        return np.maximum(self.render(pose), np.asarray(voxels, dtype=np.uint8))


def fuse_episode(voxels: np.ndarray, poses: np.ndarray, grid: GridSpec = GridSpec(),
                 camera_left_offset: float = 0.06, horizon: int | None = None) -> np.ndarray:
    """Fused grids (T, n, n, n) of one episode's grids (T, n, n, n) at its poses (T, 3)."""
    fusion = GridFusion(grid, camera_left_offset, horizon)
    return np.stack([fusion.update(v, p) for v, p in zip(voxels, poses)])
