"""Perception networks: shapes, hand-computed cost-volume levels and losses, layouts, adapters."""

from __future__ import annotations

import math

import pytest
import torch

from stereonav.geometry import CameraSpec, GridSpec
from stereonav.perception.blocks import images_to_tensor
from stereonav.perception.losses import max_pool_grid, multilevel_iou_loss, soft_iou, soft_iou_loss
from stereonav.perception.msnet3d.configuration import MSNet3DConfig
from stereonav.perception.msnet3d.modeling import MSNet3D, groupwise_correlation_volume, soft_argmin
from stereonav.perception.stereovoxelnet.configuration import StereoVoxelNetConfig, disparity_levels
from stereonav.perception.stereovoxelnet.modeling import StereoVoxelNet

TINY = CameraSpec(64, 36)


def test_disparity_levels_match_hand_computation_at_336x188():
    # fx = 168 px, B = 0.12 m -> f·B = 20.16; planes z = 0.1, 0.5, ..., 6.1 m; z = 0.1 gives 201.6 px > 192
    # (dropped); z = 0.5 -> 40.32/4 = 10.08 -> 10; 0.9 -> 5.6 -> 6; 1.3 -> 3.88 -> 4; 1.7 -> 2.96 -> 3;
    # 2.1..3.3 -> 2.4..1.53 -> 2; 3.7..6.1 -> 1.36..0.83 -> 1; plus level 0.
    assert disparity_levels(CameraSpec(336, 188), GridSpec()) == [0, 1, 2, 3, 4, 6, 10]
    # every voxel (plane_step=1) gives more levels, all below the 1/4-scale width
    dense = disparity_levels(CameraSpec(336, 188), GridSpec(), plane_step=1)
    assert len(dense) > 7 and max(dense) < 84


def test_soft_iou_against_hand_computed_case():
    pred = torch.tensor([0.5, 1.0, 0.0, 0.2])
    target = torch.tensor([1.0, 1.0, 0.0, 0.0])
    # intersection 0.5 + 1 = 1.5; union (0.5+1-0.5) + (1+1-1) + 0 + 0.2 = 2.2; IoU = 2.5 / 3.2
    assert soft_iou(pred, target).item() == pytest.approx(2.5 / 3.2)
    assert soft_iou_loss(pred, target).item() == pytest.approx(1 - 2.5 / 3.2)
    assert soft_iou_loss(target, target).item() == pytest.approx(0.0)
    with pytest.raises(ValueError, match="does not match"):
        soft_iou(pred, target[:3])


def test_multilevel_loss_uses_max_pooled_targets():
    gt = torch.zeros(1, 4, 4, 4)
    gt[0, 3, 0, 1] = 1
    pooled = max_pool_grid(gt, 2)
    expected = torch.zeros(1, 2, 2, 2)
    expected[0, 1, 0, 0] = 1
    assert torch.equal(pooled, expected)
    preds = {2: expected.clone(), 4: gt.clone()}  # perfect at both levels
    loss, logs = multilevel_iou_loss(preds, gt)
    assert loss.item() == pytest.approx(0.0) and logs == {"iou_2": 1.0, "iou_4": 1.0}
    # an empty prediction: per level IoU = 1 / (1 + 1) (one occupied voxel, smoothing 1)
    loss, _ = multilevel_iou_loss({2: torch.zeros(1, 2, 2, 2), 4: torch.zeros(1, 4, 4, 4)}, gt)
    assert loss.item() == pytest.approx(0.5)


@pytest.mark.parametrize("grid,sizes", [(64, [8, 16, 32, 64]), (16, [8, 16]), (4, [4])])
def test_stereovoxelnet_shapes_for_each_grid(grid, sizes):
    net = StereoVoxelNet(StereoVoxelNetConfig(camera=TINY, output_grid=grid)).eval()
    x = torch.randn(1, 3, 36, 64)
    with torch.no_grad():
        out = net(x, x)
    assert list(out) == sizes
    for s, p in out.items():
        assert p.shape == (1, s, s, s) and float(p.min()) >= 0 and float(p.max()) <= 1


def test_stereovoxelnet_works_at_both_paper_resolutions_with_the_same_fc():
    fcs = []
    for w, h in ((336, 188), (672, 376)):
        net = StereoVoxelNet(StereoVoxelNetConfig(camera=CameraSpec(w, h), output_grid=4)).eval()
        x = torch.randn(1, 3, h, w)
        with torch.no_grad():
            assert net(x, x)[4].shape == (1, 4, 4, 4)
        fcs.append(net.encoder.fc[0].in_features)
    assert fcs == [256 * 3 * 7] * 2


