"""The robot-centric occupancy grid (StereoVoxelNet's layout) and depth → voxels.

Axes (paper §IV-A): x to the left, y up, z forward; arrays are indexed ``[x, y, z]``.
The grid hangs off the left (reference) camera: x is measured from its optical axis
(x ∈ [-3.2, 3.2) by default), y is the height above the floor (y ∈ [0, 6.4)), z is the
distance along the optical axis (z ∈ [0, 6.4)). A voxel is occupied when a ground-truth
depth point falls in it; points less than ``floor_clearance`` above the floor are the floor
and do not count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stereonav.geometry.camera import CameraSpec

POLICY_GRID_SIZES = (64, 16, 4)
"""Voxels per side a policy may read (the paper's grid-size ablation): the 64³ grid, or it max-pooled."""


@dataclass(frozen=True)
class GridSpec:
    """Size and placement of the voxel grid. ``n`` voxels per side of ``voxel_size`` metres."""

    n: int = 64
    """Voxels per axis (64, 16 or 4; coarser grids cover the same volume)."""
    voxel_size: float = 0.1
    """Side of one voxel, metres."""
    floor_clearance: float = 0.05
    """Depth points lower than this above the floor are floor, not obstacle."""

    def __post_init__(self) -> None:
        if self.n < 1:
            raise ValueError(f"grid size must be positive, got {self.n}")

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.n, self.n, self.n)

    @property
    def extent(self) -> float:
        """Side of the whole grid, metres (6.4 m by default)."""
        return self.n * self.voxel_size

    @property
    def x_min(self) -> float:
        return -self.extent / 2.0

    def coarsen(self, n: int) -> GridSpec:
        """The grid of ``n`` voxels per side covering the same volume (for max-pooling)."""
        if self.n % n:
            raise ValueError(f"cannot pool a {self.n}³ grid to {n}³: {n} does not divide {self.n}")
        return GridSpec(n=n, voxel_size=self.extent / n, floor_clearance=self.floor_clearance)

    def voxel_centre(self, ix, iy, iz) -> np.ndarray:
        """Centre of voxel ``[ix, iy, iz]`` in grid coordinates (x left, y up from floor, z forward)."""
        s = self.voxel_size
        return np.array([self.x_min + (ix + 0.5) * s, (iy + 0.5) * s, (iz + 0.5) * s])

    def to_dict(self) -> dict:
        return {"n": self.n, "voxel_size": self.voxel_size, "floor_clearance": self.floor_clearance}

    @classmethod
    def from_dict(cls, d: dict) -> GridSpec:
        return cls(n=int(d["n"]), voxel_size=float(d["voxel_size"]), floor_clearance=float(d["floor_clearance"]))


def depth_to_points(depth: np.ndarray, camera: CameraSpec, max_depth: float | None = None) -> np.ndarray:
    """Back-project a metric depth image (H, W) to grid-frame points (N, 3): x left, y up from floor, z forward.

    Pixels with non-finite depth, depth ≤ 0 or depth ≥ ``max_depth`` (default ``camera.zfar``) are dropped.
    """
    depth = np.asarray(depth)
    if depth.shape != (camera.height, camera.width):
        raise ValueError(
            f"depth image has shape {depth.shape}, expected (H, W) = ({camera.height}, {camera.width})"
        )
    max_depth = camera.zfar if max_depth is None else max_depth
    v, u = np.nonzero(np.isfinite(depth) & (depth > 0) & (depth < max_depth * 0.999))
    z = depth[v, u].astype(np.float64)
    x_cam = (u - camera.cx) * z / camera.fx  # right
    y_cam = (v - camera.cy) * z / camera.fy  # down
    return np.stack([-x_cam, camera.mount_height - y_cam, z], axis=1)


def left_pixel(x, y, z, camera: CameraSpec):
    """Left-image pixel ``(u, v)`` of grid-frame points (x left, y up from the floor, z forward > 0), the
    inverse of :func:`depth_to_points`: ``u = cx − fx·x / z``, ``v = cy + fy·(h − y) / z`` for a camera
    ``h`` above the floor. Plain arithmetic, so numpy arrays and torch tensors broadcast alike."""
    return camera.cx - camera.fx * x / z, camera.cy + camera.fy * (camera.mount_height - y) / z


def voxelize_points(points: np.ndarray, grid: GridSpec) -> np.ndarray:
    """Occupancy (n, n, n) uint8 from grid-frame points (N, 3); the floor band is excluded."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[pts[:, 1] >= grid.floor_clearance]
    idx = np.floor((pts - [grid.x_min, 0.0, 0.0]) / grid.voxel_size).astype(np.int64)
    keep = np.all((idx >= 0) & (idx < grid.n), axis=1)
    idx = idx[keep]
    occ = np.zeros(grid.shape, dtype=np.uint8)
    occ[idx[:, 0], idx[:, 1], idx[:, 2]] = 1
    return occ


def voxelize_depth(depth: np.ndarray, camera: CameraSpec, grid: GridSpec) -> np.ndarray:
    """Ground-truth occupancy from a metric depth image: back-project, drop the floor, bin."""
    return voxelize_points(depth_to_points(depth, camera), grid)


def pool_grid(occ: np.ndarray, n: int) -> np.ndarray:
    """Max-pool an occupancy grid (..., N, N, N) to (..., n, n, n); works on numpy arrays."""
    occ = np.asarray(occ)
    big = occ.shape[-1]
    if occ.shape[-3:] != (big, big, big) or big % n:
        raise ValueError(f"cannot pool a grid of shape {occ.shape[-3:]} to {n}³")
    f = big // n
    lead = occ.shape[:-3]
    r = occ.reshape(*lead, n, f, n, f, n, f)
    return r.max(axis=(-5, -3, -1))


def obstacle_columns(voxels: np.ndarray, grid: GridSpec, top: float) -> np.ndarray:
    """(n, n) bool over ``[x, z]``: True where any voxel of the column is occupied below ``top`` metres.

    Voxels whose bottom face is at or above ``top`` (the top of the robot) cannot be hit and are
    ignored; the floor band is already empty in every grid (``GridSpec.floor_clearance``).
    """
    vox = np.asarray(voxels)
    if vox.ndim != 3 or vox.shape[0] != vox.shape[1] or vox.shape[1] != vox.shape[2]:
        raise ValueError(f"voxels must be a cubic (n, n, n) grid, got shape {vox.shape}")
    if vox.shape[0] != grid.n:
        raise ValueError(f"voxels are {vox.shape[0]}³ but the grid spec says {grid.n}³")
    n_low = int(math.ceil(top / grid.voxel_size - 1e-9))  # layers with a bottom face below top
    if n_low < 1:
        raise ValueError(f"robot top {top} m is below the first voxel layer")
    cols: np.ndarray = np.any(vox[:, :n_low, :] > 0, axis=1)
    return cols


def column_ranges(grid: GridSpec) -> np.ndarray:
    """(n, n) distance (metres) on the floor from the camera to the centre of each ``[x, z]`` column."""
    c = (np.arange(grid.n) + 0.5) * grid.voxel_size
    return np.hypot((grid.x_min + c)[:, None], c[None, :])
