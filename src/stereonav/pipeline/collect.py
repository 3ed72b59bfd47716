"""Collecting expert demonstrations: worker processes drive the PointNav env with the privileged expert.

Episode ``i`` of scene ``s`` is a pure function of ``(seed, s, i)``: its start/goal pair is drawn
from a random stream of its own (never the evaluation episodes' stream, and never within 0.5 m of
an evaluation start whose goal is within 1 m of ours), its lights are randomised from the same
draw. So ``--resume`` can fill exactly the missing ids, in any order, with any number of workers,
and get the episodes an uninterrupted run would have written.

Each worker process (``spawn`` context: a fresh interpreter, its own GL context) owns one
``World`` and writes whole episodes with :class:`~stereonav.datasets.writer.EpisodeWriter`;
the parent only schedules, counts frames for the progress bar and writes ``meta.json`` and
``split.json``. The workers stop as :mod:`~stereonav.pipeline.workers` says (Ctrl-C and SIGTERM
drop the episodes in flight; a worker whose parent died ends itself). ``--backend ray`` runs the
same episodes as Ray tasks (the end of this file).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import sys
import time
import traceback
import zlib
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stereonav import constants as K
from stereonav.datasets import schema as S
from stereonav.errors import ConfigError, DatasetError, StereoNavError
from stereonav.expert.agent import collection_expert_config
from stereonav.geometry.camera import DEFAULT_RESOLUTION, CameraSpec
from stereonav.pipeline import workers as W

DEMO_STREAM = "demo"
"""Seed stream of demonstration episodes (evaluation episodes use ``"eval"``)."""
EVAL_START_EXCLUSION = 0.5  # metres: no demonstration starts this close to an evaluation start ...
EVAL_GOAL_EXCLUSION = 1.0  # ... whose goal is this close to the demonstration's goal
MAX_ATTEMPTS = 8  # start/goal draws per episode before giving up (the expert failed each time)
BACKENDS = ("local", "ray")
"""Collection engines: the local process pool, or Ray tasks (docs/scale.md)."""


DAGGER_INDEX_STRIDE = 1000
"""Episode indices per DAgger round (round r writes r·1000 + i)."""
DART_STREAM = "dart"
"""Seed stream of the DART action noise (one stream per episode attempt, like the episode draws)."""

LEGACY_CONFIG = {"expert_controller": "pursuit", "modality": S.STEREO, "store_depth": False, "dart_noise": None}
"""What a meta.json ``config`` made before these fields existed was collected with."""


@dataclass(frozen=True)
class CollectConfig:
    """Everything that decides what a collection writes (saved in meta.json as ``config``)."""

    scenes: tuple[str, ...]
    episodes_per_scene: int
    resolution: tuple[int, int] = DEFAULT_RESOLUTION
    camera: CameraSpec | None = None
    """The stereo camera (field of view, baseline, mount height, ...); None = ``CameraSpec()`` at
    ``resolution``. Given, it sets ``resolution``; the dataset's meta.json records it whole."""
    seed: int = 0
    max_steps: int = 500
    control_period: float = 0.2
    grid_n: int = 64
    agent: str = "stereonav.expert:ExpertAgent"
    """Import path ``module:Class`` of the privileged agent that drives (the expert by default)."""
    expert_controller: str = "pursuit"
    """The expert's controller (``ExpertConfig.controller``): ``pursuit`` (the default; datasets
    whose meta.json lacks this field were made with it) or ``proportional`` (memoryless)."""

    dagger_checkpoint: str | None = None
    """DAgger (Ross et al., 2011): a trained model (``stereonav train``'s model.pt) drives instead
    of the expert, the expert labels every state the model visits with its own action, and every
    rollout is kept, successful or not. None = ordinary demonstrations."""
    dagger_round: int = 1
    """The DAgger round: its episodes are indices ``round·1000 + i``, so that rounds never collide
    with the demonstrations (0..999) or with each other."""
    modality: str = S.STEREO
    """What each frame stores (``schema.MODALITIES``): ``stereo`` (images, depth, voxels, ...) or
    ``grid`` (no images: voxels, goal, action, pose, odometry; depth is rendered for the voxels but
    drawn without colour, and stored only with ``store_depth``). Datasets whose meta.json lacks
    this field are ``stereo``."""
    store_depth: bool = False
    """``grid`` modality only: store the depth images too (``stereo`` always stores them)."""
    dart_noise: tuple[float, float] | None = None
    """DART (Laskey et al., 2017): standard deviations (σ_v m/s, σ_ω rad/s) of the Gaussian noise
    added to the expert's action before it is executed (then clipped to the robot's limits); the
    stored label stays the expert's clean action. None = no noise. DAgger rounds never perturb
    the learner; they inherit the dataset's value only so that it stays one dataset."""

    def __post_init__(self) -> None:
        if isinstance(self.camera, dict):
            object.__setattr__(self, "camera", CameraSpec.from_dict(self.camera))
        if self.camera is not None:
            object.__setattr__(self, "resolution", self.camera.resolution)
        if self.modality not in S.MODALITIES:
            raise ValueError(f"modality must be one of {', '.join(S.MODALITIES)}, got {self.modality!r}")
        if self.store_depth and self.modality != S.GRID:
            raise ValueError("store_depth is for the image-free 'grid' modality (stereo datasets always store depth)")
        if self.dart_noise is not None:
            noise = tuple(float(x) for x in self.dart_noise)
            if len(noise) != 2 or not all(np.isfinite(x) and x >= 0 for x in noise):
                raise ValueError(f"dart_noise must be two finite σ ≥ 0 (σ_v, σ_ω), got {self.dart_noise}")
            object.__setattr__(self, "dart_noise", noise)
        if self.dagger_checkpoint is not None and not 1 <= self.dagger_round <= 99:
            raise ValueError(f"dagger_round must be in 1..99, got {self.dagger_round}")
        if self.dagger_checkpoint is None and self.episodes_per_scene > DAGGER_INDEX_STRIDE:
            raise ValueError(f"at most {DAGGER_INDEX_STRIDE} demonstrations per scene (indices from "
                             f"{DAGGER_INDEX_STRIDE} on belong to DAgger rounds), got {self.episodes_per_scene}")

    def episode_index(self, i: int) -> int:
        """The dataset index of this collection's i-th episode of a scene."""
        return i if self.dagger_checkpoint is None else self.dagger_round * DAGGER_INDEX_STRIDE + i

    def frame_keys(self) -> tuple[str, ...]:
        """The per-frame datasets each episode of this collection stores (meta.json ``frame_keys``)."""
        return S.modality_frame_keys(self.modality, depth=self.store_depth)

    def camera_spec(self) -> CameraSpec:
        return self.camera or CameraSpec(*self.resolution)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["scenes"] = list(self.scenes)
        d["resolution"] = list(self.resolution)
        if self.camera is None:
            del d["camera"]  # as datasets made before the field: the default camera
        else:
            d["camera"] = self.camera.to_dict()
        d["dart_noise"] = None if self.dart_noise is None else list(self.dart_noise)
        return d

    def identity(self) -> dict:
        """The fields that must match for ``--resume`` to extend a dataset (not the counts); the
        camera as resolved (None is the default camera at ``resolution``)."""
        d = self.to_dict()
        d["camera"] = self.camera_spec().to_dict()
        d.pop("episodes_per_scene")
        d.pop("scenes")
        d.pop("agent")
        d.pop("dagger_checkpoint")  # DAgger rounds extend a demonstration dataset
        d.pop("dagger_round")
        return d


