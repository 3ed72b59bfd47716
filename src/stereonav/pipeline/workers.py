"""Worker processes that stop cleanly: what the collection's and the evaluation's local pools share.

The parent alone decides on Ctrl-C: while it schedules, SIGINT and SIGTERM only record themselves
(:func:`stop_signals`), and its loop then ends the pool (:func:`guarded_pool`, :func:`stop_pool`).
A worker (:func:`guard_worker`, called first in it) ignores SIGINT, drops the task in flight on
SIGTERM (:func:`run_stoppable`: an episode being written unwinds, and its writer deletes the
temporary file), and ends itself when its parent is gone, so a killed parent leaves no orphan
writing beside a later ``--resume``.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any, NoReturn, TypeVar

T = TypeVar("T")

PARENT_POLL_SECONDS = 0.5
"""How often a worker checks that the process that started it is still alive."""
STOP_GRACE_SECONDS = 5.0
"""After SIGTERM, how long a worker may take to drop its task before it is ended outright."""

_GUARD: dict[str, Any] = {"busy": False, "stopping": False}


class WorkerStop(BaseException):
    """Raised inside a worker's task by SIGTERM; not an ``Exception``, so no task code catches it."""


class StopSignalled(KeyboardInterrupt):
    """A pool's parent stopped by the signal ``signum`` (Ctrl-C or SIGTERM; :func:`stop_signals`)."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum = int(signum)


# -- in a worker -----------------------------------------------------------------------------------
def exit_worker() -> NoReturn:
    os._exit(128 + signal.SIGTERM)  # no interpreter teardown: nothing of the worker is worth flushing


def _on_worker_sigterm(signum, frame) -> None:
    if _GUARD["stopping"]:
        return
    _GUARD["stopping"] = True
    # a last resort in case the main thread never gets back to Python (stuck in a C call)
    threading.Timer(STOP_GRACE_SECONDS, exit_worker).start()
    if _GUARD["busy"]:
        raise WorkerStop
    exit_worker()


def _quiet_stop_in_finaliser(unraisable) -> None:
    # SIGTERM's WorkerStop can land inside a finaliser (a weakref callback, a __del__), where Python
    # prints "Exception ignored" and goes on; the task then raises it again at its next check (an
    # episode's next frame), and the grace timer ends a worker stuck elsewhere (a leftover temporary
    # episode file is removed by --resume, as after SIGKILL). Anything else is reported.
    if isinstance(unraisable.exc_value, WorkerStop):
        return
    sys.__unraisablehook__(unraisable)


def _watch_parent(parent_pid: int) -> None:
    """Stop this worker once its parent is gone (SIGKILL leaves workers re-parented to init)."""
    while True:
        time.sleep(PARENT_POLL_SECONDS)
        if os.getppid() != parent_pid:
            os.kill(os.getpid(), signal.SIGTERM)
            return


def guard_worker(parent_pid: int) -> None:
    """Called first in a worker process: the parent alone decides on Ctrl-C, SIGTERM drops the
    task in flight, and a worker whose parent died stops by itself."""
    # Ctrl-C reaches the whole process group; the parent stops the workers itself, so a worker
    # never dies on SIGINT mid-teardown (the stray "Exception ignored ... KeyboardInterrupt").
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_worker_sigterm)
    sys.unraisablehook = _quiet_stop_in_finaliser
    if os.getppid() != parent_pid:  # the parent died before we got here
        exit_worker()
    threading.Thread(target=_watch_parent, args=(parent_pid,), name="parent-watch", daemon=True).start()


def raise_if_stopped() -> None:
    """For a task's loop: raise :class:`WorkerStop` if SIGTERM came and its raise was swallowed by a
    finaliser (``_quiet_stop_in_finaliser``)."""
    if _GUARD["stopping"]:
        raise WorkerStop


def run_stoppable(task: Callable[..., T], *args: Any) -> T:
    """``task(*args)`` as a task SIGTERM may interrupt: it unwinds (``finally`` clauses and context
    managers run), then the worker exits. Outside such a task SIGTERM exits at once."""
    _GUARD["busy"] = True
    try:
        return task(*args)
    except WorkerStop:
        exit_worker()
    finally:
        _GUARD["busy"] = False


# -- in the parent ---------------------------------------------------------------------------------
@contextmanager
def stop_signals() -> Iterator[list[int]]:
    """While scheduling, SIGINT and SIGTERM only record themselves; the loop then stops the pool.

    A KeyboardInterrupt raised wherever the parent happens to be (inside a weakref callback of
    multiprocessing, say) cannot be cleaned up after; a flag checked by the loop can.
    """
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():  # signals reach the main thread only
        yield received
        return

    def record(signum, frame) -> None:
        received.append(signum)

    old = {s: signal.signal(s, record) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield received
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


@contextmanager
def guarded_pool(workers: int, ctx, initializer: Callable[..., None], initargs: tuple) -> Iterator[ProcessPoolExecutor]:
    """A process pool that is shut down when the block ends, and stopped at once (:func:`stop_pool`)
    when it raises (Ctrl-C, SIGTERM, a worker's error). ``initializer`` should call
    :func:`guard_worker` first."""
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=initializer, initargs=initargs)
    try:
        yield pool
    except BaseException:
        stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """End the workers now: each drops its task in flight (SIGTERM), stragglers are killed."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    deadline = time.monotonic() + STOP_GRACE_SECONDS + 1.0
    for proc in procs:
        proc.join(max(0.0, deadline - time.monotonic()))
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)
    if manager is not None:
        manager.join(2.0)
