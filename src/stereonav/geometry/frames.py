"""World ↔ robot frames and the point-goal encoding."""

from __future__ import annotations

import math

import numpy as np


def wrap_angle(a):
    """Wrap an angle (or array of angles) to [-π, π)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def goal_in_robot_frame(pose, goal_xy) -> np.ndarray:
    """The goal as ``(d, cos θ, sin θ)`` seen from ``pose = (x, y, yaw)``.

    θ is the bearing of the goal relative to the heading, positive to the left (counter-clockwise),
    as in Habitat's PointNav. At ``d == 0`` the bearing is undefined and reported as θ = 0.
    """
    x, y, yaw = (float(p) for p in pose)
    dx, dy = float(goal_xy[0]) - x, float(goal_xy[1]) - y
    d = math.hypot(dx, dy)
    theta = float(wrap_angle(math.atan2(dy, dx) - yaw)) if d > 1e-9 else 0.0
    return np.array([d, math.cos(theta), math.sin(theta)], dtype=np.float32)


def world_to_robot(pose, points_xy) -> np.ndarray:
    """Express world-frame floor points (N, 2) in the robot frame (x forward, y left)."""
    x, y, yaw = (float(p) for p in pose)
    p = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2) - [x, y]
    c, s = math.cos(yaw), math.sin(yaw)
    return np.stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]], axis=1)


def odometry_from_poses(pose: np.ndarray) -> np.ndarray:
    """(T, 3) world poses → (T, 3) poses in the frame of the first one: (x, y) rotated by −yaw₀, yaw − yaw₀ wrapped.

    What a perfect wheel odometry reports from the episode start: the rigid transform between two
    steps of an episode is the same computed from their odometry entries as from their poses.
    """
    pose = np.asarray(pose, dtype=np.float64).reshape(-1, 3)
    x0, y0, yaw0 = pose[0]
    c, s = np.cos(yaw0), np.sin(yaw0)
    dx, dy = pose[:, 0] - x0, pose[:, 1] - y0
    dyaw = np.arctan2(np.sin(pose[:, 2] - yaw0), np.cos(pose[:, 2] - yaw0))
    return np.stack([c * dx + s * dy, -s * dx + c * dy, dyaw], axis=1)
