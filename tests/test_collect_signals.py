"""A real ``stereonav collect`` killed with SIGTERM or SIGKILL: no process is left behind, nothing
half-written is visible, and ``--resume`` then completes a dataset that validates."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from processes import descendants, kill_group, left_after
from stereonav.datasets.reader import episode_files, temporary_files
from stereonav.datasets.validate import validate_dataset

REPO = Path(__file__).resolve().parents[1]
SCENE = "apartment_0"
EPISODES = 6  # two workers: when the first file lands, at least four episodes are still to come

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")


def _cmd(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "stereonav.cli.main", "collect", "--scenes", SCENE,
            "--episodes-per-scene", str(EPISODES), "--out", str(out), "--workers", "2",
            "--resolution", "64", "48", "--no-progress", *extra]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL, signal.SIGINT], ids=["sigterm", "sigkill", "ctrl-c"])
def test_killed_collect_leaves_no_process_and_resume_completes(tmp_path, sig):
    out = tmp_path / "demos"
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    proc = subprocess.Popen(_cmd(out), cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)  # its own group: a leftover can be cleaned up below
    children: set[int] = set()
    try:
        deadline = time.monotonic() + 180
        while not episode_files(out):  # the workers are up and writing
            assert proc.poll() is None, proc.stdout.read().decode()
            assert time.monotonic() < deadline, "no episode written in 180 s"
            children |= descendants(proc.pid)
            time.sleep(0.05)
        children |= descendants(proc.pid)
        assert len(children) >= 2, "expected the worker processes"
        if sig == signal.SIGINT:
            os.killpg(proc.pid, sig)  # Ctrl-C: the terminal signals the whole foreground group
        else:
            os.kill(proc.pid, sig)  # the main process only, as `kill PID` or the OOM killer would
        proc.wait(timeout=30)
        left = left_after(children)
        assert not left, f"processes left behind 10 s after {sig.name}: {sorted(left)}"
    finally:
        kill_group(proc)
    text = proc.stdout.read().decode()
    if sig != signal.SIGKILL:
        assert proc.returncode == 128 + sig, text
        assert "Traceback" not in text and "Exception ignored" not in text, text
        assert temporary_files(out) == [], "the episodes in flight are dropped, not left half-written"
    partial = validate_dataset(out, allow_partial=True)
    assert partial.ok, [str(p) for p in partial.errors]

    done = subprocess.run(_cmd(out, "--resume"), cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    report = validate_dataset(out)
    assert report.ok and report.episodes == EPISODES, [str(p) for p in report.errors]
    assert temporary_files(out) == []