@dataclass
class CollectResult:
    out: str
    written: int = 0
    skipped_existing: int = 0
    frames: int = 0
    seconds: float = 0.0
    removed_tmp: int = 0
    failures: list[str] = field(default_factory=list)
    stepped_frames: int = 0
    """Frames the workers recorded, including those of discarded (failed) attempts."""
    startup_seconds: float = 0.0
    """From the start until the first frame arrived (worker start, imports, scene build, GL context)."""
    rollout_successes: int | None = None
    """DAgger: how many of the written rollouts the model itself brought to the goal."""

    @property
    def frames_per_second(self) -> float:
        """Kept frames per wall-clock second, start-up included."""
        return self.frames / self.seconds if self.seconds > 0 else 0.0

    @property
    def steady_frames_per_second(self) -> float:
        """Recorded frames per second once the workers are running (start-up excluded)."""
        busy = self.seconds - self.startup_seconds
        return self.stepped_frames / busy if busy > 0 else 0.0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["frames_per_second"] = self.frames_per_second
        d["steady_frames_per_second"] = self.steady_frames_per_second
        return d


# -- episode sampling -----------------------------------------------------------------------------
def episode_rng(seed: int, scene: str, index: int, attempt: int) -> np.random.Generator:
    """The random stream of one demonstration episode (independent of every other episode)."""
    return np.random.default_rng([seed, zlib.crc32(f"{DEMO_STREAM}:{scene}".encode()), index, attempt])


