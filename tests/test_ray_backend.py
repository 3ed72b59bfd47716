"""``collect --backend ray``: the same episodes as the local pool, and a kill mid-run → --resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")

import h5py  # noqa: E402

from stereonav.datasets import schema as S  # noqa: E402
from stereonav.datasets.reader import episode_files, scan_episodes, temporary_files  # noqa: E402
from stereonav.datasets.validate import validate_dataset  # noqa: E402
from stereonav.pipeline.collect import CollectConfig, collect  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SMOKE = dict(scenes=("apartment_0",), episodes_per_scene=2, resolution=(96, 54), max_steps=150, modality=S.GRID)


def _contents(path: Path) -> tuple[dict, dict]:
    """Every dataset's array and every attribute of one episode file."""
    arrays: dict = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: arrays.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
        attrs = {k: f.attrs[k] for k in f.attrs}
    return arrays, attrs


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b))
    return bool(a == b)


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray instance of 2 CPUs for the equivalence tests (started here, so collect leaves it running)."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_tasks_write_the_episodes_the_local_pool_writes(tmp_path, local_ray):
    config = CollectConfig(**SMOKE)
    local = collect(tmp_path / "local", config, workers=2, progress=False)
    remote = collect(tmp_path / "ray", config, workers=2, progress=False, backend="ray")
    assert ray.is_initialized()  # not shut down: collect did not start it
    assert local.written == remote.written == 2 and local.frames == remote.frames
    names = sorted(p.name for p in episode_files(tmp_path / "local"))
    assert names == sorted(p.name for p in episode_files(tmp_path / "ray"))
    for name in names:
        (la, lt), (ra, rt) = (_contents(tmp_path / d / S.EPISODES_DIR / name) for d in ("local", "ray"))
        assert la.keys() == ra.keys() and all(np.array_equal(la[k], ra[k]) for k in la), name
        assert lt.keys() == rt.keys() and all(_same(lt[k], rt[k]) for k in lt), name
    meta = [json.loads((tmp_path / d / S.META_FILE).read_text())["config"] for d in ("local", "ray")]
    assert meta[0] == meta[1]


def test_backend_ray_refuses_a_bad_backend_name(tmp_path):
    from stereonav.errors import ConfigError

    with pytest.raises(ConfigError, match="--backend"):
        collect(tmp_path / "x", CollectConfig(**SMOKE), backend="dask")


def _cmd(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "stereonav.cli.main", "collect", "--scenes", "apartment_0", "--episodes-per-scene",
            "4", "--out", str(out), "--workers", "2", "--resolution", "96", "54", "--max-steps", "150",
            "--modality", "grid", "--no-progress", *extra]


def test_killed_ray_collection_resumes_to_whole_unique_episodes(tmp_path):
    out = tmp_path / "demos"
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"),
               PYTHONPATH=os.pathsep.join(p for p in (str(REPO / "src"), os.environ.get("PYTHONPATH")) if p))
    # own session: SIGKILL reaches the driver and the Ray instance it started (raylet, workers) at once
    proc = subprocess.Popen(_cmd(out, "--backend", "ray"), cwd=REPO, env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 120
        while not episode_files(out):
            assert proc.poll() is None, proc.stdout.read().decode()
            assert time.monotonic() < deadline, "no episode written in 120 s"
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    time.sleep(2.0)  # the Ray workers notice their raylet is gone and end (each within 0.2 s)
    killed_with = {p.name for p in episode_files(out)}
    assert 1 <= len(killed_with) < 4, "the kill came too late to interrupt the collection"
    partial = validate_dataset(out, allow_partial=True)
    assert partial.ok, [str(p) for p in partial.errors]

    tmp_left = temporary_files(out)
    done = subprocess.run(_cmd(out, "--resume", "--backend", "ray"), cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    assert f"{len(killed_with)} already there" in done.stdout  # no orphaned worker wrote on after the kill
    if tmp_left:
        assert f"{len(tmp_left)} unfinished removed" in done.stdout
    assert temporary_files(out) == []
    report = validate_dataset(out)
    assert report.ok, [str(p) for p in report.errors]
    keys = [e.key for e in scan_episodes(out)]
    assert len(keys) == len(set(keys)) == 4 and set(keys) == {f"apartment_0/{S.episode_id(i)}" for i in range(4)}
    assert killed_with <= {p.name for p in episode_files(out)}


def test_eval_backend_ray_gives_the_records_of_the_local_run(tmp_path, local_ray):
    from stereonav.cli.main import main

    args = ["eval", "--method", "planner", "--perception", "gt", "--scenes", "apartment_5", "--episodes-per-scene", "2",
            "--max-steps", "40", "--resolution", "96", "54", "--no-progress", "--json"]
    assert main([*args, "--out", str(tmp_path / "local")]) == 0
    assert main([*args, "--out", str(tmp_path / "ray"), "--backend", "ray"]) == 0
    runs = [[json.loads(line) for line in (tmp_path / d / "episodes.jsonl").read_text().splitlines()]
            for d in ("local", "ray")]
    assert [r["episode_id"] for r in runs[0]] == [r["episode_id"] for r in runs[1]] and len(runs[0]) == 2
    for a, b in zip(*runs):
        a.pop("wall_time"), b.pop("wall_time")
        assert a == b
    summaries = [json.loads((tmp_path / d / "summary.json").read_text()) for d in ("local", "ray")]
    for s in summaries:
        s.pop("wall_time", None)
        s.get("aggregate", {}).pop("wall_time", None)
    assert {k: v for k, v in summaries[0].items() if "time" not in k} == \
        {k: v for k, v in summaries[1].items() if "time" not in k}


def test_missing_ray_is_one_clear_error(monkeypatch, tmp_path):
    from stereonav.errors import ConfigError

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(ConfigError, match=r"pip install -e \.\[ray\]"):
        collect(tmp_path / "x", CollectConfig(**SMOKE), backend="ray")
    assert not (tmp_path / "x").exists()  # nothing written
