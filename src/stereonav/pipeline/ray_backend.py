"""Ray as the scale-out engine of ``stereonav collect --backend ray`` and ``stereonav eval --backend
ray`` (docs/scale.md): starting or joining Ray, cancelling tasks, and ending a worker whose raylet
is gone. Each pool's own tasks live beside its local pool (:mod:`~stereonav.pipeline.collect`,
:mod:`~stereonav.pipeline.eval_pool`): one episode is one Ray task (``num_cpus=1``) that runs the
local worker's own functions, so the same seeds give the same episodes and records.

Ray is imported only here, and only when ``--backend ray`` is chosen (the ``ray`` extra).
"""

from __future__ import annotations

import os
import threading
import time
from typing import Any

from stereonav.errors import ConfigError

RAY_MISSING = "--backend ray needs Ray: pip install -e .[ray]"
POLL_SECONDS = 0.5
"""How often a driver looks for a stop signal while it waits for its tasks."""
WATCH_SECONDS = 0.2
"""How often a Ray worker checks that its raylet (its parent process) is still alive."""


def import_ray() -> Any:
    """The ``ray`` module, or a clear error naming the extra that installs it."""
    try:
        import ray
    except ImportError as exc:
        raise ConfigError(f"{RAY_MISSING} ({exc})") from None
    return ray


_WATCHING: dict[str, int] = {}


def _watch_raylet(parent_pid: int) -> None:
    """End this Ray worker at once when its raylet is gone (the driver that started the local Ray
    instance was killed): an orphan must not go on writing episodes beside a later ``--resume``.
    The episode in flight stays a ``.tmp`` file, which ``--resume`` removes."""
    while True:
        time.sleep(WATCH_SECONDS)
        if os.getppid() != parent_pid:
            os._exit(1)


def watch_raylet() -> None:
    """Called first in a Ray task: the first time in each worker process, start the thread that ends
    it when its raylet is gone (a Ray worker process is reused across tasks)."""
    if _WATCHING.get("pid") != os.getpid():
        _WATCHING["pid"] = os.getpid()
        threading.Thread(target=_watch_raylet, args=(os.getppid(),), name="raylet-watch", daemon=True).start()


def cancel_all(ray: Any, refs) -> None:
    """Cancel every task of ``refs`` (force: their workers end; a task already finished is no error)."""
    for ref in refs:
        try:
            ray.cancel(ref, force=True)
        except Exception:  # noqa: BLE001, S110 - already finished or gone
            pass


def init_ray(ray: Any, address: str | None, workers: int) -> bool:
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