def eval_starts_goals(scene: str) -> np.ndarray:
    """(N, 4) start xy and goal xy of the shipped evaluation episodes of ``scene`` (empty if none)."""
    try:
        from stereonav.envs.episodes import load_episodes

        eps = load_episodes(scene)
    except (StereoNavError, OSError, ImportError, KeyError, ValueError):
        return np.zeros((0, 4))
    return np.array([[e.start[0], e.start[1], e.goal[0], e.goal[1]] for e in eps], dtype=np.float64).reshape(-1, 4)


def overlaps_evaluation(start_xy, goal_xy, eval_sg: np.ndarray) -> bool:
    """True when (start, goal) is close to an evaluation episode: start within 0.5 m and goal within 1 m."""
    if eval_sg.size == 0:
        return False
    ds = np.hypot(eval_sg[:, 0] - start_xy[0], eval_sg[:, 1] - start_xy[1])
    dg = np.hypot(eval_sg[:, 2] - goal_xy[0], eval_sg[:, 3] - goal_xy[1])
    return bool(np.any((ds < EVAL_START_EXCLUSION) & (dg < EVAL_GOAL_EXCLUSION)))


def sample_demo_episode(scene: str, occ, seed: int, index: int, attempt: int, eval_sg: np.ndarray):
    """The ``attempt``-th candidate episode for demonstration ``index`` of ``scene``."""
    from stereonav.envs.episodes import sample_episode

    rng = episode_rng(seed, scene, index, attempt)
    for _ in range(100):
        ep = sample_episode(scene, occ, rng, episode_id=S.episode_id(index))
        if not overlaps_evaluation(ep.start[:2], ep.goal, eval_sg):
            return ep
    raise StereoNavError(f"{scene}: every sampled demonstration episode overlaps an evaluation episode")


def dart_rng(seed: int, scene: str, index: int, attempt: int) -> np.random.Generator:
    """The DART noise stream of one episode attempt: a pure function of (seed, scene, index, attempt),
    so ``--resume`` and any number of workers execute the same noisy actions."""
    return np.random.default_rng([seed, zlib.crc32(f"{DART_STREAM}:{scene}".encode()), index, attempt])


# -- the worker ------------------------------------------------------------------------------------
_WORKER: dict[str, Any] = {}


def _init_worker(out: str, config: dict, progress_queue) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    _WORKER.clear()
    _WORKER.update(out=Path(out), config=config, queue=progress_queue, world=None, envs={}, eval_sg={})


def _worker_env(scene: str):
    """The worker's env for ``scene`` (all envs of a worker share one World, hence one GL context)."""
    from stereonav.envs import PointNavEnv
    from stereonav.geometry.robot import RobotSpec
    from stereonav.sim.world import World

    cfg = _WORKER["config"]
    if _WORKER["world"] is None:
        _WORKER["world"] = World(_config_camera(cfg), RobotSpec(control_period=cfg["control_period"]))
    _WORKER["world"].load(scene)  # a no-op when it is already the loaded scene
    env = _WORKER["envs"].get(scene)
    if env is None:
        dart = cfg.get("dart_noise") is not None and cfg.get("dagger_checkpoint") is None
        env = _WORKER["envs"][scene] = PointNavEnv(
            scene=scene,
            camera=_config_camera(cfg),
            with_depth=True,
            max_steps=cfg["max_steps"],
            # DART: a noisy step into a wall is refused (the robot stays put) and the expert goes on
            # from there, so the recovery states near walls are kept (docs/dataset.md)
            end_on_collision=not dart,
            control_period=cfg["control_period"],
            world=_WORKER["world"],
            rgb=cfg.get("modality", S.STEREO) == S.STEREO,  # grid: depth alone, drawn without colour
        )
    return env


def _config_camera(cfg: dict) -> CameraSpec:
    """The camera of a collection config dict (``CollectConfig.to_dict``)."""
    return CameraSpec.from_dict(cfg["camera"]) if cfg.get("camera") else CameraSpec(*cfg["resolution"])


