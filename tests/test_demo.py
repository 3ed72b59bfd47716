"""``stereonav demo``: the GIF's frame delay, why each episode ended, the voxel panel, a quick first line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from stereonav.cli.demo import _voxel_top_view, episode_outcome, write_gif

REPO = Path(__file__).resolve().parents[1]


def _gif_delays_ms(path: Path) -> list[int]:
    with Image.open(path) as im:
        out = []
        for i in range(im.n_frames):
            im.seek(i)
            out.append(int(im.info["duration"]))
    return out


def test_gif_frame_delays_are_written_in_milliseconds(tmp_path):
    frames = [np.full((8, 8, 3), v, np.uint8) for v in (0, 120, 250)]
    write_gif(tmp_path / "a.gif", frames, [0.6, 0.6, 2.0])
    assert _gif_delays_ms(tmp_path / "a.gif") == [600, 600, 2000]


def test_episode_outcome_names_the_reason_and_step():
    assert episode_outcome({"success": True, "steps": 41, "collisions": 0}, 300) == "success at step 41"
    assert episode_outcome({"success": False, "steps": 17, "collisions": 1}, 300) == "collision at step 17"
    assert episode_outcome({"success": False, "steps": 300, "collisions": 0}, 300) == "step limit (300 steps)"


def test_voxel_panel_shows_robot_fov_and_scale():
    size = 188
    empty = _voxel_top_view(np.zeros((64, 64, 64), np.float32), size)
    assert empty.shape == (size, size, 3)
    robot = empty[size - 6, size // 2]
    assert robot[1] > 120 and robot[0] < 80 and robot[2] < 80, "the robot (green) at the bottom centre"
    # the field of view's edges (blue) leave the robot at ±45°
    d = 40
    for x in (size // 2 - d, size // 2 + d):
        patch = empty[size - 1 - d - 3:size - 1 - d + 4, x - 3:x + 4].reshape(-1, 3).astype(int)
        assert np.any((patch[:, 2] - patch[:, 0]) > 80), "a field-of-view edge"
    bar = empty[size - 8, 8:30].astype(int)  # the 1 m scale bar (red)
    assert np.all(bar[:, 0] - bar[:, 2] > 80)
    # an obstacle 3 m ahead shows as a dark cell on the centre line
    prob = np.zeros((64, 64, 64), np.float32)
    prob[31:33, :, 29:31] = 1.0
    full = _voxel_top_view(prob, size)
    assert full[int(size * (1 - 3.0 / 6.4)), size // 2].max() < 60


def test_trajectory_plot_marks_the_outcome(tmp_path, monkeypatch):
    import matplotlib.axes

    from stereonav.evaluation.report import plot_scene_trajectories

    texts = []
    orig = matplotlib.axes.Axes.annotate
    monkeypatch.setattr(matplotlib.axes.Axes, "annotate",
                        lambda self, text, *a, **k: texts.append(text) or orig(self, text, *a, **k))
    rec = {"success": False, "trajectory": [[0, 0, 0], [1, 0, 0]], "start": [0, 0, 0], "goal": [2, 0],
           "outcome": "collision at step 2"}
    plot_scene_trajectories("x", "novel", {"snn": [rec]}, tmp_path / "t.png")
    assert "collision at step 2" in texts


@pytest.mark.slow
def test_demo_prints_at_once_and_marks_each_episode(tmp_path):
    out = tmp_path / "demo"
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    cmd = [sys.executable, "-m", "stereonav.cli.main", "demo", "--out", str(out), "--scenes", "apartment_5",
           "--max-steps", "4", "--frame-stride", "2"]
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stdout.readline()
    first_after = time.monotonic() - t0
    rest, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert first.startswith("stereonav demo: loading") and "1 episode " in first, first
    assert first_after < 2.0, f"first line after {first_after:.1f} s"
    ends = [line for line in rest.splitlines() if line.startswith("apartment_5 episode")]
    assert len(ends) == 1 and ("step limit (4 steps)" in ends[0] or "collision at step" in ends[0]
                               or "success at step" in ends[0]), rest
    rec = json.loads((out / "episodes.jsonl").read_text().splitlines()[0])
    assert rec["outcome"] in ends[0]
    delays = _gif_delays_ms(out / "demo.gif")
    assert delays[-1] == 2000 and all(d >= 200 for d in delays[:-1]), delays


def test_demo_with_the_ground_truth_grid_policy(tmp_path, capsys):
    from stereonav.cli.main import main

    out = tmp_path / "demo_gt"
    assert main(["demo", "--method", "gt-grid", "--out", str(out), "--scenes", "apartment_5", "--max-steps", "6",
                 "--frame-stride", "3"]) == 0
    printed = capsys.readouterr().out
    assert "loading the shipped ground-truth-grid policy" in printed
    rec = json.loads((out / "episodes.jsonl").read_text().splitlines()[0])
    assert rec["method"] == "gt-grid" and rec["steps"] >= 1
    assert len(_gif_delays_ms(out / "demo.gif")) >= 2


def test_demo_with_an_sgbm_fallback_guide(tmp_path, capsys):
    from stereonav.cli.main import main

    out = tmp_path / "demo_fb"
    assert main(["demo", "--guide-voxels", "sgbm-fallback", "--out", str(out), "--scenes", "apartment_5",
                 "--max-steps", "3", "--no-animation"]) == 0
    rec = json.loads((out / "episodes.jsonl").read_text().splitlines()[0])
    assert rec["guide_voxels"] == "sgbm-fallback" and rec["steps"] >= 1
    with pytest.raises(SystemExit):
        main(["demo", "--guide-voxels", "ground-truth", "--out", str(out)])
