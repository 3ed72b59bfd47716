"""The classical reference method's core: voxels → a 2-D map fused with odometry → A* → safe arcs.

No learning. Pure functions (plus one small accumulator class) so that each piece is tested on
hand-made cases; :mod:`stereonav.navigation.planner_agent` wires them behind the ``Agent``
protocol. Frames (docs/conventions.md):

* the **voxel grid** hangs off the left camera: ``[x, y, z]`` = (left of its optical axis, up from
  the floor, forward), ``GridSpec.voxel_size`` metres per voxel;
* the **robot frame** is (forward, left) on the floor, centred on the robot; the left camera sits
  ``camera.baseline / 2`` to the left of the centre, so a grid point ``(x, z)`` is the robot-frame
  point ``(z, x + baseline / 2)``;
* the **map frame** is the odometry frame: the robot's pose relative to its pose at the start of
  the episode, ``(0, 0, 0)`` there. Rows run along map +y, columns along map +x
  (:class:`~stereonav.navigation.occupancy.OccupancyMap`'s layout).

Fusion is by counting (:class:`EvidenceMap`): per cell, the number of frames that saw it occupied
(``hits``) and seen free (``misses``); a cell is an obstacle when ``hits > miss_weight · misses``.
Integer sums commute, so the map of a static scene does not depend on the order of the frames.
Unobserved cells are free (``hits = 0``): the planner is optimistic about what it has not seen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stereonav.geometry.frames import wrap_angle
from stereonav.geometry.grid import GridSpec
from stereonav.geometry.robot import integrate_unicycle
from stereonav.navigation.geodesic import (
    astar_cells,
    astar_weighted_cells,
    clearance_weights,
    inflate,
    line_of_sight,
    polyline_length,
    smooth_path,
)
from stereonav.navigation.occupancy import OccupancyMap

# ----------------------------------------------------------------------------------------------
# Voxels → robot-frame floor points
# ----------------------------------------------------------------------------------------------


def _subcell_offsets(grid: GridSpec, map_resolution: float) -> np.ndarray:
    """(k², 2) offsets (metres, in the grid's x/z) that cover one voxel's square at the map resolution."""
    k = max(1, int(math.ceil(grid.voxel_size / map_resolution - 1e-9)))
    t = (np.arange(k) + 0.5) / k - 0.5  # centres of k equal parts of [-½, ½]
    xx, zz = np.meshgrid(t, t, indexing="ij")
    return np.stack([xx.ravel(), zz.ravel()], axis=1) * grid.voxel_size


def columns_to_robot_points(columns: np.ndarray, grid: GridSpec, camera_left_offset: float,
                            map_resolution: float) -> np.ndarray:
    """(N, 2) robot-frame (forward, left) points covering every True cell of a (n, n) ``[x, z]`` mask.

    Each voxel square is covered by ⌈voxel / map resolution⌉² points so that a rotated square still
    lands on every map cell it overlaps (roughly), instead of on one cell per voxel.
    """
    ix, iz = np.nonzero(columns)
    s = grid.voxel_size
    x = grid.x_min + (ix + 0.5) * s  # grid x (left of the camera axis)
    z = (iz + 0.5) * s  # grid z (forward)
    off = _subcell_offsets(grid, map_resolution)  # (k², 2)
    px = (x[:, None] + off[None, :, 0]).ravel()
    pz = (z[:, None] + off[None, :, 1]).ravel()
    return np.stack([pz, px + camera_left_offset], axis=1)


@dataclass(frozen=True)
class _Rays:
    """Per grid column: range from the camera, bearing bin (−1 outside the field of view)."""

    rng: np.ndarray
    bin: np.ndarray
    n_bins: int


_RAYS_CACHE: dict[tuple, _Rays] = {}


def _rays(grid: GridSpec, hfov: float, n_bins: int) -> _Rays:
    key = (grid.n, grid.voxel_size, round(hfov, 9), n_bins)
    if key not in _RAYS_CACHE:
        c = (np.arange(grid.n) + 0.5) * grid.voxel_size
        x = grid.x_min + c  # (n,)
        z = c
        xx, zz = np.meshgrid(x, z, indexing="ij")  # (n, n) over [x, z]
        bearing = np.arctan2(xx, zz)
        b = np.floor((bearing + hfov / 2) / hfov * n_bins).astype(np.int64)
        b[(b < 0) | (b >= n_bins)] = -1
        _RAYS_CACHE[key] = _Rays(np.hypot(xx, zz), b, n_bins)
    return _RAYS_CACHE[key]


def visible_free_columns(columns: np.ndarray, grid: GridSpec, hfov: float, min_range: float,
                         n_bins: int = 90) -> np.ndarray:
    """(n, n) bool: columns the camera saw to be free in this frame (a 2-D ray cast on ``columns``).

    A column is seen free when it is inside the horizontal field of view ``hfov`` (radians), at
    least ``min_range`` metres from the camera (closer, the floor and low obstacles are below the
    view), and more than one voxel nearer than the first obstacle column in its bearing bin.
    """
    occ = np.asarray(columns, dtype=bool)
    rays = _rays(grid, hfov, n_bins)
    first = np.full(n_bins + 1, np.inf)  # last slot collects the out-of-view columns
    hit = occ & (rays.bin >= 0)
    np.minimum.at(first, rays.bin[hit], rays.rng[hit])
    limit = first[np.where(rays.bin >= 0, rays.bin, n_bins)] - grid.voxel_size
    return (rays.bin >= 0) & (rays.rng >= min_range) & (rays.rng < limit) & ~occ


# ----------------------------------------------------------------------------------------------
# Frames and odometry
# ----------------------------------------------------------------------------------------------


def robot_to_map(pose, points) -> np.ndarray:
    """Robot-frame points (N, 2) (forward, left) → map-frame (x, y) seen from ``pose = (x, y, yaw)``."""
    x, y, yaw = (float(p) for p in pose)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.stack([x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1]], axis=1)


def relative_pose(origin, pose) -> np.ndarray:
    """``pose`` expressed in the frame of ``origin`` (both (x, y, yaw)): ``origin⁻¹ ∘ pose``."""
    ox, oy, oyaw = (float(p) for p in origin)
    x, y, yaw = (float(p) for p in pose)
    c, s = math.cos(oyaw), math.sin(oyaw)
    dx, dy = x - ox, y - oy
    return np.array([c * dx + s * dy, -s * dx + c * dy, float(wrap_angle(yaw - oyaw))])


def compose_pose(a, b) -> np.ndarray:
    """``a ∘ b``: the pose ``b`` given in the frame of ``a``, expressed in ``a``'s parent frame."""
    ax, ay, ayaw = (float(p) for p in a)
    bx, by, byaw = (float(p) for p in b)
    c, s = math.cos(ayaw), math.sin(ayaw)
    return np.array([ax + c * bx - s * by, ay + s * bx + c * by, float(wrap_angle(ayaw + byaw))])


def goal_to_map(pose, goal_obs) -> np.ndarray:
    """The point goal ``(d, cos θ, sin θ)`` (robot frame, θ left of the heading) → map (x, y)."""
    d, c, s = (float(v) for v in np.asarray(goal_obs).reshape(3))
    return robot_to_map(pose, [[d * c, d * s]])[0]


# ----------------------------------------------------------------------------------------------
# The fused map
# ----------------------------------------------------------------------------------------------


class EvidenceMap:
    """Per-cell counts of frames that saw a cell occupied (``hits``) and free (``misses``).

    ``size`` metres square, centred on the odometry origin (the episode's start). Points outside
    are dropped. Each frame counts a cell at most once, so the counts are numbers of frames.
    """

    def __init__(self, size: float = 30.0, resolution: float = 0.05) -> None:
        if not (size > 0 and resolution > 0):
            raise ValueError(f"map size and resolution must be > 0, got {size} and {resolution}")
        n = int(math.ceil(size / resolution))
        self.resolution = float(resolution)
        self.origin = (-n * resolution / 2.0, -n * resolution / 2.0)
        self.hits = np.zeros((n, n), dtype=np.int32)
        self.misses = np.zeros((n, n), dtype=np.int32)

    @property
    def shape(self) -> tuple[int, int]:
        return self.hits.shape

    def _cells(self, xy: np.ndarray) -> np.ndarray:
        """Unique flat indices of the in-map cells under the map points (N, 2)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        col = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        rows, cols = self.shape
        keep = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        return np.unique(row[keep] * cols + col[keep])

    def add(self, occupied_xy, free_xy=None) -> None:
        """Count one frame: map points seen occupied, and (optionally) seen free; occupied wins a tie."""
        hit = self._cells(occupied_xy)
        self.hits.ravel()[hit] += 1
        if free_xy is not None and len(free_xy):
            miss = np.setdiff1d(self._cells(free_xy), hit, assume_unique=True)
            self.misses.ravel()[miss] += 1

    def occupied(self, miss_weight: float = 0.0) -> np.ndarray:
        """(rows, cols) bool: ``hits > miss_weight · misses`` (never-seen cells are free)."""
        if miss_weight < 0:
            raise ValueError(f"miss_weight must be >= 0, got {miss_weight}")
        if miss_weight == 0:
            return self.hits > 0
        return self.hits > miss_weight * self.misses

    def occupancy_map(self, miss_weight: float = 0.0) -> OccupancyMap:
        return OccupancyMap(self.occupied(miss_weight), self.origin, self.resolution)


# ----------------------------------------------------------------------------------------------
# A* on the fused map
# ----------------------------------------------------------------------------------------------


def snap_to_free(blocked: OccupancyMap, xy, max_distance: float) -> np.ndarray | None:
    """The centre of the free cell of ``blocked`` nearest to ``xy`` within ``max_distance``, or None."""
    xy = np.asarray(xy, dtype=np.float64)[:2]
    if blocked.is_free(xy):
        return xy
    res = blocked.resolution
    r, c = blocked.world_to_cell(xy)
    k = int(math.ceil(max_distance / res))
    rows, cols = blocked.grid.shape
    r0, r1, c0, c1 = max(r - k, 0), min(r + k + 1, rows), max(c - k, 0), min(c + k + 1, cols)
    if r0 >= r1 or c0 >= c1:
        return None
    rr, cc = np.nonzero(~blocked.grid[r0:r1, c0:c1])
    if rr.size == 0:
        return None
    centres = blocked.cell_to_world(np.stack([rr + r0, cc + c0], axis=1))
    d = np.linalg.norm(centres - xy, axis=1)
    i = int(np.argmin(d))
    return centres[i] if d[i] <= max_distance else None


def plan_on_map(occ: OccupancyMap, start_xy, goal_xy, radius: float, margins=(0.0,),
                snap_distance: float = 0.3, soft_penalty: float | None = None,
                toward_goal: bool = False) -> np.ndarray | None:
    """A* path (N, 2) on ``occ`` inflated by ``radius + margin``, trying each margin in turn; None if none.

    The same planner as :func:`stereonav.navigation.geodesic.plan_path` (8-connected A*, no corner
    cutting, string pulling), but a start or goal that falls inside the inflated obstacles (the
    fused map over-approximates obstacles by up to a voxel) is first moved onto the nearest free
    cell within ``snap_distance``. The path starts at the (snapped) start and ends at the goal.

    ``soft_penalty``: when no margin finds a path, instead of None the cheapest path on a cost map
    (:func:`~stereonav.navigation.geodesic.clearance_weights` at ``radius + min(margins)``): a cell
    costs up to ``1 + soft_penalty`` free ones the closer it is to an obstacle, so the path goes
    where the obstacles leave the most room.

    ``toward_goal``: when no margin (and no soft path) reaches the goal, instead of None the path at
    the smallest margin to the reachable free cell nearest the goal (:func:`path_toward`); it ends
    there, short of the goal.
    """
    start = np.asarray(start_xy, dtype=np.float64)[:2]
    goal = np.asarray(goal_xy, dtype=np.float64)[:2]
    for margin in margins:
        blocked = inflate(occ, radius + margin)
        s = snap_to_free(blocked, start, snap_distance)
        g = snap_to_free(blocked, goal, snap_distance)
        if s is None or g is None:
            continue
        if line_of_sight(blocked, s, g):
            path = np.stack([s, g])
        else:
            found = astar_cells(~blocked.grid, blocked.world_to_cell(s), blocked.world_to_cell(g))
            if found is None:
                continue
            raw = np.concatenate([s[None], blocked.cell_to_world(found[1]), g[None]])
            path = smooth_path(blocked, raw)
        if not np.allclose(g, goal):
            path = np.concatenate([path, goal[None]])
        return path
    if soft_penalty is not None:
        weights = clearance_weights(occ, radius + min(margins), soft_penalty)
        found = astar_weighted_cells(weights, occ.world_to_cell(start), occ.world_to_cell(goal))
        if found is not None:
            # no string pulling: its line-of-sight test would refuse every segment through the obstacles
            return np.concatenate([start[None], occ.cell_to_world(found[1][1:-1]), goal[None]])
    if toward_goal:
        blocked = inflate(occ, radius + min(margins))
        s = snap_to_free(blocked, start, snap_distance)
        if s is not None:
            return path_toward(blocked, s, goal)
    return None


def path_toward(blocked: OccupancyMap, start_xy, goal_xy) -> np.ndarray:
    """(N, 2) path on the free cells of ``blocked`` from ``start_xy`` (free) to the cell reachable from
    it whose centre is nearest ``goal_xy``: a navigation stack's "closest reachable point" when the
    goal itself cannot be reached. ``[start, start]`` when no reachable cell is nearer than the start's.

    Reachable = 4-connected to the start's cell: with A*'s rule of no corner cutting a diagonal step
    needs both side cells free, so the 8-connected moves reach exactly the 4-connected component.
    """
    from scipy.ndimage import label

    start = np.asarray(start_xy, dtype=np.float64)[:2]
    goal = np.asarray(goal_xy, dtype=np.float64)[:2]
    s_rc = blocked.world_to_cell(start)
    labels, _ = label(~blocked.grid)  # 4-connected components of the free cells
    component = labels[s_rc[0], s_rc[1]]
    if component == 0:
        raise ValueError(f"path_toward needs a free start; {start.tolist()} is blocked or off the map")
    cells = np.argwhere(labels == component)  # (K, 2) (row, col)
    d = np.hypot(*(blocked.cell_to_world(cells) - goal).T)
    best = cells[int(np.argmin(d))]
    if (best == s_rc).all() or float(d.min()) >= math.hypot(*(start - goal)):
        return np.stack([start, start])
    found = astar_cells(~blocked.grid, s_rc, best)
    assert found is not None  # same component
    raw = np.concatenate([start[None], blocked.cell_to_world(found[1])])
    return smooth_path(blocked, raw)


def path_blocked(blocked: OccupancyMap, path: np.ndarray, from_index: int = 0) -> bool:
    """True when a segment of ``path`` from waypoint ``from_index`` on crosses a blocked cell."""
    for a, b in zip(path[from_index:-1], path[from_index + 1:]):
        if not line_of_sight(blocked, a, b):
            return True
    return False


def project_on_path(path: np.ndarray, xy) -> tuple[float, float]:
    """``(s, lateral)``: arc length of the point of ``path`` nearest to ``xy``, and the distance to it."""
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    xy = np.asarray(xy, dtype=np.float64)[:2]
    if len(p) == 1:
        return 0.0, float(np.linalg.norm(xy - p[0]))
    a, b = p[:-1], p[1:]
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", xy - a, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    near = a + t[:, None] * ab
    d = np.linalg.norm(near - xy, axis=1)
    i = int(np.argmin(d))
    cum = np.concatenate([[0.0], np.cumsum(np.sqrt(ll))])
    return float(cum[i] + t[i] * math.sqrt(ll[i])), float(d[i])


def point_at(path: np.ndarray, s: float) -> np.ndarray:
    """The point of ``path`` at arc length ``s`` (clipped to the path)."""
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = min(max(float(s), 0.0), float(cum[-1]))
    i = min(int(np.searchsorted(cum, s, side="right")) - 1, len(seg) - 1)
    if i < 0 or seg[i] == 0:
        return p[max(i, 0)].copy()
    return p[i] + (s - cum[i]) / seg[i] * (p[i + 1] - p[i])


# ----------------------------------------------------------------------------------------------
# Safe arcs
# ----------------------------------------------------------------------------------------------


def candidate_arcs(v_max: float, w_max: float, n_v: int = 4, n_w: int = 11) -> np.ndarray:
    """(n_v · n_w, 2) ``(v, ω)`` with v in (0, v_max] and ω in [−w_max, w_max], evenly spaced."""
    if n_v < 1 or n_w < 1:
        raise ValueError(f"need at least one speed and one turn rate, got n_v={n_v}, n_w={n_w}")
    vs = v_max * np.arange(1, n_v + 1) / n_v
    ws = np.linspace(-w_max, w_max, n_w) if n_w > 1 else np.zeros(1)
    return np.array([(v, w) for v in vs for w in ws], dtype=np.float64)


def arc_poses(pose, v: float, w: float, duration: float, spacing: float = 0.05) -> np.ndarray:
    """(K, 3) poses along the arc ``(v, ω)`` held for ``duration`` s from ``pose``, ≤ ``spacing`` m apart, end included."""
    n = max(1, int(math.ceil(v * duration / spacing)), int(math.ceil(abs(w) * duration / 0.2)))
    ts = duration * np.arange(1, n + 1) / n
    return np.stack([integrate_unicycle(pose, v, w, float(t)) for t in ts])


def first_blocked(blocked: OccupancyMap, poses: np.ndarray) -> int:
    """Index of the first pose whose centre lies on a blocked (or out-of-map) cell of ``blocked``; len if none."""
    free = blocked.is_free(np.asarray(poses)[:, :2])
    bad = np.flatnonzero(~free)
    return int(bad[0]) if bad.size else len(poses)


@dataclass(frozen=True)
class ArcChoice:
    action: np.ndarray
    """(2,) ``(v, ω)``."""
    safe: int
    """How many candidate arcs were safe for one control step."""
    turned_in_place: bool


def path_tangent(path: np.ndarray, s: float) -> float:
    """Heading (radians) of the path segment at arc length ``s``."""
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    seg = np.diff(p, axis=0)
    ll = np.linalg.norm(seg, axis=1)
    keep = ll > 1e-9
    if not keep.any():
        return 0.0
    seg, ll = seg[keep], ll[keep]
    cum = np.concatenate([[0.0], np.cumsum(ll)])
    i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1))
    return math.atan2(seg[i, 1], seg[i, 0])


def path_window(path: np.ndarray, s0: float, s1: float) -> np.ndarray:
    """The part of ``path`` between arc lengths ``s0`` and ``s1`` (a polyline of at least two points)."""
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    s0, s1 = max(s0, 0.0), min(s1, float(cum[-1]))
    inner = p[(cum > s0) & (cum < s1)]
    return np.concatenate([point_at(p, s0)[None], inner, point_at(p, s1)[None]])


def arc_score(path: np.ndarray, s_now: float, end, lateral_weight: float, heading_weight: float) -> float:
    """Progress of an arc ending at ``end = (x, y, yaw)``: ``Δs − λ_lat·d_lat − λ_head·|yaw − tangent|``.

    ``Δs`` is how far along the path the end projects beyond the robot's projection ``s_now``,
    ``d_lat`` its distance from the path and the last term its heading error against the path's
    direction there (metres per radian). The path is the (N, 2) polyline being followed.
    """
    s_end, lat = project_on_path(path, end[:2])
    heading = abs(float(wrap_angle(end[2] - path_tangent(path, s_end))))
    return (s_end - s_now) - lateral_weight * lat - heading_weight * heading


def choose_arc(pose, path: np.ndarray, blocked: OccupancyMap, arcs: np.ndarray, control_period: float,
               horizon: float, w_max: float, lateral_weight: float = 1.0, heading_weight: float = 0.1,
               turn_towards=None) -> ArcChoice:
    """The safe arc that makes the most progress along ``path``; else turn in place.

    Safe: every pose along the first control step lies on a free cell of ``blocked`` (the fused
    map inflated by the robot radius plus a margin). A disk turning in place never sweeps new
    floor, so a safe first step is all that safety needs. Each arc is followed for ``horizon``
    seconds (stopping at its first blocked pose) and scored by :func:`arc_score` on the part of
    the path from the robot to a little beyond the horizon (so a hairpin's far leg cannot
    attract it). Turning in place towards ``turn_towards`` (default: the path's direction ahead)
    is a candidate too, scored the same way, so an arc must beat it; when no arc is safe the
    robot turns in place.
    """
    pose = np.asarray(pose, dtype=np.float64)
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    v_max = float(np.max(arcs[:, 0])) if len(arcs) else 0.0
    s_now, _ = project_on_path(path, pose[:2])
    local = path_window(path, s_now - 0.3, s_now + v_max * horizon + 0.5)
    s_local, _ = project_on_path(local, pose[:2])
    if turn_towards is None:
        alpha0 = float(wrap_angle(path_tangent(local, s_local) - pose[2]))
    else:
        d0 = np.asarray(turn_towards, dtype=np.float64)[:2] - pose[:2]
        alpha0 = float(wrap_angle(math.atan2(d0[1], d0[0]) - pose[2])) if np.hypot(*d0) > 1e-6 else 0.0
    turn_w = math.copysign(min(w_max, abs(alpha0) / control_period), alpha0) if alpha0 else 0.0
    # Turning in place: at most w_max·horizon of the heading error is removed within the horizon.
    turned = pose + [0.0, 0.0, math.copysign(min(abs(alpha0), w_max * horizon), alpha0)]
    best = np.array([0.0, turn_w])
    best_score = arc_score(local, s_local, turned, lateral_weight, heading_weight)
    n_safe = 0
    for v, w in arcs:
        poses = arc_poses(pose, v, w, horizon)
        k = first_blocked(blocked, poses)
        if horizon * k / len(poses) + 1e-9 < control_period:
            continue  # the first step itself is unsafe
        n_safe += 1
        score = arc_score(local, s_local, poses[k - 1], lateral_weight, heading_weight)
        if score > best_score + 1e-9:
            best, best_score = np.array([v, w]), score
    if n_safe == 0 and abs(best[1]) < 0.5 * w_max:
        # Facing the path with every arc blocked: standing still would wait for ever, so turn
        # (the map has an obstacle ahead; another heading may open a safe arc).
        best = np.array([0.0, math.copysign(w_max, alpha0) if alpha0 else w_max])
    return ArcChoice(best.astype(np.float32), n_safe, bool(best[0] == 0.0))


def path_length(path: np.ndarray | None) -> float:
    """Length of a planned path (inf for None)."""
    return math.inf if path is None else polyline_length(path)
