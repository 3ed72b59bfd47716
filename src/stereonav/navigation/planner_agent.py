"""``PlannerAgent``: the classical reference method ``planner`` (no learning) behind the Agent protocol.

Per control step::

    voxels = perception(obs)                   # ground truth, SGBM's or SNN's 64³ grid
    pose   = odometry.update(info["pose"])      # relative to the episode's start pose
    map   += voxels seen from pose              # EvidenceMap: occupied / seen-free counts
    path   = A* on the map (unknown = free)     # replanned when blocked, off-path or every k steps
    (v, ω) = the safe arc closest to a point lookahead metres along the path, else turn in place

**Perception sources** (``perception=``): ``"gt"`` reads the environment's ground-truth voxels
(``obs["voxels"]``, the ``gt-grid`` upper bound's input); ``"sgbm"`` runs OpenCV SGBM on the
stereo pair (:func:`stereonav.perception.sgbm.sgbm_voxels`, no learning); ``"snn"`` thresholds the
finest grid an SNN checkpoint predicts from the stereo pair. Each gives a (64, 64, 64) grid in
the same frame (docs/conventions.md: it hangs off the left camera), so everything after it is
shared.

**Odometry.** The robot's pose relative to its pose at the start of the episode. In simulation
wheel odometry is exact, so it is read from ``info["pose"]`` (the one privileged value the
planner uses; it never sees the scene's map). ``odometry_noise = (σ_t, σ_r)`` perturbs every
step's increment: σ_t metres of error per metre driven (forward and sideways), σ_r radians per
radian turned plus σ_t radians per metre driven, drawn from a generator seeded per episode, so
that drift accumulates as it would on real wheels. The goal comes from the observation
(``obs["goal"]``, robot frame) and is placed on the map through the same odometry.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from stereonav.constants import GOAL, LEFT, PLANNER_PERCEPTIONS, RIGHT, VOXELS
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec, column_ranges, obstacle_columns
from stereonav.geometry.robot import RobotSpec
from stereonav.navigation import planner as P
from stereonav.navigation.geodesic import inflate, line_of_sight
from stereonav.navigation.occupancy import OccupancyMap

PERCEPTIONS = PLANNER_PERCEPTIONS
"""Where the planner's voxels come from: ground truth, OpenCV SGBM, an SNN checkpoint."""


