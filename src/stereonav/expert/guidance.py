"""Waypoint guidance for a learned policy: the next point to steer to, ``(d, cos θ, sin θ)`` in the robot frame.

A reactive policy sees a 6.4 m cube in front of the robot and a goal that may lie behind two
walls; on winding episodes the action the expert took is not a function of that view (docs/policy.md).
With ``guidance="waypoint"`` the policy also reads a *waypoint* a short way along a path to the
goal, so that the long-range choice (which door) is made by a path and the policy learns the
short-range one (how to drive there past what it sees). The waypoint uses the goal's encoding
(docs/conventions.md: θ positive to the left of the heading).

Where the waypoint comes from:

* **training** — :func:`expert_waypoints` replays the expert over an episode's recorded poses
  and returns, per frame, the point it steered to (its pure-pursuit target on the global A*
  path, :attr:`ExpertAgent.target`). The label is then the expert's action towards that point:
  a clean mapping, which behaviour cloning learns;
* **deployment** — :class:`PathGuide` (not privileged): the classical planner's map fused with
  odometry from the method's own voxels (:class:`~stereonav.navigation.planner_agent.PlannerAgent`,
  unknown = free), A* on it, and the same target rule as the expert's: ``lookahead`` metres along
  the path from the robot's projection, pulled back (not below ``min_lookahead``) until the
  straight line to it is free on the map inflated by the robot's radius plus ``los_margin``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from stereonav.constants import GOAL, GUIDANCES
from stereonav.geometry.frames import goal_in_robot_frame
from stereonav.navigation import planner as P
from stereonav.navigation.geodesic import farthest_visible, inflate
from stereonav.navigation.occupancy import OccupancyMap
from stereonav.navigation.planner_agent import PlannerAgent, PlannerConfig, planner_config

__all__ = ["GUIDANCES", "NO_PATH_WAYPOINT", "PathGuide", "expert_waypoints", "make_path_guide"]

NO_PATH_WAYPOINT = np.zeros(3, dtype=np.float32)
"""The waypoint while A* has no path, for a policy trained with ``waypoint_dropout``: (0, 0, 0),
which no real waypoint is, as cos² θ + sin² θ = 1 for every point."""


def expert_waypoints(occupancy_map: OccupancyMap, start, goal_xy, poses, expert_config=None) -> np.ndarray:
    """(T, 3) float32: per recorded pose, the point the expert steered to, as ``(d, cos θ, sin θ)``.

    The expert is deterministic given the poses it is asked at, so replaying it over an
    episode's recorded poses (from ``start``, towards ``goal_xy`` on the scene's global map)
    reproduces the targets it had when it acted, DAgger and DART episodes included (their poses
    are the executed ones, the expert was asked at each).
    """
    from stereonav.expert.agent import ExpertAgent

    expert = ExpertAgent(expert_config)
    expert.reset({"occupancy_map": occupancy_map, "pose": np.asarray(start, dtype=np.float64),
                  "goal_xy": np.asarray(goal_xy, dtype=np.float64)})
    out = np.zeros((len(poses), 3), dtype=np.float32)
    for t, pose in enumerate(np.asarray(poses, dtype=np.float64)):
        expert.act({}, {"pose": pose})
        out[t] = goal_in_robot_frame(pose, expert.target)
    return out


class PathGuide(PlannerAgent):
    """The planner's odometry-fused map and A*, without its follower: :meth:`waypoint` per step.

    ``target_rule``: the :class:`~stereonav.expert.agent.ExpertConfig` whose ``lookahead``,
    ``min_lookahead`` and ``los_margin`` make the target (default: the expert's defaults, so that
    deployment waypoints mean what the training ones meant).
    ``no_path_token``: while A* has no path, the waypoint is :data:`NO_PATH_WAYPOINT` instead of a
    point on the straight line to the goal (for a policy trained with ``waypoint_dropout``).
    """

    def __init__(self, perception: Callable[[dict], np.ndarray] | None, camera=None, grid=None,
                 config: PlannerConfig | None = None, target_rule=None, no_path_token: bool = False) -> None:
        from stereonav.expert.agent import ExpertConfig

        super().__init__(perception, camera, grid, config)
        self.target_rule = target_rule or ExpertConfig()
        self.no_path_token = bool(no_path_token)

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        raise TypeError("PathGuide gives waypoints (waypoint()), not actions; use PlannerAgent to drive")

    def update(self, observation: dict[str, np.ndarray], info: dict[str, Any],
               voxels: np.ndarray | None = None) -> np.ndarray:
        """Fuse this step's voxels into the map (no planning); → the odometry pose.

        ``voxels``: this step's (n, n, n) grid when the caller already has it (a learned agent's own
        perception); else the guide's ``perception`` makes it from the observation.
        """
        if "pose" not in info:
            raise KeyError("waypoint guidance reads wheel odometry from info['pose']")
        if voxels is None:
            if self.perception is None:
                raise ValueError("this PathGuide has no perception of its own: pass the step's voxels")
            voxels = self.perception(observation)
        pose = self.odometry.update(info["pose"])
        self.observe(pose, voxels)
        self._voxels = voxels  # this step's, for clear_when_no_path
        return pose

    def plan_step(self, observation: dict[str, np.ndarray], info: dict[str, Any],
                  voxels: np.ndarray | None = None, confirm: PathGuide | None = None
                  ) -> tuple[np.ndarray, np.ndarray, OccupancyMap | None]:
        """Fuse this step's voxels and replan: → ``(pose, goal, map A* saw)`` for :meth:`aim`; the
        map is None inside ``stop_distance`` of the goal (no planning there).

        ``voxels``: as for :meth:`update`. ``confirm``: a second guide, already updated with this
        step, whose map must hold a cell too for A* to treat it as an obstacle (two maps' agreement).
        """
        cfg = self.config
        pose = self.update(observation, info, voxels)
        goal = P.goal_to_map(pose, observation[GOAL])
        self.steps += 1
        if math.hypot(*(goal - pose[:2])) <= cfg.stop_distance:
            return pose, goal, None
        occ = self.map.occupancy_map(cfg.miss_weight)
        if confirm is not None:
            other = confirm.map.occupancy_map(confirm.config.miss_weight)
            if other.grid.shape != occ.grid.shape or other.origin != occ.origin:
                raise ValueError("a confirming guide needs a map of the same size and resolution")
            occ = OccupancyMap(occ.grid & other.grid, occ.origin, occ.resolution)
        self._maybe_replan(occ, pose, goal)
        if confirm is None:  # two maps' agreement: neither is cleared alone
            occ = self._clear_if_no_path(occ, pose, goal, self._voxels)
        return pose, goal, occ

    def aim(self, pose: np.ndarray, goal: np.ndarray, occ: OccupancyMap | None) -> np.ndarray:
        """(3,) float32 ``(d, cos θ, sin θ)``: the waypoint of a :meth:`plan_step`, in the robot frame
        (the goal itself inside ``stop_distance``; while A* has no path, the straight line to it, or
        :data:`NO_PATH_WAYPOINT` with ``no_path_token``)."""
        if occ is None:
            return goal_in_robot_frame(pose, goal)
        if self.path is None and self.no_path_token:
            return NO_PATH_WAYPOINT.copy()
        path = self.path if self.path is not None else np.stack([pose[:2], goal])
        return goal_in_robot_frame(pose, self.target_on(occ, pose, path))

    def waypoint(self, observation: dict[str, np.ndarray], info: dict[str, Any],
                 voxels: np.ndarray | None = None, confirm: PathGuide | None = None) -> np.ndarray:
        """(3,) float32 ``(d, cos θ, sin θ)`` of this step's waypoint in the robot frame; updates the map
        (:meth:`plan_step`, then :meth:`aim`)."""
        return self.aim(*self.plan_step(observation, info, voxels, confirm))

    def target_on(self, occ: OccupancyMap, pose: np.ndarray, path: np.ndarray) -> np.ndarray:
        """The farthest point ≤ ``lookahead`` along ``path`` in sight of the robot (≥ ``min_lookahead``)."""
        rule, xy = self.target_rule, pose[:2]
        s0, _ = P.project_on_path(path, xy)
        maps = (inflate(occ, self.config.robot.radius + extra) for extra in dict.fromkeys((rule.los_margin, 0.0)))
        visible = farthest_visible(maps, xy, lambda s: P.point_at(path, s), s0 + rule.lookahead,
                                   s0 + rule.min_lookahead)
        return visible if visible is not None else P.point_at(path, s0 + rule.lookahead)


def make_path_guide(perception: Callable[[dict], np.ndarray] | None, source: str, camera=None,
                    grid=None, odometry_noise: tuple[float, float] | None = None,
                    overrides: dict[str, Any] | None = None, no_path_token: bool = False) -> PathGuide:
    """A :class:`PathGuide` with the planner's settings for voxels from ``source`` (gt, sgbm, snn).

    ``perception`` None: the caller passes each step's voxels to :meth:`PathGuide.waypoint`.
    ``odometry_noise``: ``PlannerConfig.odometry_noise`` (None: exact odometry).
    ``overrides``: :class:`PlannerConfig` fields over the source's defaults (:func:`planner_config`).
    ``no_path_token``: as for :class:`PathGuide`."""
    extra: dict[str, Any] = {} if odometry_noise is None else {"odometry_noise": tuple(odometry_noise)}
    return PathGuide(perception, camera, grid, planner_config(source, {**(overrides or {}), **extra}),
                     no_path_token=no_path_token)
