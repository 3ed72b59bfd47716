"""Geodesics on the top-down occupancy map: inflation, A* paths, shortest-path distances.

This is the *one* definition of "shortest path" in the project: the expert plans with
:func:`plan_path`, episode sampling filters with :func:`distance_field` and stores
:func:`geodesic_distance`, and SPL divides by that same :func:`geodesic_distance`.

Conventions (see ``navigation/occupancy.py``): ``grid[row, col]`` True = obstacle, rows along
world +y, columns along world +x. The robot is a disk; planning treats its *centre* as a point
on the map inflated by the radius (configuration space):

* :func:`inflate` blocks every cell whose **centre** lies closer than ``radius`` to an obstacle
  cell (the distance from the centre to the obstacle cell's *square*, not to its centre), and
  every cell within ``radius`` of the map border (outside the map counts as obstacle).
  A robot whose centre sits at a free cell's centre therefore never overlaps an obstacle; a
  centre anywhere else inside a free cell may overlap by at most ``resolution·√2/2`` (3.5 cm at
  0.05 m). Controllers that must not touch anything plan with a ``margin`` (the expert does).
* A* is 8-connected with costs 1 (side) and √2 (diagonal) times the resolution, octile
  heuristic, and **no corner cutting**: a diagonal step needs both side neighbours free. That
  makes every step of the raw path pass :func:`line_of_sight`, so smoothing can always fall back
  to the raw path.
* Smoothing is string pulling (:func:`smooth_path`): greedy jumps to far visible waypoints, then
  vertices are dropped or slid along the raw path while that shortens the path and keeps every
  segment visible on the same inflated map. The result is never longer than the raw path and
  never shorter than the straight line; it is close to, but not exactly, the Euclidean
  shortest path (its vertices are restricted to raw-path cell centres).
"""

from __future__ import annotations

import hashlib
import heapq
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from stereonav.errors import StereoNavError
from stereonav.geometry.robot import ROBOT_RADIUS
from stereonav.navigation.occupancy import OccupancyMap

SQRT2 = math.sqrt(2.0)
DEFAULT_ROBOT_RADIUS = ROBOT_RADIUS
"""Metres; the same as ``RobotSpec.radius`` (kept as a literal so this module stays import-light)."""


class NoPathError(StereoNavError, ValueError):
    """No collision-free path exists between the requested start and goal."""


# ----------------------------------------------------------------------------------------------
# Inflation (with a per-map cache)
# ----------------------------------------------------------------------------------------------


def disk_kernel(radius: float, resolution: float) -> np.ndarray:
    """(2k+1, 2k+1) bool: the cell offsets whose obstacle square is closer than ``radius`` to the centre cell's centre.

    Offset ``(di, dj)`` (in cells) is inside when the distance from a cell centre to the square of
    a cell ``(di, dj)`` away, ``res·hypot(max(|di|-½, 0), max(|dj|-½, 0))``, is below ``radius``.
    """
    if not (math.isfinite(radius) and radius >= 0):
        raise ValueError(f"inflation radius must be finite and >= 0, got {radius}")
    if not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"map resolution must be > 0, got {resolution}")
    k = int(math.ceil(radius / resolution + 0.5))
    d = np.arange(-k, k + 1, dtype=np.float64)
    gap = np.maximum(np.abs(d) - 0.5, 0.0) * resolution  # (2k+1,)
    dist = np.hypot(gap[:, None], gap[None, :])  # (2k+1, 2k+1)
    return dist < radius - 1e-12 if radius > 0 else dist == 0.0


