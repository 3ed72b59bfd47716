"""The classical planner's pieces on hand-made scenes with known answers, and one closed loop without MuJoCo."""

import math

import numpy as np
import pytest

from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec, column_ranges, obstacle_columns, voxelize_points
from stereonav.geometry.robot import RobotSpec, integrate_unicycle
from stereonav.navigation import planner as P
from stereonav.navigation.collision import footprint_collides
from stereonav.navigation.geodesic import inflate, line_of_sight
from stereonav.navigation.occupancy import OccupancyMap
from stereonav.navigation.planner_agent import PlannerAgent, PlannerConfig, WheelOdometry

GRID = GridSpec()
CAM = CameraSpec()
OFFSET = CAM.baseline / 2.0  # the left camera sits this far left of the robot centre


def room(width=6.0, height=4.0, res=0.05, wall_x=None, gap=None) -> OccupancyMap:
    """A walled room, origin at its lower-left corner; optionally a wall at x = wall_x with a gap (y0, y1)."""
    rows, cols = int(round(height / res)), int(round(width / res))
    g = np.zeros((rows, cols), dtype=bool)
    g[:2, :] = g[-2:, :] = g[:, :2] = g[:, -2:] = True
    if wall_x is not None:
        c = int(round(wall_x / res))
        g[:, c:c + 2] = True
        if gap is not None:
            g[int(round(gap[0] / res)):int(round(gap[1] / res)), c:c + 2] = False
    return OccupancyMap(g, (0.0, 0.0), res)


def voxels_seen_from(occ: OccupancyMap, pose) -> np.ndarray:
    """Ground-truth-like voxels of the map's obstacles inside the camera's horizontal view (no occlusion)."""
    rr, cc = np.nonzero(occ.grid)
    xy = occ.cell_to_world(np.stack([rr, cc], axis=1))
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    d = xy - [x, y]
    fwd, left = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    gx, gz = left - OFFSET, fwd  # grid frame: x left of the left camera's axis, z along it
    keep = (gz > 0) & (np.abs(np.arctan2(gx, gz)) < math.radians(CAM.hfov_deg) / 2)
    pts = [np.stack([gx[keep], np.full(keep.sum(), h), gz[keep]], axis=1) for h in (0.15, 0.35)]
    return voxelize_points(np.concatenate(pts), GRID)


# -- voxels → points --------------------------------------------------------------------------------


def test_obstacle_columns_ignore_voxels_above_the_robot():
    vox = np.zeros(GRID.shape, dtype=np.uint8)
    vox[10, 2, 20] = 1  # 0.2–0.3 m up: the robot hits it
    vox[40, 30, 20] = 1  # 3 m up: it cannot
    cols = obstacle_columns(vox, GRID, top=0.55)
    assert cols[10, 20] and not cols[40, 20] and cols.sum() == 1
    with pytest.raises(ValueError, match="cubic"):
        obstacle_columns(np.zeros((4, 4, 5)), GRID, 0.55)


def test_a_voxel_lands_at_its_robot_frame_place():
    cols = np.zeros((GRID.n, GRID.n), dtype=bool)
    cols[32, 15] = True  # x ∈ [0, 0.1) left of the camera axis, z ∈ [1.5, 1.6) ahead
    pts = P.columns_to_robot_points(cols, GRID, OFFSET, map_resolution=0.05)
    assert pts.shape == (4, 2)  # a 0.1 m voxel is covered by 2 × 2 points at 0.05 m
    np.testing.assert_allclose(pts.mean(axis=0), [1.55, 0.05 + OFFSET])
    assert pts[:, 0].min() > 1.5 and pts[:, 0].max() < 1.6


def test_visible_free_columns_stop_at_the_first_obstacle():
    cols = np.zeros((GRID.n, GRID.n), dtype=bool)
    cols[31:33, 30] = True  # an obstacle 3 m straight ahead
    free = P.visible_free_columns(cols, GRID, math.radians(90), min_range=0.9)
    assert free[31, 20] and free[32, 25]  # 2.0–2.5 m ahead, in front of it
    assert not free[31, 40] and not free[32, 50]  # behind it
    assert not free[31, 5]  # nearer than the floor comes into view
    assert not free[0, 5]  # 2.7 m to the left at 0.5 m ahead: outside the field of view
    assert free[10, 40]  # another bearing: seen free to the end of the grid


