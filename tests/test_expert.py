"""The privileged expert, driven by the pure-Python kinematic rollout on hand-made and random maps."""

import math

import numpy as np
import pytest

from stereonav.agents import Agent
from stereonav.expert import ExpertAgent, ExpertConfig, rollout_on_map
from stereonav.geometry.robot import RobotSpec
from stereonav.navigation.collision import footprint_collides
from stereonav.navigation.geodesic import NoPathError, geodesic_distance, sample_free_point
from synthetic_maps import empty_map, rooms_map

ROBOT = RobotSpec()


def gap_map():
    """6 × 4 m room, a wall at x ∈ [2.95, 3.05] with a 1 m gap at y ∈ [0.5, 1.5]."""
    occ = empty_map(6.0, 4.0)
    occ.grid[:, 59:61] = True
    occ.grid[10:30, 59:61] = False
    return occ


def check_clean_success(r):
    assert r["success"], f"failed after {r['steps']} steps, {r['final_distance']:.2f} m from the goal"
    assert r["collisions"] == 0
    assert r["actions_in_limits"]
    assert r["actions"].dtype == np.float32


def test_expert_is_a_privileged_agent():
    agent = ExpertAgent()
    assert isinstance(agent, Agent) and agent.privileged is True


def test_straight_run_on_an_empty_map():
    occ = empty_map(5.0, 3.0)
    r = rollout_on_map(ExpertAgent(), occ, (1.0, 1.5, 0.0), (4.0, 1.5))
    check_clean_success(r)
    assert r["spl"] == 1.0
    assert r["path_length"] == pytest.approx(3.0 - r["final_distance"], abs=1e-6)  # no wiggle
    assert np.abs(r["actions"][:, 1]).max() < 1e-3
    assert r["actions"][:, 0].max() == pytest.approx(ROBOT.v_max)


def test_turns_in_place_for_a_goal_behind():
    occ = empty_map(5.0, 5.0)
    r = rollout_on_map(ExpertAgent(), occ, (3.5, 2.5, 0.0), (1.0, 2.5))
    check_clean_success(r)
    # a half turn at ω_max = 1 rad/s and 0.2 s steps: the first ≥ 11 steps turn on the spot
    first = r["actions"][:11]
    assert np.all(first[:, 0] == 0.0) and np.all(np.abs(first[:, 1]) == pytest.approx(ROBOT.w_max))
    np.testing.assert_allclose(r["trajectory"][:12, :2], [[3.5, 2.5]] * 12)
    assert r["spl"] == 1.0  # turning costs time, not distance


def test_slows_down_and_stops_inside_the_success_radius():
    occ = empty_map(5.0, 3.0)
    # success_distance tiny so the rollout keeps going: the expert must park by itself
    r = rollout_on_map(ExpertAgent(), occ, (1.0, 1.5, 0.0), (4.0, 1.5), success_distance=1e-3, max_steps=80)
    cfg = ExpertConfig()
    assert r["final_distance"] <= cfg.stop_distance < 0.36
    moving = r["actions"][r["actions"][:, 0] > 0]
    assert moving[-1, 0] < 0.5 * ROBOT.v_max  # the last moving steps are slow
    parked = r["actions"][-20:]
    assert np.all(parked == 0.0)


def test_detours_through_the_gap_in_a_wall():
    occ = gap_map()
    r = rollout_on_map(ExpertAgent(), occ, (1.0, 3.5, -math.pi / 2), (5.0, 3.5))
    check_clean_success(r)
    assert r["trajectory"][:, 1].min() < 1.5 - 0.18  # it went under the wall end
    assert r["spl"] >= 0.9
    assert r["path_length"] + r["final_distance"] <= 1.1 * r["geodesic_distance"]


@pytest.mark.parametrize("controller", ["proportional", "pursuit"])
def test_random_rooms_with_doorways(controller):
    n, efficiency = 10, []
    for seed in range(n):
        occ = rooms_map(500 + seed)
        rng = np.random.default_rng(seed)
        while True:  # a typical PointNav episode: 2–10 m of shortest path
            start, goal = sample_free_point(occ, rng), sample_free_point(occ, rng)
            geo = geodesic_distance(occ, start, goal)
            if 2.0 <= geo <= 10.0:
                break
        r = rollout_on_map(ExpertAgent(ExpertConfig(controller=controller)), occ,
                           (*start, rng.uniform(-math.pi, math.pi)), goal, geodesic=geo)
        check_clean_success(r)
        assert r["spl"] >= 0.9
        efficiency.append((r["path_length"] + r["final_distance"]) / geo)  # SPL caps at 1: also check p itself
    assert max(efficiency) <= 1.15 and float(np.median(efficiency)) <= 1.05


def test_replans_when_pushed_off_the_path():
    occ = gap_map()
    agent = ExpertAgent()
    agent.reset({"occupancy_map": occ, "pose": np.array([1.0, 3.5, 0.0]), "goal_xy": np.array([5.0, 3.5])})
    assert agent.replans == 0
    moved = np.array([1.0, 1.0, 0.0])  # far from the planned path, still in free space
    assert not footprint_collides(occ, moved[:2], ROBOT.radius)
    agent.act({}, {"pose": moved})
    assert agent.replans == 1
    assert np.linalg.norm(agent.path[0] - moved[:2]) < 0.05  # the new path starts where the robot is


def test_reset_reports_missing_info_and_unreachable_goals():
    with pytest.raises(KeyError, match="occupancy_map"):
        ExpertAgent().reset({"pose": np.zeros(3), "goal_xy": np.ones(2)})
    occ = gap_map()
    occ.grid[:, 59:61] = True  # close the gap
    with pytest.raises(NoPathError, match="no path"):
        ExpertAgent().reset({"occupancy_map": occ, "pose": np.array([1.0, 3.5, 0.0]), "goal_xy": np.array([5.0, 3.5])})
    with pytest.raises(RuntimeError, match="before reset"):
        ExpertAgent().act({}, {"pose": np.zeros(3)})