def test_batched_cost_volume_equals_the_per_level_reference():
    net = StereoVoxelNet(StereoVoxelNetConfig(camera=TINY)).eval()
    torch.manual_seed(0)
    for m in net.cost_volume.modules():  # non-trivial BN statistics
        if isinstance(m, (torch.nn.BatchNorm2d, torch.nn.BatchNorm3d)):
            m.running_mean.uniform_(-0.5, 0.5)
            m.running_var.uniform_(0.5, 2.0)
    fl, fr = torch.randn(2, 32, 9, 16), torch.randn(2, 32, 9, 16)
    with torch.no_grad():
        fast = net.cost_volume(fl, fr)
        ref = net.cost_volume.forward_reference(fl, fr)
    assert fast.shape == (2, len(net.config.levels), 9, 16)
    torch.testing.assert_close(fast, ref, atol=1e-5, rtol=1e-5)


def test_images_to_tensor_accepts_uint8_nhwc_and_float_nchw():
    u8 = torch.randint(0, 256, (2, 36, 64, 3), dtype=torch.uint8)
    a = images_to_tensor(u8)
    b = images_to_tensor(u8.permute(0, 3, 1, 2).float() / 255)
    assert a.shape == (2, 3, 36, 64)
    torch.testing.assert_close(a, b)
    with pytest.raises(ValueError, match="4 dims"):
        images_to_tensor(u8[0])
    with pytest.raises(ValueError, match="3 colour channels"):
        images_to_tensor(torch.zeros(2, 4, 36, 64))


def test_groupwise_correlation_and_soft_argmin_hand_cases():
    left = torch.arange(8.0).view(1, 4, 1, 2)  # channels 0..3, width 2
    right = torch.ones(1, 4, 1, 2)
    vol = groupwise_correlation_volume(left, right, levels=2, groups=2)  # (1, 2, 2, 1, 2)
    # group 0 = channels 0,1: at x=0 values (0, 2) -> mean 1; at x=1 (1, 3) -> 2
    assert vol[0, 0, 0, 0].tolist() == [1.0, 2.0]
    assert vol[0, 0, 1, 0].tolist() == [0.0, 2.0]  # disparity 1 is undefined at x = 0
    cost = torch.tensor([0.0, 0.0, 100.0]).view(1, 3, 1, 1)
    assert soft_argmin(cost).item() == pytest.approx(2.0)


def test_msnet3d_shapes_train_and_eval():
    assert MSNet3DConfig(camera=TINY).disparity_range == 32  # 192 · 64/672 = 18.3 -> next multiple of 16
    assert MSNet3DConfig(camera=CameraSpec(336, 188)).disparity_range == 96
    net = MSNet3D(MSNet3DConfig(camera=TINY, max_disparity=16))
    x = torch.randn(2, 3, 36, 64)
    outs = net(x, x)
    assert len(outs) == 4 and all(o.shape == (2, 36, 64) for o in outs)
    net.eval()
    with torch.no_grad():
        d = net(x, x)
    assert d.shape == (2, 36, 64) and float(d.min()) >= 0 and float(d.max()) <= 15
    with pytest.raises(ValueError, match="multiple of 16"):
        MSNet3DConfig(max_disparity=20)


def test_mono_depth_unet_range():
    from stereonav.perception.monodepth.modeling import MonoDepthNet, log_depth_l1

    net = MonoDepthNet(0.1, 10.0).eval()
    with torch.no_grad():
        d = net(torch.randn(2, 3, 36, 64))
    assert d.shape == (2, 36, 64) and float(d.min()) >= 0.1 - 1e-6 and float(d.max()) <= 10.0 + 1e-4
    gt = torch.full((2, 36, 64), 2.0)
    assert log_depth_l1(gt.clone(), gt, zfar=20.0, max_depth=10.0).item() == pytest.approx(0.0)
    far = torch.full((2, 36, 64), 20.0)  # at the far plane: no valid pixel -> zero loss
    assert log_depth_l1(d, far, zfar=20.0, max_depth=10.0).item() == 0.0


def test_depth_anything_adapter_on_a_tiny_random_config():
    pytest.importorskip("transformers")
    from stereonav.perception.monodepth.depth_anything import DepthAnythingAdapter, tiny_depth_anything_config

    adapter = DepthAnythingAdapter.from_config(tiny_depth_anything_config(), input_width=56)
    with torch.no_grad():
        adapter.shift.fill_(0.5)  # inverse depth 0.5 + … -> depths inside the clip range
    depth = adapter(torch.randn(2, 3, 36, 64))
    assert depth.shape == (2, 36, 64) and torch.isfinite(depth).all()
    depth.mean().backward()
    assert adapter.shift.grad is not None and adapter.shift.grad.abs() > 0  # the affine head learns
    assert all(p.grad is None for p in adapter.model.parameters())  # the backbone is frozen