def _make_collection_agent(cfg: dict):
    """The driving agent named by ``cfg["agent"]`` (``module:Class``); the expert gets its controller."""
    import importlib

    from stereonav.expert import ExpertAgent

    path = cfg["agent"]
    module, _, name = path.partition(":")
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise StereoNavError(f"cannot load the collection agent {path!r}: {exc}") from exc
    if isinstance(cls, type) and issubclass(cls, ExpertAgent):
        return cls(collection_expert_config(cfg))  # the controller the collection names
    return cls()


def _dagger_learner(cfg: dict):
    """The worker's learned agent for DAgger (loaded once per worker, one torch thread)."""
    if "learner" not in _WORKER:
        import torch

        from stereonav.pipeline.agents import make_agent
        from stereonav.policy.checkpoint import read_checkpoint

        torch.set_num_threads(1)  # one per worker process: the workers already fill the cores
        path = cfg["dagger_checkpoint"]  # checked by collect() before the workers started
        _WORKER["learner"] = make_agent(read_checkpoint(path)["method"], path)
    return _WORKER["learner"]


def collect_episode(scene: str, index: int) -> dict:
    """Run the expert (or, for DAgger, the learned model labelled by the expert) on episode
    ``index`` of ``scene`` and write it. Runs inside a worker process."""
    from stereonav.datasets.writer import EpisodeWriter
    from stereonav.geometry.grid import GridSpec, voxelize_depth

    cfg = _WORKER["config"]
    dagger = cfg.get("dagger_checkpoint") is not None
    learner = _dagger_learner(cfg) if dagger else None
    sigma = None if dagger or cfg.get("dart_noise") is None else np.asarray(cfg["dart_noise"], dtype=np.float64)
    keys = S.modality_frame_keys(cfg.get("modality", S.STEREO), depth=cfg.get("store_depth", False))
    images = all(k in keys for k in S.IMAGE_KEYS)
    store_depth = K.DEPTH in keys
    out: Path = _WORKER["out"]
    progress = _WORKER["queue"]
    env = _worker_env(scene)
    grid = GridSpec(n=cfg["grid_n"])
    if scene not in _WORKER["eval_sg"]:
        _WORKER["eval_sg"][scene] = eval_starts_goals(scene)
    occ = env.occupancy_map
    last_reason = ""
    for attempt in range(MAX_ATTEMPTS):
        episode = sample_demo_episode(scene, occ, cfg["seed"], index, attempt, _WORKER["eval_sg"][scene])
        agent = _make_collection_agent(cfg)
        obs, info = env.reset(options={"episode": episode})
        info = dict(info, occupancy_map=occ)
        try:
            agent.reset(info)
        except (StereoNavError, ValueError) as exc:  # e.g. the expert's planner finds no path: draw again
            last_reason = f"agent reset failed: {exc}"
            continue
        if learner is not None:
            learner.reset(info)
        noise = dart_rng(cfg["seed"], scene, index, attempt) if sigma is not None else None
        with EpisodeWriter(out, scene, index, env.camera, grid, keys=keys) as writer:
            while True:
                action = env.robot.clip_action(agent.act(obs, info)).astype(np.float32)  # the label
                voxels = voxelize_depth(obs[K.DEPTH], env.camera, grid)
                writer.add_frame(
                    left=obs[K.LEFT] if images else None,
                    right=obs[K.RIGHT] if images else None,
                    depth=obs[K.DEPTH] if store_depth else None,
                    voxels=voxels,
                    goal=obs[K.GOAL],
                    action=action,
                    pose=info["pose"],
                )
                progress.put(1)  # one small message per frame: the bar's frames/s
                W.raise_if_stopped()  # a SIGTERM a finaliser swallowed drops the episode here
                if learner is not None:  # the model drives; the expert's action is only the label
                    action = env.robot.clip_action(learner.act({**obs, K.VOXELS: voxels}, info)).astype(np.float32)
                elif noise is not None:  # DART: the perturbed action is executed, the clean one was stored
                    assert sigma is not None  # the noise generator exists only with a sigma
                    action = env.robot.clip_action(action + noise.normal(0.0, sigma)).astype(np.float32)
                obs, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break
            if dagger:  # every rollout is kept: the states where the model fails are the point
                writer.commit(
                    start=episode.start,
                    goal_xy=episode.goal,
                    geodesic_distance=episode.geodesic_distance,
                    light_seed=episode.light_seed,
                    success=bool(info["success"]),
                    path_length=info["path_length"],
                    collisions=info["collisions"],
                    extra_attrs={"attempt": attempt, "seed": cfg["seed"], "dagger_round": cfg["dagger_round"],
                                 "dagger_checkpoint": str(cfg["dagger_checkpoint"]),
                                 "spl": float(info.get("spl", 0.0))},
                )
                return {"key": S.episode_key(scene, S.episode_id(index)), "frames": len(writer), "attempt": attempt,
                        "success": bool(info["success"])}
            if info["success"]:
                writer.commit(
                    start=episode.start,
                    goal_xy=episode.goal,
                    geodesic_distance=episode.geodesic_distance,
                    light_seed=episode.light_seed,
                    success=True,
                    path_length=info["path_length"],
                    collisions=info["collisions"],
                    extra_attrs={"attempt": attempt, "seed": cfg["seed"], "spl": float(info.get("spl", 0.0)),
                                 **({"dart_noise": sigma} if sigma is not None else {})},
                )
                return {"key": S.episode_key(scene, S.episode_id(index)), "frames": len(writer), "attempt": attempt}
            last_reason = "collision" if info["collided"] else f"not at the goal after {info['steps']} steps"
            # leaving the block without commit deletes the temporary file; draw another pair
    raise StereoNavError(
        f"expert failed {MAX_ATTEMPTS} times on episode {S.episode_key(scene, S.episode_id(index))} (last: {last_reason})"
    )


