"""``LearnedAgent``: any trained method behind the :class:`stereonav.agents.Agent` protocol.

Observation in (one control step): ``LEFT``/``RIGHT`` uint8 (H, W, 3), ``GOAL`` (3,) float and,
for ``gt-grid`` only, ``VOXELS`` (n, n, n). A ``gt-grid`` model with ``guidance="waypoint"`` also
gets this step's waypoint from a :class:`~stereonav.expert.guidance.PathGuide` on the same
voxels and ``info["pose"]`` as wheel odometry. Action out: float32 ``(v, ω)`` clipped to the robot's
limits. The model runs in eval mode under ``torch.inference_mode()``, in bf16 autocast when that
is faster on this CPU (AMX), through :func:`~stereonav.policy.inference.optimize_for_inference`
(BatchNorm folded, exact cheaper layers, channels-last; ``optimize=False`` runs the model as is;
``compile=True`` adds torch.compile, ~20–60 s once) — see docs/models.md for the measurements.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import torch

from stereonav.constants import (
    CARVED_GUIDE_VOXELS,
    GOAL,
    GUIDE_VOXELS,
    LEFT,
    NEAR_UNION_MAX_RANGE,
    RIGHT,
    STRICT_FALLBACK_THRESHOLD,
    VOXELS,
    WAYPOINT,
)
from stereonav.cpu import has_amx_bf16
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec, column_ranges
from stereonav.geometry.robot import RobotSpec
from stereonav.methods import get_method, method_names
from stereonav.policy.configuration import PolicyConfig

if TYPE_CHECKING:
    from stereonav.expert.guidance import PathGuide
    from stereonav.geometry.fusion import GridFusion
    from stereonav.perception.sgbm import SGBMParams

def _make_guide(method: str, cfg, camera: CameraSpec, grid: GridSpec, odometry_noise=None,
                guide_voxels: str = "own", overrides: dict | None = None):
    from stereonav.expert.guidance import make_path_guide

    # every guide of this agent: a policy trained with waypoint_dropout reads the no-path token
    # while its guide has no path
    common = {"odometry_noise": odometry_noise, "no_path_token": getattr(cfg, "waypoint_dropout", 0.0) > 0}
    guide = get_method(method).guide
    if guide is None:
        raise ValueError(f"waypoint guidance maps voxels, which {method!r} does not produce; it works for "
                         f"{', '.join(method_names(lambda m: m.guide is not None))}")
    if guide_voxels == "ground-truth":
        return make_path_guide(None, "gt", camera, grid, **common, overrides=overrides)
    from stereonav.navigation.planner_agent import SGBMVoxels

    if guide_voxels == "sgbm":
        return make_path_guide(SGBMVoxels(camera, grid), "sgbm", camera, grid, **common,
                               overrides=overrides)
    if not get_method(method).ground_truth_grid and cfg.policy_grid != grid.n:
        raise ValueError(f"waypoint guidance maps the predicted {grid.n}³ voxels; this model's policy reads "
                         f"{cfg.policy_grid}³ (use policy_grid={grid.n})")
    if guide_voxels == "strict-fallback":
        if get_method(method).ground_truth_grid:
            raise ValueError(f"a strict-fallback guide maps predicted voxels at a stricter threshold; {method!r} "
                             "predicts none")
        # the agent's own voxels at the stricter threshold (LearnedAgent._waypoint thresholds them)
        return make_path_guide(None, guide, camera, grid, **common,
                               overrides={**(overrides or {}), "occupancy_threshold": STRICT_FALLBACK_THRESHOLD})
    if guide_voxels in CARVED_GUIDE_VOXELS and get_method(method).ground_truth_grid:
        raise ValueError(f"a carving guide maps predicted voxels less those SGBM sees through; {method!r} "
                         "predicts none")
    if guide_voxels == "agree":
        if get_method(method).ground_truth_grid:
            raise ValueError(f"an agreement guide maps predicted voxels that SGBM confirms; {method!r} predicts none")
        # its perception is SGBM's, ANDed with the agent's own voxels each step (LearnedAgent._waypoint)
        return make_path_guide(SGBMVoxels(camera, grid), "sgbm", camera, grid, **common,
                               overrides=overrides)
    return make_path_guide(None, guide, camera, grid, **common, overrides=overrides)


def _occupied(voxels: torch.Tensor, threshold: float) -> np.ndarray:
    """(1, n, n, n) predicted probabilities → (n, n, n) uint8, 1 above ``threshold`` (what a guide maps)."""
    return (voxels[0].float() > threshold).to(torch.uint8).cpu().numpy()


class PolicyRunner(Protocol):
    """What a LearnedAgent drives: a NavModel, its optimised copy, or an ONNX export's OnnxModel."""

    @property
    def config(self) -> PolicyConfig: ...

    def eval(self) -> Any: ...

    def predict_action(self, batch: dict) -> torch.Tensor: ...

    def perceive(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor | None]: ...

    def decide(self, h_o: torch.Tensor, batch: dict) -> torch.Tensor: ...


