"""collect → train a few steps → eval → report, at smoke size, through the real command line."""

import json
import math
import os
import subprocess
import sys

import pytest

RUNS = ["snn", "gt-grid", "sgbm"]


@pytest.mark.slow
def test_smoke_reproduction(tmp_path):
    out = tmp_path / "repro"
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    cmd = [sys.executable, "-m", "stereonav.cli.main", "reproduce", "--preset", "smoke", "--out", str(out),
           "--only", *RUNS, "--skip-cost", "--no-progress", "--seeds", "0", "1", "--eval-workers", "2"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    assert proc.returncode == 0, proc.stderr[-4000:]

    report = out / "report"
    for name in ("report.md", "results_table.md", "results_table.tex", "bars.png", "summary.json"):
        assert (report / name).is_file(), name
    summary = json.loads((report / "summary.json").read_text())
    assert summary["checks"] == {"ok": True, "problems": []}  # SR, SPL in [0, 1], NE >= 0, SPL <= SR
    for method in ("snn", "gt-grid", "sgbm"):
        recs = [json.loads(line) for line in (out / "eval" / method / "episodes.jsonl").read_text().splitlines()]
        assert len(recs) == 13  # one fixed episode in each of the 13 scenes
        for r in recs:
            assert 0.0 <= r["spl"] <= 1.0 and r["navigation_error"] >= 0.0
            assert r["spl"] <= float(r["success"]) + 1e-9
            assert math.isfinite(r["path_length"])
        # the run's summary, as `stereonav eval` writes one, from the same records
        run_summary = json.loads((out / "eval" / method / "summary.json").read_text())
        assert run_summary["method"] == method and run_summary["episode_set"] == "test"
        assert run_summary["all"]["SR"]["n"] == 13
        assert math.isclose(run_summary["all"]["SR"]["mean"], sum(r["success"] for r in recs) / 13)

    # the report keeps every finished run's small files, so it holds what its tables came from
    for run in ("snn", "gt-grid", "gt-grid-seed1", "sgbm"):
        kept = report / "runs" / run
        assert (kept / "episodes.jsonl").read_bytes() == (out / "eval" / run / "episodes.jsonl").read_bytes()
        assert (kept / "summary.json").read_bytes() == (out / "eval" / run / "summary.json").read_bytes()
        assert json.loads((kept / "config.json").read_text()) == json.loads((out / "train" / run / "config.json").read_text())
        assert (kept / "metrics.jsonl").read_text().strip()

    # --seeds 0 1: the cheap runs again with seed 1, and their spread over seeds
    assert (out / "eval" / "gt-grid-seed1" / "episodes.jsonl").is_file() and not (out / "eval" / "snn-seed1").exists()
    seeds = json.loads((report / "seeds.json").read_text())
    assert sorted(r["run"] for r in seeds) == ["gt-grid", "sgbm"]
    assert all([e["seed"] for e in r["seeds"]] == [0, 1] and r["all"]["sd"] is not None for r in seeds)

    # a second invocation finds every stage done and only rewrites the report
    proc2 = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert proc2.returncode == 0, proc2.stderr[-4000:]
    assert "stage 1/" in proc2.stderr and "done already" in proc2.stderr
