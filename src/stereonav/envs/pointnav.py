"""PointNav in a MuJoCo apartment as a Gymnasium environment (``stereonav/PointNav-v0``).

Observation ``Dict``: ``left``/``right`` uint8 (H, W, 3) stereo RGB, ``goal`` float32 (d, cos θ, sin θ)
in the robot frame (θ positive to the left); optionally ``depth`` float32 (H, W) metres (left camera)
and ``voxels`` uint8 (n, n, n) robot-centric ground-truth occupancy (``GridSpec``). ``rgb=False``
drops the images and renders depth alone (image-free collection, ``collect --modality grid``).

Action ``Box`` of ``(v, ω)`` in physical units (m/s, rad/s). Out-of-range actions are clipped to the
robot's limits; NaN or infinite actions raise ``ValueError``. The robot moves kinematically; a step
whose swept footprint would touch the scene is refused (the robot stays put) and counted as a
collision. ``terminated`` on success (centre within ``success_radius`` of the goal) or, by default,
on a collision; ``truncated`` at ``max_steps``.

``info``: ``pose``, ``goal_xy``, ``distance_to_goal``, ``geodesic_distance_to_goal``, ``success``,
``collisions``, ``collided`` (this step), ``path_length``, ``steps``, ``scene``, ``episode_id``, and at
the end of an episode ``spl`` and ``navigation_error``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from stereonav import constants as K
from stereonav.envs.episode import Episode
from stereonav.envs.rules import MAX_STEPS, SUCCESS_DISTANCE, apply_step
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.frames import goal_in_robot_frame
from stereonav.geometry.grid import POLICY_GRID_SIZES, GridSpec, pool_grid, voxelize_depth
from stereonav.geometry.robot import RobotSpec


class PointNavEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(
        self,
        scene: str = "apartment_0",
        resolution: tuple[int, int] | None = None,
        with_depth: bool = False,
        with_voxels: bool = False,
        grid_n: int = 64,
        max_steps: int = MAX_STEPS,
        end_on_collision: bool = True,
        success_radius: float = SUCCESS_DISTANCE,
        control_period: float = 0.2,
        randomize_lights: bool = True,
        render_mode: str | None = None,
        world=None,
        rgb: bool = True,
        camera: CameraSpec | None = None,
    ) -> None:
        """``camera``: the stereo camera (default ``CameraSpec()``); ``resolution=(W, H)`` is the
        shorthand for the default camera at that size. A given ``world`` must carry the same camera."""
        from stereonav.sim.scenes import get_scene

        self.scene_spec = get_scene(scene)  # fails early, listing the scenes, on an unknown name
        if camera is not None and resolution is not None and tuple(resolution) != camera.resolution:
            raise ValueError(f"resolution {tuple(resolution)} contradicts the camera's {camera.resolution}")
        self.camera = camera or (CameraSpec(*resolution) if resolution is not None else CameraSpec())
        if world is not None and world.camera != self.camera:
            raise ValueError(f"the world renders with {world.camera}, the environment was given {self.camera}")
        self.robot = RobotSpec(control_period=control_period)
        self.grid = GridSpec()
        if grid_n not in POLICY_GRID_SIZES:
            raise ValueError(f"grid_n must be one of {POLICY_GRID_SIZES}, got {grid_n}")
        self.grid_n = grid_n
        if not rgb and not (with_depth or with_voxels):
            raise ValueError("rgb=False leaves nothing to observe but the goal: ask for depth or voxels")
        self.rgb = rgb
        self.with_depth = with_depth
        self.with_voxels = with_voxels
        self.max_steps = int(max_steps)
        self.end_on_collision = end_on_collision
        self.success_radius = float(success_radius)
        self.randomize_lights = randomize_lights
        self.render_mode = render_mode
        self._world = world
        self._owns_world = world is None

        w, h = self.camera.resolution
        obs = {
            K.GOAL: spaces.Box(
                np.array([0.0, -1.0, -1.0], np.float32), np.array([np.inf, 1.0, 1.0], np.float32), dtype=np.float32
            ),
        }
        if rgb:
            obs = {K.LEFT: spaces.Box(0, 255, (h, w, 3), np.uint8), K.RIGHT: spaces.Box(0, 255, (h, w, 3), np.uint8),  # type: ignore[arg-type]
                   **obs}
        if with_depth:
            obs[K.DEPTH] = spaces.Box(0.0, np.inf, (h, w), np.float32)
        if with_voxels:
            obs[K.VOXELS] = spaces.Box(0, 1, (grid_n,) * 3, np.uint8)  # type: ignore[arg-type]
        self.observation_space = spaces.Dict(obs)  # type: ignore[arg-type]
        self.action_space = spaces.Box(self.robot.action_low, self.robot.action_high, dtype=np.float32)

        self.episode: Episode | None = None
        self._pose = np.zeros(3)
        self._last_frame: dict[str, np.ndarray] | None = None
        self._distance_field: np.ndarray | None = None
        self._map = None

    # -- world access -------------------------------------------------------------------------
    @property
    def world(self):
        if self._world is None:
            from stereonav.sim.world import World

            self._world = World(self.camera, self.robot)
        if self._world.scene is None or self._world.scene.name != self.scene_spec.name:
            self._world.load(self.scene_spec)
        return self._world

    @property
    def occupancy_map(self):
        """The scene's global top-down map (privileged: for the expert and for metrics only)."""
        if self._map is None or self._map[0] != self.scene_spec.name:
            self._map = (self.scene_spec.name, self.world.occupancy_map())
        return self._map[1]

    @property
    def pose(self) -> np.ndarray:
        return self._pose.copy()

    # -- gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        episode = options.get("episode")
        if episode is None:
            from stereonav.envs.episodes import sample_episode

            episode = sample_episode(self.scene_spec.name, self.occupancy_map, self.np_random, episode_id="random")
        elif isinstance(episode, dict):
            episode = Episode.from_dict(episode)
        if episode.scene != self.scene_spec.name:
            from stereonav.sim.scenes import get_scene

            self.scene_spec = get_scene(episode.scene)
        world = self.world
        self.episode = episode
        self._pose = np.asarray(episode.start, dtype=np.float64)
        world.set_pose(self._pose)
        if self.randomize_lights:
            world.randomize_lights(episode.light_seed)
        self._distance_field = None
        self._steps = 0
        self._collisions = 0
        self._path_length = 0.0
        self._done = False
        obs = self._observe()
        return obs, self._info(collided=False)

    def step(self, action):
        if self.episode is None:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode has ended: call reset()")
        pose, collided, travelled = apply_step(self._pose, action, self.robot, self.world.collides)
        if collided:
            self._collisions += 1
        else:
            self._path_length += travelled
            self._pose = pose
            self.world.set_pose(self._pose)
        self._steps += 1
        success = self._distance() <= self.success_radius
        terminated = success or (collided and self.end_on_collision)
        truncated = (not terminated) and self._steps >= self.max_steps
        self._done = terminated or truncated
        obs = self._observe()
        info = self._info(collided=collided)
        if self._done:
            from stereonav.envs.metrics import navigation_error, spl

            info["spl"] = spl(success, self.episode.geodesic_distance, self._path_length)
            info["navigation_error"] = navigation_error(success, self._distance())
        reward = 1.0 if success else (-1.0 if collided else 0.0)  # for completeness; the paper uses BC
        return obs, reward, terminated, truncated, info

    def render(self):
        if self._last_frame is None:
            return None
        return self._last_frame.get(K.LEFT)  # None without rgb

    def close(self):
        if self._world is not None and self._owns_world:
            self._world.close()
            self._world = None

    # -- internals ----------------------------------------------------------------------------
    def _current(self) -> Episode:
        if self.episode is None:
            raise RuntimeError("call reset() before step()")
        return self.episode

    def _distance(self) -> float:
        g = self._current().goal
        return math.hypot(g[0] - self._pose[0], g[1] - self._pose[1])

    def _geodesic_to_goal(self) -> float:
        if self._steps == 0:
            return float(self._current().geodesic_distance)  # known; keeps reset() cheap
        if self._distance_field is None:
            from stereonav.navigation.geodesic import distance_field

            self._distance_field = distance_field(self.occupancy_map, self._current().goal, self.robot.radius)
        occ = self.occupancy_map
        r, c = occ.world_to_cell(self._pose[:2])
        if not occ.in_bounds(np.array([r, c])):
            return math.inf
        return float(self._distance_field[r, c])

    def _observe(self) -> dict[str, np.ndarray]:
        if self.rgb:
            frame = self.world.render(depth=self.with_depth or self.with_voxels)
        else:  # the same depth without drawing the colour images (World.render_depth)
            frame = {K.DEPTH: self.world.render_depth()}
        self._last_frame = frame
        obs = {K.GOAL: goal_in_robot_frame(self._pose, self._current().goal)}
        if self.rgb:
            obs = {K.LEFT: frame[K.LEFT], K.RIGHT: frame[K.RIGHT], **obs}
        if self.with_depth:
            obs[K.DEPTH] = frame[K.DEPTH].astype(np.float32)
        if self.with_voxels:
            vox = voxelize_depth(frame[K.DEPTH], self.camera, self.grid)
            obs[K.VOXELS] = vox if self.grid_n == 64 else pool_grid(vox, self.grid_n)
        return obs

    def _info(self, collided: bool) -> dict[str, Any]:
        d = self._distance()
        return {
            "scene": self.scene_spec.name,
            "episode_id": self._current().episode_id,
            "pose": self._pose.copy(),
            "goal_xy": np.asarray(self._current().goal, dtype=np.float64),
            "distance_to_goal": d,
            "geodesic_distance_to_goal": self._geodesic_to_goal(),
            "success": bool(d <= self.success_radius),
            "collided": bool(collided),
            "collisions": self._collisions,
            "path_length": self._path_length,
            "steps": self._steps,
        }
