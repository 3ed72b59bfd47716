"""Geodesics: inflation, A* against independent shortest-path solvers, smoothing, hand-made maps."""

import itertools
import math
import time

import networkx as nx
import numpy as np
import pytest
from skimage.graph import MCP_Geometric

from stereonav.navigation import OccupancyMap
from stereonav.navigation.collision import clearance, footprint_collides
from stereonav.navigation.geodesic import (
    astar_cells,
    distance_field,
    geodesic_distance,
    inflate,
    line_of_sight,
    plan_path,
    polyline_length,
    sample_free_point,
    segment_cells,
)
from synthetic_maps import empty_map, rooms_map

RES = 0.05


def random_grid(rng, shape=(28, 32), density=0.28) -> np.ndarray:
    return rng.random(shape) < density


def networkx_cost(free: np.ndarray, s, g) -> float:
    """Reference: Dijkstra in networkx on an explicitly built 8-connected graph without corner cutting."""
    graph = nx.Graph()
    rows, cols = free.shape
    for r in range(rows):
        for c in range(cols):
            if not free[r, c]:
                continue
            graph.add_node((r, c))
            for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
                rr, cc = r + dr, c + dc
                if not (0 <= rr < rows and 0 <= cc < cols) or not free[rr, cc]:
                    continue
                if dr and dc and not (free[r + dr, c] and free[r, c + dc]):
                    continue
                graph.add_edge((r, c), (rr, cc), weight=math.sqrt(2.0) if dr and dc else 1.0)
    try:
        return nx.dijkstra_path_length(graph, tuple(s), tuple(g))
    except nx.NetworkXNoPath:
        return math.inf


def random_free_pairs(rng, free: np.ndarray, k: int):
    cells = np.argwhere(free)
    for _ in range(k):
        a, b = cells[rng.integers(len(cells), size=2)]
        yield a, b


# ---------------------------------------------------------------------------------------------
# inflation


def test_inflate_matches_brute_force_disk_and_blocks_the_border():
    grid = np.zeros((25, 25), dtype=bool)
    grid[12, 12] = True
    occ = OccupancyMap(grid, (0.0, 0.0), RES)
    radius = 0.18
    got = inflate(occ, radius).grid
    # Independent: distance from each cell centre to the obstacle square [0.6, 0.65]², or to the border.
    centres = (np.arange(25) + 0.5) * RES
    cx, cy = np.meshgrid(centres, centres)  # (rows, cols): x varies along columns
    dx = np.maximum(np.maximum(0.60 - cx, cx - 0.65), 0)
    dy = np.maximum(np.maximum(0.60 - cy, cy - 0.65), 0)
    to_border = np.minimum.reduce([cx, 25 * RES - cx, cy, 25 * RES - cy])
    expected = (np.hypot(dx, dy) < radius) | (to_border < radius)
    np.testing.assert_array_equal(got, expected)
    assert got[12, 12 + 4] and not got[12, 12 + 5]  # 3.5 cells to the square's edge < 3.6, 4.5 > 3.6


def test_inflate_is_cached_by_content():
    occ = rooms_map(3)
    twin = OccupancyMap(occ.grid.copy(), occ.origin, occ.resolution)
    assert inflate(occ, 0.2) is inflate(twin, 0.2)
    assert inflate(occ, 0.2) is not inflate(occ, 0.25)


def test_inflate_rejects_bad_radius():
    with pytest.raises(ValueError, match="radius"):
        inflate(empty_map(), -0.1)


# ---------------------------------------------------------------------------------------------
# line of sight