# -- the fused map ----------------------------------------------------------------------------------


def test_map_of_a_static_scene_does_not_depend_on_the_order_of_the_frames():
    occ = room(wall_x=3.0, gap=(1.6, 2.4))
    start = np.array([1.0, 1.0, 0.3])
    poses = [start, [1.2, 1.1, 0.0], [1.5, 1.8, -0.4], [2.0, 2.0, 0.6], [1.0, 3.0, -1.0]]
    frames = [(P.relative_pose(start, p), voxels_seen_from(occ, p)) for p in poses]

    def fused(order):
        m = P.EvidenceMap(size=12.0, resolution=0.05)
        for i in order:
            pose, vox = frames[i]
            cols = obstacle_columns(vox, GRID, 0.55)
            hit = P.robot_to_map(pose, P.columns_to_robot_points(cols, GRID, OFFSET, 0.05))
            seen = P.visible_free_columns(cols, GRID, math.radians(90), 0.9)
            free = P.robot_to_map(pose, P.columns_to_robot_points(seen, GRID, OFFSET, 0.05))
            m.add(hit, free)
        return m

    a, b, c = fused([0, 1, 2, 3, 4]), fused([4, 2, 0, 3, 1]), fused([3, 1, 0, 4, 2])
    np.testing.assert_array_equal(a.hits, b.hits)
    np.testing.assert_array_equal(a.misses, b.misses)
    np.testing.assert_array_equal(a.hits, c.hits)
    assert a.hits.sum() > 0 and a.misses.sum() > 0

    # and the hits are where the walls are: back in the world frame, every hit is near a wall cell
    rr, cc = np.nonzero(a.hits)
    world = P.robot_to_map(start, np.stack([a.origin[0] + (cc + 0.5) * 0.05, a.origin[1] + (rr + 0.5) * 0.05], axis=1))
    wall_r, wall_c = np.nonzero(occ.grid)
    wall = occ.cell_to_world(np.stack([wall_r, wall_c], axis=1))
    nearest = np.min(np.linalg.norm(world[:, None, :] - wall[None, :, :], axis=2), axis=1)
    assert nearest.max() < 0.15  # within about a voxel of a true wall cell