def _inflate_grid(grid: np.ndarray, radius: float, resolution: float) -> np.ndarray:
    """Boolean dilation of ``grid`` (rows, cols) by :func:`disk_kernel`, outside the map = obstacle."""
    kernel = disk_kernel(radius, resolution)
    k = kernel.shape[0] // 2
    if k == 0:
        return grid.copy()
    import cv2  # local: cv2 is heavy to import and only needed here

    # Pad with obstacles so that cells near the border are blocked (the world ends at the map edge).
    padded = np.pad(grid.astype(np.uint8), k, mode="constant", constant_values=1)  # (R+2k, C+2k)
    grown = cv2.dilate(padded, kernel.astype(np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=1)
    return grown[k:-k, k:-k].astype(bool)


@dataclass
class _Inflated:
    """One inflated map and the planning structures derived from it (built lazily, cached together)."""

    occ: OccupancyMap
    """The inflated map (True = the robot centre may not be here)."""
    _padded_free: list | None = None
    _free_cells: np.ndarray | None = None
    _graph: object | None = None
    lock: threading.Lock = field(default_factory=threading.Lock)

    @property
    def padded_free(self) -> list:
        """Free flags of the grid padded by one blocked cell, flattened row-major, as a Python list (fast scalar access)."""
        if self._padded_free is None:
            self._padded_free = np.pad(~self.occ.grid, 1, constant_values=False).ravel().tolist()
        return self._padded_free

    @property
    def free_cells(self) -> np.ndarray:
        """(F,) flat indices of free cells."""
        if self._free_cells is None:
            self._free_cells = np.flatnonzero(~self.occ.grid)
        return self._free_cells

    @property
    def graph(self):
        """Sparse 8-connected graph (no corner cutting) over all cells, edge weights in cells."""
        if self._graph is None:
            self._graph = _grid_graph(~self.occ.grid)
        return self._graph


_CACHE: OrderedDict[tuple, _Inflated] = OrderedDict()
_CACHE_SIZE = 32
_CACHE_LOCK = threading.Lock()


def _map_key(occ: OccupancyMap) -> tuple:
    # Content hash, not id(): ids are reused after garbage collection and grids can be edited in place.
    digest = hashlib.blake2b(np.ascontiguousarray(occ.grid).tobytes(), digest_size=16).digest()
    return (digest, occ.grid.shape, occ.origin, float(occ.resolution))


def _inflated(occ: OccupancyMap, radius: float) -> _Inflated:
    if not isinstance(occ, OccupancyMap):
        raise TypeError(f"expected an OccupancyMap, got {type(occ).__name__}")
    key = (*_map_key(occ), round(float(radius), 9))
    with _CACHE_LOCK:
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
            return hit
    grid = _inflate_grid(occ.grid, float(radius), occ.resolution)
    grid.flags.writeable = False  # shared through the cache: editing it would corrupt later plans
    entry = _Inflated(OccupancyMap(grid, occ.origin, occ.resolution))
    with _CACHE_LOCK:
        _CACHE[key] = entry
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return entry


def inflate(occ: OccupancyMap, radius: float) -> OccupancyMap:
    """The map with every obstacle grown by ``radius`` metres (a disk), outside the map counting as obstacle.

    A cell is blocked when its centre is closer than ``radius`` to an obstacle cell's square or to
    the map border. The result is cached per (map content, radius) and its grid is read-only.
    """
    return _inflated(occ, radius).occ


# ----------------------------------------------------------------------------------------------
# Line of sight
# ----------------------------------------------------------------------------------------------


def _segment_rows_cols(occ: OccupancyMap, p0, p1) -> tuple[np.ndarray, np.ndarray]:
    """(4P,) rows and cols of the cells around every grid-line crossing of ``p0 → p1`` (with repeats)."""
    res = occ.resolution
    u0, w0 = (float(p0[0]) - occ.origin[0]) / res, (float(p0[1]) - occ.origin[1]) / res
    u1, w1 = (float(p1[0]) - occ.origin[0]) / res, (float(p1[1]) - occ.origin[1]) / res
    du, dw = u1 - u0, w1 - w0
    # Vertical grid lines u = k and horizontal ones w = k crossed by the segment, as points on it.
    ku = np.arange(math.ceil(min(u0, u1)), math.floor(max(u0, u1)) + 1, dtype=np.float64) if du else np.empty(0)
    kw = np.arange(math.ceil(min(w0, w1)), math.floor(max(w0, w1)) + 1, dtype=np.float64) if dw else np.empty(0)
    u = np.concatenate(([u0, u1], ku, u0 + (kw - w0) / dw * du if dw else kw))
    w = np.concatenate(([w0, w1], w0 + (ku - u0) / du * dw if du else ku, kw))
    eps = 1e-9  # a point on a grid line touches the cells on both sides (four at a corner)
    cl, ch = np.floor(u - eps).astype(np.int64), np.floor(u + eps).astype(np.int64)
    rl, rh = np.floor(w - eps).astype(np.int64), np.floor(w + eps).astype(np.int64)
    return np.concatenate((rl, rl, rh, rh)), np.concatenate((cl, ch, cl, ch))


def segment_cells(occ: OccupancyMap, p0, p1) -> np.ndarray:
    """(K, 2) int (row, col): every cell the closed segment ``p0 → p1`` touches (may lie outside the map).

    Exact and conservative: a segment through a cell corner touches all four cells around it.
    Found from the points where the segment crosses grid lines (vectorised, no sampling).
    """
    r, c = _segment_rows_cols(occ, p0, p1)
    return np.unique(np.stack([r, c], axis=1), axis=0)


def line_of_sight(occ: OccupancyMap, p0, p1) -> bool:
    """True when the segment ``p0 → p1`` touches no blocked cell of ``occ`` (and stays inside the map)."""
    r, c = _segment_rows_cols(occ, p0, p1)
    rows, cols = occ.grid.shape
    if r.min() < 0 or c.min() < 0 or r.max() >= rows or c.max() >= cols:
        return False
    return not bool(occ.grid[r, c].any())


def farthest_visible(maps, xy, point_at, s_far: float, s_near: float) -> np.ndarray | None:
    """The path point ``point_at(s)`` for the largest ``s`` in ``[s_near, s_far]`` in sight of ``xy``.

    ``s`` steps down from ``s_far`` by the map's resolution. ``maps`` are tried in turn (e.g. the
    map inflated by decreasing margins; a lazy iterable inflates only what is needed); a map on
    which ``xy`` itself is blocked is skipped. None when no map gives a visible point. This is the
    target rule of the expert's follower and of the waypoint guide (stereonav.expert.guidance).
    """
    for occ in maps:
        if not occ.is_free(xy):
            continue
        s = s_far
        while s >= s_near - 1e-9:
            p = point_at(s)
            if line_of_sight(occ, xy, p):
                return p
            s -= occ.resolution
    return None


# ----------------------------------------------------------------------------------------------
# A*
# ----------------------------------------------------------------------------------------------


def astar_cells(free: np.ndarray, start_rc, goal_rc, corner_cutting: bool = False) -> tuple[float, np.ndarray] | None:
    """A* on a boolean grid: ``(cost, cells)`` with cost in **cells** and cells (N, 2) (row, col), or None.

    8-connected, side steps cost 1 and diagonal steps √2, octile heuristic (admissible and
    consistent, so the cost is optimal). Without ``corner_cutting`` a diagonal step needs both
    side neighbours free. Ties on f are broken towards the smaller heuristic (deeper nodes first),
    which keeps open areas from being flooded. ``free`` is (rows, cols) bool, True = traversable.
    """
    free = np.asarray(free, dtype=bool)
    rows, cols = free.shape
    sr, sc = int(start_rc[0]), int(start_rc[1])
    gr, gc = int(goal_rc[0]), int(goal_rc[1])
    for r, c in ((sr, sc), (gr, gc)):
        if not (0 <= r < rows and 0 <= c < cols) or not free[r, c]:
            return None
    padded = np.pad(free, 1, constant_values=False).ravel().tolist()
    return _astar_padded(padded, rows, cols, (sr, sc), (gr, gc), corner_cutting)


def astar_weighted_cells(weights: np.ndarray, start_rc, goal_rc) -> tuple[float, np.ndarray] | None:
    """A* where entering a cell costs its ``weight`` (≥ 1) times the step: ``(cost, cells)`` as
    :func:`astar_cells`, every cell traversable (None only for a start or goal off the grid)."""
    weights = np.asarray(weights, dtype=np.float64)
    if weights.size and float(weights.min()) < 1:
        raise ValueError("cell weights must be >= 1 (the octile heuristic assumes it)")
    rows, cols = weights.shape
    for r, c in (start_rc, goal_rc):
        if not (0 <= int(r) < rows and 0 <= int(c) < cols):
            return None
    padded = np.pad(np.ones(weights.shape, dtype=bool), 1, constant_values=False).ravel().tolist()
    flat = np.pad(weights, 1, constant_values=1.0).ravel().tolist()
    return _astar_padded(padded, rows, cols, (int(start_rc[0]), int(start_rc[1])), (int(goal_rc[0]), int(goal_rc[1])),
                         corner_cutting=True, weights=flat)


def clearance_weights(occ: OccupancyMap, radius: float, penalty: float) -> np.ndarray:
    """(rows, cols) cell weights for :func:`astar_weighted_cells`: ``1 + penalty · (1 - d / radius)``
    where a cell's distance ``d`` to the nearest obstacle is below ``radius``, 1 elsewhere. An
    obstacle cell costs ``1 + penalty``; a cell a robot of ``radius`` only grazes costs little, so
    the cheapest way through over-drawn obstacles is where they leave the most room."""
    from scipy.ndimage import distance_transform_edt

    if penalty <= 0 or radius <= 0:
        raise ValueError(f"penalty and radius must be > 0, got {penalty}, {radius}")
    d = distance_transform_edt(~occ.grid) * occ.resolution  # metres to the nearest obstacle cell
    d[occ.grid] = 0.0
    return 1.0 + penalty * np.clip(1.0 - d / radius, 0.0, 1.0)


def _astar_padded(padded: list, rows: int, cols: int, start_rc, goal_rc, corner_cutting: bool,
                  weights: list | None = None):
    """A* on a grid given as a flat list of free flags padded by one blocked cell (no bounds checks needed).

    ``weights``: per padded cell, the factor (≥ 1, so the octile heuristic stays admissible) on the
    cost of a step into it; None = 1 everywhere."""
    width = cols + 2
    start = (start_rc[0] + 1) * width + start_rc[1] + 1
    goal = (goal_rc[0] + 1) * width + goal_rc[1] + 1
    if start == goal:
        return 0.0, np.array([start_rc], dtype=np.int64)

    # Octile heuristic of every padded cell to the goal, precomputed with numpy (list for fast lookup).
    rr, cc = np.divmod(np.arange((rows + 2) * width), width)
    dr, dc = np.abs(rr - (goal_rc[0] + 1)), np.abs(cc - (goal_rc[1] + 1))
    h = (np.maximum(dr, dc) + (SQRT2 - 1.0) * np.minimum(dr, dc)).tolist()

    # (offset, cost, side neighbour a, side neighbour b); a == 0 for side steps.
    steps = [(1, 1.0, 0, 0), (-1, 1.0, 0, 0), (width, 1.0, 0, 0), (-width, 1.0, 0, 0)]
    for drow in (-width, width):
        for dcol in (-1, 1):
            steps.append((drow + dcol, SQRT2, drow, dcol))

    inf = math.inf
    g = [inf] * len(padded)
    parent = [-1] * len(padded)
    closed = bytearray(len(padded))
    g[start] = 0.0
    heap = [(h[start], h[start], start)]
    push, pop = heapq.heappush, heapq.heappop
    found = False
    while heap:
        _, _, i = pop(heap)
        if closed[i]:
            continue
        if i == goal:
            found = True
            break
        closed[i] = 1
        gi = g[i]
        for off, cost, a, b in steps:
            j = i + off
            if not padded[j] or closed[j]:
                continue
            if a and not corner_cutting and not (padded[i + a] and padded[i + b]):
                continue
            ng = gi + (cost if weights is None else cost * weights[j])
            if ng < g[j]:
                g[j] = ng
                parent[j] = i
                hj = h[j]
                push(heap, (ng + hj, hj, j))
    if not found:
        return None
    chain = [goal]
    while chain[-1] != start:
        chain.append(parent[chain[-1]])
    chain.reverse()
    r, c = np.divmod(np.asarray(chain, dtype=np.int64), width)
    return g[goal], np.stack([r - 1, c - 1], axis=1)


def _grid_graph(free: np.ndarray):
    """scipy CSR adjacency (cells as nodes, row-major) of the 8-connected grid without corner cutting."""
    from scipy.sparse import coo_matrix

    rows, cols = free.shape
    idx = np.arange(rows * cols).reshape(rows, cols)
    src, dst, wts = [], [], []

    def add(mask: np.ndarray, a: np.ndarray, b: np.ndarray, w: float) -> None:
        src.append(a[mask])
        dst.append(b[mask])
        wts.append(np.full(int(mask.sum()), w))

    add(free[:, :-1] & free[:, 1:], idx[:, :-1], idx[:, 1:], 1.0)  # right
    add(free[:-1, :] & free[1:, :], idx[:-1, :], idx[1:, :], 1.0)  # up
    side = free[:-1, :-1] & free[1:, 1:] & free[:-1, 1:] & free[1:, :-1]  # all four cells of a 2×2 block
    add(side, idx[:-1, :-1], idx[1:, 1:], SQRT2)  # up-right
    add(side, idx[:-1, 1:], idx[1:, :-1], SQRT2)  # up-left
    s, d, w = np.concatenate(src), np.concatenate(dst), np.concatenate(wts)
    n = rows * cols
    return coo_matrix((np.concatenate([w, w]), (np.concatenate([s, d]), np.concatenate([d, s]))), shape=(n, n)).tocsr()


# ----------------------------------------------------------------------------------------------
# Paths and distances in world coordinates
# ----------------------------------------------------------------------------------------------


def _as_xy(p, name: str) -> np.ndarray:
    a = np.asarray(p, dtype=np.float64).reshape(-1)
    if a.shape[0] < 2:
        raise ValueError(f"{name} must be (x, y), got {np.shape(p)}")
    a = a[:2]
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    return a


def polyline_length(points) -> float:
    """Sum of segment lengths of a (N, 2) polyline; 0 for fewer than two points."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(p) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def _furthest_visible(occ: OccupancyMap, points: np.ndarray, anchor: int) -> int:
    """Index of a far waypoint after ``anchor`` visible from it: gallop, then bisect (``anchor + 1`` is always visible)."""
    n = len(points)
    good, step = anchor + 1, 1
    bad = n
    while True:
        probe = anchor + 1 + step
        if probe >= n:
            probe = n - 1
        if probe <= good:
            break
        if line_of_sight(occ, points[anchor], points[probe]):
            good = probe
            if probe == n - 1:
                return good
            step *= 2
        else:
            bad = probe
            break
    while bad - good > 1:
        mid = (good + bad) // 2
        if line_of_sight(occ, points[anchor], points[mid]):
            good = mid
        else:
            bad = mid
    return good


def smooth_path(occ: OccupancyMap, points, refine_passes: int = 2, max_candidates: int = 12) -> np.ndarray:
    """String pulling of a (N, 2) waypoint list on ``occ`` (already inflated): (M, 2), M ≤ N.

    1. Greedy: from each anchor jump to a far waypoint it sees (gallop + bisect).
    2. ``refine_passes`` times: drop a vertex whose neighbours see each other, else move it to the
       original waypoint between its neighbours that makes the detour shortest while both new
       segments stay visible (pulls the kinks that greedy leaves just past obstacle corners);
       at most ``max_candidates`` of the best positions are tried per vertex (bounds the cost).

    Assumes consecutive waypoints see each other (true for A* paths without corner cutting); keeps
    the first and last point; every returned segment passes :func:`line_of_sight`, and the length
    never increases from one step to the next.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) <= 2:
        return pts.copy()
    keep = [0]
    while keep[-1] < len(pts) - 1:
        keep.append(_furthest_visible(occ, pts, keep[-1]))
    for _ in range(refine_passes):
        changed = False
        i = 1
        while i < len(keep) - 1:
            a, v, b = pts[keep[i - 1]], pts[keep[i]], pts[keep[i + 1]]
            if line_of_sight(occ, a, b):
                del keep[i]
                changed = True
                continue
            cand = np.arange(keep[i - 1] + 1, keep[i + 1])  # (k,) original waypoints between the neighbours
            detour = np.linalg.norm(pts[cand] - a, axis=1) + np.linalg.norm(pts[cand] - b, axis=1)
            current = float(np.linalg.norm(v - a) + np.linalg.norm(b - v))
            for j in cand[np.argsort(detour, kind="stable")][:max_candidates]:
                if float(np.linalg.norm(pts[j] - a) + np.linalg.norm(b - pts[j])) >= current - 1e-9:
                    break
                if line_of_sight(occ, a, pts[j]) and line_of_sight(occ, pts[j], b):
                    keep[i] = int(j)
                    changed = True
                    break
            i += 1
        if not changed:
            break
    return pts[keep]


