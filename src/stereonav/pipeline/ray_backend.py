"""Ray as the scale-out engine of ``stereonav collect --backend ray`` (docs/scale.md).

One episode is one Ray task (``num_cpus=1``). The task runs the local backend's own functions
(:func:`~stereonav.pipeline.collect.collect_episode` on the worker's ``World`` from
``_worker_env``), so the same seeds give byte-for-byte the same episodes, and it writes the
episode file itself through :class:`~stereonav.datasets.writer.EpisodeWriter` (a temporary file,
renamed once the episode is whole). The output directory must therefore be on a filesystem every
Ray node shares; a task killed mid-episode leaves at most a ``.tmp`` file, which ``--resume``
removes. The driver only schedules, counts and writes ``meta.json`` / ``split.json``.

Ray is imported only here, and only when ``--backend ray`` is chosen (the ``ray`` extra).
"""

from __future__ import annotations

import os
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any

from stereonav.datasets import schema as S
from stereonav.errors import ConfigError

RAY_MISSING = "--backend ray needs Ray: pip install -e .[ray]"
POLL_SECONDS = 0.5
WATCH_SECONDS = 0.2
"""How often a Ray worker checks that its raylet (its parent process) is still alive."""


def import_ray() -> Any:
    """The ``ray`` module, or a clear error naming the extra that installs it."""
    try:
        import ray
    except ImportError as exc:
        raise ConfigError(f"{RAY_MISSING} ({exc})") from None
    return ray


class _FrameCounter:
    """Stands in for the local backend's progress queue inside a Ray task: counts recorded frames."""

    def __init__(self) -> None:
        self.frames = 0

    def put(self, n: int) -> None:
        self.frames += n


_WATCHING: dict[str, int] = {}


def _watch_raylet(parent_pid: int) -> None:
    """End this Ray worker at once when its raylet is gone (the driver that started the local Ray
    instance was killed): an orphan must not go on writing episodes beside a later ``--resume``.
    The episode in flight stays a ``.tmp`` file, which ``--resume`` removes."""
    while True:
        time.sleep(WATCH_SECONDS)
        if os.getppid() != parent_pid:
            os._exit(1)


def ray_episode(out: str, config: dict, scene: str, index: int) -> dict:
    """One Ray task: collect and write episode ``index`` of ``scene`` (the local worker's code).

    A Ray worker process is reused across tasks, so its ``World`` (and GL context) is built once
    per worker and collection, as a local pool worker's is.
    """
    from stereonav.pipeline import collect as C

    if _WATCHING.get("pid") != os.getpid():
        _WATCHING["pid"] = os.getpid()
        threading.Thread(target=_watch_raylet, args=(os.getppid(),), name="raylet-watch", daemon=True).start()
    if C._WORKER.get("out") != Path(out) or C._WORKER.get("config") != config:
        C._init_worker(out, config, None)
    counter = _FrameCounter()
    C._WORKER["queue"] = counter
    try:
        res = C.collect_episode(scene, index)
    except Exception as exc:  # noqa: BLE001 - reported to the driver with the episode it concerns
        res = {"key": S.episode_key(scene, S.episode_id(index)), "error": f"{exc}", "traceback": traceback.format_exc()}
    res["stepped"] = counter.frames
    return res


def _cancel_all(ray: Any, refs) -> None:
    """Cancel every task of ``refs`` (force: their workers end; a task already finished is no error)."""
    for ref in refs:
        try:
            ray.cancel(ref, force=True)
        except Exception:  # noqa: BLE001, S110 - already finished or gone
            pass


def _init_ray(ray: Any, address: str | None, workers: int) -> bool:
    """Start (``address`` None: a local instance of ``workers`` CPUs) or join Ray, unless it already runs
    in this process; True when this call did (the caller then shuts it down)."""
    if ray.is_initialized():
        return False
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
    if address is None:
        kwargs["num_cpus"] = workers
    else:
        kwargs["address"] = address
    ray.init(**kwargs)
    return True


def run_ray(out: Path, config, tasks: list[tuple[str, int]], workers: int, address: str | None,
            show_progress: bool, result, on_episode) -> None:
    """Run ``tasks`` as Ray tasks; fills ``result`` as the local pool does.

    ``address`` None starts a local Ray instance with ``workers`` CPUs (shut down at the end);
    ``auto`` or ``HOST:PORT`` connects to a running cluster (left running).
    """
    from tqdm import tqdm

    from stereonav.pipeline import collect as C

    ray = import_ray()
    t_init = time.perf_counter()
    started = _init_ray(ray, address, workers)
    # start-up: Ray's own start (a task reports its frames only at its end, so the workers' start-up
    # is not separated from their episodes)
    result.startup_seconds = time.perf_counter() - t_init
    task = ray.remote(num_cpus=1, max_retries=0)(ray_episode)
    bar = tqdm(total=len(tasks), unit="ep", desc="collect (ray)", disable=not show_progress, file=sys.stderr,
               dynamic_ncols=True, smoothing=0.1)
    t0 = time.perf_counter()
    cfg = config.to_dict()
    refs: dict[Any, tuple[str, int]] = {}
    with C.stop_signals() as stop:
        try:
            refs = {task.remote(str(out), cfg, scene, i): (scene, i) for scene, i in tasks}
            pending = list(refs)
            while pending:
                if stop:  # SIGINT / SIGTERM: as the local backend, stop here (the tasks in flight are ended)
                    raise C.CollectInterrupted(stop[0])
                done, pending = ray.wait(pending, num_returns=1, timeout=POLL_SECONDS)
                for ref in done:
                    try:
                        res = ray.get(ref)
                    except Exception as exc:  # noqa: BLE001 - a worker died (killed, out of memory): --resume retries
                        scene, i = refs[ref]
                        res = {"key": S.episode_key(scene, S.episode_id(i)), "error": f"the Ray task died: {exc}",
                               "traceback": ""}
                    result.stepped_frames += res.get("stepped", 0)
                    C.count_episode(result, res, on_episode)
                    bar.update(1)
                    elapsed = time.perf_counter() - t0
                    if elapsed > 1.0:
                        bar.set_postfix_str(f"{result.stepped_frames / elapsed:.1f} frames/s, {result.frames} frames kept")
        except BaseException:
            _cancel_all(ray, refs)  # Ctrl-C: end the tasks in flight (each leaves at most a .tmp file)
            raise
        finally:
            bar.close()
            if started:
                ray.shutdown()


# -- evaluation: one episode a task, records appended by the driver in order ---------------------
def evaluate_ray(agent_args: dict, method: str, scenes: list[str], episodes_per_scene: int, out_dir: Path,
                 camera, workers: int = 2, address: str | None = None, progress: bool = True,
                 end_on_collision: bool = True, max_steps: int = 500, episode_set: str = "test") -> list[dict]:
    """:func:`~stereonav.evaluation.runner.evaluate` with one Ray task per episode: the same plan, episodes
    and records (``episodes.jsonl`` appended by the driver in the plan's order, so it resumes the same way)."""
    from tqdm import tqdm

    from stereonav.evaluation.runner import append_record, exclusive_records, finish_record, open_plan
    from stereonav.pipeline.eval_pool import eval_episode_task

    ray = import_ray()
    with exclusive_records(out_dir):
        path, records, rules, plan = open_plan(scenes, episodes_per_scene, out_dir, camera, end_on_collision, max_steps,
                                               episode_set)
        if not plan:
            return records
        started = _init_ray(ray, address, workers)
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
            _cancel_all(ray, refs)
            raise
        finally:
            bar.close()
            if started:
                ray.shutdown()
        return records
