"""``stereonav eval --workers K``: the records of a one-process run, resumed the same way, and no
worker left behind when the evaluation is killed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from processes import descendants, kill_group, left_after
from stereonav.cli.main import main
from stereonav.evaluation.runner import EPISODES_FILE, read_records

REPO = Path(__file__).resolve().parents[1]
PLANNER = ["eval", "--method", "planner", "--perception", "gt", "--scenes", "apartment_5", "cafe_0",
           "--resolution", "96", "54", "--no-progress"]
EVAL = [*PLANNER, "--max-steps", "40", "--json"]


def _records(out: Path) -> dict[tuple[str, str], dict]:
    recs = read_records(out / EPISODES_FILE)
    for r in recs:
        r.pop("wall_time")
    return {(r["scene"], r["episode_id"]): r for r in recs}


def test_two_workers_resume_to_the_records_of_one_process(tmp_path):
    assert main([*EVAL, "--episodes-per-scene", "2", "--out", str(tmp_path / "one")]) == 0
    # half of it in this process, then the rest resumed by two workers
    assert main([*EVAL, "--episodes-per-scene", "1", "--out", str(tmp_path / "pool")]) == 0
    assert main([*EVAL, "--episodes-per-scene", "2", "--out", str(tmp_path / "pool"), "--workers", "2"]) == 0
    one, pool = _records(tmp_path / "one"), _records(tmp_path / "pool")
    assert len(one) == 4 and one == pool
    # the workers' records are appended in the plan's order, after the resumed ones
    lines = [json.loads(x) for x in (tmp_path / "pool" / EPISODES_FILE).read_text().splitlines()]
    assert [(r["scene"], r["episode_id"]) for r in lines] == [
        ("apartment_5", "000"), ("cafe_0", "000"), ("apartment_5", "001"), ("cafe_0", "001")]
    summaries = [json.loads((tmp_path / d / "summary.json").read_text()) for d in ("one", "pool")]
    strip = [{k: v for k, v in s.items() if "time" not in k} for s in summaries]
    assert strip[0] == strip[1]


def test_the_folder_stays_held_while_the_workers_records_are_appended(tmp_path, monkeypatch):
    import stereonav.evaluation.runner as runner
    from stereonav.errors import StereoNavError

    out = tmp_path / "pool"
    append, held = runner.append_record, []

    def append_while_checking(f, rec):
        with pytest.raises(StereoNavError, match="another process is evaluating into"):
            with runner.exclusive_records(out):
                pass
        held.append(rec["scene"])
        append(f, rec)

    monkeypatch.setattr(runner, "append_record", append_while_checking)
    assert main([*EVAL, "--episodes-per-scene", "1", "--out", str(out), "--workers", "2"]) == 0
    assert held == ["apartment_5", "cafe_0"]


def test_rerun_with_workers_is_refused(tmp_path, capsys):
    rc = main([*EVAL, "--episodes-per-scene", "1", "--out", str(tmp_path / "ev"), "--workers", "2",
               "--rerun", str(tmp_path / "x.rrd")])
    assert rc == 2 and "one worker" in capsys.readouterr().err
    assert not (tmp_path / "ev").exists()


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_killed_evaluation_leaves_no_worker(tmp_path):
    out = tmp_path / "ev"
    cmd = [sys.executable, "-m", "stereonav.cli.main", *PLANNER, "--max-steps", "150", "--episodes-per-scene", "6",
           "--workers", "2", "--out", str(out)]
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    workers: set[int] = set()
    try:
        deadline = time.monotonic() + 180
        while not read_records(out / EPISODES_FILE):  # the workers are up and their first record is in
            assert proc.poll() is None, proc.stdout.read().decode()
            assert time.monotonic() < deadline, "no record written in 180 s"
            workers |= descendants(proc.pid)
            time.sleep(0.05)
        workers |= descendants(proc.pid)
        assert len(workers) >= 2, "expected the worker processes"
        os.kill(proc.pid, signal.SIGKILL)  # the parent only, as the OOM killer would
        proc.wait(timeout=30)
        left = left_after(workers)
        assert not left, f"workers left behind 10 s after SIGKILL: {sorted(left)}"
    finally:
        kill_group(proc)
    written = read_records(out / EPISODES_FILE)
    assert 1 <= len(written) < 12 and all(line.endswith("\n") for line in
                                          (out / EPISODES_FILE).read_text().splitlines(keepends=True))


def test_a_worker_runs_opencv_and_torch_on_one_thread_each():
    # K workers on K cores: each worker's own thread pools would oversubscribe them (SGBM runs in every worker).
    probe = ("import os, cv2, torch; cv2.setNumThreads(4); torch.set_num_threads(4); "
             "from stereonav.pipeline.eval_pool import _init_eval_worker; _init_eval_worker(os.getppid()); "
             "print(cv2.getNumThreads(), torch.get_num_threads())")
    out = subprocess.run([sys.executable, "-c", probe], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["1", "1"]
