"""Run any agent through the fixed episodes of some scenes; one JSON line per episode; resumable.

The loop is the same for every method (learned or privileged), with the same episodes, seeds and
lights, so the numbers are comparable::

    obs, info = env.reset(options={"episode": ep})
    agent.reset(info (+ the global map for a privileged agent))
    until done: obs, ..., info = env.step(agent.act(obs, info))

``episodes.jsonl`` is appended and fsync'ed one line at a time; an interrupted evaluation resumes
by skipping the (scene, episode_id) pairs already there (a torn last line is dropped).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from stereonav import constants as K
from stereonav.agents import Agent
from stereonav.atomic import write_lines
from stereonav.geometry.camera import CameraSpec

if TYPE_CHECKING:
    from stereonav.envs.episode import Episode

EPISODES_FILE = "episodes.jsonl"


def resolve_scenes(spec: Iterable[str]) -> list[str]:
    """``seen`` / ``novel`` / ``all`` / scene names / ``procedural:STYLE:SEED`` → scene names, in order."""
    from stereonav.sim.scenes import get_scene, scenes_for_split

    out: list[str] = []
    for s in spec:
        names = scenes_for_split(s) if s in (K.SEEN, K.NOVEL, "all") else [get_scene(s).name]
        out.extend(n for n in names if n not in out)
    return out


def read_records(path: Path) -> list[dict]:
    """Episode records of a JSONL file, dropping a torn (unterminated or unparsable) last line."""
    path = Path(path)
    if not path.exists():
        return []
    records = []
    with open(path) as f:
        for line in f:
            if not line.endswith("\n"):
                break
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                break
    return records


def _rewrite_clean(path: Path, records: list[dict]) -> None:
    write_lines(path, (json.dumps(r) for r in records))


LOCK_FILE = ".episodes.lock"


@contextmanager
def exclusive_records(out_dir: Path) -> Iterator[None]:
    """Hold ``out_dir`` for one evaluation: a second process evaluating into it is refused.

    Resuming rewrites ``episodes.jsonl`` cleaned of a torn line (:func:`open_records`), so a
    process still appending to the old file would write its records into the replaced one and
    lose them. The lock (``flock`` on ``out_dir/.episodes.lock``) ends with the evaluation or the
    process, a crash included.
    """
    import fcntl

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / LOCK_FILE, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            from stereonav.errors import StereoNavError

            raise StereoNavError(f"another process is evaluating into {out_dir}; wait for it to finish "
                                 "(it resumes there) or use another --out") from None
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def run_episode(env, agent: Agent, episode, record_trajectory: bool = True,
                on_step: Callable[[int, dict, dict, list], None] | None = None,
                on_action: Callable[[int, np.ndarray], None] | None = None) -> dict:
    """One episode; ``on_step(step, obs, info, trajectory)`` is called before each action (e.g. the demo's frames),
    ``on_action(step, action)`` with the action the agent chose at that step (e.g. the Rerun log's commands)."""
    t0 = time.perf_counter()
    obs, info = env.reset(options={"episode": episode})
    reset_info = dict(info)
    if agent.privileged:
        reset_info["occupancy_map"] = env.occupancy_map
    agent.reset(reset_info)
    trajectory = [info["pose"].tolist()]
    step = 0
    while True:
        if on_step is not None:
            on_step(step, obs, info, trajectory)
        action = agent.act(obs, info)
        if on_action is not None:
            on_action(step, action)
        step += 1
        obs, _, terminated, truncated, info = env.step(action)
        if record_trajectory:
            trajectory.append([round(float(v), 4) for v in info["pose"]])
        if terminated or truncated:
            break
    return {
        "scene": episode.scene,
        "episode_id": episode.episode_id,
        "success": bool(info["success"]),
        "spl": float(info["spl"]),
        "navigation_error": float(info["navigation_error"]),
        "collisions": int(info["collisions"]),
        "path_length": float(info["path_length"]),
        "geodesic_distance": float(episode.geodesic_distance),
        "steps": int(info["steps"]),
        "wall_time": time.perf_counter() - t0,
        "start": list(episode.start),
        "goal": list(episode.goal),
        "trajectory": trajectory,
    }


def evaluate(
    make_agent: Callable[[], Agent],
    method: str,
    scenes: list[str],
    episodes_per_scene: int,
    out_dir: Path,
    resolution: tuple[int, int] | None = None,
    progress: bool = True,
    end_on_collision: bool = True,
    max_steps: int = 500,
    episode_set: str = "test",
    camera: CameraSpec | None = None,
    on_step: Callable[[int, dict, dict, list], None] | None = None,
    on_action: Callable[[int, np.ndarray], None] | None = None,
    on_episode: Callable[[object, Episode], None] | None = None,
) -> list[dict]:
    """Evaluate and return all records (old and new) of ``out_dir/episodes.jsonl``.

    ``camera``: what the world renders with; default the agent's own (a learned model's
    checkpoint camera), else ``CameraSpec()``; ``resolution=(W, H)``: the default camera at that
    size. An agent built for another camera is refused.

    ``episode_set``: ``test`` = the fixed episodes of each scene; ``val`` = validation episodes
    sampled from their own stream (:func:`~stereonav.envs.episodes.validation_episodes_for_scene`).

    ``on_episode(env, episode)`` is called before each episode run here, ``on_step`` and ``on_action``
    are :func:`run_episode`'s (e.g. the Rerun log of ``eval --rerun``); none by default.
    """
    from tqdm import tqdm

    from stereonav.sim.world import World

    with exclusive_records(out_dir):
        path, records, done, rules = open_records(out_dir, end_on_collision, max_steps, episode_set)
        agent = make_agent()
        needs = set(agent.needs)
        camera = eval_camera(agent, method, camera, resolution)
        from stereonav.geometry.robot import RobotSpec

        world = World(camera, RobotSpec())
        plan = plan_episodes(scenes, episodes_per_scene, episode_set, world, done)
        bar = tqdm(total=len(plan), desc=f"eval {method}", unit="ep", disable=not progress, dynamic_ncols=True)
        envs: dict[str, object] = {}
        try:
            with open(path, "a") as f:
                for scene, ep in plan:
                    if scene not in envs:
                        envs[scene] = make_eval_env(scene, camera, needs, end_on_collision, max_steps, world)
                    if on_episode is not None:
                        on_episode(envs[scene], ep)
                    rec = run_episode(envs[scene], agent, ep, on_step=on_step, on_action=on_action)
                    append_record(f, finish_record(rec, method, rules))
                    records.append(rec)
                    sr = np.mean([r["success"] for r in records])
                    bar.set_postfix(scene=scene, SR=f"{sr:.2f}")
                    bar.update(1)
        finally:
            bar.close()
            world.close()
        return records


def open_records(out_dir: Path, end_on_collision: bool, max_steps: int,
                 episode_set: str) -> tuple[Path, list[dict], set[tuple[str, str]], dict]:
    """``out_dir/episodes.jsonl`` cleaned of a torn last line: (path, records, done pairs, the episode rules),
    refusing a file made under other rules."""
    from stereonav.envs.episodes import EPISODE_SETS

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / EPISODES_FILE
    records = read_records(path)
    _rewrite_clean(path, records)  # drops a torn last line before appending
    done = {(r["scene"], r["episode_id"]) for r in records}
    if episode_set not in EPISODE_SETS:
        raise ValueError(f"episode_set must be one of {EPISODE_SETS}, got {episode_set!r}")
    rules = {"end_on_collision": bool(end_on_collision), "max_steps": int(max_steps), "episode_set": episode_set}
    for r in records:  # a resumed file must have been made under the same episode rules
        old = {k: r.get(k, default) for k, default in (("end_on_collision", True), ("max_steps", rules["max_steps"]),
                                                        ("episode_set", "test"))}
        if old != rules:
            from stereonav.errors import StereoNavError

            raise StereoNavError(f"{path} holds episodes run with {old}, not {rules}; use another --out")
    return path, records, done, rules


def open_plan(scenes: list[str], episodes_per_scene: int, out_dir: Path, camera: CameraSpec, end_on_collision: bool,
              max_steps: int, episode_set: str) -> tuple[Path, list[dict], dict, list[tuple[str, Episode]]]:
    """For an evaluation whose workers build their own worlds: :func:`open_records` and the
    :func:`plan_episodes` still to run (on a world opened for it) → (path, records, rules, plan)."""
    from stereonav.geometry.robot import RobotSpec
    from stereonav.sim.world import World

    path, records, done, rules = open_records(out_dir, end_on_collision, max_steps, episode_set)
    world = World(camera, RobotSpec())
    try:
        plan = plan_episodes(scenes, episodes_per_scene, episode_set, world, done)
    finally:
        world.close()
    return path, records, rules, plan


def eval_camera(agent: Agent, method: str, camera: CameraSpec | None,
                resolution: tuple[int, int] | None) -> CameraSpec:
    """What the world renders with (see :func:`evaluate`); an agent built for another camera is refused."""
    if camera is None:
        camera = CameraSpec(*resolution) if resolution is not None else (agent.camera or CameraSpec())
    if agent.camera is not None and agent.camera != camera:
        from stereonav.errors import StereoNavError

        raise StereoNavError(f"the {method} agent was built for camera {agent.camera}, the evaluation renders "
                             f"with {camera}")
    return camera


def plan_episodes(scenes: list[str], episodes_per_scene: int, episode_set: str, world,
                  done: set[tuple[str, str]]) -> list[tuple[str, Episode]]:
    """The (scene, episode) pairs still to run, in order."""
    from stereonav.envs.episodes import episodes_for_scene, validation_episodes_for_scene

    plan: list[tuple[str, Episode]] = []
    for scene in scenes:
        if episode_set == "val":
            eps = validation_episodes_for_scene(scene, episodes_per_scene, world=world)
        else:
            eps = episodes_for_scene(scene, episodes_per_scene, world=world)
        plan.extend((scene, ep) for ep in eps if (scene, ep.episode_id) not in done)
    return plan


def make_eval_env(scene: str, camera: CameraSpec, needs: set[str], end_on_collision: bool, max_steps: int, world):
    """The evaluation's env of ``scene`` on ``world``."""
    from stereonav.envs import PointNavEnv

    return PointNavEnv(scene=scene, camera=camera, with_depth=K.DEPTH in needs, with_voxels=K.VOXELS in needs,
                       end_on_collision=end_on_collision, max_steps=max_steps, world=world)


def finish_record(rec: dict, method: str, rules: dict) -> dict:
    """An episode's record as ``episodes.jsonl`` holds it: with the method, the episode rules and the split."""
    from stereonav.sim.scenes import get_scene

    rec["method"] = method
    rec.update(rules)
    rec["split"] = get_scene(rec["scene"]).split
    return rec


def append_record(f, rec: dict) -> None:
    """Append one record line to the open ``episodes.jsonl`` and fsync it."""
    f.write(json.dumps(rec) + "\n")
    f.flush()
    os.fsync(f.fileno())