def plan_path(
    occ: OccupancyMap,
    start_xy,
    goal_xy,
    robot_radius: float = DEFAULT_ROBOT_RADIUS,
    margin: float = 0.0,
) -> np.ndarray | None:
    """Collision-free path for the robot centre: (N, 2) world waypoints from ``start_xy`` to ``goal_xy``, or None.

    A* (8-connected, octile heuristic, no corner cutting) on the map inflated by
    ``robot_radius + margin``, then string pulling on the same inflated map. The first row is
    exactly ``start_xy`` and the last exactly ``goal_xy``; interior rows are cell centres.
    None when the start or goal cell is blocked (or outside the map) or no path exists.
    """
    start, goal = _as_xy(start_xy, "start_xy"), _as_xy(goal_xy, "goal_xy")
    if margin < 0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    entry = _inflated(occ, robot_radius + margin)
    inflated = entry.occ
    if not (inflated.is_free(start) and inflated.is_free(goal)):
        return None
    if line_of_sight(inflated, start, goal):  # open space: nothing to search
        return np.stack([start, goal])
    s_rc, g_rc = inflated.world_to_cell(start), inflated.world_to_cell(goal)
    rows, cols = inflated.grid.shape
    with entry.lock:  # the padded list is shared; A* only reads it, building it must happen once
        padded = entry.padded_free
    found = _astar_padded(padded, rows, cols, tuple(s_rc), tuple(g_rc), corner_cutting=False)
    if found is None:
        return None
    _, cells = found
    # start point → its cell centre → ... → goal cell centre → goal point: consecutive points see each other.
    raw = np.concatenate([start[None], inflated.cell_to_world(cells), goal[None]])  # (N+2, 2)
    return smooth_path(inflated, raw)