def test_segment_through_a_corner_touches_all_four_cells():
    occ = OccupancyMap(np.zeros((4, 4), dtype=bool), (0.0, 0.0), 1.0)
    cells = {tuple(rc) for rc in segment_cells(occ, (0.5, 0.5), (1.5, 1.5))}
    assert cells == {(0, 0), (0, 1), (1, 0), (1, 1)}
    blocked = occ.grid.copy()
    blocked[0, 1] = True  # a diagonal squeezing past one blocked cell is not visible
    assert not line_of_sight(OccupancyMap(blocked, (0.0, 0.0), 1.0), (0.5, 0.5), (1.5, 1.5))
    assert line_of_sight(occ, (0.5, 0.5), (3.5, 2.2))
    assert not line_of_sight(occ, (0.5, 0.5), (4.5, 0.5))  # leaves the map


def test_segment_cells_cover_dense_samples():
    rng = np.random.default_rng(1)
    occ = OccupancyMap(np.zeros((20, 20), dtype=bool), (-0.3, 0.2), RES)
    for _ in range(50):
        p0, p1 = rng.uniform([-0.3, 0.2], [0.7, 1.2], size=(2, 2))
        cells = {tuple(rc) for rc in segment_cells(occ, p0, p1)}
        dense = occ.world_to_cell(p0 + np.linspace(0, 1, 2000)[:, None] * (p1 - p0))
        assert {tuple(rc) for rc in dense} <= cells


# ---------------------------------------------------------------------------------------------
# A* against independent solvers


def test_astar_cost_equals_networkx_without_corner_cutting():
    rng = np.random.default_rng(0)
    checked_unreachable = 0
    for _ in range(6):
        free = ~random_grid(rng)
        for s, g in random_free_pairs(rng, free, 6):
            expected = networkx_cost(free, s, g)
            got = astar_cells(free, s, g)
            if math.isinf(expected):
                assert got is None
                checked_unreachable += 1
                continue
            cost, cells = got
            assert cost == pytest.approx(expected, abs=1e-6)
            assert tuple(cells[0]) == tuple(s) and tuple(cells[-1]) == tuple(g)
            steps = np.abs(np.diff(cells, axis=0))
            assert steps.max() <= 1 and free[cells[:, 0], cells[:, 1]].all()
            assert float(np.linalg.norm(steps, axis=1).sum()) == pytest.approx(cost, abs=1e-9)
    assert checked_unreachable > 0  # the density makes some pairs disconnected: that branch is exercised


def test_astar_with_corner_cutting_equals_skimage_mcp():
    rng = np.random.default_rng(7)
    for _ in range(6):
        free = ~random_grid(rng)
        costs = np.where(free, 1.0, np.inf)
        for s, g in random_free_pairs(rng, free, 4):
            cumulative, _ = MCP_Geometric(costs, fully_connected=True).find_costs([tuple(s)])
            got = astar_cells(free, s, g, corner_cutting=True)
            if math.isinf(cumulative[tuple(g)]):
                assert got is None
            else:
                assert got[0] == pytest.approx(cumulative[tuple(g)], abs=1e-6)


def test_distance_field_equals_astar_costs():
    rng = np.random.default_rng(3)
    occ = OccupancyMap(random_grid(rng, (30, 30), 0.08), (1.0, -2.0), RES)
    free = ~inflate(occ, 0.05).grid
    goal_rc = np.argwhere(free)[17]
    field = distance_field(occ, occ.cell_to_world(goal_rc), robot_radius=0.05)
    assert field[tuple(goal_rc)] == 0.0
    assert np.isinf(field[~free]).all()
    for s, _ in random_free_pairs(rng, free, 15):
        got = astar_cells(free, s, goal_rc)
        expected = math.inf if got is None else got[0] * RES
        assert field[tuple(s)] == pytest.approx(expected, abs=1e-9)


# ---------------------------------------------------------------------------------------------
# smoothed paths


def dense_points_free(inflated: OccupancyMap, path: np.ndarray) -> bool:
    """Independent of the segment traversal: 400 samples per segment all on free inflated cells."""
    for a, b in itertools.pairwise(path):
        pts = a + np.linspace(0.0, 1.0, 400)[:, None] * (b - a)
        if not inflated.is_free(pts).all():
            return False
    return True


