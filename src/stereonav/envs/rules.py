"""The PointNav task's rules, one definition for the environment and the map-only rollout.

One control step: the action is clipped to the robot's limits, the pose moves by exact unicycle
integration over the control period, and the step is refused (the robot stays put, a collision
is counted) when the robot's footprint touches an obstacle at any point every :data:`SWEEP_STEP`
metres along the straight line between the two poses, so that a thin wall cannot be tunnelled.
The episode is a success once the robot's centre is within :data:`SUCCESS_DISTANCE` of the goal
after a step (docs/conventions.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from stereonav.geometry.robot import RobotSpec, integrate_unicycle

SUCCESS_DISTANCE = 0.36
"""Metres: success radius around the goal (the Habitat challenge's 2 × the 0.18 m robot radius)."""
MAX_STEPS = 500
"""Step limit of an episode (Habitat's)."""
SWEEP_STEP = 0.05
"""Metres between footprint checks along a step."""


def swept_collision(collides: Callable[[np.ndarray], bool], start: np.ndarray, end: np.ndarray,
                    sweep_step: float = SWEEP_STEP) -> bool:
    """True when ``collides(pose)`` holds at any of the points every ``sweep_step`` along ``start → end``
    (the end included, the start not: it was checked when the robot got there)."""
    start, end = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    n = max(1, math.ceil(math.hypot(end[0] - start[0], end[1] - start[1]) / sweep_step))
    return any(collides(start + (i / n) * (end - start)) for i in range(1, n + 1))


def apply_step(pose: np.ndarray, action, robot: RobotSpec,
               collides: Callable[[np.ndarray], bool]) -> tuple[np.ndarray, bool, float]:
    """One control step from ``pose`` (x, y, yaw): ``(new pose, collided, metres travelled)``."""
    v, w = robot.clip_action(action)
    target = integrate_unicycle(pose, v, w, robot.control_period)
    if swept_collision(collides, pose, target):
        return np.array(pose, dtype=np.float64), True, 0.0
    travelled = math.hypot(target[0] - pose[0], target[1] - pose[1])
    target[2] = math.atan2(math.sin(target[2]), math.cos(target[2]))
    return target, False, travelled

