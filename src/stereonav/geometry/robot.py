"""The wheeled robot's shape and limits (docs/conventions.md, docs/world.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ROBOT_RADIUS = 0.18
"""Metres: the radius of the robot's circular footprint (docs/conventions.md)."""


@dataclass(frozen=True)
class RobotSpec:
    """A differential-drive robot with a cylindrical footprint."""

    radius: float = ROBOT_RADIUS
    """Footprint radius, metres."""
    height: float = 0.45
    """Body height, metres (the camera sits above it on a mast)."""
    v_max: float = 0.5
    """Maximum forward speed, m/s (no reversing: v ∈ [0, v_max])."""
    w_max: float = 1.0
    """Maximum turn rate, rad/s (ω ∈ [-w_max, w_max], positive counter-clockwise)."""
    control_period: float = 0.2
    """Seconds per control step (5 Hz)."""

    @property
    def action_low(self) -> np.ndarray:
        return np.array([0.0, -self.w_max], dtype=np.float32)

    @property
    def action_high(self) -> np.ndarray:
        return np.array([self.v_max, self.w_max], dtype=np.float32)

    def clip_action(self, action) -> np.ndarray:
        """Validate and clip ``(v, ω)``: NaN/inf raise ``ValueError``, out-of-range values are clipped."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (2,):
            raise ValueError(f"action must be (v, ω) with 2 values, got shape {np.shape(action)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        return np.clip(a, self.action_low, self.action_high)


def integrate_unicycle(pose, v: float, w: float, dt: float, substeps: int = 4) -> np.ndarray:
    """Pose after driving ``(v, ω)`` for ``dt`` seconds (exact arc integration).

    pose is ``(x, y, yaw)``; yaw counter-clockwise from +x.
    """
    x, y, yaw = (float(p) for p in pose)
    if abs(w) < 1e-9:
        return np.array([x + v * dt * np.cos(yaw), y + v * dt * np.sin(yaw), yaw])
    r = v / w
    new_yaw = yaw + w * dt
    nx = x + r * (np.sin(new_yaw) - np.sin(yaw))
    ny = y - r * (np.cos(new_yaw) - np.cos(yaw))
    return np.array([nx, ny, new_yaw])


def robot_top(camera, robot: RobotSpec) -> float:
    """Height of the top of the robot's collision cylinder: body or camera mast, whichever is higher.

    ``camera``: a :class:`~stereonav.geometry.camera.CameraSpec` (its ``mount_height``)."""
    return max(robot.height, camera.mount_height + 0.05)