class LearnedAgent:
    privileged = False

    def __init__(self, model: PolicyRunner, camera: CameraSpec | None = None, grid: GridSpec | None = None,
                 robot: RobotSpec | None = None, bf16: bool | None = None, optimize: bool = True,
                 compile: bool = False, odometry_noise: tuple[float, float] | None = None,
                 guide_voxels: str = "own", guide_options: dict | None = None):
        """``camera`` / ``grid``: the environment's, checked against the model's (default: the model's own).

        ``guide_voxels``: one of :data:`GUIDE_VOXELS`, what a waypoint-guided agent's guide maps.
        ``guide_options``: ``PlannerConfig`` fields of that guide's map and A* (its
        ``occupancy_threshold`` for the predicted voxels it maps, ``miss_weight``, ...) over the
        planner's settings for the method's voxels (``PERCEPTION_DEFAULTS``)."""
        cfg = model.config
        camera = camera or cfg.camera
        grid = grid or cfg.grid
        if cfg.camera.resolution != camera.resolution:
            raise ValueError(
                f"model was built for {cfg.camera.width}x{cfg.camera.height} images, the camera gives "
                f"{camera.width}x{camera.height}"
            )
        if cfg.camera != camera:
            raise ValueError(f"model was built for camera {cfg.camera}, the environment's is {camera}")
        if cfg.grid != grid:
            raise ValueError(f"model was trained on grid {cfg.grid}, the environment uses {grid}")
        self.camera, self.grid = camera, grid
        self.robot = robot or RobotSpec()
        self.method = cfg.method
        self.spec = get_method(self.method)
        self.observes = self.spec.observes
        self.needs_voxels = VOXELS in self.observes
        self.memory = getattr(cfg, "memory", "none")
        if self.memory != "none" and not self.needs_voxels:
            raise ValueError(f"memory {self.memory!r} fuses the voxel observation, which only gt-grid reads at "
                             f"inference; {self.method!r} was configured with it")
        self._fusion: GridFusion | None = None
        if self.memory == "fused":
            from stereonav.geometry.fusion import GridFusion

            self._fusion = GridFusion(grid, camera.baseline / 2.0, getattr(cfg, "memory_horizon", None))
        self._start_pose: np.ndarray | None = None
        self.guidance = getattr(cfg, "guidance", "none")
        if guide_voxels not in GUIDE_VOXELS:
            raise ValueError(f"guide_voxels must be one of {GUIDE_VOXELS}, got {guide_voxels!r}")
        if guide_voxels != "own" and self.guidance != "waypoint":
            raise ValueError(f"{self.method!r} was trained without waypoint guidance: there is no guide to give "
                             f"{guide_voxels} voxels")
        self.guide_voxels = guide_voxels
        self._sgbm_params: SGBMParams | None = None  # the carving guides' matcher settings
        if guide_voxels in CARVED_GUIDE_VOXELS:
            from stereonav.perception.sgbm import SGBMParams

            self._sgbm_params = SGBMParams.for_camera(camera)
        # (n, 1, n): the [x, z] columns the union guides take SGBM's voxels from, over every height (all of
        # them for sgbm-union-fallback); None for the guides that map no union
        self._union_columns: np.ndarray | None = None
        if guide_voxels == "sgbm-union-fallback":
            self._union_columns = np.ones((grid.n, 1, grid.n), dtype=bool)
        elif guide_voxels == "sgbm-near-union-fallback":
            self._union_columns = (column_ranges(grid) <= NEAR_UNION_MAX_RANGE)[:, None, :]
        if guide_options and self.guidance != "waypoint":
            raise ValueError(f"{self.method!r} was trained without waypoint guidance: it has no guide to set "
                             f"({', '.join(sorted(guide_options))})")
        self._guide: PathGuide | None = None
        self._second: PathGuide | None = None
        """The map beside the own one: SGBM's (``agree-map``, ``sgbm-fallback``) or the own voxels' at the
        stricter threshold (``strict-fallback``)."""
        if self.guidance == "waypoint":
            two_maps = guide_voxels in ("agree-map", "sgbm-fallback", "strict-fallback", "sgbm-carve-fallback",
                                        "sgbm-union-fallback", "sgbm-near-union-fallback")
            own = "sgbm-carve" if guide_voxels in CARVED_GUIDE_VOXELS else "own" if two_maps else guide_voxels
            self._guide = _make_guide(self.method, cfg, camera, grid, odometry_noise, own, guide_options)
            if two_maps:
                second = "strict-fallback" if guide_voxels == "strict-fallback" else "sgbm"
                self._second = _make_guide(self.method, cfg, camera, grid, odometry_noise, second, guide_options)
                own_threshold = self._guide.config.occupancy_threshold
                if second == "strict-fallback" and own_threshold >= self._second.config.occupancy_threshold:
                    raise ValueError(f"strict-fallback's second map holds voxels above "
                                     f"{self._second.config.occupancy_threshold}; the own map's occupancy_threshold "
                                     f"({own_threshold}) must be below it")
        if bf16 is None:
            bf16 = self.spec.bf16 and has_amx_bf16()
        self.bf16 = bool(bf16)
        self.model: PolicyRunner
        if optimize:
            from stereonav.policy.inference import optimize_for_inference

            if not isinstance(model, torch.nn.Module):
                raise TypeError(f"optimize=True rewrites a torch model; {type(model).__name__} runs as it is (optimize=False)")
            self.model = optimize_for_inference(model, bf16=self.bf16, compile=compile)
        else:
            self.model = model.eval()

    @property
    def needs(self) -> tuple[str, ...]:
        """What the environment must render for it besides the stereo pair (ground-truth voxels for gt-grid
        and for an oracle guide)."""
        extra = (VOXELS,) if self.guide_voxels == "ground-truth" and not self.needs_voxels else ()
        return tuple(k for k in self.observes if k not in (LEFT, RIGHT)) + extra

    @property
    def resolution(self) -> tuple[int, int]:
        return self.camera.resolution

    def _waypoint(self, obs: dict, info: dict[str, Any] | None, voxels: torch.Tensor | None) -> np.ndarray:
        """This step's waypoint from the guide, mapping the voxels the policy's features came from."""
        if info is None or "pose" not in info:
            raise KeyError("a waypoint-guided agent needs info['pose'] every step (wheel odometry)")
        assert self._guide is not None  # called only for a guided agent
        if self.guide_voxels == "sgbm":
            return self._guide.waypoint(obs, info)  # the guide's own SGBM on the stereo pair
        if self.needs_voxels or self.guide_voxels == "ground-truth":
            if VOXELS not in obs:
                raise KeyError("a guide on ground-truth voxels needs the VOXELS observation (an environment made "
                               "with with_voxels=True)")
            grid = np.asarray(obs[VOXELS])  # this step's ground truth (the guide fuses it itself)
        else:
            assert voxels is not None  # _make_guide checked that the policy reads the full grid
            grid = _occupied(voxels, self._guide.config.occupancy_threshold)
        if self.guide_voxels == "agree":
            # Only the voxels both estimates hold: the two err in different places (docs/models.md).
            assert self._guide.perception is not None  # the agreement guide's perception is SGBM
            grid = (grid.astype(bool) & self._guide.perception(obs).astype(bool)).astype(np.uint8)
        disparity = sgbm = None
        if self.guide_voxels in CARVED_GUIDE_VOXELS:
            from stereonav.perception.sgbm import disparity_voxels

            grid, disparity = self._carve(obs, grid)
            if self._second is not None:
                sgbm = disparity_voxels(disparity, self.camera, self.grid)
            if self._union_columns is not None:
                # the lift's recall and SGBM's where the lift is silent, within the range SGBM's columns are
                # kept (docs/models.md, "Carving")
                assert sgbm is not None  # a union guide is a fallback guide: it has the second map
                grid = grid | (sgbm & self._union_columns)
        if self._second is None:
            return self._guide.waypoint(obs, info, voxels=grid)
        if self.guide_voxels == "agree-map":
            # A* avoids the cells both fused maps hold: a phantom one map keeps, the other clears.
            self._second.update(obs, info)
            return self._guide.waypoint(obs, info, voxels=grid, confirm=self._second)
        # The fallbacks (sgbm-, sgbm-carve-, sgbm-union-, strict-): both maps are fused and replanned every
        # step; the second's path leads only while the own map has none (the own map's phantoms close the
        # way, docs/models.md).
        own = self._guide.plan_step(obs, info, voxels=grid)
        if self.guide_voxels == "strict-fallback":
            assert voxels is not None  # _make_guide refused a method that predicts none
            second = self._second.plan_step(obs, info, voxels=_occupied(voxels, self._second.config.occupancy_threshold))
        elif sgbm is not None:
            # the carved fallbacks: SGBM's map from the disparity the carving matched
            second = self._second.plan_step(obs, info, voxels=sgbm)
        else:
            second = self._second.plan_step(obs, info)
        if self._guide.path is None and self._second.path is not None:
            return self._second.aim(*second)
        return self._guide.aim(*own)

    def _carve(self, obs: dict, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """→ (the own voxels less those SGBM's disparity of the same pair sees through, that disparity):
        the lift's phantoms in free space (docs/models.md, "Carving the lift's voxels with SGBM's free
        space")."""
        from stereonav.perception.sgbm import seen_through, sgbm_disparity

        assert self._sgbm_params is not None  # set in __init__ for every carving guide
        disparity = sgbm_disparity(np.asarray(obs[LEFT]), np.asarray(obs[RIGHT]), self._sgbm_params)
        carved = grid.copy()
        carved[seen_through(grid, disparity, self.camera, self.grid)] = 0
        return carved, disparity

    def reset(self, info: dict[str, Any]) -> None:
        """A new episode: forget the fused grids and the guide's map (the paper's policy keeps nothing)."""
        if self._guide is not None:
            if info is None or "pose" not in info:
                raise KeyError("a waypoint-guided agent needs info['pose'] at reset (its odometry origin)")
            self._guide.reset(info)
            if self._second is not None:
                self._second.reset(info)
        if self._fusion is not None:
            self._fusion.reset()
            if info is None or "pose" not in info:
                raise KeyError("a fused-memory agent needs info['pose'] at reset (its odometry origin)")
            self._start_pose = np.asarray(info["pose"], dtype=np.float64)

    def _image(self, obs: dict, key: str) -> torch.Tensor:
        if key not in obs:
            raise KeyError(f"observation has no {key!r} image")
        img = np.asarray(obs[key])
        expected = (self.camera.height, self.camera.width, 3)
        if img.shape != expected:
            raise ValueError(f"{key} image has shape {img.shape}, expected (H, W, 3) = {expected}")
        if img.dtype != np.uint8:
            raise ValueError(f"{key} image must be uint8, got {img.dtype}")
        return torch.from_numpy(np.ascontiguousarray(img))[None]  # (1, H, W, 3)

    def _odometry(self, info: dict[str, Any] | None) -> np.ndarray:
        """The pose relative to the episode start (wheel odometry; exact in simulation)."""
        if info is None or "pose" not in info or self._start_pose is None:
            raise KeyError("a fused-memory agent needs info['pose'] every step and reset() at the episode start")
        from stereonav.geometry.frames import odometry_from_poses

        return odometry_from_poses(np.stack([self._start_pose, np.asarray(info["pose"], dtype=np.float64)]))[1]

    def batch(self, obs: dict, info: dict[str, Any] | None = None) -> dict[str, torch.Tensor]:
        goal = np.asarray(obs.get(GOAL), dtype=np.float32) if GOAL in obs else None
        if goal is None or goal.shape != (3,):
            raise ValueError(f"observation needs {GOAL!r} of shape (3,), got {None if goal is None else goal.shape}")
        batch = {GOAL: torch.from_numpy(goal)[None]}
        for key in (LEFT, RIGHT):
            if key in self.observes:
                batch[key] = self._image(obs, key)
        if self.needs_voxels:
            if VOXELS not in obs:
                raise KeyError(f"the {self.method} agent needs the ground-truth VOXELS observation")
            vox = np.asarray(obs[VOXELS])
            if vox.shape != self.grid.shape:
                raise ValueError(f"{VOXELS} has shape {vox.shape}, expected {self.grid.shape}")
            if self._fusion is not None:
                vox = self._fusion.update(vox, self._odometry(info))
            batch[VOXELS] = torch.from_numpy(np.ascontiguousarray(vox))[None]
        return batch

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any] | None = None) -> np.ndarray:
        batch = self.batch(observation, info)
        with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.bf16):
            if self._guide is None:
                action = self.model.predict_action(batch)
            else:
                h_o, voxels = self.model.perceive(batch)
                batch[WAYPOINT] = torch.from_numpy(self._waypoint(observation, info, voxels))[None]
                action = self.model.decide(h_o, batch)
            vw = action[0].float().cpu().numpy()
        if not np.all(np.isfinite(vw)):
            raise FloatingPointError(f"{self.method} model produced a non-finite action {vw.tolist()}")
        return self.robot.clip_action(vw).astype(np.float32)
