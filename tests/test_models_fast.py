"""The fast-inference rewrites compute the same function as the original layers/models."""

from __future__ import annotations

import pytest
import torch
from tests.test_policy import make_batch
from torch import nn

from stereonav.geometry import CameraSpec
from stereonav.perception.fast import SubPixelConvTranspose3d, fold_batchnorm
from stereonav.policy import build_model
from stereonav.policy.inference import optimize_for_inference

TINY = CameraSpec(64, 36)


@pytest.mark.parametrize("k,p,bias", [(5, 0, False), (5, 1, False), (6, 1, False), (6, 2, True)])
def test_subpixel_conv_transpose_equals_conv_transpose(k, p, bias):
    torch.manual_seed(0)
    convt = nn.ConvTranspose3d(3, 2, k, 2, p, bias=bias)
    if k % 2:  # odd kernels are not rewritten
        with pytest.raises(ValueError, match="unsupported"):
            SubPixelConvTranspose3d(convt)
        return
    x = torch.randn(2, 3, 5, 5, 5)
    torch.testing.assert_close(SubPixelConvTranspose3d(convt)(x), convt(x), atol=1e-5, rtol=1e-5)


def test_fold_batchnorm_is_exact_in_eval_mode():
    torch.manual_seed(0)
    seq = nn.Sequential(nn.Conv2d(3, 4, 3, padding=1, bias=False), nn.BatchNorm2d(4), nn.ReLU())
    seq[1].running_mean.uniform_(-1, 1)
    seq[1].running_var.uniform_(0.5, 2)
    seq.eval()
    x = torch.randn(2, 3, 8, 8)
    ref = seq(x)
    fold_batchnorm(seq)
    assert isinstance(seq[1], nn.Identity)
    torch.testing.assert_close(seq(x), ref, atol=1e-5, rtol=1e-5)


def _randomise_bn(model: nn.Module) -> None:
    for m in model.modules():
        if isinstance(m, (nn.BatchNorm1d, nn.BatchNorm2d, nn.BatchNorm3d)):
            m.running_mean.uniform_(-0.2, 0.2)
            m.running_var.uniform_(0.5, 1.5)
            m.weight.data.uniform_(0.5, 1.5)
            m.bias.data.uniform_(-0.2, 0.2)


def test_optimised_snn_matches_the_original_fp32_exactly_and_bf16_closely():
    torch.manual_seed(0)
    model = build_model("snn", camera=TINY, policy_grid=16).eval()  # the 32³/64³ rewrites: unit test above
    _randomise_bn(model)
    batch = make_batch(cam=TINY)
    with torch.inference_mode():
        ref_vox = model.predict_voxels(batch)
        ref_act = model.predict_action(batch)
    fast = optimize_for_inference(model, bf16=False)
    vox = fast.predict_voxels(batch, only_finest=False)
    for size in ref_vox:
        torch.testing.assert_close(vox[size], ref_vox[size], atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(fast.predict_action(batch), ref_act, atol=1e-5, rtol=1e-4)
    bf16 = optimize_for_inference(model, bf16=True)
    assert (bf16.predict_voxels(batch)[16] - ref_vox[16]).abs().max() < 0.02  # probabilities
    assert (bf16.predict_action(batch) - ref_act).abs().max() < 0.02
    with pytest.raises(RuntimeError, match="cannot be trained"):
        fast.train()
    # the original is untouched (still has its BatchNorms and trains)
    assert any(isinstance(m, nn.BatchNorm3d) for m in model.modules())


def test_grid_size_cost_is_the_snn_built_on_each_grid():
    from stereonav.evaluation.cost import grid_size_cost

    cam = CameraSpec(96, 54)
    cost = grid_size_cost(cam, sizes=(64, 16, 4))
    for n in (64, 16, 4):
        model = build_model("snn", camera=cam, policy_grid=n)
        assert cost[n]["params"] == sum(p.numel() for p in model.parameters())
    # a coarser grid drops decoder stages and shrinks the encoder's input: fewer params and MACs
    assert cost[64]["params"] > cost[16]["params"] > cost[4]["params"]
    assert cost[64]["macs"] > cost[16]["macs"] > cost[4]["macs"] > 0