@dataclass
class PlannerConfig:
    """Parameters of the classical planner (chosen on validation episodes, docs/policy.md)."""

    robot: RobotSpec = field(default_factory=RobotSpec)
    map_size: float = 30.0
    """Metres: side of the square map centred on the start (episodes are at most 10 m geodesic)."""
    map_resolution: float = 0.05
    """Metres per cell of the fused map (half a voxel, so a rotated voxel covers its cells)."""
    plan_window: float = 4.0
    """Metres of map kept around the box spanned by the robot and the goal for A* (bounds its cost)."""
    occupancy_threshold: float = 0.5
    """Probability above which a predicted voxel (an SNN's) is mapped as occupied; binary voxels
    (ground truth, SGBM) are mapped as they are."""
    miss_weight: float = 0.0
    """A cell is an obstacle while hits > miss_weight · misses; 0 = once seen occupied, always."""
    memory: bool = True
    """False: the map holds the current frame only (a memoryless arc planner, the reference in docs/policy.md)."""
    max_range: float | None = None
    """Metres from the camera beyond which a frame's columns are ignored (None: the whole grid).
    Stereo depth error grows with the square of the distance (1 px of disparity is ~0.45 m at
    3 m with our rig), so far stereo voxels are smeared along their rays."""
    min_range: float = 0.0
    """Metres from the camera within which a frame's obstacle columns are not mapped (they still
    block its free-space rays). For a perception whose nearest voxels are its least precise: the
    lift SNN's obstacle columns within 1 m of the camera in new-look scenes (docs/models.md);
    obstacles are then mapped while farther away, and the policy reads the near ones itself."""
    plan_margins: tuple[float, ...] = (0.1, 0.05, 0.0)
    """Metres added to the radius for A*, tried in turn (the first that finds a path wins). A
    negative margin (above ``-radius``) plans through gaps narrower than the robot: for a guide whose
    map over-draws obstacles, where the policy, not the path, keeps the robot clear."""
    soft_plan_penalty: float | None = None
    """When A* finds no path at any margin: None = no path (the planner waits, a guide points at the
    goal); a number = the path crossing the fewest blocked cells, each costing ``1 + soft_plan_penalty``
    free ones (:func:`~stereonav.navigation.planner.plan_on_map`), the way through over-drawn obstacles."""
    toward_goal_when_no_path: bool = False
    """When A* finds no path to the goal at any margin (and no soft path): True = the path to the
    reachable free cell nearest the goal (:func:`~stereonav.navigation.planner.path_toward`, a
    navigation stack's "closest reachable point"); the periodic replan tries the goal again. For a
    guide, instead of the straight line to the goal through the obstacles that close the way."""
    clear_when_no_path: bool = False
    """A recovery of the planner and of a waypoint guide (a navigation stack's "clear costmap"): when
    A* finds no path, forget the fused map, keep only the current frame and plan again on it;
    obstacles the perception draws again come back with the next frames, stale ones (phantoms seen
    once) do not. On the lift SNN's guide in new-look scenes it turned collisions into episodes that
    ran out of steps, and reached no goal more (docs/models.md)."""
    safety_margin: float = 0.04
    """Metres added to the radius for the arcs' safety check (≥ half a map cell's diagonal)."""
    snap_distance: float = 0.4
    """Metres a start or goal inside inflated obstacles may be moved onto free space for A*."""
    lookahead: float = 0.8
    """Metres along the path to the point the robot turns towards in place (pulled back until in sight)."""
    horizon: float = 1.0
    """Seconds each candidate arc is followed when scored."""
    n_v: int = 4
    n_w: int = 11
    lateral_weight: float = 1.0
    """Metres of progress an arc gives up per metre its end lies off the path."""
    heading_weight: float = 0.1
    """Metres of progress an arc gives up per radian its end heading differs from the path's."""
    replan_every: int = 5
    """Steps between unconditional replans (a path is also replanned when blocked or left)."""
    replan_distance: float = 0.3
    """Metres from the path beyond which it is replanned."""
    stop_distance: float = 0.2
    """Metres: stand still inside this distance of the goal (the success radius is 0.36 m)."""
    odometry_noise: tuple[float, float] = (0.0, 0.0)
    """(σ_t m/m, σ_r rad/rad) of the simulated wheel odometry; (0, 0) is exact."""
    seed: int = 0

    def __post_init__(self) -> None:
        if not (self.map_resolution > 0 and self.plan_window > 0):
            raise ValueError("PlannerConfig needs map_resolution > 0 and plan_window > 0")
        if not self.plan_margins or min(self.plan_margins) <= -self.robot.radius:
            raise ValueError(f"plan_margins must be a non-empty tuple of margins > -radius ({-self.robot.radius} m)")
        if self.soft_plan_penalty is not None and not self.soft_plan_penalty > 0:
            raise ValueError(f"soft_plan_penalty must be > 0 or None, got {self.soft_plan_penalty}")
        if not 0 < self.occupancy_threshold < 1:
            raise ValueError(f"occupancy_threshold must be in (0, 1), got {self.occupancy_threshold}")
        if len(self.odometry_noise) != 2 or min(self.odometry_noise) < 0:
            raise ValueError(f"odometry_noise must be (σ_t, σ_r) >= 0, got {self.odometry_noise}")
        for name in ("lookahead", "horizon", "replan_distance"):
            if not getattr(self, name) > 0:
                raise ValueError(f"PlannerConfig.{name} must be > 0")
        if not self.min_range >= 0:
            raise ValueError(f"PlannerConfig.min_range must be >= 0, got {self.min_range}")
        if self.replan_every < 1:
            raise ValueError("PlannerConfig.replan_every must be >= 1")


class WheelOdometry:
    """The pose relative to the episode's start, from the true poses, with optional per-step noise."""

    def __init__(self, noise: tuple[float, float] = (0.0, 0.0)) -> None:
        self.noise = (float(noise[0]), float(noise[1]))
        self._start = np.zeros(3)
        self._last = np.zeros(3)
        self.pose = np.zeros(3)
        self._rng = np.random.default_rng(0)

    def reset(self, pose, seed: int = 0) -> np.ndarray:
        self._start = np.asarray(pose, dtype=np.float64).copy()
        self._last = self._start.copy()
        self.pose = np.zeros(3)
        self._rng = np.random.default_rng(seed)
        return self.pose.copy()

    def update(self, pose) -> np.ndarray:
        pose = np.asarray(pose, dtype=np.float64)
        if self.noise == (0.0, 0.0):
            self.pose = P.relative_pose(self._start, pose)  # exact: no drift from summing increments
        else:
            step = P.relative_pose(self._last, pose)
            dist, turn = math.hypot(step[0], step[1]), abs(step[2])
            st, sr = self.noise
            noisy = step + self._rng.normal(0.0, 1.0, 3) * [st * dist, st * dist, sr * turn + st * dist]
            self.pose = P.compose_pose(self.pose, noisy)
        self._last = pose.copy()
        return self.pose.copy()


