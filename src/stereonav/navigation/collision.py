"""Exact footprint checks of a disk robot against the (non-inflated) occupancy grid.

Used by the pure-Python kinematic rollout (``stereonav.expert.rollout``) and by the expert's
one-step safety check. The MuJoCo world has its own, geometric, collision check; this one is the
grid's ground truth: the disk collides when it overlaps any obstacle cell's square (touching
counts) or leaves the map.
"""

from __future__ import annotations

import math

import numpy as np

from stereonav.navigation.occupancy import OccupancyMap


def clearance(occ: OccupancyMap, xy, search_radius: float = 1.0) -> float:
    """Distance (metres) from the point ``xy`` to the nearest obstacle cell square or map border, capped at ``search_radius``."""
    x, y = float(xy[0]), float(xy[1])
    res = occ.resolution
    x0, y0 = occ.origin
    rows, cols = occ.grid.shape
    border = min(x - x0, x0 + cols * res - x, y - y0, y0 + rows * res - y)
    if border <= 0:
        return 0.0
    reach = min(search_radius, border)
    c_lo, c_hi = int(math.floor((x - reach - x0) / res)), int(math.floor((x + reach - x0) / res))
    r_lo, r_hi = int(math.floor((y - reach - y0) / res)), int(math.floor((y + reach - y0) / res))
    c_lo, r_lo = max(c_lo, 0), max(r_lo, 0)
    c_hi, r_hi = min(c_hi, cols - 1), min(r_hi, rows - 1)
    window = occ.grid[r_lo : r_hi + 1, c_lo : c_hi + 1]  # (h, w)
    if not window.any():
        return reach
    rr, cc = np.nonzero(window)
    # Distance from the point to each obstacle square [x_lo, x_lo + res] × [y_lo, y_lo + res].
    x_lo = x0 + (cc + c_lo) * res
    y_lo = y0 + (rr + r_lo) * res
    dx = np.maximum(np.maximum(x_lo - x, x - (x_lo + res)), 0.0)
    dy = np.maximum(np.maximum(y_lo - y, y - (y_lo + res)), 0.0)
    return float(min(reach, np.hypot(dx, dy).min()))


def footprint_collides(occ: OccupancyMap, xy, radius: float) -> bool:
    """True when a disk of ``radius`` centred at ``xy`` overlaps (or touches) an obstacle cell or leaves the map."""
    if radius <= 0:
        raise ValueError(f"footprint radius must be > 0, got {radius}")
    return clearance(occ, xy, search_radius=radius + occ.resolution) <= radius