def _init_guarded_worker(parent_pid: int, *init_args) -> None:
    W.guard_worker(parent_pid)
    _init_worker(*init_args)


def _episode_or_error(scene: str, index: int) -> dict:
    """:func:`collect_episode`, or its error reported with the episode it concerns."""
    try:
        return collect_episode(scene, index)
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which goes on with the other episodes
        return {"key": S.episode_key(scene, S.episode_id(index)), "error": f"{exc}", "traceback": traceback.format_exc()}


def _run_task(scene: str, index: int) -> dict:
    # SIGTERM unwinds the episode: its EpisodeWriter deletes the temporary file on the way out
    return W.run_stoppable(_episode_or_error, scene, index)


# -- the parent ------------------------------------------------------------------------------------
def resolve_scenes(names: list[str], allow_novel: bool = False) -> list[str]:
    """``seen`` / ``extra:N`` / ``dr:N`` / explicit names → scene names; novel scenes are refused (they are for testing only).

    ``extra:N`` is the N extra training scenes ``proc_apartment_0..N-1`` (split ``train-extra``:
    seen-style, layouts of their own; the "scene diversity" lever, beyond the paper's 5 scenes).
    ``dr:N`` is ``proc_dr_0..N-1``, the same kind of scenes with randomised appearance
    (the "appearance diversity" lever; docs/training.md).
    """
    from stereonav.sim.scenes import EXTRA_FAMILIES, extra_scene_names, get_scene, scenes_for_split

    out: list[str] = []
    for name in names:
        family, sep, count = name.partition(":")
        if sep and family in EXTRA_FAMILIES:
            try:
                extra = extra_scene_names(int(count), family)
            except ValueError as exc:
                raise StereoNavError(f"--scenes {name}: expected {family}:N with N a count of scenes ({exc})") from None
            out.extend(s for s in extra if s not in out)  # valid by construction: not generated here
            continue
        for scene in scenes_for_split(name) if name in ("seen", "novel", "all") else [name]:
            spec = get_scene(scene)
            if spec.split == K.NOVEL and not allow_novel:
                raise StereoNavError(
                    f"scene {scene!r} is a novel (held-out) scene: demonstrations come only from seen scenes "
                    "(pass --allow-novel to override)"
                )
            if scene not in out:
                out.append(scene)
    return out


