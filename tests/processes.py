"""Processes seen through /proc: what a test checks is left running after it stopped a command."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path


def process_stat(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of a live process, None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()
    return fields[0], int(fields[1])


def descendants(root: int) -> set[int]:
    parents: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and (st := process_stat(int(d.name))) is not None:
            parents[int(d.name)] = st[1]
    found, frontier = set(), {root}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - found
        found |= frontier
    return found


def alive(pids: set[int]) -> set[int]:
    return {p for p in pids if (st := process_stat(p)) is not None and st[0] not in ("Z", "X")}


def left_after(pids: set[int], seconds: float = 10.0) -> set[int]:
    """The processes of ``pids`` still alive once they have had ``seconds`` to end."""
    deadline = time.monotonic() + seconds
    while alive(pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return alive(pids)


def kill_group(proc: subprocess.Popen) -> None:
    """End ``proc`` and everything of its process group (started with ``start_new_session``)."""
    if proc.poll() is None:
        proc.kill()
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
