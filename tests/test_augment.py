"""Photometric augmentation of stereo pairs: one shared change per pair, geometry untouched, off at 0."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from stereonav.configs import TrainConfig
from stereonav.constants import LEFT, RIGHT, VOXELS
from stereonav.train import plan_stages
from stereonav.train.augment import photometric_augment
from stereonav.train.trainer import fit


def _pair(b=4, h=6, w=8, seed=0):
    g = torch.Generator().manual_seed(seed)
    left = (torch.rand(b, h, w, 3, generator=g) * 200 + 20).to(torch.uint8)  # NHWC uint8, as stored
    return {LEFT: left, RIGHT: left.clone(), VOXELS: torch.ones(b, 2, 2, 2)}


def test_strength_zero_is_the_identity():
    batch = _pair()
    assert photometric_augment(batch, 0.0) is batch
    with pytest.raises(ValueError, match="≥ 0"):
        photometric_augment(batch, -0.1)


def test_the_change_is_shared_by_the_pair_and_differs_between_samples():
    batch = _pair()
    out = photometric_augment(batch, 0.4, torch.Generator().manual_seed(1))
    left, right = out[LEFT], out[RIGHT]
    assert left.shape == (4, 3, 6, 8) and left.dtype == torch.float32
    assert 0 <= float(left.min()) and float(left.max()) <= 1
    assert out[VOXELS] is batch[VOXELS]  # the target is geometry: never changed
    # identical inputs: left and right differ only by each camera's own gain (≤ ±4 % at s = 0.4),
    # a ratio that is constant over a sample's unclamped pixels
    inside = (left > 0.02) & (left < 0.98) & (right > 0.02) & (right < 0.98)
    for i in range(4):
        ratio = (left[i] / right[i])[inside[i]]
        assert float(ratio.std()) < 1e-3
        assert abs(float(ratio.mean()) - 1) <= 0.12
    original = batch[LEFT].permute(0, 3, 1, 2).float() / 255
    change = (left - original).abs().mean(dim=(1, 2, 3))
    assert float(change.min()) > 0.005  # every sample is changed, by its own draw
    assert len({round(float(c), 4) for c in change}) == 4


def test_a_seeded_generator_repeats_the_change():
    a = photometric_augment(_pair(), 0.3, torch.Generator().manual_seed(5))
    b = photometric_augment(_pair(), 0.3, torch.Generator().manual_seed(5))
    assert torch.equal(a[LEFT], b[LEFT]) and torch.equal(a[RIGHT], b[RIGHT])


def test_the_config_refuses_a_strength_out_of_range():
    assert TrainConfig(photometric_augmentation=0.4).photometric_augmentation == 0.4
    with pytest.raises(ValueError, match="photometric_augmentation"):
        TrainConfig(photometric_augmentation=1.5)


class _Spy(nn.Module):
    """Records what its forward pass is fed: training batches augmented, validation ones as stored."""

    def __init__(self):
        super().__init__()
        self.w = nn.Parameter(torch.zeros(()))
        self.seen: list[tuple[bool, torch.dtype]] = []

    def set_stage(self, stage):
        pass

    def forward(self, batch):
        self.seen.append((self.training, batch[LEFT].dtype))
        return (self.w - batch[LEFT].float().mean()) ** 2, {}


def test_fit_augments_training_batches_only(tmp_path):
    data = [{LEFT: b[LEFT][0], RIGHT: b[RIGHT][0], VOXELS: b[VOXELS][0]} for b in (_pair(1, seed=i) for i in range(6))]
    cfg = TrainConfig(batch_size=3, progress=False, photometric_augmentation=0.3)
    model = _Spy()
    fit(model, plan_stages("snn", TrainConfig(perception_epochs=1, policy_epochs=0, joint_epochs=0)),
        lambda stage: (data, data), cfg, tmp_path)
    assert {dtype for training, dtype in model.seen if training} == {torch.float32}
    assert {dtype for training, dtype in model.seen if not training} == {torch.uint8}