# -- perception sources ---------------------------------------------------------------------------


class GroundTruthVoxels:
    """The environment's ground-truth voxels (``obs["voxels"]``)."""

    needs = (VOXELS,)

    def __call__(self, obs: dict) -> np.ndarray:
        if VOXELS not in obs:
            raise KeyError("the planner with perception 'gt' needs the ground-truth VOXELS observation "
                           "(an environment made with with_voxels=True)")
        return np.asarray(obs[VOXELS])


class SGBMVoxels:
    """OpenCV SGBM on the stereo pair → depth → voxels (the ``sgbm`` method's grid, no learning)."""

    needs = ()

    def __init__(self, camera: CameraSpec, grid: GridSpec, params=None) -> None:
        from stereonav.perception.sgbm import SGBMParams

        self.camera, self.grid = camera, grid
        self.params = params or SGBMParams.for_camera(camera)

    def __call__(self, obs: dict) -> np.ndarray:
        from stereonav.perception.sgbm import sgbm_voxels

        return sgbm_voxels(np.asarray(obs[LEFT]), np.asarray(obs[RIGHT]), self.camera, self.grid, self.params)


class SNNVoxels:
    """The finest occupancy grid an SNN checkpoint predicts from the stereo pair, thresholded."""

    needs = ()

    def __init__(self, model, threshold: float = 0.5) -> None:
        import torch

        self.model = model.eval()
        self.threshold = float(threshold)
        self._torch = torch

    def __call__(self, obs: dict) -> np.ndarray:
        torch = self._torch
        batch = {k: torch.from_numpy(np.ascontiguousarray(obs[k]))[None] for k in (LEFT, RIGHT)}
        with torch.inference_mode():
            levels = self.model.predict_voxels(batch, only_finest=True)
            prob = levels[max(levels)][0]
        return (prob.float().cpu().numpy() > self.threshold).astype(np.uint8)


# -- the agent ------------------------------------------------------------------------------------


