"""The top-down 2-D occupancy map of a scene.

``grid[row, col]`` is True where the floor cell is blocked (wall, furniture, anything the robot's
body would hit). Rows run along world +y, columns along world +x; ``origin`` is the world
``(x, y)`` of the *corner* of cell ``[0, 0]``; cells are ``resolution`` metres square.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class OccupancyMap:
    grid: np.ndarray
    """(rows, cols) bool, True = obstacle."""
    origin: tuple[float, float]
    """World (x, y) of the lower-left corner of cell [0, 0]."""
    resolution: float = 0.05
    """Cell side, metres."""

    def __post_init__(self) -> None:
        self.grid = np.asarray(self.grid, dtype=bool)
        if self.grid.ndim != 2:
            raise ValueError(f"occupancy grid must be 2-D, got shape {self.grid.shape}")
        self.origin = (float(self.origin[0]), float(self.origin[1]))

    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.shape

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) in world metres (for ``imshow(extent=...)``)."""
        r, c = self.grid.shape
        x0, y0 = self.origin
        return (x0, x0 + c * self.resolution, y0, y0 + r * self.resolution)

    def world_to_cell(self, xy) -> np.ndarray:
        """World points (..., 2) → integer cells (..., 2) as (row, col). May fall outside the map."""
        xy = np.asarray(xy, dtype=np.float64)
        col = np.floor((xy[..., 0] - self.origin[0]) / self.resolution)
        row = np.floor((xy[..., 1] - self.origin[1]) / self.resolution)
        return np.stack([row, col], axis=-1).astype(np.int64)

    def cell_to_world(self, rc) -> np.ndarray:
        """Cells (..., 2) as (row, col) → world (x, y) of the cell centres."""
        rc = np.asarray(rc, dtype=np.float64)
        x = self.origin[0] + (rc[..., 1] + 0.5) * self.resolution
        y = self.origin[1] + (rc[..., 0] + 0.5) * self.resolution
        return np.stack([x, y], axis=-1)

    def in_bounds(self, rc) -> np.ndarray:
        rc = np.asarray(rc)
        return (rc[..., 0] >= 0) & (rc[..., 0] < self.grid.shape[0]) & (rc[..., 1] >= 0) & (rc[..., 1] < self.grid.shape[1])

    def is_free(self, xy) -> np.ndarray:
        """True where the world point lies on a free cell inside the map."""
        rc = self.world_to_cell(xy)
        inside = self.in_bounds(rc)
        out = np.zeros(inside.shape, dtype=bool)
        r, c = rc[..., 0][inside], rc[..., 1][inside]
        out[inside] = ~self.grid[r, c]
        return out
