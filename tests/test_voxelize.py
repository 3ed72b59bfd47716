"""depth_to_voxels (torch) against hand-computed voxels and against the ground truth's voxelize_depth."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec, voxelize_depth
from stereonav.perception.voxelize import depth_to_voxels

CAM = CameraSpec(336, 188)  # fx = fy = 168, cx = 167.5, cy = 93.5, mounted 0.5 m up


def test_one_pixel_lands_in_the_voxel_computed_by_hand():
    depth = torch.full((1, 188, 336), float("inf"))
    depth[0, 93, 167] = 2.0  # half a pixel left of and above the principal point
    # x = 0.5 / 168 · 2 = 0.006 m left → ix = floor((0.006 + 3.2) / 0.1) = 32
    # y = 0.5 + 0.006 = 0.506 m up → iy = 5;  z = 2.0 m → iz = 20
    occ = depth_to_voxels(depth, CAM, GridSpec())
    assert occ.shape == (1, 64, 64, 64)
    assert occ.sum() == 1 and occ[0, 32, 5, 20] == 1


def test_the_floor_the_far_plane_and_invalid_depths_mark_nothing():
    grid = GridSpec()
    depth = torch.full((1, 188, 336), float("nan"))
    depth[0, 187, 167] = 0.888  # the bottom row: y = 0.5 - 93.5 / 168 · 0.888 = 0.006 m, under the clearance
    depth[0, 10, 10] = CAM.zfar  # the far plane
    depth[0, 20, 20] = 0.0
    depth[0, 30, 30] = -1.0
    assert depth_to_voxels(depth, CAM, grid).sum() == 0
    depth[0, 93, 167] = 7.0  # beyond the grid's 6.4 m
    assert depth_to_voxels(depth, CAM, grid).sum() == 0


@pytest.mark.parametrize("n", [64, 16])
def test_it_equals_the_ground_truth_voxelizer(n):
    grid = GridSpec().coarsen(n) if n != 64 else GridSpec()
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.05, 9.0, (2, 188, 336)).astype(np.float32)
    depth[0, :5] = np.inf
    depth[1, :3] = np.nan
    depth[0, 10:20] = 0.0
    got = depth_to_voxels(torch.from_numpy(depth), CAM, grid).numpy()
    for i in range(2):
        want = voxelize_depth(depth[i].astype(np.float64), CAM, grid)
        assert want.sum() > 100
        assert np.array_equal(got[i], want)


def test_a_depth_of_another_size_is_refused():
    with pytest.raises(ValueError, match=r"\(B, 188, 336\)"):
        depth_to_voxels(torch.ones(1, 94, 168), CAM, GridSpec())