class PlannerAgent:
    """Voxels → odometry-fused 2-D map → A* → safe-arc follower (Agent protocol)."""

    privileged = False  # never given the scene's map; reads only info["pose"] as wheel odometry

    def __init__(self, perception: Callable[[dict], np.ndarray] | None, camera: CameraSpec | None = None,
                 grid: GridSpec | None = None, config: PlannerConfig | None = None) -> None:
        from stereonav.geometry.robot import robot_top

        self.config = config or PlannerConfig()
        self.camera = camera or CameraSpec()
        self.grid = grid or GridSpec()
        self.perception = perception
        self.needs = tuple(getattr(perception, "needs", ()))
        self.resolution = self.camera.resolution
        robot = self.config.robot
        self.top = robot_top(self.camera, robot)  # obstacles above the mast cannot be hit
        self.column_range = column_ranges(self.grid)  # (n, n) metres from the camera to each [x, z] column
        # The floor (and anything on it) comes into view this far from the camera; closer cells
        # are never cleared, so remembered low obstacles there stay.
        self.min_clear_range = self.camera.mount_height / math.tan(math.radians(self.camera.vfov_deg) / 2)
        self.arcs = P.candidate_arcs(robot.v_max, robot.w_max, self.config.n_v, self.config.n_w)
        self.odometry = WheelOdometry(self.config.odometry_noise)
        self.reset({})

    # -- Agent protocol -----------------------------------------------------------------------
    def reset(self, info: dict[str, Any]) -> None:
        cfg = self.config
        self.map = P.EvidenceMap(cfg.map_size, cfg.map_resolution)
        seed = zlib.crc32(f"{cfg.seed}:{info.get('scene')}:{info.get('episode_id')}".encode())
        self.odometry.reset(info.get("pose", np.zeros(3)), seed=seed)
        self.path: np.ndarray | None = None
        self.soft_path = False
        """The path crosses blocked cells (``soft_plan_penalty``'s fallback)."""
        self._since_plan = math.inf
        self.steps = 0
        self.replans = 0
        self.turns_in_place = 0
        self.clears = 0
        """Times the map was forgotten (``clear_when_no_path``)."""

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        cfg, robot = self.config, self.config.robot
        if "pose" not in info:
            raise KeyError("the planner reads wheel odometry from info['pose']")
        pose = self.odometry.update(info["pose"])
        if not cfg.memory:
            self.map = P.EvidenceMap(cfg.map_size, cfg.map_resolution)
        if self.perception is None:  # a PathGuide's: the caller brings each step's voxels
            raise ValueError("this planner has no perception of its own to drive with")
        voxels = self.perception(observation)
        self.observe(pose, voxels)
        goal = P.goal_to_map(pose, observation[GOAL])
        self.steps += 1
        if math.hypot(*(goal - pose[:2])) <= cfg.stop_distance:
            return np.zeros(2, dtype=np.float32)
        occ = self.map.occupancy_map(cfg.miss_weight)
        self._maybe_replan(occ, pose, goal)
        occ = self._clear_if_no_path(occ, pose, goal, voxels)
        safety = self._safety_map(occ, pose)
        path = self.path if self.path is not None else np.stack([pose[:2], goal])  # none: straight at the goal
        choice = P.choose_arc(pose, path, safety, self.arcs, robot.control_period, cfg.horizon, robot.w_max,
                              cfg.lateral_weight, cfg.heading_weight, turn_towards=self._target(safety, pose, path))
        self.turns_in_place += int(choice.turned_in_place)
        return robot.clip_action(choice.action).astype(np.float32)

    # -- pieces -------------------------------------------------------------------------------
    def observe(self, pose, voxels: np.ndarray) -> None:
        """Add one frame's voxels, seen from the odometry ``pose``, to the map."""
        cols = obstacle_columns(voxels, self.grid, self.top)
        if self.config.max_range is not None:
            near = self.column_range <= self.config.max_range
            cols = cols & near
        offset, res = self.camera.baseline / 2.0, self.config.map_resolution
        mapped = cols & (self.column_range >= self.config.min_range) if self.config.min_range > 0 else cols
        hit = P.robot_to_map(pose, P.columns_to_robot_points(mapped, self.grid, offset, res))
        free = None
        if self.config.miss_weight > 0:
            seen = P.visible_free_columns(cols, self.grid, math.radians(self.camera.hfov_deg), self.min_clear_range)
            if self.config.max_range is not None:
                seen &= near
            free = P.robot_to_map(pose, P.columns_to_robot_points(seen, self.grid, offset, res))
        self.map.add(hit, free)

    def _plan_map(self, occ: OccupancyMap, pose: np.ndarray, goal: np.ndarray) -> OccupancyMap:
        """The part of the map A* searches: the robot–goal box grown by ``plan_window`` metres."""
        pad = self.config.plan_window
        lo = np.minimum(pose[:2], goal) - pad
        hi = np.maximum(pose[:2], goal) + pad
        (r0, c0), (r1, c1) = occ.world_to_cell(lo), occ.world_to_cell(hi) + 1
        rows, cols = occ.grid.shape
        r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, rows), min(c1, cols)
        origin = (occ.origin[0] + c0 * occ.resolution, occ.origin[1] + r0 * occ.resolution)
        return OccupancyMap(occ.grid[r0:r1, c0:c1], origin, occ.resolution)

    def _maybe_replan(self, occ: OccupancyMap, pose: np.ndarray, goal: np.ndarray) -> None:
        cfg = self.config
        self._since_plan += 1
        # Without a path (none found) wait for the periodic replan: a failing A* floods the map.
        need = self._since_plan >= cfg.replan_every
        plan_map = self._plan_map(occ, pose, goal)
        if not need and self.path is not None:
            _, lateral = P.project_on_path(self.path, pose[:2])
            # A soft path crosses blocked cells by design: only the periodic replan renews it.
            need = lateral > cfg.replan_distance or (not self.soft_path and self._path_blocked(plan_map))
        if need:
            self.path = P.plan_on_map(plan_map, pose[:2], goal, cfg.robot.radius, cfg.plan_margins,
                                      cfg.snap_distance, cfg.soft_plan_penalty, cfg.toward_goal_when_no_path)
            # only the soft fallback returns a path through blocked cells
            self.soft_path = cfg.soft_plan_penalty is not None and self.path is not None and self._path_blocked(plan_map)
            self._since_plan = 0
            self.replans += 1

    def _clear_if_no_path(self, occ: OccupancyMap, pose: np.ndarray, goal: np.ndarray,
                          voxels: np.ndarray) -> OccupancyMap:
        """``clear_when_no_path``: after a replan that found no path, the map of this step's frame
        (``voxels``, seen from ``pose``) alone, planned on at once; → the occupancy map now in use."""
        cfg = self.config
        if not (cfg.clear_when_no_path and self.path is None and self._since_plan == 0):
            return occ
        self.map = P.EvidenceMap(cfg.map_size, cfg.map_resolution)
        self.observe(pose, voxels)
        self.clears += 1
        occ = self.map.occupancy_map(cfg.miss_weight)
        self._since_plan = cfg.replan_every
        self._maybe_replan(occ, pose, goal)
        return occ

    def _path_blocked(self, plan_map: OccupancyMap) -> bool:
        """The path crosses the map A* saw at its smallest margin (the last leg may end on a snapped goal)."""
        assert self.path is not None
        blocked = inflate(plan_map, self.config.robot.radius + min(self.config.plan_margins))
        return P.path_blocked(blocked, self.path[:-1] if len(self.path) > 2 else self.path)

    def _safety_map(self, occ: OccupancyMap, pose: np.ndarray) -> OccupancyMap:
        """The map inflated for the arc check; shrunk when the robot already stands in the inflation.

        The fused map over-approximates obstacles, so the robot can end up inside the margin of
        one; with the full margin every arc would then look unsafe and it would spin for ever.
        """
        radius = self.config.robot.radius
        for r in (radius + self.config.safety_margin, radius, 0.5 * radius):
            blocked = inflate(occ, r)
            if blocked.is_free(pose[:2]):
                return blocked
        return blocked

    def _target(self, safety: OccupancyMap, pose: np.ndarray, path: np.ndarray) -> np.ndarray:
        """The farthest point up to ``lookahead`` metres along the path that the robot can see (turn-in-place aim)."""
        s, _ = P.project_on_path(path, pose[:2])
        ahead = self.config.lookahead
        while ahead > 0.15:
            target = P.point_at(path, s + ahead)
            if line_of_sight(safety, pose[:2], target):
                return target
            ahead -= 0.1
        return P.point_at(path, s + ahead)