def test_smoothed_paths_are_short_and_collision_free_on_random_maps():
    rng = np.random.default_rng(5)
    n_paths = 0
    for _ in range(4):
        occ = OccupancyMap(random_grid(rng, (60, 60), 0.04), (0.0, 0.0), RES)
        inflated = inflate(occ, 0.12)
        free = ~inflated.grid
        for s_rc, g_rc in random_free_pairs(rng, free, 6):
            s, g = occ.cell_to_world(s_rc), occ.cell_to_world(g_rc)
            raw = astar_cells(free, s_rc, g_rc)
            path = plan_path(occ, s, g, robot_radius=0.12)
            if raw is None:
                assert path is None and math.isinf(geodesic_distance(occ, s, g, robot_radius=0.12))
                continue
            n_paths += 1
            length = polyline_length(path)
            np.testing.assert_allclose(path[0], s)
            np.testing.assert_allclose(path[-1], g)
            assert np.linalg.norm(g - s) - 1e-9 <= length <= raw[0] * RES + 1e-9
            assert dense_points_free(inflated, path)
            assert all(line_of_sight(inflated, a, b) for a, b in itertools.pairwise(path))
            assert geodesic_distance(occ, s, g, robot_radius=0.12) == pytest.approx(length)
    assert n_paths >= 10


def test_empty_map_gives_the_straight_line():
    occ = empty_map(5.0, 5.0)
    path = plan_path(occ, (1.0, 1.0), (4.0, 3.5))
    assert path.shape == (2, 2)
    assert geodesic_distance(occ, (1.0, 1.0), (4.0, 3.5)) == pytest.approx(math.hypot(3.0, 2.5), abs=1e-12)


def test_start_equals_goal_is_zero_and_blocked_ends_are_none():
    occ = empty_map(3.0, 3.0)
    assert geodesic_distance(occ, (1.5, 1.5), (1.5, 1.5)) == 0.0
    assert plan_path(occ, (0.1, 1.5), (1.5, 1.5)) is None  # start within the radius of the wall
    assert plan_path(occ, (1.5, 1.5), (9.0, 9.0)) is None  # goal outside the map
    with pytest.raises(ValueError, match="goal_xy must be finite"):
        plan_path(occ, (1.5, 1.5), (math.nan, 1.0))


def test_wall_with_a_gap_detours_through_the_gap():
    # 6 × 4 m room, a wall at x ∈ [2.95, 3.05] with a 1 m gap at y ∈ [0.5, 1.5].
    occ = empty_map(6.0, 4.0)
    col = int(round(2.95 / RES))
    occ.grid[:, col : col + 2] = True
    occ.grid[int(round(0.5 / RES)) : int(round(1.5 / RES)), col : col + 2] = False
    start, goal = (1.0, 3.5), (5.0, 3.5)
    # Continuous answer: the configuration-space wall end is a rounded rectangle (corner circles of
    # radius r at (2.95, 1.5) and (3.05, 1.5)); the shortest path is tangent + arc + 0.1 m + arc + tangent.
    r = 0.18
    centre_to_start = math.hypot(2.95 - 1.0, 3.5 - 1.5)
    tangent = math.sqrt(centre_to_start**2 - r**2)
    to_start = math.atan2(3.5 - 1.5, 1.0 - 2.95)  # direction centre → start
    touch = to_start + math.acos(r / centre_to_start)  # tangent point, on the lower-left of the circle
    arc = (1.5 * math.pi - touch) * r  # from the tangent point round to the bottom of the circle
    expected = 2 * (tangent + arc) + 0.1  # ≈ 5.985 m, vs 4 m straight through the wall
    d = geodesic_distance(occ, start, goal)
    # Grid effects: vertices at cell centres and cells blocked by their centres' distance keep the
    # path up to a cell further out (≲ 2 % longer here); a segment may clip the continuous obstacle by ≤ 3.5 cm.
    assert expected - 0.02 <= d <= expected + 0.12
    path = plan_path(occ, start, goal)
    assert path[:, 1].min() < 1.5 - 0.18  # it went under the wall end
    occ.grid[:, col : col + 2] = True  # close the gap: unreachable
    assert math.isinf(geodesic_distance(occ, start, goal))
    assert plan_path(occ, start, goal) is None