def prepare_output(out: Path, config: CollectConfig, resume: bool) -> tuple[set[str], int]:
    """Create or check ``out``; returns (keys already written, temporary files removed)."""
    from stereonav.datasets.reader import episode_files, read_episode_info, read_meta, temporary_files
    from stereonav.datasets.writer import make_meta, write_meta
    from stereonav.geometry.grid import GridSpec
    from stereonav.geometry.robot import RobotSpec

    out = Path(out)
    meta_path = out / S.META_FILE
    existing: set[str] = set()
    removed = 0
    if meta_path.exists():
        if not resume:
            raise DatasetError(f"{out} already holds a dataset: pass --resume to continue it, or choose another --out")
        meta = read_meta(out)
        old = dict(meta.get("config", {}))
        for k, v in LEGACY_CONFIG.items():  # made before the field existed
            old.setdefault(k, v)
        if old.get("camera") is None:  # made by default or before the field: the meta's own camera
            old["camera"] = meta.get("camera") or CameraSpec(*old.get("resolution", DEFAULT_RESOLUTION)).to_dict()
        old_identity = {k: old.get(k) for k in config.identity()}
        if old_identity != config.identity():
            diff = {k: (old_identity[k], v) for k, v in config.identity().items() if old_identity[k] != v}
            raise DatasetError(f"{out}: --resume with different settings than the dataset was made with: {diff} (was, now)")
        for tmp in temporary_files(out):
            tmp.unlink(missing_ok=True)
            removed += 1
        for path in episode_files(out):
            try:
                existing.add(read_episode_info(path).key)
            except DatasetError as exc:
                raise DatasetError(f"{exc}; delete that file and run --resume again to collect the episode anew") from exc
        scenes = list(meta["scenes"]) + [s for s in config.scenes if s not in meta["scenes"]]
        meta["scenes"] = scenes
        meta["config"] = dict(config.to_dict(), scenes=scenes,
                              episodes_per_scene=max(config.episodes_per_scene, old.get("episodes_per_scene", 0)))
        meta[S.REQUESTED_FIELD] = requested_episodes(config, meta.get(S.REQUESTED_FIELD))
        write_meta(out, meta)
    else:
        if out.exists() and any(out.iterdir()) and not resume:
            raise DatasetError(f"{out} exists and is not empty (and holds no dataset): choose another --out")
        meta = make_meta(config.camera_spec(), GridSpec(n=config.grid_n), RobotSpec(control_period=config.control_period),
                         list(config.scenes), config.to_dict(), modality=config.modality,
                         frame_keys=config.frame_keys())
        meta[S.REQUESTED_FIELD] = requested_episodes(config)
        write_meta(out, meta)
    return existing, removed


def requested_episodes(config: CollectConfig, before: dict | None = None) -> dict[str, list[list[int]]]:
    """The episode indices asked of the dataset, ``{scene: [[start, stop), ...]}``: what was asked
    before, with this collection's added. ``dataset validate`` checks the files against it, so an
    interrupted collection is not mistaken for a complete one."""
    spans: dict[str, list[list[int]]] = {s: [list(map(int, r)) for r in rs] for s, rs in (before or {}).items()}
    first, stop = config.episode_index(0), config.episode_index(config.episodes_per_scene - 1) + 1
    for scene in config.scenes:
        spans[scene] = S.merge_ranges(spans.get(scene, []) + [[first, stop]])
    return spans


def refresh_split(out: Path) -> dict[str, list[str]]:
    """Rewrite ``split.json`` from the episodes on disk."""
    from stereonav.datasets.reader import scan_episodes
    from stereonav.datasets.writer import write_split

    split: dict[str, list[str]] = {K.TRAIN: [], K.VAL: []}
    for e in scan_episodes(out):
        split.setdefault(e.split, []).append(e.key)
    write_split(out, split)
    return split


def count_episode(result: CollectResult, res: dict, on_episode: Callable[[dict], None] | None) -> None:
    """Add one finished episode task's outcome (``res``, from :func:`collect_episode`) to ``result``,
    whichever backend ran it; a failure is reported with its traceback and counted, not raised."""
    if "error" in res:
        result.failures.append(f"{res['key']}: {res['error']}")
        print(f"collect: episode {res['key']} failed:\n{res['traceback']}", file=sys.stderr)
        return
    result.written += 1
    result.frames += res["frames"]
    if "success" in res:  # a DAgger rollout
        result.rollout_successes = (result.rollout_successes or 0) + int(res["success"])
    if on_episode is not None:
        on_episode(res)