def test_config_validation():
    with pytest.raises(ValueError, match="lookahead"):
        ExpertConfig(lookahead=0.0)
    with pytest.raises(ValueError, match="turn_exit_angle"):
        ExpertConfig(turn_exit_angle=1.0, turn_in_place_angle=0.5)


class StraightAhead:
    """Drives forward at full speed whatever happens (to exercise the rollout's collision rule)."""

    privileged = False

    def reset(self, info):
        self.reset_info = info

    def act(self, observation, info):
        return np.array([0.5, 0.0], dtype=np.float32)


def test_rollout_refuses_colliding_steps():
    occ = empty_map(3.0, 3.0)
    agent = StraightAhead()
    r = rollout_on_map(agent, occ, (1.5, 1.5, 0.0), (1.5, 2.5))
    assert "occupancy_map" not in agent.reset_info  # only privileged agents see the map
    assert not r["success"] and r["collisions"] == 1 and r["spl"] == 0.0
    x_end = r["trajectory"][-1, 0]
    assert x_end + ROBOT.radius <= 3.0 - 0.05  # stopped before the one-cell wall at x ∈ [2.95, 3]
    assert r["navigation_error"] == pytest.approx(r["final_distance"])
    keep_going = rollout_on_map(StraightAhead(), occ, (1.5, 1.5, 0.0), (1.5, 2.5), end_on_collision=False, max_steps=30)
    assert keep_going["steps"] == 30 and keep_going["collisions"] > 1
    with pytest.raises(ValueError, match="unreachable"):
        blocked = empty_map(3.0, 3.0)
        blocked.grid[:, 30] = True
        rollout_on_map(StraightAhead(), blocked, (0.5, 1.5, 0.0), (2.5, 1.5))


def test_squeezes_through_a_door_that_only_fits_without_the_margin():
    # a 0.45 m door: 0.09 m of play for the 0.36 m wide robot, no room for the 0.08 m planning margin
    occ = empty_map(6.0, 4.0)
    occ.grid[:, 59:61] = True
    occ.grid[36:45, 59:61] = False  # y ∈ [1.8, 2.25)
    r = rollout_on_map(ExpertAgent(), occ, (1.0, 3.2, 0.0), (5.0, 0.8))
    check_clean_success(r)


def test_regression_pinned_next_to_a_box_in_a_one_cell_gap():
    # Found by a stress run: the start touches the clearance of a box in a one-cell-wide corridor;
    # the expert used to dither ±ω forever there (no safe forward arc while aligned).
    occ = rooms_map(2045, 10.0, 10.0)
    rng = np.random.default_rng(2045)
    while True:
        start, goal = sample_free_point(occ, rng, clearance=0.0), sample_free_point(occ, rng, clearance=0.0)
        geo = geodesic_distance(occ, start, goal)
        if 1.0 <= geo <= 12.0:
            break
    agent = ExpertAgent()
    r = rollout_on_map(agent, occ, (*start, rng.uniform(-math.pi, math.pi)), goal, geodesic=geo)
    check_clean_success(r)
    assert agent.safety_stops > 0  # the situation really arose: the pursuit step was refused at least once


def _act_at(agent, pose):
    return agent.act({}, {"pose": np.asarray(pose, dtype=float)})


def test_proportional_controller_is_memoryless_and_continuous_in_the_heading_error():
    occ = empty_map(8.0, 5.0)
    goal = np.array([7.0, 2.5])
    agent = ExpertAgent(ExpertConfig(controller="proportional"))
    agent.reset({"occupancy_map": occ, "pose": np.array([1.0, 2.5, 0.0]), "goal_xy": goal})
    cfg = agent.config
    # the same pose gives the same action whatever came before (the pursuit expert's hysteresis does not)
    a1 = _act_at(agent, (1.0, 2.5, 0.5))
    _act_at(agent, (1.0, 2.5, math.pi))
    np.testing.assert_array_equal(a1, _act_at(agent, (1.0, 2.5, 0.5)))
    # heading error α = -yaw on this straight path: v = v_max (1 - |α| / stop_angle), ω = clip(k α)
    for yaw in (0.0, 0.2, 0.5, -0.8, 1.2, 2.5):
        v, w = _act_at(agent, (1.0, 2.5, yaw))
        alpha = -yaw
        assert v == pytest.approx(ROBOT.v_max * max(0.0, 1.0 - abs(alpha) / cfg.stop_angle), abs=1e-5)
        assert w == pytest.approx(float(np.clip(cfg.heading_gain * alpha, -ROBOT.w_max, ROBOT.w_max)), abs=1e-5)


def test_pursuit_controller_keeps_turning_until_the_exit_angle():
    occ = empty_map(8.0, 5.0)
    agent = ExpertAgent()  # the default: pursuit
    assert agent.config.controller == "pursuit"
    agent.reset({"occupancy_map": occ, "pose": np.array([1.0, 2.5, 0.0]), "goal_xy": np.array([7.0, 2.5])})
    assert _act_at(agent, (1.0, 2.5, 0.5))[0] > 0  # 29° < 45°: drives
    assert _act_at(agent, (1.0, 2.5, 1.0))[0] == 0  # 57° > 45°: turns in place ...
    assert _act_at(agent, (1.0, 2.5, 0.5))[0] == 0  # ... and still at 29° (> 15°): hysteresis
    with pytest.raises(ValueError, match="controller"):
        ExpertConfig(controller="pid")
