"""Small synthetic occupancy maps for tests and benchmarks (no simulator needed).

``rooms_map`` draws an apartment-like floor plan: an outer wall, the interior split recursively
into rooms by walls with one doorway each (so every room is reachable), and a few box-shaped
pieces of furniture that never touch a doorway. Deterministic for a given seed.
"""

from __future__ import annotations

import numpy as np

from stereonav.navigation.occupancy import OccupancyMap


def empty_map(width: float = 5.0, height: float = 5.0, resolution: float = 0.05, walls: bool = True) -> OccupancyMap:
    """A rectangle ``width × height`` metres with origin (0, 0), optionally with a one-cell outer wall."""
    grid = np.zeros((int(round(height / resolution)), int(round(width / resolution))), dtype=bool)
    if walls:
        grid[0, :] = grid[-1, :] = True
        grid[:, 0] = grid[:, -1] = True
    return OccupancyMap(grid, (0.0, 0.0), resolution)


def rooms_map(
    seed: int,
    width: float = 8.0,
    height: float = 8.0,
    resolution: float = 0.05,
    min_room: float = 2.2,
    door_width: tuple[float, float] = (0.8, 1.0),
    wall_thickness: float = 0.1,
    furniture_per_room: tuple[int, int] = (0, 2),
) -> OccupancyMap:
    """A random rooms-with-doorways map (``height/res`` × ``width/res`` cells, origin (0, 0)).

    Rooms are split along their longer side while both halves stay ≥ ``min_room`` metres; each
    split wall gets one doorway of a width drawn from ``door_width``, and later walls never cross
    the 0.5 m in front of an earlier doorway (so doors keep their full width). Furniture boxes (0.3–0.8 m)
    keep 0.5 m of free space in front of every doorway and from each other's doorways.
    """
    rng = np.random.default_rng(seed)
    rows, cols = int(round(height / resolution)), int(round(width / resolution))
    wall = max(1, int(round(wall_thickness / resolution)))
    grid = np.zeros((rows, cols), dtype=bool)
    grid[:wall, :] = grid[-wall:, :] = True
    grid[:, :wall] = grid[:, -wall:] = True
    min_cells = int(round(min_room / resolution))
    keep_clear = np.zeros_like(grid)  # cells in front of doorways: no furniture there
    rooms: list[tuple[int, int, int, int]] = []  # (r0, r1, c0, c1) interior, half-open

    def split(r0: int, r1: int, c0: int, c1: int) -> None:
        h, w = r1 - r0, c1 - c0
        vertical = w >= h  # split the longer side
        span = w if vertical else h
        if span < 2 * min_cells + wall or rng.random() < 0.15 and (h < 3 * min_cells and w < 3 * min_cells):
            rooms.append((r0, r1, c0, c1))
            return
        door = int(round(rng.uniform(*door_width) / resolution))
        for _ in range(10):  # a new wall must not cross the space in front of an existing doorway
            cut = int(rng.integers(min_cells, span - min_cells - wall + 1))
            if vertical and not keep_clear[r0:r1, c0 + cut : c0 + cut + wall].any():
                break
            if not vertical and not keep_clear[r0 + cut : r0 + cut + wall, c0:c1].any():
                break
        else:
            rooms.append((r0, r1, c0, c1))
            return
        if vertical:
            wc = c0 + cut
            grid[r0:r1, wc : wc + wall] = True
            d0 = int(rng.integers(r0 + 2, max(r0 + 3, r1 - door - 2)))
            grid[d0 : d0 + door, wc : wc + wall] = False
            pad = int(round(0.5 / resolution))
            keep_clear[d0 : d0 + door, max(wc - pad, 0) : wc + wall + pad] = True
            split(r0, r1, c0, wc)
            split(r0, r1, wc + wall, c1)
        else:
            wr = r0 + cut
            grid[wr : wr + wall, c0:c1] = True
            d0 = int(rng.integers(c0 + 2, max(c0 + 3, c1 - door - 2)))
            grid[wr : wr + wall, d0 : d0 + door] = False
            pad = int(round(0.5 / resolution))
            keep_clear[max(wr - pad, 0) : wr + wall + pad, d0 : d0 + door] = True
            split(r0, wr, c0, c1)
            split(wr + wall, r1, c0, c1)

    split(wall, rows - wall, wall, cols - wall)
    for r0, r1, c0, c1 in rooms:
        for _ in range(int(rng.integers(furniture_per_room[0], furniture_per_room[1] + 1))):
            bh, bw = (int(round(rng.uniform(0.3, 0.8) / resolution)) for _ in range(2))
            if r1 - r0 <= bh + 2 or c1 - c0 <= bw + 2:
                continue
            br = int(rng.integers(r0, r1 - bh))
            bc = int(rng.integers(c0, c1 - bw))
            if keep_clear[br : br + bh, bc : bc + bw].any():
                continue
            grid[br : br + bh, bc : bc + bw] = True
    return OccupancyMap(grid, (0.0, 0.0), resolution)