def test_margin_keeps_the_path_further_from_walls():
    occ = rooms_map(11)
    rng = np.random.default_rng(11)
    for _ in range(5):
        s, g = sample_free_point(occ, rng, clearance=0.15), sample_free_point(occ, rng, clearance=0.15)
        path = plan_path(occ, s, g, margin=0.08)
        if path is None:
            continue
        pts = np.concatenate([a + np.linspace(0, 1, 50)[:, None] * (b - a) for a, b in itertools.pairwise(path)])
        # within the A* grid semantics: at most half a cell diagonal closer than radius + margin
        assert min(clearance(occ, p) for p in pts) >= 0.18 + 0.08 - RES * math.sqrt(2) / 2 - 1e-9


# ---------------------------------------------------------------------------------------------
# sampling and speed


def test_sample_free_point_has_clearance_and_is_seeded():
    occ = rooms_map(2)
    pts = [sample_free_point(occ, np.random.default_rng(4), clearance=0.1) for _ in range(2)]
    np.testing.assert_array_equal(pts[0], pts[1])
    rng = np.random.default_rng(0)
    for _ in range(100):
        p = sample_free_point(occ, rng, robot_radius=0.18, clearance=0.1)
        assert not footprint_collides(occ, p, 0.18)
        assert clearance(occ, p) >= 0.28 - RES * math.sqrt(2) / 2
    full = OccupancyMap(np.ones((10, 10), dtype=bool), (0, 0), RES)
    with pytest.raises(ValueError, match="no free space"):
        sample_free_point(full, rng)


def test_geodesic_is_fast_enough_for_sampling():
    occ = rooms_map(0, 10.0, 10.0)  # 200 × 200 cells
    rng = np.random.default_rng(0)
    geodesic_distance(occ, (5.0, 5.0), (5.1, 5.1))  # warm the inflation cache
    times = []
    for _ in range(20):
        s, g = sample_free_point(occ, rng), sample_free_point(occ, rng)
        t0 = time.perf_counter()
        geodesic_distance(occ, s, g)
        times.append(time.perf_counter() - t0)
    # Target is ≤ 50 ms (median ~15 ms measured); the bound is loose because the CI cores are shared.
    assert float(np.median(times)) < 0.25


def test_distance_field_of_a_blocked_goal_is_all_inf_and_inflated_maps_are_read_only():
    occ = empty_map(3.0, 3.0)
    assert np.isinf(distance_field(occ, (0.05, 0.05))).all()  # goal inside the wall's inflation
    with pytest.raises(ValueError, match="read-only"):
        inflate(occ, 0.18).grid[10, 10] = True


def test_clearance_and_footprint_by_hand():
    grid = np.zeros((20, 20), dtype=bool)
    grid[10, 10] = True  # square [0.5, 0.55]²
    occ = OccupancyMap(grid, (0.0, 0.0), RES)
    assert clearance(occ, (0.3, 0.52)) == pytest.approx(0.2)  # straight left of the square
    assert clearance(occ, (0.3, 0.3)) == pytest.approx(math.hypot(0.2, 0.2))  # towards its corner
    assert clearance(occ, (0.1, 0.9), search_radius=0.5) == pytest.approx(0.1)  # the map border
    assert footprint_collides(occ, (0.3, 0.52), 0.2 + 1e-12)  # touching (to rounding) counts
    assert not footprint_collides(occ, (0.3, 0.52), 0.19)
    assert footprint_collides(occ, (-0.5, 0.5), 0.1)  # outside the map
