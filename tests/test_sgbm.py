"""SGBM: unit cases, and real stereo with ground truth (Middlebury 2014 Motorcycle from scikit-image)."""

from __future__ import annotations

import numpy as np
import pytest

from stereonav.geometry import CameraSpec, GridSpec
from stereonav.geometry.grid import voxelize_depth
from stereonav.perception.sgbm import (
    SGBMParams,
    disparity_errors,
    disparity_to_depth,
    disparity_voxels,
    middlebury_motorcycle,
    middlebury_voxels,
    seen_through,
    sgbm_disparity,
    sgbm_voxels,
)


def test_disparity_to_depth_hand_case():
    d = np.array([10.0, 0.0, np.nan, 5.0])
    z = disparity_to_depth(d, focal=100.0, baseline=0.1, doffs=0.0)
    assert z[0] == pytest.approx(1.0) and z[3] == pytest.approx(2.0) and np.isinf(z[1]) and np.isinf(z[2])
    assert disparity_to_depth(np.array([5.0]), 100.0, 0.1, doffs=5.0)[0] == pytest.approx(1.0)


def test_sgbm_recovers_a_known_shift_of_random_texture():
    rng = np.random.default_rng(0)
    texture = (rng.random((60, 140)) * 255).astype(np.uint8)
    texture = np.repeat(np.repeat(texture, 2, 0), 2, 1)[:, :200]  # 2-px blobs: matchable
    shift = 12
    left = texture[:, :160]
    right = texture[:, shift:shift + 160]  # right(x) = left(x + shift): a point at left x is at right x − shift
    disp = sgbm_disparity(left, right, SGBMParams(num_disparities=32, block_size=5))
    inner = disp[10:-10, 50:-10]
    assert np.nanmedian(inner) == pytest.approx(shift, abs=0.25)
    assert np.isfinite(inner).mean() > 0.9


def test_sgbm_params_and_inputs_are_validated():
    with pytest.raises(ValueError, match="multiple of 16"):
        SGBMParams(num_disparities=20)
    with pytest.raises(ValueError, match="odd"):
        SGBMParams(block_size=4)
    assert SGBMParams.for_camera(CameraSpec(336, 188)).num_disparities == 80  # 168·0.12/0.3 = 67.2 -> 80
    with pytest.raises(ValueError, match="differ in shape"):
        sgbm_disparity(np.zeros((10, 40), np.uint8), np.zeros((10, 48), np.uint8))
    with pytest.raises(TypeError, match="uint8"):
        sgbm_disparity(np.zeros((10, 40)), np.zeros((10, 40)))


def test_sgbm_voxels_of_a_synthetic_fronto_parallel_plane():
    cam = CameraSpec(336, 188)
    rng = np.random.default_rng(1)
    d = 16  # px -> z = 168·0.12/16 = 1.26 m
    tex = (rng.random((188, 336 + d)) * 255).astype(np.uint8)
    tex = np.stack([tex] * 3, axis=-1)
    left, right = tex[:, :336], tex[:, d : d + 336]
    vox = sgbm_voxels(left, right, cam, GridSpec())
    expected = voxelize_depth(np.full((188, 336), cam.fx * cam.baseline / d), cam, GridSpec())
    z_planes = np.nonzero(vox.any(axis=(0, 1)))[0]
    assert vox.sum() > 0.5 * expected.sum()
    assert set(z_planes) <= {11, 12, 13}  # the plane is at z = 1.26 m -> voxel 12 (± SGBM sub-pixel noise)


# Measured on this pair (SGBM 3-way, 64 disparities, block 5; opencv-python-headless 4.x):
# EPE 1.04 px, bad-2 6.2 % of matched pixels, density 0.87, voxel IoU vs GT-disparity voxels 0.44 (64³).
def test_sgbm_on_real_middlebury_stereo_within_measured_bounds():
    pair = middlebury_motorcycle()
    disp = sgbm_disparity(pair.left, pair.right, SGBMParams(num_disparities=64, block_size=5))
    err = disparity_errors(disp, pair.disparity, bad_threshold=2.0)
    assert err["epe"] < 1.3
    assert err["bad"] < 0.08
    assert err["density"] > 0.80
    grid = GridSpec()
    pred = middlebury_voxels(pair, disp, grid)
    gt = middlebury_voxels(pair, pair.disparity, grid)
    iou = (pred & gt).sum() / (pred | gt).sum()
    assert iou > 0.35


