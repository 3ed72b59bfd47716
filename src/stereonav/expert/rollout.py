"""A pure-Python kinematic PointNav rollout on an occupancy grid (no simulator).

The environment's own step rules (:mod:`stereonav.envs.rules`) on the 2-D map instead of the
simulator: a step whose swept footprint overlaps an obstacle cell is refused and counted as a
collision; the episode ends as a success when the centre is within ``success_distance`` of the
goal after a step, as a failure on a collision (``end_on_collision``), or after ``max_steps``.

Handy for testing any Agent against ground truth quickly: a 500-step episode costs milliseconds
plus the agent's own time.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from stereonav import constants as K
from stereonav.envs.metrics import navigation_error, spl
from stereonav.envs.rules import SUCCESS_DISTANCE, apply_step
from stereonav.geometry.frames import goal_in_robot_frame
from stereonav.geometry.robot import RobotSpec
from stereonav.navigation.collision import footprint_collides
from stereonav.navigation.geodesic import geodesic_distance
from stereonav.navigation.occupancy import OccupancyMap


def rollout_on_map(
    agent,
    occ: OccupancyMap,
    start,
    goal,
    robot: RobotSpec | None = None,
    success_distance: float = SUCCESS_DISTANCE,
    max_steps: int = 500,
    end_on_collision: bool = True,
    geodesic: float | None = None,
) -> dict[str, Any]:
    """Drive ``agent`` (Agent protocol) from ``start = (x, y, yaw)`` to ``goal = (x, y)`` on ``occ``.

    The agent sees ``obs = {"goal": (d, cos θ, sin θ)}`` and ``info`` with ``pose``, ``goal_xy``,
    ``distance_to_goal`` (and ``occupancy_map`` at reset when ``agent.privileged``). ``geodesic``
    defaults to :func:`~stereonav.navigation.geodesic.geodesic_distance` (must be finite).

    Returns a dict: ``success``, ``spl``, ``navigation_error``, ``collisions``, ``steps``,
    ``path_length``, ``geodesic_distance``, ``final_distance``, ``trajectory`` (T+1, 3) and
    ``actions`` (T, 2) float32 as returned by the agent (before clipping), and
    ``actions_in_limits`` (whether every action was within the robot's limits).
    """
    robot = robot or RobotSpec()
    pose = np.asarray(start, dtype=np.float64).reshape(3).copy()
    goal = np.asarray(goal, dtype=np.float64).reshape(2)
    if geodesic is None:
        geodesic = geodesic_distance(occ, pose[:2], goal, robot_radius=robot.radius)
    if not math.isfinite(geodesic):
        raise ValueError(f"the goal {goal.tolist()} is unreachable from {pose[:2].tolist()} on this map")
    if footprint_collides(occ, pose[:2], robot.radius):
        raise ValueError(f"the start pose {pose.tolist()} already overlaps an obstacle")

    def observe() -> tuple[dict, dict]:
        d = float(np.linalg.norm(goal - pose[:2]))
        info = {"pose": pose.copy(), "goal_xy": goal.copy(), "distance_to_goal": d}
        return {K.GOAL: goal_in_robot_frame(pose, goal)}, info

    def hits_obstacle(p: np.ndarray) -> bool:
        return footprint_collides(occ, p[:2], robot.radius)

    obs, info = observe()
    reset_info = dict(info)
    if getattr(agent, "privileged", False):
        reset_info["occupancy_map"] = occ
    agent.reset(reset_info)

    trajectory, actions = [pose.copy()], []
    collisions, travelled, success, in_limits = 0, 0.0, False, True
    lo, hi = robot.action_low.astype(np.float64), robot.action_high.astype(np.float64)
    for _ in range(max_steps):
        raw = np.asarray(agent.act(obs, info))
        actions.append(raw.astype(np.float32).reshape(-1))
        in_limits &= bool(np.all(raw >= lo - 1e-6) and np.all(raw <= hi + 1e-6))
        pose, collided, step_length = apply_step(pose, raw, robot, hits_obstacle)
        if collided:
            collisions += 1
        else:
            travelled += step_length
        trajectory.append(pose.copy())
        obs, info = observe()
        success = info["distance_to_goal"] <= success_distance
        if success or (collided and end_on_collision):
            break
    final = float(np.linalg.norm(goal - pose[:2]))
    return {
        "success": bool(success),
        "spl": spl(success, geodesic, travelled),
        "navigation_error": navigation_error(success, final),
        "collisions": collisions,
        "steps": len(actions),
        "path_length": travelled,
        "geodesic_distance": float(geodesic),
        "final_distance": final,
        "trajectory": np.asarray(trajectory),
        "actions": np.asarray(actions, dtype=np.float32).reshape(-1, 2),
        "actions_in_limits": bool(in_limits),
    }
