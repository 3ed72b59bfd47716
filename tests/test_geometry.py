"""Frames, camera and grid: pure functions against hand-computed cases."""

import math

import numpy as np
import pytest

from stereonav.geometry import CameraSpec, GridSpec, goal_in_robot_frame, pool_grid, voxelize_depth, voxelize_points
from stereonav.geometry.frames import world_to_robot, wrap_angle
from stereonav.geometry.grid import depth_to_points
from stereonav.geometry.robot import RobotSpec, integrate_unicycle


def test_camera_intrinsics_for_90_degree_fov():
    cam = CameraSpec(672, 376)
    assert cam.fx == pytest.approx(336.0)  # W / (2 tan 45°)
    assert cam.cx == pytest.approx(335.5) and cam.cy == pytest.approx(187.5)
    # vertical fov from square pixels: 2 atan(188 / 336)
    assert cam.vfov_deg == pytest.approx(math.degrees(2 * math.atan(188 / 336)))


def test_disparity_depth_round_trip():
    cam = CameraSpec(336, 188)
    assert cam.disparity_from_depth(2.0) == pytest.approx(168 * 0.12 / 2.0)
    assert cam.depth_from_disparity(cam.disparity_from_depth(3.3)) == pytest.approx(3.3)
    assert np.isinf(cam.depth_from_disparity(0.0))


def test_goal_in_robot_frame_left_is_positive():
    # robot at origin facing +y; goal at (-1, 1) is ahead-left at 45°
    d, c, s = goal_in_robot_frame((0.0, 0.0, math.pi / 2), (-1.0, 1.0))
    assert d == pytest.approx(math.sqrt(2))
    assert math.atan2(s, c) == pytest.approx(math.pi / 4, abs=1e-6)
    # behind-right
    d, c, s = goal_in_robot_frame((1.0, 1.0, 0.0), (0.0, 0.0))
    assert math.atan2(s, c) == pytest.approx(-3 * math.pi / 4, abs=1e-6)
    assert goal_in_robot_frame((2, 3, 1), (2, 3)).tolist() == [0.0, 1.0, 0.0]


def test_wrap_and_world_to_robot():
    assert wrap_angle(3 * math.pi) == pytest.approx(-math.pi)
    p = world_to_robot((1.0, 0.0, math.pi / 2), [[1.0, 2.0], [0.0, 0.0]])
    np.testing.assert_allclose(p, [[2.0, 0.0], [0.0, 1.0]], atol=1e-12)  # x forward, y left


def test_unicycle_straight_and_arc():
    np.testing.assert_allclose(integrate_unicycle((0, 0, 0), 0.5, 0.0, 0.2), [0.1, 0, 0], atol=1e-12)
    # quarter circle of radius 1: v = 1, ω = 1 for π/2 seconds
    np.testing.assert_allclose(integrate_unicycle((0, 0, 0), 1.0, 1.0, math.pi / 2), [1, 1, math.pi / 2], atol=1e-9)


def test_clip_action_rejects_nan_and_clips():
    r = RobotSpec()
    np.testing.assert_allclose(r.clip_action([2.0, -3.0]), [0.5, -1.0])
    np.testing.assert_allclose(r.clip_action([-0.1, 0.3]), [0.0, 0.3])
    with pytest.raises(ValueError, match="finite"):
        r.clip_action([np.nan, 0.0])
    with pytest.raises(ValueError, match="finite"):
        r.clip_action([0.1, np.inf])
    with pytest.raises(ValueError, match="2 values"):
        r.clip_action([0.1, 0.2, 0.3])


def test_voxelize_points_axes_and_floor():
    g = GridSpec()
    # x left 0.05 → ix 32; height 0.25 → iy 2; forward 1.05 → iz 10
    occ = voxelize_points(np.array([[0.05, 0.25, 1.05], [0.0, 0.02, 1.0], [10.0, 1.0, 1.0]]), g)
    assert occ.sum() == 1 and occ[32, 2, 10] == 1  # floor point and out-of-grid point dropped


def test_depth_of_a_fronto_parallel_wall_fills_one_z_slab():
    cam = CameraSpec(64, 36)
    depth = np.full((36, 64), 2.05, dtype=np.float32)
    occ = voxelize_depth(depth, cam, GridSpec())
    zs = np.nonzero(occ.any(axis=(0, 1)))[0]
    assert zs.tolist() == [20]
    # the wall spans x ∈ [-2.05, 2.05] at z = 2.05 with a 90° fov: voxels ix 11..52
    xs = np.nonzero(occ.any(axis=(1, 2)))[0]
    assert xs.min() == 11 and xs.max() == 52
    pts = depth_to_points(depth, cam)
    assert pts[:, 2] == pytest.approx(2.05)


def test_depth_shape_error_names_shapes():
    with pytest.raises(ValueError, match=r"\(36, 64\)"):
        depth_to_points(np.ones((10, 10)), CameraSpec(64, 36))


def test_pool_grid_max_pools():
    occ = np.zeros((64, 64, 64), dtype=np.uint8)
    occ[5, 6, 63] = 1
    p16 = pool_grid(occ, 16)
    assert p16.shape == (16, 16, 16) and p16.sum() == 1 and p16[1, 1, 15] == 1
    p4 = pool_grid(occ, 4)
    assert p4[0, 0, 3] == 1 and p4.sum() == 1
    batch = np.stack([occ, occ])
    assert pool_grid(batch, 4).shape == (2, 4, 4, 4)
    with pytest.raises(ValueError):
        pool_grid(occ, 5)
    assert GridSpec().coarsen(16).voxel_size == pytest.approx(0.4)