def test_resnet_loads_a_local_state_dict_and_reports_a_bad_one(tmp_path):
    from torchvision.models import resnet18

    from stereonav.errors import CheckpointError
    from stereonav.perception.resnet import ResNetEncoder

    ref = resnet18(weights=None)
    torch.save(ref.state_dict(), tmp_path / "r18.pth")
    enc = ResNetEncoder(3, 256, str(tmp_path / "r18.pth"))
    torch.testing.assert_close(enc.net.layer1[0].conv1.weight, ref.layer1[0].conv1.weight)
    depth_enc = ResNetEncoder(1, 256, str(tmp_path / "r18.pth"))  # RGB filters summed
    torch.testing.assert_close(depth_enc.net.conv1.weight, ref.conv1.weight.sum(1, keepdim=True))
    torch.save({"nope": torch.zeros(1)}, tmp_path / "bad.pth")
    with pytest.raises(CheckpointError, match="not a torchvision ResNet-18"):
        ResNetEncoder(3, 256, str(tmp_path / "bad.pth"))
    with pytest.raises(CheckpointError, match="not found"):
        ResNetEncoder(3, 256, str(tmp_path / "missing.pth"))


def test_weighted_bce_against_hand_computed_case():
    from stereonav.perception.losses import weighted_bce

    pred = torch.tensor([0.5, 0.5, 0.9, 0.1])
    target = torch.tensor([1.0, 0.0, 1.0, 0.0])
    w = 10.0
    expected = -(w * math.log(0.5) + math.log(0.5) + w * math.log(0.9) + math.log(0.9)) / 4
    assert float(weighted_bce(pred, target, w)) == pytest.approx(expected, rel=1e-5)
    assert torch.isfinite(weighted_bce(torch.tensor([0.0, 1.0]), torch.tensor([1.0, 0.0]), w))  # clamped
    preds = {8: torch.full((1, 8, 8, 8), 0.5)}
    voxels = torch.zeros(1, 64, 64, 64)
    iou_only, _ = multilevel_iou_loss(preds, voxels)
    both, logs = multilevel_iou_loss(preds, voxels, bce_weight=0.5)
    assert float(both - iou_only) == pytest.approx(0.5 * math.log(2), rel=1e-5) and "bce" in logs


def test_slim_half_resolution_network_takes_full_size_images():
    cam = CameraSpec(336, 188)
    authors = StereoVoxelNetConfig(camera=cam)
    slim = StereoVoxelNetConfig(camera=cam, extractor_blocks=(1, 4, 1, 1), fc_hidden=128, input_scale=2,
                                latent_norm=True)
    # the pooled pair is 168×94: its features are at 1/8 of the camera's pixels, so the levels are
    # f·B/z / 8 (max_disparity stays in the camera's pixels: z = 0.1 m, 202 px, is still dropped)
    assert slim.levels == disparity_levels(cam, GridSpec(), feature_stride=8) == [0, 1, 2, 3, 5]
    n_authors = sum(p.numel() for p in StereoVoxelNet(authors).parameters())
    net = StereoVoxelNet(slim).eval()
    assert sum(p.numel() for p in net.parameters()) < 0.6 * n_authors
    left, right = torch.rand(2, 3, 188, 336), torch.rand(2, 3, 188, 336)
    with torch.no_grad():
        out = net(left, right)
        latent = net.encoder(net.cost_volume(*net.features(left, right)))
    assert {s: tuple(v.shape) for s, v in out.items()} == {s: (2, s, s, s) for s in (8, 16, 32, 64)}
    # the latent norm: zero mean per sample, and a variance that cannot exceed 1 however large the
    # FC outputs grow (at most 1: LayerNorm's ε shrinks the tiny latents of a fresh network)
    assert torch.allclose(latent.mean(1), torch.zeros(2), atol=1e-5)
    assert float(latent.var(1, unbiased=False).max()) <= 1.0 + 1e-4
    huge = net.encoder.norm(1e6 * torch.rand(2, 128))
    assert torch.allclose(huge.var(1, unbiased=False), torch.ones(2), atol=1e-3)
    # a config saved before these fields existed rebuilds the authors' network
    old = {k: v for k, v in authors.to_dict().items()
           if k not in ("extractor_blocks", "fc_hidden", "input_scale", "latent_norm")}
    assert StereoVoxelNetConfig.from_dict(old).extractor_blocks == (3, 16, 3, 3)
    with pytest.raises(ValueError, match="input_scale"):
        StereoVoxelNetConfig(camera=cam, input_scale=3)
    with pytest.raises(ValueError, match="extractor_blocks"):
        StereoVoxelNetConfig(camera=cam, extractor_blocks=(1, 2, 3))


