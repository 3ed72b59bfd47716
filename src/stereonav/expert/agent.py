"""The privileged expert: A* on the scene's global map, then a path follower (proportional or pure pursuit).

It is the teacher whose actions the learned policies clone, so besides reaching the goal it
should act *smoothly and predictably* from what the robot could see: one consistent rule for
``(v, ω)`` along the path, slowing near the goal, turning in place when the path is behind.

Per episode (``reset``): plan with :func:`~stereonav.navigation.geodesic.plan_path` on the map
inflated by ``robot.radius + planning_margin`` so that corner cutting by the follower keeps
clearance; when that path is more than ``max_detour`` times longer than the margin-0 one (a gap
that only fits without the margin), use half the margin, then none. A start or goal inside the
inflated obstacles is snapped onto the nearest free cell for planning.

Per step (``act``):

1. stop, ``(0, 0)``, once the centre is within ``stop_distance`` of the goal;
2. project the pose onto the path (progress only moves forward); replan from the pose when the
   cross-track error exceeds ``replan_distance``;
3. the target is the path point ``lookahead`` metres ahead of the projection, pulled back until
   the robot can see it on the map inflated by ``robot.radius + los_margin`` (so the follower
   never aims across an obstacle corner);
4. heading error α to the target → ``(v, ω)``. ``controller="proportional"``:
   ω = clip(heading_gain·α), v = v_max·(1 − |α|/stop_angle)⁺, slowed near the goal: memoryless
   and continuous (docs/expert.md compares the two). ``controller="pursuit"`` (default): above
   ``turn_in_place_angle`` turn in place (v = 0) until it is
   below ``turn_exit_angle`` (hysteresis avoids dithering); otherwise pure pursuit, curvature
   κ = 2 sin α / D (D = distance to the target), v = v_max scaled down linearly inside
   ``slowdown_distance`` of the goal (not below ``min_speed``), ω = v κ, and v reduced when
   |ω| would exceed ω_max so the arc is kept;
5. safety: if the step's swept footprint would touch an obstacle cell of the (non-inflated) map,
   halve v; failing that pick the safe slow arc that ends closest to the target (a tiny dynamic
   window), else turn in place towards the nearest heading from which a short straight step is
   safe and gets closer (a disk turning in place never collides).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stereonav.geometry.frames import wrap_angle
from stereonav.geometry.robot import RobotSpec, integrate_unicycle
from stereonav.navigation.collision import footprint_collides
from stereonav.navigation.geodesic import NoPathError, farthest_visible, inflate, plan_path, polyline_length
from stereonav.navigation.occupancy import OccupancyMap


@dataclass
class ExpertConfig:
    """Parameters of the expert; defaults tuned on synthetic rooms-with-doorways maps (docs/expert.md)."""

    robot: RobotSpec = field(default_factory=RobotSpec)
    """Footprint radius, speed and turn-rate limits, control period."""
    stop_distance: float = 0.25
    """Metres: output (0, 0) inside this distance of the goal (inside the 0.36 m success radius, with room for noise)."""
    planning_margin: float = 0.08
    """Metres of clearance added to the robot radius when planning (then half of it, then 0, see ``max_detour``)."""
    max_detour: float = 1.1
    """A margin is used only if its path is at most this many times the margin-0 path (else the next smaller one)."""
    lookahead: float = 0.4
    """Metres along the path from the robot's projection to the pure-pursuit target."""
    min_lookahead: float = 0.15
    """Metres: the target is never pulled back closer than this along the path."""
    los_margin: float = 0.03
    """Metres added to the radius for the robot → target visibility check."""
    turn_in_place_angle: float = math.radians(45.0)
    """Radians: heading errors above this stop the robot and turn it in place."""
    turn_exit_angle: float = math.radians(15.0)
    """Radians: turning in place continues until the heading error is below this."""
    slowdown_distance: float = 0.8
    """Metres: inside this distance of the goal the speed falls linearly with the distance."""
    min_speed: float = 0.1
    """m/s: the slow-down never goes below this (so the robot does reach the stop distance)."""
    replan_distance: float = 0.3
    """Metres: replan from the current pose when the robot is further than this from the path."""
    snap_distance: float = 0.3
    """Metres: how far a blocked start or goal may be moved onto the nearest free cell for planning."""
    safety_margin: float = 0.0
    """Metres added to the radius in the one-step footprint safety check (0 = exactly the collision rule)."""
    controller: str = "pursuit"
    """How the heading error α to the target becomes ``(v, ω)``. ``"pursuit"`` (default): turn in
    place above ``turn_in_place_angle`` until below ``turn_exit_angle`` (hysteresis: the action
    depends on the past), else pure pursuit at v_max. ``"proportional"`` (the paper's "PD
    controller" with the D term at 0): ω = clip(``heading_gain``·α), v falls linearly from v_max
    at α = 0 to 0 at ``stop_angle``; a function of the current pose alone (docs/expert.md)."""
    heading_gain: float = 2.0
    """1/s: ω = heading_gain · α before clipping to ±ω_max (proportional controller)."""
    stop_angle: float = math.radians(60.0)
    """Radians: the proportional controller's speed is v_max·(1 − |α|/stop_angle), 0 beyond it."""

    def __post_init__(self) -> None:
        for name in ("stop_distance", "lookahead", "slowdown_distance", "replan_distance"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ExpertConfig.{name} must be > 0, got {getattr(self, name)}")
        if not 0 < self.turn_exit_angle <= self.turn_in_place_angle <= math.pi:
            raise ValueError("ExpertConfig needs 0 < turn_exit_angle <= turn_in_place_angle <= π")
        if self.controller not in ("proportional", "pursuit"):
            raise ValueError(f"ExpertConfig.controller must be 'proportional' or 'pursuit', got {self.controller!r}")
        if not (self.heading_gain > 0 and 0 < self.stop_angle <= math.pi):
            raise ValueError("ExpertConfig needs heading_gain > 0 and 0 < stop_angle <= π")
        if not 0 <= self.min_speed <= self.robot.v_max:
            raise ValueError(f"ExpertConfig.min_speed must be in [0, v_max], got {self.min_speed}")


def _required(info: dict[str, Any], key: str, who: str):
    if key not in info:
        raise KeyError(f"{who} needs info[{key!r}] (keys present: {sorted(info)})")
    return info[key]


class ExpertAgent:
    """Privileged PointNav expert (Agent protocol): global A* path + pure-pursuit follower."""

    privileged = True
    needs: tuple[str, ...] = ()
    camera = None  # reads the map and the true pose, no images

    def __init__(self, config: ExpertConfig | None = None) -> None:
        self.config = config or ExpertConfig()
        self.occ: OccupancyMap | None = None
        self.goal = np.zeros(2)
        self.path = np.zeros((0, 2))  # (N, 2) world waypoints, start → goal
        self._cum = np.zeros(0)  # (N,) arc length at each waypoint
        self._progress = 0.0  # arc length of the robot's projection, never decreases
        self._turning = False
        self.replans = 0
        self.safety_stops = 0
        self.target = np.zeros(2)
        """World (x, y) the last ``act`` steered towards: its pure-pursuit target, the goal once stopped."""

    # -- Agent protocol -----------------------------------------------------------------------
    def reset(self, info: dict[str, Any]) -> None:
        occ = _required(info, "occupancy_map", "ExpertAgent.reset")
        if not isinstance(occ, OccupancyMap):
            raise TypeError(f"info['occupancy_map'] must be an OccupancyMap, got {type(occ).__name__}")
        self.occ = occ
        pose = np.asarray(_required(info, "pose", "ExpertAgent.reset"), dtype=np.float64)
        self.goal = np.asarray(_required(info, "goal_xy", "ExpertAgent.reset"), dtype=np.float64)[:2]
        self._turning = False
        self.replans = 0
        self.safety_stops = 0
        self.target = self.goal.copy()
        if not self._plan(pose[:2]):
            raise NoPathError(
                f"the expert found no path from {np.round(pose[:2], 3).tolist()} to {np.round(self.goal, 3).tolist()} "
                f"for a robot of radius {self.config.robot.radius} m"
            )

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        if self.occ is None:
            raise RuntimeError("ExpertAgent.act() called before reset()")
        cfg, robot = self.config, self.config.robot
        pose = np.asarray(_required(info, "pose", "ExpertAgent.act"), dtype=np.float64)
        xy, yaw = pose[:2], float(pose[2])
        d_goal = float(np.linalg.norm(self.goal - xy))
        if d_goal <= cfg.stop_distance:
            self._turning = False
            self.target = self.goal.copy()
            return np.zeros(2, dtype=np.float32)

        cross_track = self._project(xy)
        if cross_track > cfg.replan_distance:
            self._replan(xy)
        target = self._target(xy)
        if target is None:  # nothing on the path is visible from here: the map changed or we slid off
            self._replan(xy)
            target = self._target(xy)
            if target is None:
                target = self.path[min(1, len(self.path) - 1)]
        self.target = np.asarray(target, dtype=np.float64).copy()

        alpha = float(wrap_angle(math.atan2(target[1] - xy[1], target[0] - xy[0]) - yaw))
        if cfg.controller == "proportional":
            return self._proportional(pose, target, alpha, d_goal)
        if self._turning and abs(alpha) < cfg.turn_exit_angle:
            self._turning = False
        elif abs(alpha) > cfg.turn_in_place_angle:
            self._turning = True
        if self._turning:
            return self._turn_in_place(alpha)

        v = robot.v_max
        if d_goal < cfg.slowdown_distance:
            v = max(cfg.min_speed, robot.v_max * d_goal / cfg.slowdown_distance)
        dist = max(float(np.linalg.norm(target - xy)), 1e-6)
        kappa = 2.0 * math.sin(alpha) / dist  # pure pursuit: the arc through the target tangent to the heading
        if abs(v * kappa) > robot.w_max:
            v = robot.w_max / abs(kappa)
        steps = [(trial_v, float(np.clip(trial_v * kappa, -robot.w_max, robot.w_max))) for trial_v in (v, 0.5 * v)]
        return self._first_safe(pose, target, alpha, steps)

    def _first_safe(self, pose: np.ndarray, target: np.ndarray, alpha: float, steps) -> np.ndarray:
        """The first ``(v, ω)`` of ``steps`` whose swept footprint is free, else :meth:`_escape`."""
        for v, w in steps:
            if self._step_is_safe(pose, v, w):
                return np.array([v, w], dtype=np.float32)
        self.safety_stops += 1
        return self._escape(pose, target, alpha)

    def _proportional(self, pose: np.ndarray, target: np.ndarray, alpha: float, d_goal: float) -> np.ndarray:
        """ω = clip(k·α), v = v_max·(1 − |α|/stop_angle)⁺ (slower near the goal), then the safety check."""
        cfg, robot = self.config, self.config.robot
        w = float(np.clip(cfg.heading_gain * alpha, -robot.w_max, robot.w_max))
        v_cap = robot.v_max
        if d_goal < cfg.slowdown_distance:
            v_cap = max(cfg.min_speed, robot.v_max * d_goal / cfg.slowdown_distance)
        v = v_cap * max(0.0, 1.0 - abs(alpha) / cfg.stop_angle)
        if v <= 0.0:
            return np.array([0.0, w], dtype=np.float32)
        return self._first_safe(pose, target, alpha, [(v, w), (0.5 * v, w)])

    def _escape(self, pose: np.ndarray, target: np.ndarray, alpha: float) -> np.ndarray:
        """The pursuit step would touch something: the safe slow arc that gets closest to the target, else turn.

        A small dynamic-window search (a few speeds × turn rates); if no arc helps, turn in place
        towards the nearest workable heading (always safe for a disk), so the robot never freezes
        with (0, 0) in front of an obstacle and never dithers left-right.
        """
        robot = self.config.robot
        best, best_cost = None, math.inf
        for v in (0.5 * robot.v_max, 0.25 * robot.v_max, 0.1 * robot.v_max):
            for w in np.linspace(-robot.w_max, robot.w_max, 9):
                if not self._step_is_safe(pose, v, float(w)):
                    continue
                nxt = integrate_unicycle(pose, v, float(w), robot.control_period)
                cost = float(np.linalg.norm(target - nxt[:2]))
                if cost < best_cost:
                    best, best_cost = (v, float(w)), cost
        here = float(np.linalg.norm(target - pose[:2]))
        if best is not None and best_cost < here:
            return np.array(best, dtype=np.float32)
        # Pinned: find the nearest heading (either way round) from which a short straight step is safe
        # and gets closer to the target, and turn towards it.
        first = 1.0 if alpha >= 0 else -1.0
        step = robot.w_max * robot.control_period  # one control step of turning
        slow = 0.1 * robot.v_max
        for k in range(1, int(math.ceil(math.pi / step)) + 1):
            for sign in (first, -first):
                probe = np.array([pose[0], pose[1], pose[2] + sign * k * step])
                nxt = integrate_unicycle(probe, slow, 0.0, robot.control_period)
                if float(np.linalg.norm(target - nxt[:2])) < here and self._step_is_safe(probe, slow, 0.0):
                    return np.array([0.0, sign * robot.w_max], dtype=np.float32)
        return self._turn_in_place(alpha if abs(alpha) > 1e-3 else math.pi)

    # -- planning -----------------------------------------------------------------------------
    def _plan(self, xy: np.ndarray) -> bool:
        """Plan from ``xy``: the largest margin in (m, m/2, 0) whose path is at most ``max_detour`` × the margin-0 one."""
        cfg = self.config
        found: dict[float, np.ndarray] = {}
        for margin in dict.fromkeys((0.0, cfg.planning_margin, 0.5 * cfg.planning_margin)):
            path = self._plan_with_margin(xy, margin)
            if path is not None:
                found[margin] = path
            if margin == 0.0 and path is None:
                return False  # nothing fits even without a margin
            if margin > 0.0 and path is not None:
                if polyline_length(path) <= cfg.max_detour * polyline_length(found[0.0]) + 1e-9:
                    self._set_path(path)
                    return True
        self._set_path(found[0.0])
        return True

    def _plan_with_margin(self, xy: np.ndarray, margin: float) -> np.ndarray | None:
        radius = self.config.robot.radius
        start = self._snap(xy, radius + margin)
        goal = self._snap(self.goal, radius + margin)
        if start is None or goal is None:
            return None
        path = plan_path(self._map(), start, goal, robot_radius=radius, margin=margin)
        if path is None:
            return None
        if np.linalg.norm(start - xy) > 1e-9:
            path = np.concatenate([xy[None], path])
        return path

    def _map(self) -> OccupancyMap:
        if self.occ is None:
            raise RuntimeError("ExpertAgent used before reset()")
        return self.occ

    def _replan(self, xy: np.ndarray) -> None:
        self.replans += 1
        self._plan(xy)  # keeps the old path if no new one is found

    def _snap(self, xy: np.ndarray, radius: float) -> np.ndarray | None:
        """``xy`` if its cell is free on the map inflated by ``radius``, else the nearest free cell centre.

        None when no free cell lies within ``snap_distance``.
        """
        inflated = inflate(self._map(), radius)
        if inflated.is_free(xy):
            return np.asarray(xy, dtype=np.float64)
        res = inflated.resolution
        k = int(math.ceil(self.config.snap_distance / res))
        r0, c0 = inflated.world_to_cell(xy)
        rows, cols = inflated.grid.shape
        r_lo, r_hi, c_lo, c_hi = max(r0 - k, 0), min(r0 + k + 1, rows), max(c0 - k, 0), min(c0 + k + 1, cols)
        if r_lo >= r_hi or c_lo >= c_hi:
            return None
        free = np.argwhere(~inflated.grid[r_lo:r_hi, c_lo:c_hi]) + [r_lo, c_lo]  # (F, 2)
        if len(free) == 0:
            return None
        centres = inflated.cell_to_world(free)
        d = np.linalg.norm(centres - xy, axis=1)
        best = int(np.argmin(d))
        return centres[best] if d[best] <= self.config.snap_distance else None

    def _set_path(self, path: np.ndarray) -> None:
        self.path = np.asarray(path, dtype=np.float64)
        seg = np.linalg.norm(np.diff(self.path, axis=0), axis=1)
        self._cum = np.concatenate([[0.0], np.cumsum(seg)])
        self._progress = 0.0

    # -- following ----------------------------------------------------------------------------
    def _project(self, xy: np.ndarray) -> float:
        """Advance the progress to the closest path point near the current progress; return the distance to it."""
        a, b = self.path[:-1], self.path[1:]  # (S, 2) segments
        if len(a) == 0:
            return float(np.linalg.norm(self.path[0] - xy))
        ab = b - a
        seg_len2 = np.maximum((ab**2).sum(axis=1), 1e-12)
        t = np.clip(((xy - a) * ab).sum(axis=1) / seg_len2, 0.0, 1.0)
        closest = a + t[:, None] * ab
        dist = np.linalg.norm(closest - xy, axis=1)
        s = self._cum[:-1] + t * np.sqrt(seg_len2)
        # Only look a little behind and a bounded distance ahead: a path passing near itself must not make progress jump.
        window = (s >= self._progress - 0.2) & (s <= self._progress + 2.0 * self.config.lookahead + 0.5)
        if not window.any():
            window[:] = True
        dist_w = np.where(window, dist, np.inf)
        i = int(np.argmin(dist_w))
        self._progress = max(self._progress, float(s[i]))
        return float(dist_w[i])

    def _point_at(self, s: float) -> np.ndarray:
        s = min(max(s, 0.0), float(self._cum[-1]))
        i = int(np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0, len(self.path) - 2))
        seg = self._cum[i + 1] - self._cum[i]
        t = 0.0 if seg <= 0 else (s - self._cum[i]) / seg
        return self.path[i] + t * (self.path[i + 1] - self.path[i])

    def _target(self, xy: np.ndarray) -> np.ndarray | None:
        """The furthest path point at most ``lookahead`` ahead that the robot sees; None if none does.

        Visibility is checked on the map inflated by ``radius + los_margin``, then by the bare radius
        (narrow doors planned with margin 0). A target closer than ``min_lookahead`` would make the
        heading error meaningless, so then the un-checked lookahead point is used (the one-step safety
        check still refuses colliding motions).
        """
        if len(self.path) < 2:
            return self.path[-1] if len(self.path) else None
        cfg = self.config
        ahead = self._point_at(self._progress + cfg.lookahead)
        maps = (inflate(self._map(), cfg.robot.radius + extra) for extra in dict.fromkeys((cfg.los_margin, 0.0)))
        visible = farthest_visible(maps, xy, self._point_at, self._progress + cfg.lookahead,
                                   self._progress + cfg.min_lookahead)
        if visible is not None:
            return visible
        if np.linalg.norm(ahead - xy) < 1e-6:
            return None
        return ahead

    def _turn_in_place(self, alpha: float) -> np.ndarray:
        robot = self.config.robot
        # Dead-beat when close (ω·dt = α), saturated otherwise.
        w = float(np.clip(alpha / robot.control_period, -robot.w_max, robot.w_max))
        return np.array([0.0, w], dtype=np.float32)

    def _step_is_safe(self, pose: np.ndarray, v: float, w: float) -> bool:
        robot = self.config.robot
        if v <= 0:
            return True
        nxt = integrate_unicycle(pose, v, w, robot.control_period)
        radius = robot.radius + self.config.safety_margin
        # Sample the swept footprint every ≤ 2.5 cm (a step is at most v_max·dt = 0.1 m).
        n = max(2, int(math.ceil(v * robot.control_period / 0.025)))
        for t in np.linspace(1.0 / n, 1.0, n):
            p = integrate_unicycle(pose, v, w, robot.control_period * t)
            if footprint_collides(self._map(), p[:2], radius):
                return False
        return not footprint_collides(self._map(), nxt[:2], radius)


def make_eval_agent(checkpoint=None, camera=None, perception: str | None = None,
                    odometry_noise: tuple[float, float] | None = None) -> ExpertAgent:
    """The ``expert`` method's agent factory (its :class:`~stereonav.methods.MethodSpec`)."""
    from stereonav.errors import StereoNavError

    if checkpoint is not None:
        raise StereoNavError("the expert is not learned: it takes no checkpoint")
    if odometry_noise is not None:
        raise StereoNavError("the expert reads the true pose: --odometry-noise is for the planner and guided policies")
    return ExpertAgent()


def collection_expert_config(cfg: dict) -> ExpertConfig:
    """The :class:`ExpertConfig` a collection config (a dataset's ``meta.json`` ``config``) drove
    its expert with: the default but for the controller it names."""
    return ExpertConfig(controller=cfg.get("expert_controller", "pursuit"))
