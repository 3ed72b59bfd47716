"""``stereonav eval --workers K``: the evaluation's episodes over K local worker processes.

The plan, the episodes and the records are those of
:func:`~stereonav.evaluation.runner.evaluate`: each worker builds the agent once, from
:func:`~stereonav.pipeline.agents.make_agent`'s arguments, and runs whole episodes with one torch
thread; this process appends their records to ``episodes.jsonl`` in the plan's order. So the file,
its summary and its resuming are a one-process run's, only sooner on a machine with K cores
(docs/scale.md). The episodes are independent: every one resets the world and the agent.

The workers are guarded as the collection's are (:mod:`~stereonav.pipeline.workers`): Ctrl-C or
SIGTERM here ends them, and a worker whose parent died ends itself. The episodes in flight at that
moment are dropped and run again on resume. ``stereonav eval --backend ray`` runs the same
episodes as Ray tasks (:func:`evaluate_ray`).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import TimeoutError as FutureTimeout
from pathlib import Path
from typing import Any

from stereonav.pipeline import workers as W

POLL_SECONDS = 0.5
"""How often the parent looks for a stop signal while it waits for the next record."""

_WORKER: dict[str, Any] = {}


class EvaluationInterrupted(W.StopSignalled):
    """Evaluation stopped by Ctrl-C or SIGTERM: the records written stay, the episodes in flight are dropped."""


def eval_episode_task(agent_args: dict, camera: dict, end_on_collision: bool, max_steps: int, scene: str,
                      episode) -> dict:
    """One episode in a worker (of this pool or of Ray): :func:`~stereonav.evaluation.runner.run_episode`
    with the agent ``make_agent(**agent_args)`` on a world of ``camera``, both built once per worker."""
    from stereonav.evaluation.runner import make_eval_env, run_episode
    from stereonav.geometry.camera import CameraSpec
    from stereonav.geometry.robot import RobotSpec
    from stereonav.pipeline.agents import make_agent
    from stereonav.sim.world import World

    os.environ.setdefault("MUJOCO_GL", "egl")
    key = (repr(sorted(agent_args.items())), repr(camera), end_on_collision, max_steps)
    if _WORKER.get("key") != key:
        if _WORKER.get("world") is not None:
            _WORKER["world"].close()
        spec = CameraSpec.from_dict(camera)
        _WORKER.clear()
        _WORKER.update(key=key, agent=make_agent(**agent_args), world=World(spec, RobotSpec()), envs={}, camera=spec)
    envs = _WORKER["envs"]
    if scene not in envs:
        envs[scene] = make_eval_env(scene, _WORKER["camera"], set(_WORKER["agent"].needs), end_on_collision,
                                    max_steps, _WORKER["world"])
    return run_episode(envs[scene], _WORKER["agent"], episode)


def _init_eval_worker(parent_pid: int) -> None:
    W.guard_worker(parent_pid)
    import torch

    torch.set_num_threads(1)  # K workers already fill K cores
    import cv2

    # SGBM guides and baselines run OpenCV in every worker; its own pool would put 2K threads on K cores.
    # StereoSGBM's disparities do not depend on the thread count, so this changes speed only.
    cv2.setNumThreads(1)


def evaluate_pool(agent_args: dict, method: str, scenes: list[str], episodes_per_scene: int, out_dir: Path,
                  camera, workers: int = 2, progress: bool = True, end_on_collision: bool = True,
                  max_steps: int = 500, episode_set: str = "test") -> list[dict]:
    """:func:`~stereonav.evaluation.runner.evaluate` over ``workers`` processes; returns all records (old and new)."""
    from tqdm import tqdm

    from stereonav.evaluation.runner import append_record, exclusive_records, finish_record, open_plan

    with exclusive_records(out_dir):
        path, records, rules, plan = open_plan(scenes, episodes_per_scene, out_dir, camera, end_on_collision, max_steps,
                                               episode_set)
        if not plan:
            return records
        cam = camera.to_dict()
        bar = tqdm(total=len(plan), desc=f"eval {method} ({workers} workers)", unit="ep", disable=not progress,
                   dynamic_ncols=True)
        with W.stop_signals() as stop, W.guarded_pool(min(workers, len(plan)), mp.get_context("spawn"), _init_eval_worker,
                                                  (os.getpid(),)) as pool:
            try:
                futures = [pool.submit(eval_episode_task, agent_args, cam, end_on_collision, max_steps, scene, ep)
                           for scene, ep in plan]
                with open(path, "a") as f:
                    for fut in futures:  # in the plan's order: a record is appended once those before it are
                        while True:
                            if stop:
                                raise EvaluationInterrupted(stop[0])
                            try:
                                rec = fut.result(timeout=POLL_SECONDS)
                                break
                            except FutureTimeout:
                                continue
                        append_record(f, finish_record(rec, method, rules))
                        records.append(rec)
                        bar.set_postfix(scene=rec["scene"], SR=f"{sum(r['success'] for r in records) / len(records):.2f}")
                        bar.update(1)
            finally:
                bar.close()
        return records


# -- the Ray backend: one episode a task, records appended by the driver in order ------------------
def evaluate_ray(agent_args: dict, method: str, scenes: list[str], episodes_per_scene: int, out_dir: Path,
                 camera, workers: int = 2, address: str | None = None, progress: bool = True,
                 end_on_collision: bool = True, max_steps: int = 500, episode_set: str = "test") -> list[dict]:
    """:func:`~stereonav.evaluation.runner.evaluate` with one Ray task per episode: the same plan, episodes
    and records (``episodes.jsonl`` appended by the driver in the plan's order, so it resumes the same way)."""
    from tqdm import tqdm

    from stereonav.evaluation.runner import append_record, exclusive_records, finish_record, open_plan
    from stereonav.pipeline import ray_backend as R

    ray = R.import_ray()
    with exclusive_records(out_dir):
        path, records, rules, plan = open_plan(scenes, episodes_per_scene, out_dir, camera, end_on_collision, max_steps,
                                               episode_set)
        if not plan:
            return records
        started = R.init_ray(ray, address, workers)
        task = ray.remote(num_cpus=1, max_retries=0)(eval_episode_task)
        bar = tqdm(total=len(plan), desc=f"eval {method} (ray)", unit="ep", disable=not progress, dynamic_ncols=True)
        refs: list[Any] = []
        try:
            cam = camera.to_dict()
            refs = [task.remote(agent_args, cam, end_on_collision, max_steps, scene, ep) for scene, ep in plan]
            with open(path, "a") as f:
                for ref in refs:  # in the plan's order: a record is appended once those before it are
                    rec = finish_record(ray.get(ref), method, rules)
                    append_record(f, rec)
                    records.append(rec)
                    bar.update(1)
        except BaseException:
            R.cancel_all(ray, refs)
            raise
        finally:
            bar.close()
            if started:
                ray.shutdown()
        return records
