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


def run_ray(out: Path, config, tasks: list[tuple[str, int]], workers: int, address: str | None,
            show_progress: bool, result, on_episode) -> None:
    """Run ``tasks`` as Ray tasks; fills ``result`` as the local pool does.

    ``address`` None starts a local Ray instance with ``workers`` CPUs (shut down at the end);
    ``auto`` or ``HOST:PORT`` connects to a running cluster (left running).
    """
    from tqdm import tqdm

    ray = import_ray()
    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address is None:
            kwargs["num_cpus"] = workers
        else:
            kwargs["address"] = address
        ray.init(**kwargs)
        started = True
    task = ray.remote(num_cpus=1, max_retries=0)(ray_episode)
    bar = tqdm(total=len(tasks), unit="ep", desc="collect (ray)", disable=not show_progress, file=sys.stderr,
               dynamic_ncols=True, smoothing=0.1)
    t0 = time.perf_counter()
    cfg = config.to_dict()
    refs: dict[Any, tuple[str, int]] = {}
    try:
        refs = {task.remote(str(out), cfg, scene, i): (scene, i) for scene, i in tasks}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1, timeout=POLL_SECONDS)
            for ref in done:
                try:
                    res = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - a worker died (killed, out of memory): --resume retries
                    scene, i = refs[ref]
                    res = {"key": S.episode_key(scene, S.episode_id(i)), "error": f"the Ray task died: {exc}",
                           "traceback": ""}
                result.stepped_frames += res.get("stepped", 0)
                if "error" in res:
                    result.failures.append(f"{res['key']}: {res['error']}")
                    print(f"collect: episode {res['key']} failed:\n{res['traceback']}", file=sys.stderr)
                else:
                    result.written += 1
                    result.frames += res["frames"]
                    if "success" in res:  # a DAgger rollout
                        result.rollout_successes = (result.rollout_successes or 0) + int(res["success"])
                    if on_episode is not None:
                        on_episode(res)
                bar.update(1)
                elapsed = time.perf_counter() - t0
                if elapsed > 1.0:
                    bar.set_postfix_str(f"{result.stepped_frames / elapsed:.1f} frames/s, {result.frames} frames kept")
    except BaseException:
        for ref in refs:  # Ctrl-C: end the tasks in flight (each leaves at most a .tmp file)
            try:
                ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001, S110 - already finished or gone
                pass
        raise
    finally:
        bar.close()
        if started:
            ray.shutdown()