def collect(
    out: Path,
    config: CollectConfig,
    workers: int = 2,
    resume: bool = False,
    progress: bool = True,
    on_episode: Callable[[dict], None] | None = None,
    backend: str = "local",
    ray_address: str | None = None,
) -> CollectResult:
    """Collect the missing episodes ``0..episodes_per_scene-1`` of every scene into ``out``.

    ``backend`` ``local`` runs a process pool of ``workers``; ``ray`` runs one Ray task per episode
    (:func:`_run_ray`, docs/scale.md) on a local Ray instance of ``workers`` CPUs, or on
    the cluster at ``ray_address`` (``auto`` or ``HOST:PORT``) whose nodes share ``out``.
    """
    out = Path(out)
    if backend not in BACKENDS:
        raise ConfigError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "ray":
        from stereonav.pipeline.ray_backend import import_ray

        import_ray()  # the clear error before anything is written
    if workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {workers}")
    if config.episodes_per_scene < 1:
        raise ConfigError(f"--episodes-per-scene must be at least 1, got {config.episodes_per_scene}")
    if config.dagger_checkpoint is not None:
        from stereonav.policy.checkpoint import read_checkpoint

        if not (out / S.META_FILE).exists():
            raise DatasetError(f"{out}: --dagger extends a demonstration dataset; collect one there first")
        # a clear error now, before anything is written, not one per worker and episode
        ckpt = read_checkpoint(config.dagger_checkpoint)
        camera = ckpt["config"].get("camera", {})
        seen = (camera.get("width"), camera.get("height"))
        if seen != tuple(config.resolution):
            raise StereoNavError(f"--dagger {config.dagger_checkpoint}: the model sees {seen} images, "
                                 f"the dataset is {tuple(config.resolution)}")
        if CameraSpec.from_dict(camera) != config.camera_spec():
            raise StereoNavError(f"--dagger {config.dagger_checkpoint}: the model was built for camera "
                                 f"{CameraSpec.from_dict(camera)}, the dataset's is {config.camera_spec()}")
        if config.modality == S.GRID:
            from stereonav.methods import get_method, learned_methods

            method = ckpt.get("method")
            observes = get_method(method).observes if method in learned_methods() else ()
            needs = [k for k in observes if k in S.IMAGE_KEYS]
            if needs:  # the model drives from images the image-free workers do not render
                raise StereoNavError(f"--dagger {config.dagger_checkpoint}: a {method!r} model drives from "
                                     f"{', '.join(needs)} images; this is an image-free (--modality grid) dataset")
    existing, removed = prepare_output(out, config, resume)
    tasks = [
        (scene, config.episode_index(i))
        for scene in config.scenes
        for i in range(config.episodes_per_scene)
        if S.episode_key(scene, S.episode_id(config.episode_index(i))) not in existing
    ]
    result = CollectResult(out=str(out), skipped_existing=len(existing), removed_tmp=removed)
    t0 = time.perf_counter()
    try:
        if tasks and backend == "ray":
            _run_ray(out, config, tasks, workers, ray_address, progress, result, on_episode)
        elif tasks:
            _run_pool(out, config, tasks, workers, progress, result, on_episode)
    finally:  # also after Ctrl-C: the listing matches the whole episodes on disk
        result.seconds = time.perf_counter() - t0
        refresh_split(out)
    if result.failures:
        raise StereoNavError(
            f"{len(result.failures)} episodes could not be collected (the rest are saved; --resume retries): "
            + "; ".join(result.failures[:3])
        )
    return result


class CollectInterrupted(W.StopSignalled):
    """Collection stopped by Ctrl-C or SIGTERM: the whole episodes stay, the ones in flight are dropped."""


def _run_pool(out, config, tasks, workers, show_progress, result, on_episode) -> None:
    from tqdm import tqdm

    ctx = mp.get_context("spawn")
    progress_queue = ctx.Queue()
    bar = tqdm(total=len(tasks), unit="ep", desc="collect", disable=not show_progress, file=sys.stderr,
               dynamic_ncols=True, smoothing=0.1)
    recorded = 0  # frames stepped, including those of discarded attempts (what the machine did)
    t0 = time.perf_counter()
    first_frame_at = None

    def drain() -> None:
        nonlocal recorded, first_frame_at
        while True:
            try:
                recorded += progress_queue.get_nowait()
            except queue.Empty:
                return
            if first_frame_at is None:
                first_frame_at = time.perf_counter()

    with W.stop_signals() as stop, W.guarded_pool(min(workers, len(tasks)), ctx, _init_guarded_worker,
                                              (os.getpid(), str(out), config.to_dict(), progress_queue)) as pool:
        try:
            pending = {pool.submit(_run_task, scene, i) for scene, i in tasks}
            while pending:
                if stop:
                    raise CollectInterrupted(stop[0])
                done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                drain()
                for fut in done:
                    count_episode(result, fut.result(), on_episode)
                    bar.update(1)
                # rate since the workers started producing (start-up excluded), once it means something
                elapsed = time.perf_counter() - first_frame_at if first_frame_at is not None else 0.0
                if elapsed > 1.0:
                    bar.set_postfix_str(f"{recorded / elapsed:.1f} frames/s, {result.frames} frames kept")
        finally:
            bar.close()
    drain()
    result.stepped_frames = recorded
    result.startup_seconds = (first_frame_at - t0) if first_frame_at is not None else 0.0


