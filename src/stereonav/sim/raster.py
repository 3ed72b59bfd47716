"""Top-down rasterisation of vertical prisms (boxes, cylinders) and free-space connectivity.

The scene generator (to keep every scene's free floor connected) and ``World.occupancy_map``
(for the planner) both use these functions, so the layout the generator checks is exactly the
map the expert plans on, and both agree with MuJoCo's collision check of the robot cylinder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class Footprint:
    """A vertical prism standing on the floor plan: an oriented box or a cylinder.

    ``kind`` is ``"box"`` (half sizes ``hx``, ``hy`` along its own axes, rotated by ``yaw``) or
    ``"cylinder"`` (radius ``hx``). ``z_min``/``z_max`` are the prism's vertical extent, metres.
    """

    kind: str
    x: float
    y: float
    hx: float
    hy: float
    yaw: float
    z_min: float
    z_max: float


def rasterize(footprints, bounds, resolution: float, z_band=(0.05, 0.55)) -> tuple[np.ndarray, tuple[float, float]]:
    """Boolean map (rows along +y, cols along +x) True where a footprint covers a cell.

    A cell counts as covered when the footprint overlaps it (the prism is grown by half a cell,
    so thin walls never slip between cell centres). Only prisms whose vertical extent overlaps
    ``z_band`` (the robot's body from just above the floor to the camera mast) count.
    Returns the grid and its origin (world xy of the corner of cell [0, 0]).
    """
    x_min, x_max, y_min, y_max = bounds
    cols = int(math.ceil((x_max - x_min) / resolution - 1e-9))
    rows = int(math.ceil((y_max - y_min) / resolution - 1e-9))
    grid = np.zeros((rows, cols), dtype=bool)
    half = resolution / 2.0
    for fp in footprints:
        if fp.z_max < z_band[0] or fp.z_min > z_band[1]:
            continue
        reach = math.hypot(fp.hx, fp.hy) if fp.kind == "box" else fp.hx
        reach += resolution
        c0 = max(int((fp.x - reach - x_min) / resolution), 0)
        c1 = min(int((fp.x + reach - x_min) / resolution) + 1, cols)
        r0 = max(int((fp.y - reach - y_min) / resolution), 0)
        r1 = min(int((fp.y + reach - y_min) / resolution) + 1, rows)
        if c0 >= c1 or r0 >= r1:
            continue
        xs = x_min + (np.arange(c0, c1) + 0.5) * resolution - fp.x  # (C,)
        ys = y_min + (np.arange(r0, r1) + 0.5) * resolution - fp.y  # (R,)
        dx, dy = np.meshgrid(xs, ys)  # (R, C)
        if fp.kind == "box":
            c, s = math.cos(fp.yaw), math.sin(fp.yaw)
            lx = np.abs(c * dx + s * dy)
            ly = np.abs(-s * dx + c * dy)
            # growing by half a cell along the box's own axes is exact for axis-aligned boxes
            inside = (lx <= fp.hx + half) & (ly <= fp.hy + half)
        else:
            inside = np.hypot(dx, dy) <= fp.hx + half
        grid[r0:r1, c0:c1] |= inside
    return grid, (float(x_min), float(y_min))


def inflate(grid: np.ndarray, radius: float, resolution: float) -> np.ndarray:
    """Grow obstacles by ``radius`` metres (Euclidean): True where a cell centre is within
    ``radius`` of an obstacle cell centre."""
    if radius <= 0:
        return grid.copy()
    if not grid.any():
        return grid.copy()
    dist = ndimage.distance_transform_edt(~grid) * resolution
    return dist <= radius


def free_components(blocked: np.ndarray) -> tuple[np.ndarray, int]:
    """4-connected components of the free cells: (labels, count)."""
    labels, n = ndimage.label(~blocked)
    return labels, int(n)