def _one_voxel(grid: GridSpec) -> tuple[np.ndarray, float]:
    """A single occupied voxel on the optical axis, its centre 1.95 m ahead (back face at 2.0 m)."""
    vox = np.zeros(grid.shape, dtype=np.uint8)
    vox[grid.n // 2, 3, 19] = 1  # x ∈ [0, 0.1) left of the axis, y ∈ [0.3, 0.4), z ∈ [1.9, 2.0)
    return vox, 2.0


def test_seen_through_carves_a_voxel_only_where_sgbm_sees_a_surface_beyond_it():
    """Hand case: the voxel's back face at 2.0 m has disparity fx·B / 2 = 168·0.12 / 2 = 10.08 px."""
    cam, grid = CameraSpec(), GridSpec()
    vox, back = _one_voxel(grid)
    d_back = cam.fx * cam.baseline / back
    assert d_back == pytest.approx(10.08)

    def carved(disparity) -> int:
        return int(seen_through(vox, np.full((cam.height, cam.width), disparity), cam, grid).sum())

    assert carved(cam.fx * cam.baseline / 4.0) == 1  # a wall at 4 m: the line of sight runs through it
    assert carved(d_back - 0.5) == 0  # beyond the back face by less than the 1 px margin
    assert carved(d_back - 1.5) == 1
    assert carved(cam.fx * cam.baseline / 1.95) == 0  # the surface is the voxel's own
    assert carved(cam.fx * cam.baseline / 1.0) == 0  # a surface in front hides it: no evidence
    assert carved(np.nan) == 0  # SGBM matched nothing (a textureless wall): kept
    assert seen_through(np.zeros(grid.shape), np.full((cam.height, cam.width), 1.0), cam, grid).sum() == 0


def test_seen_through_needs_a_majority_of_the_voxels_footprint():
    """Only the left third of the footprint's samples see past the voxel: 3 votes of 9."""
    cam, grid = CameraSpec(), GridSpec()
    vox, _ = _one_voxel(grid)
    # the voxel's centre (x = 0.05 m left, y = 0.35 m, z = 1.95 m) lands at u = cx − fx·0.05 / 1.95
    u = cam.cx - cam.fx * 0.05 / 1.95
    disparity = np.full((cam.height, cam.width), np.nan)
    disparity[:, : int(np.floor(u - 1))] = cam.fx * cam.baseline / 4.0  # the samples at u − ⅔·half-width
    assert seen_through(vox, disparity, cam, grid).sum() == 0
    assert seen_through(vox, disparity, cam, grid, min_votes=3).sum() == 1
    with pytest.raises(ValueError, match="min_votes"):
        seen_through(vox, disparity, cam, grid, min_votes=0)
    with pytest.raises(ValueError, match="disparity has shape"):
        seen_through(vox, disparity[:, :-1], cam, grid)
    with pytest.raises(ValueError, match="voxels have shape"):
        seen_through(vox[:-1], disparity, cam, grid)


def test_disparity_voxels_are_sgbm_voxels_of_the_same_match():
    """The carving guide maps SGBM's voxels from the disparity it matched once: the same grid."""
    cam, grid = CameraSpec(96, 54), GridSpec()
    rng = np.random.default_rng(0)
    left = rng.integers(0, 255, (54, 96, 3), dtype=np.uint8)
    right = np.roll(left, -6, axis=1)  # every pixel 6 px of disparity: a wall fx·B / 6 ≈ 0.96 m ahead
    params = SGBMParams.for_camera(cam)
    voxels = disparity_voxels(sgbm_disparity(left, right, params), cam, grid)
    assert voxels.sum() > 0
    np.testing.assert_array_equal(voxels, sgbm_voxels(left, right, cam, grid, params))