# -- the Ray backend: one episode a Ray task (docs/scale.md) ---------------------------------------
# The task runs the local worker's own functions, so the same seeds give byte-for-byte the same
# episodes, and it writes the episode file itself (a temporary file, renamed once the episode is
# whole): the output directory must be on a filesystem every Ray node shares; a task killed
# mid-episode leaves at most a ``.tmp`` file, which ``--resume`` removes. The driver only
# schedules, counts and writes ``meta.json`` / ``split.json``.
class _FrameCounter:
    """Stands in for the local pool's progress queue inside a Ray task: counts recorded frames."""

    def __init__(self) -> None:
        self.frames = 0

    def put(self, n: int) -> None:
        self.frames += n


def _ray_episode(out: str, config: dict, scene: str, index: int) -> dict:
    """One Ray task: collect and write episode ``index`` of ``scene``.

    A Ray worker process is reused across tasks, so its ``World`` (and GL context) is built once
    per worker and collection, as a local pool worker's is.
    """
    from stereonav.pipeline.ray_backend import watch_raylet

    watch_raylet()
    if _WORKER.get("out") != Path(out) or _WORKER.get("config") != config:
        _init_worker(out, config, None)
    counter = _FrameCounter()
    _WORKER["queue"] = counter
    res = _episode_or_error(scene, index)
    res["stepped"] = counter.frames
    return res


def _run_ray(out: Path, config: CollectConfig, tasks: list[tuple[str, int]], workers: int, address: str | None,
             show_progress: bool, result: CollectResult, on_episode: Callable[[dict], None] | None) -> None:
    """Run ``tasks`` as Ray tasks; fills ``result`` as the local pool does.

    ``address`` None starts a local Ray instance with ``workers`` CPUs (shut down at the end);
    ``auto`` or ``HOST:PORT`` connects to a running cluster (left running).
    """
    from tqdm import tqdm

    from stereonav.pipeline import ray_backend as R

    ray = R.import_ray()
    t_init = time.perf_counter()
    started = R.init_ray(ray, address, workers)
    # start-up: Ray's own start (a task reports its frames only at its end, so the workers' start-up
    # is not separated from their episodes)
    result.startup_seconds = time.perf_counter() - t_init
    task = ray.remote(num_cpus=1, max_retries=0)(_ray_episode)
    bar = tqdm(total=len(tasks), unit="ep", desc="collect (ray)", disable=not show_progress, file=sys.stderr,
               dynamic_ncols=True, smoothing=0.1)
    t0 = time.perf_counter()
    cfg = config.to_dict()
    refs: dict[Any, tuple[str, int]] = {}
    with W.stop_signals() as stop:
        try:
            refs = {task.remote(str(out), cfg, scene, i): (scene, i) for scene, i in tasks}
            pending = list(refs)
            while pending:
                if stop:  # SIGINT / SIGTERM: as the local pool, stop here (the tasks in flight are ended)
                    raise CollectInterrupted(stop[0])
                done, pending = ray.wait(pending, num_returns=1, timeout=R.POLL_SECONDS)
                for ref in done:
                    try:
                        res = ray.get(ref)
                    except Exception as exc:  # noqa: BLE001 - a worker died (killed, out of memory): --resume retries
                        scene, i = refs[ref]
                        res = {"key": S.episode_key(scene, S.episode_id(i)), "error": f"the Ray task died: {exc}",
                               "traceback": ""}
                    result.stepped_frames += res.get("stepped", 0)
                    count_episode(result, res, on_episode)
                    bar.update(1)
                    elapsed = time.perf_counter() - t0
                    if elapsed > 1.0:
                        bar.set_postfix_str(f"{result.stepped_frames / elapsed:.1f} frames/s, {result.frames} frames kept")
        except BaseException:
            R.cancel_all(ray, refs)  # Ctrl-C: end the tasks in flight (each leaves at most a .tmp file)
            raise
        finally:
            bar.close()
            if started:
                ray.shutdown()