PERCEPTION_DEFAULTS: dict[str, dict] = {
    "gt": {},
    "sgbm": {"max_range": 3.0, "miss_weight": 0.5},
    "snn": {"max_range": 3.0, "miss_weight": 0.5},
    "depth": {"max_range": 3.0, "miss_weight": 0.5},
}
"""PlannerConfig overrides per perception source (chosen on validation episodes, docs/policy.md;
``depth``, the voxels of a depth baseline's predicted depth, takes SGBM's: no other screened did better).
Exact voxels are kept for good; estimated ones only within 3 m, and a cell seen free in more
than twice as many frames as occupied is cleared, so that stereo noise does not wall the robot in."""


MAP_OPTIONS = tuple(f.name for f in fields(PlannerConfig) if f.name not in ("robot", "odometry_noise", "seed"))
"""The :class:`PlannerConfig` fields ``stereonav eval --map-option`` may set (all but the robot,
the odometry noise, which has its own flag, and the seed)."""


def planner_config(source: str, overrides: dict[str, Any] | None = None) -> PlannerConfig:
    """The planner's settings for voxels from ``source`` (:data:`PERCEPTION_DEFAULTS`) with
    ``overrides`` on top; an unknown field is a ValueError that lists :data:`MAP_OPTIONS`."""
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(MAP_OPTIONS) - {"odometry_noise"})
    if unknown:
        raise ValueError(f"unknown map option {', '.join(unknown)}; the map and planner take "
                         f"{', '.join(MAP_OPTIONS)}")
    if isinstance(overrides.get("plan_margins"), list):
        overrides["plan_margins"] = tuple(overrides["plan_margins"])
    if isinstance(overrides.get("odometry_noise"), list):
        overrides["odometry_noise"] = tuple(overrides["odometry_noise"])
    return PlannerConfig(**{**PERCEPTION_DEFAULTS[source], **overrides})


def planner_row(perception: str) -> str:
    """The method name a planner evaluation is recorded and reported under: ``planner-<perception>``."""
    if perception not in PERCEPTIONS:
        raise ValueError(f"unknown planner perception {perception!r}; choose from {', '.join(PERCEPTIONS)}")
    return f"planner-{perception}"