def test_disparity_level_targets_against_hand_computed_case():
    from stereonav.perception.losses import disparity_level_targets

    # f·B = 20.16 (336×188, 0.12 m), features at 1/8: d = 2.52 / z, levels (0, 1, 2, 3, 5)
    depth = torch.tensor([[[2.52, math.inf], [0.84, 0.5]]])
    targets = disparity_level_targets(depth, 20.16, [0, 1, 2, 3, 5], 8, (2, 2))
    assert targets.tolist() == [[[1, 0], [3, 4]]]  # 0.5 m: d = 5.04, nearest level 5 (index 4)
    # pooled to one pixel: the mean disparity (1 + 0 + 3 + 5.04) / 4 = 2.26 is nearest level 2
    assert disparity_level_targets(depth, 20.16, [0, 1, 2, 3, 5], 8, (1, 1)).tolist() == [[[2]]]
    no_return = torch.tensor([[[0.0, math.nan]]])
    assert disparity_level_targets(no_return, 20.16, [0, 1, 2], 8, (1, 2)).tolist() == [[[0, 0]]]
    with pytest.raises(ValueError, match="depth must be"):
        disparity_level_targets(torch.ones(2, 2), 20.16, [0, 1], 8, (1, 1))


def test_disparity_level_loss_rewards_costs_that_peak_at_the_target():
    from stereonav.perception.losses import disparity_level_loss

    target = torch.tensor([[[0, 2], [1, 1]]])  # (B, h, w)
    peaked = torch.nn.functional.one_hot(target, 3).permute(0, 3, 1, 2).float() * 5.0  # (B, L, h, w)
    loss, accuracy = disparity_level_loss(peaked, target)
    assert float(accuracy) == 1.0
    assert float(loss) == pytest.approx(-math.log(math.exp(5) / (math.exp(5) + 2)), rel=1e-5)
    flat_loss, _ = disparity_level_loss(torch.zeros(1, 3, 2, 2), target)
    assert float(flat_loss) == pytest.approx(math.log(3), rel=1e-5)
    cooler, _ = disparity_level_loss(peaked / 10.0, target, temperature=0.1)  # the same logits
    assert float(cooler) == pytest.approx(float(loss), rel=1e-5)
    with pytest.raises(ValueError, match="temperature"):
        disparity_level_loss(peaked, target, temperature=0.0)
    with pytest.raises(ValueError, match="disagree"):
        disparity_level_loss(torch.zeros(1, 3, 2, 2), torch.zeros(1, 3, 3, dtype=torch.long))


def test_snn_disparity_loss_adds_its_weighted_term_and_needs_depth():
    from stereonav.constants import DEPTH, LEFT, RIGHT, VOXELS
    from stereonav.policy.snn.configuration import SNNConfig
    from stereonav.policy.snn.modeling import SNNModel

    cam = CameraSpec(96, 64)
    cfg = SNNConfig(camera=cam, stage="perception", extractor_blocks=(1, 1, 1, 1), fc_hidden=16,
                    disparity_loss_weight=0.5)
    model = SNNModel(cfg).eval()  # eval: BatchNorm gives the same forward twice
    assert DEPTH in model.batch_keys("perception") and DEPTH in model.batch_keys("joint")
    assert DEPTH not in model.batch_keys("policy")
    torch.manual_seed(0)
    batch = {LEFT: torch.rand(2, 3, 64, 96), RIGHT: torch.rand(2, 3, 64, 96),
             VOXELS: (torch.rand(2, 64, 64, 64) > 0.97).to(torch.uint8), DEPTH: torch.full((2, 64, 96), 1.5)}
    with torch.no_grad():
        with_aux, logs = model(batch)
        model.config.disparity_loss_weight = 0.0
        without, _ = model(batch)
    assert float(with_aux - without) == pytest.approx(0.5 * float(logs["disparity_ce"]), rel=1e-4)
    assert 0.0 <= float(logs["disparity_accuracy"]) <= 1.0
    model.config.disparity_loss_weight = 0.5
    with pytest.raises(KeyError, match="depth"):
        model({k: v for k, v in batch.items() if k != DEPTH})
    with pytest.raises(ValueError, match="must be"):
        model({**batch, DEPTH: torch.ones(2, 32, 48)})
    with pytest.raises(ValueError, match="disparity_loss_weight"):
        SNNConfig(camera=cam, disparity_loss_weight=-1.0)