def test_a_cell_seen_free_often_enough_stops_being_an_obstacle():
    m = P.EvidenceMap(size=2.0, resolution=0.1)
    p = np.array([[0.05, 0.05]])
    m.add(p)
    for _ in range(3):
        m.add(np.zeros((0, 2)), p)
    assert m.occupied(miss_weight=0.0)[m._cells(p)[0] // m.shape[1], m._cells(p)[0] % m.shape[1]]
    assert not m.occupied(miss_weight=0.5).any()  # 1 hit ≤ 0.5 · 3 misses
    assert m.occupied(miss_weight=0.25).sum() == 1
    m.add(p, p)  # seen occupied and free in one frame: occupied wins
    assert m.hits.sum() == 2 and m.misses.sum() == 3


# -- A* ---------------------------------------------------------------------------------------------


def test_astar_goes_through_the_gap_around_a_known_wall():
    occ = room(wall_x=3.0, gap=(2.8, 3.6))
    start, goal = np.array([1.0, 1.0]), np.array([5.0, 1.0])
    path = P.plan_on_map(occ, start, goal, radius=0.18, margins=(0.05, 0.0))
    assert path is not None
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(path[-1], goal)
    blocked = inflate(occ, 0.18)
    assert all(line_of_sight(blocked, a, b) for a, b in zip(path[:-1], path[1:]))
    crossing = [p for p in path if 2.9 < p[0] < 3.2]
    assert P.path_length(path) > 4.0 + 1.0  # the detour through the gap, not the straight line
    assert path[:, 1].max() > 2.8  # it rises to the gap's height
    assert crossing == [] or all(2.8 < p[1] < 3.6 for p in crossing)
    # a wall without a gap: no path
    assert P.plan_on_map(room(wall_x=3.0), start, goal, radius=0.18) is None


def test_a_soft_plan_crosses_the_thinnest_obstacle_when_no_path_is_free():
    # a gap of 0.25 m, narrower than the robot (0.36 m): no free path, but the gap leaves more room
    # than the wall does anywhere else
    occ = room(wall_x=3.0, gap=(3.0, 3.25))
    start, goal = np.array([1.0, 1.0]), np.array([5.0, 1.0])
    assert P.plan_on_map(occ, start, goal, radius=0.18) is None
    path = P.plan_on_map(occ, start, goal, radius=0.18, soft_penalty=20.0)
    assert path is not None
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(path[-1], goal)
    dense = np.concatenate([np.linspace(a, b, 50) for a, b in zip(path[:-1], path[1:])])
    at_wall = dense[np.abs(dense[:, 0] - 3.05) < 0.05]
    assert len(at_wall) and (at_wall[:, 1] > 2.95).all() and (at_wall[:, 1] < 3.3).all()  # through the gap
    cheap = P.plan_on_map(occ, start, goal, radius=0.18, soft_penalty=0.01)  # crossing costs ~nothing: straight
    assert P.path_length(cheap) < P.path_length(path)
    with pytest.raises(ValueError, match="soft_plan_penalty"):
        PlannerConfig(soft_plan_penalty=0.0)


def test_toward_goal_ends_at_the_reachable_point_nearest_a_walled_off_goal():
    # a full wall at x = 3.0 (cells 60-61, faces at 3.0 and 3.1): the goal behind it cannot be reached;
    # inflated by 0.18 m the wall blocks x > 2.82, so the free cell nearest (5, 1) is the last column
    # before it, at the goal's height (1.01: inside the cell row 1.00-1.05)
    occ = room(wall_x=3.0)
    start, goal = np.array([1.0, 1.0]), np.array([5.0, 1.01])
    assert P.plan_on_map(occ, start, goal, radius=0.18) is None
    path = P.plan_on_map(occ, start, goal, radius=0.18, toward_goal=True)
    assert path is not None
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(path[-1], [2.775, 1.025], atol=1e-9)  # the centre of that cell
    blocked = inflate(occ, 0.18)
    assert all(line_of_sight(blocked, a, b) for a, b in zip(path[:-1], path[1:]))
    # a goal that can be reached is planned to as before
    np.testing.assert_allclose(P.plan_on_map(occ, start, [2.0, 3.0], radius=0.18, toward_goal=True)[-1], [2.0, 3.0])
    # already as near as the free space allows: the robot's own position, twice
    here = np.array([2.775, 1.025])
    np.testing.assert_allclose(P.path_toward(blocked, here, goal), [here, here])
    with pytest.raises(ValueError, match="free start"):
        P.path_toward(blocked, [3.05, 1.0], goal)


def test_a_start_inside_the_inflation_is_snapped_onto_free_space():
    occ = room()
    start = np.array([0.2, 2.0])  # 0.1 m from the wall's face: inside the 0.18 m inflation
    path = P.plan_on_map(occ, start, [3.0, 2.0], radius=0.18, snap_distance=0.3)
    assert path is not None and inflate(occ, 0.18).is_free(path[0]) and path[0][0] > start[0]
    assert P.plan_on_map(occ, start, [3.0, 2.0], radius=0.18, snap_distance=0.02) is None


def test_project_and_point_at_on_a_polyline():
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    assert P.project_on_path(path, [1.0, 0.5]) == pytest.approx((1.0, 0.5))
    assert P.project_on_path(path, [2.5, 1.0]) == pytest.approx((3.0, 0.5))
    np.testing.assert_allclose(P.point_at(path, 3.5), [2.0, 1.5])
    np.testing.assert_allclose(P.point_at(path, 99.0), [2.0, 2.0])
    assert P.path_tangent(path, 2.5) == pytest.approx(math.pi / 2)


# -- safe arcs --------------------------------------------------------------------------------------


ROBOT = RobotSpec()
ARCS = P.candidate_arcs(ROBOT.v_max, ROBOT.w_max)


def test_the_follower_never_drives_into_a_wall_ahead():
    occ = room(wall_x=3.0)
    blocked = inflate(occ, ROBOT.radius + 0.04)
    path = np.array([[1.0, 2.0], [5.0, 2.0]])  # straight through the wall: the map has no way round
    # inflated by 0.22 m, the wall's face at x = 3.0 leaves free cells up to x = 2.80
    for x in (2.3, 2.4, 2.5, 2.6, 2.7, 2.75, 2.79):
        pose = np.array([x, 2.0, 0.0])
        choice = P.choose_arc(pose, path, blocked, ARCS, ROBOT.control_period, 1.0, ROBOT.w_max)
        v, w = map(float, choice.action)
        step = integrate_unicycle(pose, v, w, ROBOT.control_period)
        assert not footprint_collides(occ, step[:2], ROBOT.radius), (x, v, w)
        if x >= 2.79:  # even the slowest arc would enter the inflation: it turns in place
            assert choice.turned_in_place and v == 0.0 and abs(w) > 0


def test_the_follower_takes_the_arc_that_follows_the_path():
    blocked = inflate(room(), ROBOT.radius + 0.04)
    pose = np.array([1.0, 1.0, 0.0])
    left_turn = np.array([[1.0, 1.0], [2.0, 1.0], [2.0, 3.0]])
    straight = P.choose_arc(pose, np.array([[1.0, 1.0], [5.0, 1.0]]), blocked, ARCS, 0.2, 1.0, 1.0)
    assert straight.action[0] == pytest.approx(ROBOT.v_max) and straight.action[1] == pytest.approx(0.0)
    behind = P.choose_arc(pose, np.array([[1.0, 1.0], [0.3, 1.0]]), blocked, ARCS, 0.2, 1.0, 1.0)
    assert behind.turned_in_place  # the path leads backwards: turn first
    assert P.choose_arc(pose, left_turn, blocked, ARCS, 0.2, 1.0, 1.0).action[1] >= 0.0


# -- odometry ---------------------------------------------------------------------------------------


def test_pose_algebra_round_trips():
    a, b = np.array([1.0, -2.0, 0.7]), np.array([3.0, 0.5, -2.9])
    np.testing.assert_allclose(P.compose_pose(a, P.relative_pose(a, b)), b, atol=1e-12)
    np.testing.assert_allclose(P.goal_to_map([1.0, 1.0, math.pi / 2], [2.0, 1.0, 0.0]), [1.0, 3.0], atol=1e-12)


def test_odometry_is_exact_without_noise_and_drifts_reproducibly_with_it():
    poses = [np.array([2.0, 1.0, 0.5])]
    for _ in range(30):
        poses.append(integrate_unicycle(poses[-1], 0.4, 0.3, 0.2))

    def run(noise, seed):
        odo = WheelOdometry(noise)
        odo.reset(poses[0], seed=seed)
        return [odo.update(p) for p in poses[1:]]

    exact = run((0.0, 0.0), 0)
    np.testing.assert_allclose(exact[-1], P.relative_pose(poses[0], poses[-1]), atol=1e-12)
    noisy = run((0.05, 0.05), 1)
    assert np.linalg.norm(noisy[-1][:2] - exact[-1][:2]) > 1e-3
    np.testing.assert_allclose(run((0.05, 0.05), 1)[-1], noisy[-1])
    assert not np.allclose(run((0.05, 0.05), 2)[-1], noisy[-1])


def test_planner_config_rejects_bad_values():
    with pytest.raises(ValueError, match="odometry_noise"):
        PlannerConfig(odometry_noise=(-0.1, 0.0))
    with pytest.raises(ValueError, match="plan_margins"):
        PlannerConfig(plan_margins=())
    with pytest.raises(ValueError, match="plan_margins"):
        PlannerConfig(plan_margins=(0.0, -0.2))  # the robot's radius is 0.18 m
    assert PlannerConfig(plan_margins=(0.0, -0.1)).plan_margins == (0.0, -0.1)


# -- closed loop without the simulator --------------------------------------------------------------


def test_planner_reaches_a_goal_behind_a_wall_without_touching_it():
    occ = room(wall_x=3.0, gap=(2.8, 3.6))
    agent = PlannerAgent(lambda obs: obs["voxels"], CAM, GRID)
    agent.needs = ("voxels",)
    pose, goal = np.array([1.0, 1.0, 0.0]), np.array([5.0, 1.0])
    agent.reset({"pose": pose, "scene": "room", "episode_id": "0"})
    for step in range(300):
        d = goal - pose[:2]
        theta = math.atan2(d[1], d[0]) - pose[2]
        obs = {"goal": np.array([np.hypot(*d), math.cos(theta), math.sin(theta)]), "voxels": voxels_seen_from(occ, pose)}
        v, w = map(float, agent.act(obs, {"pose": pose}))
        nxt = integrate_unicycle(pose, v, w, ROBOT.control_period)
        assert not footprint_collides(occ, nxt[:2], ROBOT.radius), (step, pose, v, w)
        pose = nxt
        if np.hypot(*(goal - pose[:2])) <= 0.36:
            break
    assert np.hypot(*(goal - pose[:2])) <= 0.36, pose
    assert agent.replans >= 2  # it found the wall on the way and planned again


def test_make_agent_builds_the_planner_per_perception_and_refuses_bad_combinations():
    from stereonav.errors import StereoNavError
    from stereonav.navigation.planner_agent import planner_row
    from stereonav.pipeline.agents import make_agent

    gt = make_agent("planner")
    assert isinstance(gt, PlannerAgent) and gt.needs == ("voxels",) and not gt.privileged
    assert make_agent("planner", perception="sgbm", camera=CameraSpec(168, 94)).camera.resolution == (168, 94)
    assert make_agent("planner", perception="sgbm").needs == ()
    assert planner_row("sgbm") == "planner-sgbm"
    with pytest.raises(StereoNavError, match="unknown planner perception"):
        make_agent("planner", perception="lidar")
    with pytest.raises(StereoNavError, match="no checkpoint"):
        make_agent("planner", checkpoint="x.pt", perception="gt")
    with pytest.raises(StereoNavError, match="planner only"):
        make_agent("expert", perception="sgbm")


def test_max_range_drops_far_voxels_from_the_map():
    vox = np.zeros(GRID.shape, dtype=np.uint8)
    vox[32, 2, 15] = 1  # 1.55 m ahead
    vox[32, 2, 50] = 1  # 5.05 m ahead
    near = PlannerAgent(lambda o: vox, CAM, GRID, PlannerConfig(max_range=3.0))
    full = PlannerAgent(lambda o: vox, CAM, GRID)
    for agent in (near, full):
        agent.observe(np.zeros(3), vox)
    assert near.map.hits.sum() == 4 and full.map.hits.sum() == 8  # 2 × 2 cells per voxel
    assert column_ranges(GRID)[32, 50] == pytest.approx(math.hypot(0.05, 5.05))


def test_min_range_leaves_near_voxels_off_the_map_but_lets_them_shadow_the_free_space():
    vox = np.zeros(GRID.shape, dtype=np.uint8)
    vox[32, 2, 5] = 1  # 0.55 m ahead, inside min_range
    vox[32, 2, 15] = 1  # 1.55 m ahead
    cfg = dict(miss_weight=0.5, max_range=3.0)
    short = PlannerAgent(lambda o: vox, CAM, GRID, PlannerConfig(min_range=1.0, **cfg))
    full = PlannerAgent(lambda o: vox, CAM, GRID, PlannerConfig(**cfg))
    for agent in (short, full):
        agent.observe(np.zeros(3), vox)
    assert short.map.hits.sum() == 4 and full.map.hits.sum() == 8  # 2 × 2 cells per voxel
    # the near voxel still stops the rays: no cell behind it along the axis is seen free
    np.testing.assert_array_equal(short.map.misses, full.map.misses)
    far_only = vox.copy()
    far_only[32, 2, 5] = 0
    unshadowed = PlannerAgent(lambda o: far_only, CAM, GRID, PlannerConfig(**cfg))
    unshadowed.observe(np.zeros(3), far_only)
    assert unshadowed.map.misses.sum() > short.map.misses.sum() > 0
    with pytest.raises(ValueError, match="min_range"):
        PlannerConfig(min_range=-0.5)


def test_without_memory_the_map_holds_the_current_frame_only():
    vox = np.zeros(GRID.shape, dtype=np.uint8)
    vox[32, 2, 15] = 1
    obs = {"goal": np.array([3.0, 1.0, 0.0]), "voxels": vox}
    agents = [PlannerAgent(lambda o: o["voxels"], CAM, GRID, PlannerConfig(memory=m)) for m in (True, False)]
    for agent in agents:
        agent.reset({"pose": np.zeros(3)})
        agent.act(obs, {"pose": np.zeros(3)})
        agent.act(obs, {"pose": np.array([0.0, 0.0, 1.0])})  # the same voxel seen after turning 1 rad
    last = PlannerAgent(lambda o: o["voxels"], CAM, GRID)
    last.observe(np.array([0.0, 0.0, 1.0]), vox)
    np.testing.assert_array_equal(agents[1].map.hits, last.map.hits)  # only the second frame
    assert (agents[0].map.hits > 0).sum() > (last.map.hits > 0).sum()  # both frames, in two places