def geodesic_distance(occ: OccupancyMap, start_xy, goal_xy, robot_radius: float = DEFAULT_ROBOT_RADIUS) -> float:
    """Length in metres of :func:`plan_path` (margin 0): the ℓ of SPL. ``math.inf`` if unreachable; 0 if start == goal."""
    path = plan_path(occ, start_xy, goal_xy, robot_radius=robot_radius, margin=0.0)
    return math.inf if path is None else polyline_length(path)


def distance_field(occ: OccupancyMap, goal_xy, robot_radius: float = DEFAULT_ROBOT_RADIUS) -> np.ndarray:
    """(rows, cols) float64: grid geodesic distance (metres) from every cell centre to the goal's cell; inf where unreachable.

    Dijkstra (scipy's C implementation) on exactly the graph A* searches: 8-connected, no corner
    cutting, on the map inflated by ``robot_radius``. These are *raw* grid distances: an upper
    bound of :func:`geodesic_distance` (octile paths are up to ~8 % longer than straight lines),
    meant for fast filtering when sampling episodes (reachability, distance bands). Store
    :func:`geodesic_distance` for the chosen pair. All inf when the goal itself is blocked.
    """
    from scipy.sparse.csgraph import dijkstra

    goal = _as_xy(goal_xy, "goal_xy")
    entry = _inflated(occ, robot_radius)
    shape = entry.occ.grid.shape
    if not entry.occ.is_free(goal):
        return np.full(shape, math.inf)
    r, c = entry.occ.world_to_cell(goal)
    with entry.lock:
        graph = entry.graph
    dist = dijkstra(graph, directed=False, indices=int(r * shape[1] + c))  # (rows*cols,) in cells
    return dist.reshape(shape) * entry.occ.resolution


def sample_free_point(
    occ: OccupancyMap,
    rng: np.random.Generator,
    robot_radius: float = DEFAULT_ROBOT_RADIUS,
    clearance: float = 0.1,
) -> np.ndarray:
    """A uniformly random (x, y) where the robot fits with ``clearance`` metres to spare.

    Uniform over the free area of the map inflated by ``robot_radius + clearance``: a uniformly
    chosen free cell, then a uniform point inside it. Raises ``ValueError`` if nothing is free.
    """
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    if clearance < 0:
        raise ValueError(f"clearance must be >= 0, got {clearance}")
    entry = _inflated(occ, robot_radius + clearance)
    free = entry.free_cells
    if free.size == 0:
        raise ValueError(
            f"no free space on the {occ.grid.shape} map for a robot of radius {robot_radius} m with {clearance} m clearance"
        )
    flat = int(free[rng.integers(free.size)])
    r, c = divmod(flat, occ.grid.shape[1])
    jitter = rng.uniform(-0.5, 0.5, size=2) * occ.resolution
    return occ.cell_to_world(np.array([r, c])) + jitter
