"""``--rerun FILE.rrd`` of demo, eval and drive: the recording is written and holds the expected entities."""

from __future__ import annotations

import numpy as np
import pytest

rr = pytest.importorskip("rerun")

SIM_ENTITIES = {"/camera/left", "/camera/right", "/robot/voxels/predicted", "/map/occupancy", "/map/path",
                "/map/goal", "/commands/v", "/commands/omega"}


def _schema(path):
    from rerun.chunk import RrdReader

    return RrdReader(str(path)).stream().collect().schema()


def _timelines(schema) -> set[str]:
    return {c.name for c in schema.index_columns()}


def test_voxels_to_boxes_maps_the_grid_to_the_robot_frame():
    from stereonav.evaluation.rerun_log import voxels_to_boxes
    from stereonav.geometry.grid import GridSpec

    prob = np.zeros((16, 16, 16), np.float32)
    prob[0, 2, 15] = 0.9  # leftmost column, third layer up, farthest forward
    centres, half = voxels_to_boxes(prob, GridSpec(), baseline=0.1)
    s = 6.4 / 16
    np.testing.assert_allclose(centres, [[15.5 * s, -3.2 + 0.5 * s + 0.05, 2.5 * s]], atol=1e-5)
    np.testing.assert_allclose(half, [[s / 2] * 3], atol=1e-6)
    assert voxels_to_boxes(prob * 0.5)[0].shape == (0, 3)


def test_demo_writes_a_recording(tmp_path, capsys):
    from stereonav.cli.main import main

    rrd = tmp_path / "demo.rrd"
    assert main(["demo", "--scenes", "apartment_5", "--max-steps", "3", "--no-animation", "--out", str(tmp_path / "d"),
                 "--rerun", str(rrd)]) == 0
    assert f"rerun {rrd}" in capsys.readouterr().out
    schema = _schema(rrd)
    assert SIM_ENTITIES <= set(schema.entity_paths())
    assert {"step", "episode_step", "episode"} <= _timelines(schema)


def _eval_recording(tmp_path, episodes: int, *extra: str):
    """``stereonav eval`` of the shipped SNN, 2 steps an episode, with ``--rerun``: the recording's schema."""
    from stereonav.cli.main import main

    rrd = tmp_path / "eval.rrd"
    assert main(["eval", "--method", "snn", "--scenes", "apartment_0", "--episodes-per-scene", str(episodes),
                 "--max-steps", "2", *extra, "--out", str(tmp_path / "e"), "--no-progress", "--rerun", str(rrd)]) == 0
    return _schema(rrd)


def test_eval_writes_a_recording_per_episode(tmp_path):
    schema = _eval_recording(tmp_path, 2)
    assert SIM_ENTITIES <= set(schema.entity_paths())
    assert {"step", "episode_step", "episode"} <= _timelines(schema)


def test_an_oracle_guide_run_logs_the_predicted_and_the_ground_truth_voxels(tmp_path):
    import json

    schema = _eval_recording(tmp_path, 1, "--guide-voxels", "ground-truth")
    assert {"/robot/voxels/predicted", "/robot/voxels/ground_truth"} <= set(schema.entity_paths())
    assert json.loads((tmp_path / "e" / "summary.json").read_text())["guide_voxels"] == "ground-truth"


def test_drive_writes_a_recording(tmp_path):
    import cv2

    from stereonav.cli.main import main
    from stereonav.envs import PointNavEnv
    from stereonav.envs.episodes import episodes_for_scene
    from stereonav.pipeline.agents import make_agent
    from stereonav.pipeline.calibration import StereoCalibration

    cam = make_agent("snn").camera
    env = PointNavEnv(scene="apartment_0", camera=cam, max_steps=4)
    pairs = tmp_path / "pairs"
    (pairs / "left").mkdir(parents=True)
    (pairs / "right").mkdir()
    try:
        obs, _ = env.reset(options={"episode": episodes_for_scene("apartment_0", 1)[0]})
        for i in range(2):
            for side in ("left", "right"):
                cv2.imwrite(str(pairs / side / f"{i:06d}.png"), cv2.cvtColor(obs[side], cv2.COLOR_RGB2BGR))
            obs, *_ = env.step(np.array([0.2, 0.1], np.float32))
    finally:
        env.close()
    (pairs / "odometry.csv").write_text("frame,x,y,yaw\n000000,0,0,0\n000001,0.04,0,0.02\n")
    calib = StereoCalibration(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy, cam.baseline)
    (tmp_path / "camera.yaml").write_text(calib.to_yaml())
    rrd = tmp_path / "drive.rrd"
    assert main(["drive", "--pairs", str(pairs), "--calib", str(tmp_path / "camera.yaml"), "--goal", "2", "0.5",
                 "--out", str(tmp_path / "out"), "--rerun", str(rrd)]) == 0
    paths = set(_schema(rrd).entity_paths())
    assert {"/camera/left", "/camera/right", "/robot/voxels/predicted", "/odometry/path", "/odometry/goal",
            "/commands/v", "/commands/omega"} <= paths
    assert not any(p.startswith("/map") for p in paths)


def test_a_missing_sdk_names_the_fix(monkeypatch):
    import sys

    from stereonav.errors import StereoNavError
    from stereonav.evaluation.rerun_log import import_rerun

    monkeypatch.setitem(sys.modules, "rerun", None)
    with pytest.raises(StereoNavError, match=r"pip install -e \.\[rerun\]"):
        import_rerun()
