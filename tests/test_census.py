"""Census matching (perception/census.py) against hand-computed bits and costs, and the lift's census evidence."""

from __future__ import annotations

import pytest
import torch

from lift_evidence import loads_with_the_same_voxels
from stereonav.geometry import CameraSpec
from stereonav.perception.census import UNMATCHED_COST, census_kernels, census_sweep, census_transform
from stereonav.perception.stereovoxelnet.configuration import StereoVoxelNetConfig
from stereonav.perception.stereovoxelnet.modeling import StereoVoxelNet


def test_census_bits_of_a_pixel_by_hand():
    # 3×3 image, radius 1: the centre (5) against its 8 neighbours in row order, 1 where brighter
    gray = torch.tensor([[1.0, 9.0, 2.0], [8.0, 5.0, 7.0], [3.0, 6.0, 4.0]]).view(1, 1, 3, 3)
    bits = census_transform(gray, census_kernels(1))
    assert bits.shape == (1, 8, 3, 3)
    assert bits[0, :, 1, 1].tolist() == [0, 1, 0, 1, 1, 0, 1, 0]
    # top-left corner (1): the border replicated, so above and left it sees itself and its row and column
    assert bits[0, :, 0, 0].tolist() == [0, 0, 1, 0, 1, 1, 1, 1]
    assert census_kernels(3).shape == (48, 1, 7, 7)


def test_census_sweep_is_zero_at_the_shift_of_the_right_image_and_blind_to_brightness():
    torch.manual_seed(0)
    h, w, d = 16, 48, 6
    left = torch.rand(1, 1, h, w)
    right = torch.rand(1, 1, h, w)
    right[..., : w - d] = left[..., d:]  # the left pixel u is the right pixel u − d
    kernels = census_kernels(2)
    shifts = [0, 2, 4, 6, 8, 10]
    cost = census_sweep(census_transform(left, kernels), census_transform(right, kernels), shifts, cell=1,
                        window=1, size=(h, w))
    assert cost.shape == (1, len(shifts), h, w)
    inside = cost[0, :, 2:-2, d + 2: w - 2]  # away from the image borders and the unmatched strip
    assert float(inside[shifts.index(d)].abs().max()) == 0.0
    # a local maximum in both windows has the all-zero word in both, so a rare other level ties
    assert float((inside.argmin(dim=0) == shifts.index(d)).float().mean()) > 0.98
    assert float(inside[[i for i, s in enumerate(shifts) if s != d]].mean()) > 0.3
    assert float(cost[0, shifts.index(10), 5, 3]) == UNMATCHED_COST  # u < d: no right pixel
    # only the order of intensities counts: a brighter, higher-contrast right image matches the same
    brighter = census_transform(0.3 + 2.0 * right, kernels)
    again = census_sweep(census_transform(left, kernels), brighter, shifts, cell=1, window=1, size=(h, w))
    assert torch.equal(cost, again)
    # cells of 4 pixels, 3 × 3 cells averaged: one value per cell, the mean of the pixels around it
    pooled = census_sweep(census_transform(left, kernels), census_transform(right, kernels), shifts, cell=4,
                          window=3, size=(4, 12))
    assert pooled.shape == (1, len(shifts), 4, 12)
    assert float(pooled[0, 0, 1, 5]) == pytest.approx(float(cost[0, 0, 0:12, 16:28].mean()), rel=1e-5)
    with pytest.raises(ValueError, match="odd"):
        census_sweep(torch.zeros(1, 8, 4, 4), torch.zeros(1, 8, 4, 4), [0], 1, 2, (4, 4))


def _small(**kw) -> StereoVoxelNetConfig:
    return StereoVoxelNetConfig(camera=CameraSpec(96, 54), extractor_blocks=(1, 1, 1, 1), fc_hidden=16, input_scale=2,
                                voxel_decoder="lift", **kw)


def test_census_evidence_starts_as_the_lift_without_it_and_learns():
    plain, census = StereoVoxelNet(_small(lift_ray_evidence=True)), StereoVoxelNet(_small(lift_ray_evidence=True,
                                                                                         lift_census_evidence=True))
    left, right = loads_with_the_same_voxels(plain, census, ["lift.census32.bias", "lift.census32.weight",
                                                             "lift.census64.bias", "lift.census64.weight",
                                                             "lift.census_log_scale"])
    census.train()
    census(left, right)[64].mean().backward()
    lift = census.lift
    assert lift is not None
    assert float(lift.census64.weight.grad.abs().sum()) > 0 and float(lift.census32.weight.grad.abs().sum()) > 0
    # the census sweep is on the matching-map cells, at the learnt sweep's levels
    gray = census.gray_images(left, right)
    assert gray[0].shape == (1, 1, 27, 48)
    cost = lift.census_cost(*gray, (7, 12))
    assert cost.shape == (1, len(lift.sweep_disparities), 7, 12)
    assert lift.census_cell == 4 and lift.census_shifts[:3] == [0, 2, 4]
    with pytest.raises(ValueError, match="lift_census_evidence"):
        StereoVoxelNetConfig(lift_census_evidence=True)
    assert StereoVoxelNetConfig.from_dict(_small(lift_census_evidence=True).to_dict()).lift_census_evidence
