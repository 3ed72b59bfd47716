"""Perception metrics (stereonav.perception.metrics) on hand-made grids, and `stereonav perception` end to end."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from stereonav.geometry.grid import GridSpec
from stereonav.perception import metrics as M

# 4³ grid of 1 m voxels: column centres x ∈ {-1.5, -0.5, 0.5, 1.5} (left), z ∈ {0.5, 1.5, 2.5, 3.5}
G4 = GridSpec(n=4, voxel_size=1.0, floor_clearance=0.0)


def test_confusion_counts_and_rates():
    pred = np.array([1, 1, 0, 0, 1], bool)
    truth = np.array([1, 0, 1, 0, 0], bool)
    c = M.Confusion().add(pred, truth)
    assert (c.tp, c.fp, c.fn, c.tn) == (1, 2, 1, 1)
    assert c.precision == pytest.approx(1 / 3) and c.recall == pytest.approx(1 / 2)
    assert c.iou == pytest.approx(1 / 4) and c.false_obstacle_rate == pytest.approx(2 / 3)
    c.add(pred, truth, mask=np.array([1, 0, 0, 0, 0], bool))  # only the true positive counts
    assert (c.tp, c.fp, c.fn, c.tn) == (2, 2, 1, 1)


def test_confusion_empty_is_nan_and_null_in_json():
    c = M.Confusion().add(np.zeros(3, bool), np.zeros(3, bool))
    assert math.isnan(c.precision) and math.isnan(c.recall) and c.false_obstacle_rate == 0.0
    assert c.to_dict()["precision"] is None
    with pytest.raises(ValueError, match="does not match"):
        M.Confusion().add(np.zeros(3, bool), np.zeros(4, bool))


def test_near_mask_keeps_columns_in_range_below_the_robot_top():
    r = M.column_ranges(G4)
    assert r[2, 0] == pytest.approx(math.hypot(0.5, 0.5))
    assert r[0, 3] == pytest.approx(math.hypot(1.5, 3.5))
    mask = M.near_mask(G4, max_range=1.0, top=1.5)  # two layers have their bottom below 1.5 m
    assert M.low_layers(G4, 1.5) == 2
    cols = mask.any(axis=1)
    assert np.argwhere(cols).tolist() == [[1, 0], [2, 0]]  # x = ∓0.5, z = 0.5 only
    assert mask[1, :2, 0].all() and not mask[1, 2:, 0].any()


def test_obstacle_columns_ignore_voxels_above_the_top():
    vox = np.zeros((4, 4, 4), bool)
    vox[0, 3, 0] = True  # 3–4 m up: above a 1.5 m robot
    vox[3, 1, 2] = True
    cols = M.obstacle_columns(vox, G4, top=1.5)
    assert np.argwhere(cols).tolist() == [[3, 2]]


def test_path_ahead_stops_after_the_length_in_the_start_frame():
    # driving north (+y) while facing north: in the robot frame that is straight ahead
    poses = np.array([[2.0, 1.0 + 0.3 * k, math.pi / 2] for k in range(6)])
    path = M.path_ahead(poses, 0, 1.0)
    np.testing.assert_allclose(path, [[0, 0], [0.3, 0], [0.6, 0], [0.9, 0], [1.0, 0]], atol=1e-9)
    assert len(M.path_ahead(poses, 5, 1.0)) == 1  # the episode's last frame: only where it stands


def test_corridor_mask_is_the_columns_near_the_path():
    path = np.array([[0.0, 0.0], [3.0, 0.0]])  # straight ahead 3 m
    mask = M.corridor_mask(path, G4, radius=0.6, camera_left_offset=0.0)
    expected = np.zeros((4, 4), bool)
    expected[1, :] = expected[2, :] = True  # x = ∓0.5 for every z ≤ 3.5 within 0.6 of the segment
    expected[1, 3] = expected[2, 3] = False  # z = 3.5 is 0.5 beyond the end: √(0.5² + 0.5²) > 0.6
    np.testing.assert_array_equal(mask, expected)
    # the camera sits 0.5 m left of the axis: the robot's axis is the grid's x = -0.5 column
    shifted = M.corridor_mask(path, G4, radius=0.4, camera_left_offset=0.5)
    assert np.argwhere(shifted.any(axis=1)).ravel().tolist() == [1]


def test_perception_command_scores_sgbm_on_a_dataset(tmp_path):
    from stereonav.cli.main import main
    from synthetic_dataset import write_synthetic_dataset

    data = write_synthetic_dataset(tmp_path / "data", episodes_per_scene=3, frames=3)
    out = tmp_path / "perc"
    assert main(["perception", "--data", str(data), "--source", "sgbm", "--split", "all", "--frame-stride", "1",
                 "--figure-frames", "2", "--sweep", "0.5", "0.9", "--out", str(out), "--no-progress"]) == 0
    res = json.loads((out / "perception.json").read_text())
    assert set(res["sweep"]) == {"0.5", "0.9"}
    assert res["sweep"]["0.5"]["near_columns"] == res["near"]["columns"]  # the same threshold, the same counts
    assert res["frames"] == sum(3 + i % 2 for i in range(3)) * 2
    assert set(res["levels"]) == {"8", "16", "32", "64"}
    c = res["near"]["voxels"]
    assert c["tp"] + c["fp"] + c["fn"] + c["tn"] > 0
    assert (out / "topview.png").stat().st_size > 0
    assert main(["perception", "--data", str(tmp_path), "--source", "sgbm", "--out", str(out)]) == 2  # no dataset


def test_perception_command_scores_a_depth_baseline_s_voxels(tmp_path):
    """--source depth: a mono-depth checkpoint's predicted depth, binned; another method's checkpoint is refused."""
    import torch

    from stereonav.cli.main import main
    from stereonav.geometry.camera import CameraSpec
    from stereonav.policy.checkpoint import save_checkpoint
    from stereonav.policy.factory import build_model
    from synthetic_dataset import write_synthetic_dataset

    cam = CameraSpec(64, 48)
    data = write_synthetic_dataset(tmp_path / "data", episodes_per_scene=2, frames=2, camera=cam)
    torch.manual_seed(0)
    model = build_model("mono-depth", camera=cam, pretrained=False)
    ckpt = save_checkpoint(tmp_path / "md.pt", model, model.config, "mono-depth")
    out = tmp_path / "perc"
    assert main(["perception", "--data", str(data), "--source", "depth", "--checkpoint", str(ckpt), "--split", "all",
                 "--frame-stride", "1", "--figure-frames", "0", "--out", str(out), "--no-progress"]) == 0
    res = json.loads((out / "perception.json").read_text())
    assert set(res["levels"]) == {"8", "16", "32", "64"} and "mono-depth" in res["model"]
    c = res["near"]["voxels"]
    assert c["tp"] + c["fp"] + c["fn"] + c["tn"] > 0
    grid_model = build_model("gt-grid", camera=cam, policy_grid=4)
    other = save_checkpoint(tmp_path / "gt.pt", grid_model, grid_model.config, "gt-grid")
    assert main(["perception", "--data", str(data), "--source", "depth", "--checkpoint", str(other),
                 "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    assert main(["perception", "--data", str(data), "--source", "depth", "--out", str(tmp_path / "y")]) == 2
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
