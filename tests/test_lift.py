"""The lift voxel decoder: projection against hand-computed pixels, shapes, and what it refuses."""

from __future__ import annotations

import math

import pytest
import torch

from lift_evidence import loads_with_the_same_voxels
from stereonav.geometry import CameraSpec, GridSpec
from stereonav.perception.stereovoxelnet.configuration import StereoVoxelNetConfig
from stereonav.perception.stereovoxelnet.lift import projection_grid
from stereonav.perception.stereovoxelnet.modeling import StereoVoxelNet
from stereonav.policy.snn.configuration import SNNConfig


def test_projection_of_a_voxel_centre_matches_the_pinhole_by_hand():
    cam = CameraSpec(336, 188)  # fx = 168 (90° hfov), cx = 167.5, cy = 93.5, B = 0.12, h_cam = 0.5
    grid = GridSpec()
    left, right, inside = projection_grid(cam, grid, 64, (47, 84), 4)
    # Voxel [ix, iy, iz] = [32, 4, 19]: centre x = -3.2 + 3.25 = 0.05 (left), y = 0.45, z = 1.95.
    ix, iy, iz = 32, 4, 19
    u_l = 167.5 - 168.0 * 0.05 / 1.95
    v = 93.5 + 168.0 * (0.5 - 0.45) / 1.95
    u_r = u_l - 168.0 * 0.12 / 1.95
    gx_l, gy = left[ix * 64 + iy, iz].tolist()
    gx_r, gy_r = right[ix * 64 + iy, iz].tolist()
    assert gx_l == pytest.approx((2 * u_l + 1) / 336 - 1, abs=1e-5)
    assert gx_r == pytest.approx((2 * u_r + 1) / 336 - 1, abs=1e-5)
    assert gy == pytest.approx((2 * v + 1) / 188 - 1, abs=1e-5) and gy_r == gy
    assert inside[ix, iy, iz] == 1
    # Far to the left near the camera (x = 3.15, z = 0.05) is outside the 90° view.
    assert inside[63, 4, 0] == 0
    # The covered width counts the padded feature cells: 85 cells of 4 pixels for 336 + padding.
    wide, _, _ = projection_grid(cam, grid, 64, (47, 85), 4)
    assert wide[ix * 64 + iy, iz, 0].item() == pytest.approx((2 * u_l + 1) / 340 - 1, abs=1e-5)


def test_lift_samples_the_feature_where_the_voxel_projects():
    """A feature map that is 1 in one cell only lights the voxels whose ray passes through it."""
    cam = CameraSpec(64, 32)
    left, right, _ = projection_grid(cam, GridSpec(), 64, (8, 16), 4)
    feat = torch.zeros(1, 1, 8, 16)
    feat[0, 0, 4, 8] = 1.0
    sampled = torch.nn.functional.grid_sample(feat, left[None], align_corners=False).view(64, 64, 64)
    ix, iy, iz = (int(i) for i in torch.nonzero(sampled == sampled.max())[0])
    c = lambda i: (i + 0.5) * 0.1  # noqa: E731
    u = cam.cx - cam.fx * (c(ix) - 3.2) / c(iz)
    v = cam.cy + cam.fy * (0.5 - c(iy)) / c(iz)
    assert math.floor(u / 4) == 8 and math.floor(v / 4) == 4


@pytest.mark.parametrize(("input_scale", "half"), [(1, False), (2, False), (2, True)])
def test_lift_network_shapes_and_feature_size(input_scale, half):
    cfg = StereoVoxelNetConfig(camera=CameraSpec(96, 54), extractor_blocks=(1, 1, 1, 1), fc_hidden=16,
                               input_scale=input_scale, voxel_decoder="lift", lift_half_matching=half)
    net = StereoVoxelNet(cfg)
    left, right = torch.randn(2, 3, 54, 96), torch.randn(2, 3, 54, 96)
    (feat_l, _), (half_l, _) = net.features_with_half(left, right)
    assert tuple(feat_l.shape[-2:]) == cfg.feature_size and tuple(half_l.shape[-2:]) == cfg.half_feature_size
    out = net(left, right)
    assert {k: tuple(v.shape) for k, v in out.items()} == {s: (2, s, s, s) for s in (8, 16, 32, 64)}
    assert all(float(v.detach().min()) >= 0 and float(v.detach().max()) <= 1 for v in out.values())
    # 8³ is the max-pool of 16³, so the coarse heads agree where both read.
    assert torch.allclose(out[8], torch.nn.functional.max_pool3d(out[16][:, None], 2)[:, 0])
    net.eval()
    assert set(net(left, right, only_finest=True)) == {64}
    with pytest.raises(ValueError, match="left image has size 128x54 .* built for 96x54"):
        net(torch.randn(1, 3, 54, 128), torch.randn(1, 3, 54, 128))


def test_plane_sweep_peaks_at_the_disparity_the_right_image_is_shifted_by():
    """Right features = left features moved 3 cells left (a fronto-parallel surface at 3 cells of
    disparity): every pixel whose match lies inside the right image peaks at that level."""
    cfg = StereoVoxelNetConfig(camera=CameraSpec(96, 54), extractor_blocks=(1, 1, 1, 1), fc_hidden=16,
                               input_scale=2, voxel_decoder="lift")
    lift = StereoVoxelNet(cfg).lift
    assert lift is not None and lift.match_stride == 8
    with torch.no_grad():  # the matching map is the first 16 feature channels, as they are
        lift.match.weight.zero_()
        lift.match.bias.zero_()
        lift.match.weight[:, :16, 0, 0] = torch.eye(16)
    torch.manual_seed(0)
    h, w = cfg.feature_size
    feat_l = torch.randn(1, 32, h, w)
    feat_r = torch.zeros_like(feat_l)
    feat_r[..., :-3] = feat_l[..., 3:]  # a point at column u on the left is at u − 3 on the right
    with torch.no_grad():
        sweep = lift.plane_sweep(feat_l, feat_r)  # (1, L, h, w)
    levels = lift.sweep_disparities
    assert sweep.shape == (1, len(levels), h, w) and levels[:3] == [0.0, 4.0, 8.0] and levels[-1] == 96.0
    peak = sweep[0, :, :, 3:].argmax(dim=0)  # columns whose match is inside the right image
    assert bool((peak == levels.index(24.0)).all())  # 3 cells of 8 px
    # at its own disparity a pixel's value is the mean square of its matching channels
    assert float(sweep[0, levels.index(24.0), 2, 5]) == pytest.approx(float((feat_l[0, :16, 2, 5] ** 2).mean()), rel=1e-5)


def test_lift_snn_disparity_loss_teaches_the_matching_channels():
    from stereonav.constants import DEPTH, LEFT, RIGHT, VOXELS
    from stereonav.policy.snn.modeling import SNNModel

    cam = CameraSpec(96, 64)
    cfg = SNNConfig(camera=cam, stage="perception", extractor_blocks=(1, 1, 1, 1), input_scale=2,
                    voxel_decoder="lift", disparity_loss_weight=0.5)
    model = SNNModel(cfg).eval()
    torch.manual_seed(0)
    batch = {LEFT: torch.rand(1, 3, 64, 96), RIGHT: torch.rand(1, 3, 64, 96),
             VOXELS: (torch.rand(1, 64, 64, 64) > 0.97).to(torch.uint8), DEPTH: torch.full((1, 64, 96), 1.5)}
    loss, logs = model(batch)
    loss.backward()
    assert model.perception.lift is not None and model.perception.lift.match.weight.grad is not None
    with torch.no_grad():
        model.config.disparity_loss_weight = 0.0
        without, logs0 = model(batch)
    assert "disparity_ce" in logs and "disparity_ce" not in logs0
    assert float(loss.detach() - without) == pytest.approx(0.5 * float(logs["disparity_ce"]), rel=1e-4)


def test_ray_evidence_reads_where_the_pixels_match_lies():
    """A sweep that peaks at one level everywhere (a wall at that disparity): each voxel reads
    probability ≈ 1 of the surface at its depth where its disparity is that level's, and ≈ 1 of
    the surface beyond it where the voxel is nearer than the wall (free space), ≈ 0 where farther."""
    cam = CameraSpec(96, 54)
    cfg = StereoVoxelNetConfig(camera=cam, extractor_blocks=(1, 1, 1, 1), fc_hidden=16, input_scale=2,
                               voxel_decoder="lift", lift_ray_evidence=True)
    lift = StereoVoxelNet(cfg).lift
    assert lift is not None
    levels = lift.sweep_disparities
    k, step = 2, levels[1] - levels[0]  # the wall at 8 px (0.7 m for this small camera)
    h, w = cfg.feature_size
    sweep = torch.zeros(1, len(levels), h, w)
    sweep[:, k] = 100.0
    with torch.no_grad():
        at, beyond = lift.ray_features(sweep, 64)[0]  # (64, 64, 64) each, [x, y, z]
    grid = GridSpec()
    size = grid.voxel_size
    z = (torch.arange(64, dtype=torch.float64) + 0.5) * size
    centre = cam.fx * cam.baseline / z / step  # the level of each z slice's centre, by hand
    back = cam.fx * cam.baseline / (z + size / 2) / step
    # a row of voxels along the optical axis (middle x, the camera's height), where they project well inside
    ix = int((-grid.x_min) / size)
    iy = int(cam.mount_height / size)
    left, _, _ = projection_grid(cam, grid, 64, (h, w), lift.match_stride)
    well_inside = (left.view(64, 64, 64, 2)[ix, iy].abs() < 0.9).all(dim=-1)  # (64,) over z
    centre, back, at, beyond = (t[well_inside] for t in (centre, back, at[ix, iy], beyond[ix, iy]))
    # linear in the level between neighbours: 1 − |level − k| near the wall's level, 0 beyond one level
    inside = centre <= len(levels) - 1
    expected = (1.0 - (centre - k).abs()).clamp(min=0.0)
    assert torch.allclose(at[inside].double(), expected[inside], atol=1e-3)
    near = (back >= k + 1) & (back <= len(levels) - 1)  # nearer than the wall, back face included
    far = centre <= k - 0.5
    assert bool(near.any()) and bool(far.any())
    assert float(beyond[near].min()) > 0.99
    assert float(beyond[far].max()) < 0.01


def test_ray_evidence_starts_as_the_plain_lift_and_learns():
    """Its two convolutions start at zero, so a plain lift's weights give the same voxels; the
    occupancy loss then reaches them and, through the sweep, the matching channels."""
    cam = CameraSpec(96, 54)
    kw = dict(camera=cam, extractor_blocks=(1, 1, 1, 1), fc_hidden=16, input_scale=2, voxel_decoder="lift")
    plain, ray = StereoVoxelNet(StereoVoxelNetConfig(**kw)), StereoVoxelNet(StereoVoxelNetConfig(**kw, lift_ray_evidence=True))
    left, right = loads_with_the_same_voxels(plain, ray, ["lift.ray32.bias", "lift.ray32.weight", "lift.ray64.bias",
                                                          "lift.ray64.weight", "lift.ray_log_scale"])
    ray.train()
    out, sweep = ray.forward_with_cost(left, right, sweep=True)
    assert sweep is not None and sweep.shape[1] == len(ray.lift.sweep_disparities)
    out[64].mean().backward()
    lift = ray.lift
    assert float(lift.ray64.weight.grad.abs().sum()) > 0 and float(lift.ray32.weight.grad.abs().sum()) > 0
    # the evidence is differentiable in the sweep, so the occupancy loss also trains the matching
    cost = sweep.detach().requires_grad_()
    (lift.ray_features(cost, 32) * torch.rand(1, 2, 32, 32, 32)).sum().backward()
    assert cost.grad is not None and float(cost.grad.abs().sum()) > 0
    assert lift.ray_log_scale.grad is not None


def test_lift_is_refused_where_it_cannot_work():
    with pytest.raises(ValueError, match="voxel_decoder"):
        StereoVoxelNetConfig(voxel_decoder="mlp")
    with pytest.raises(ValueError, match="lift_half_matching"):
        StereoVoxelNetConfig(lift_half_matching=True)
    with pytest.raises(ValueError, match="lift_ray_evidence"):
        StereoVoxelNetConfig(lift_ray_evidence=True)
    with pytest.raises(ValueError, match="64³"):
        StereoVoxelNetConfig(output_grid=16, voxel_decoder="lift")
    cfg = StereoVoxelNetConfig(voxel_decoder="lift")
    assert StereoVoxelNetConfig.from_dict(cfg.to_dict()).voxel_decoder == "lift"
    old = cfg.to_dict()
    del old["voxel_decoder"]  # checkpoints from before the field: the authors' decoder
    assert StereoVoxelNetConfig.from_dict(old).voxel_decoder == "latent"


@pytest.mark.parametrize(("ray_evidence", "census_evidence"), [(False, False), (True, False), (True, True)])
def test_lift_snn_exports_to_onnx_with_parity(tmp_path, ray_evidence, census_evidence):
    pytest.importorskip("onnxruntime")
    import numpy as np

    from stereonav import constants as K
    from stereonav.policy.export import OnnxModel, export_onnx
    from stereonav.policy.factory import build_model

    torch.manual_seed(0)
    model = build_model("snn", camera=CameraSpec(96, 54), guidance="waypoint", head="classification", norm="layer",
                        voxel_decoder="lift", extractor_blocks=(1, 1, 1, 1), input_scale=2,
                        lift_ray_evidence=ray_evidence, lift_census_evidence=census_evidence).eval()
    if ray_evidence:  # read the evidence (its convolutions start at zero)
        with torch.no_grad():
            model.perception.lift.ray64.weight.fill_(0.5)
            model.perception.lift.ray32.weight.normal_()
    if census_evidence:
        with torch.no_grad():
            model.perception.lift.census64.weight.view(-1)[:] = torch.tensor([0.2, -0.4])
            model.perception.lift.census32.weight.normal_()
    rng = np.random.default_rng(1)
    batch = {K.LEFT: torch.from_numpy(rng.integers(0, 255, (1, 54, 96, 3), dtype=np.uint8)),
             K.RIGHT: torch.from_numpy(rng.integers(0, 255, (1, 54, 96, 3), dtype=np.uint8)),
             K.GOAL: torch.tensor([[2.0, 0.6, 0.8]]), K.WAYPOINT: torch.tensor([[0.4, 0.0, 1.0]])}
    meta = export_onnx(model, "snn", tmp_path / "onnx", parity_batches=[batch])
    assert meta["parity"]["actions_equal"] == 1 and meta["parity"]["max_abs_voxels"] < 1e-3
    with torch.inference_mode():
        h_t, v_t = model.perceive(batch)
    h_o, v_o = OnnxModel(tmp_path / "onnx").perceive(batch)
    assert torch.allclose(h_t, h_o, atol=1e-3) and torch.allclose(v_t, v_o, atol=1e-3)


def test_ray_evidence_checkpoint_script_carves_the_voxels_its_own_sweep_sees_through(tmp_path, monkeypatch):
    """scripts/ray_evidence_checkpoint.py: the same weights, ray evidence on at the set weights, so
    the 64³ voxels can only lose probability (beyond ≥ 0, at-weight 0) and the coarser heads keep theirs."""
    import runpy
    import sys
    from pathlib import Path

    from stereonav.policy.checkpoint import load_checkpoint, save_checkpoint
    from stereonav.policy.factory import build_model

    torch.manual_seed(0)
    kw = dict(camera=CameraSpec(96, 54), voxel_decoder="lift", extractor_blocks=(1, 1, 1, 1), input_scale=2)
    model = build_model("snn", **kw).eval()
    save_checkpoint(tmp_path / "plain.pt", model, model.config, "snn")
    script = Path(__file__).resolve().parents[1] / "scripts" / "ray_evidence_checkpoint.py"
    monkeypatch.setattr(sys, "argv", [str(script), str(tmp_path / "plain.pt"), str(tmp_path / "ray.pt"),
                                      "--beyond-weight", "4"])
    runpy.run_path(str(script), run_name="__main__")
    ray, cfg, _ = load_checkpoint(tmp_path / "ray.pt", expected_method="snn")
    assert cfg.lift_ray_evidence and ray.perception.lift.ray64.weight.flatten().tolist() == [0.0, -4.0]
    left, right = torch.rand(1, 3, 54, 96), torch.rand(1, 3, 54, 96)
    with torch.no_grad():
        a, b = model.perception(left, right), ray.eval().perception(left, right)
    assert torch.equal(a[32], b[32]) and bool((b[64] <= a[64] + 1e-6).all()) and bool((b[64] < a[64] - 1e-3).any())
    with pytest.raises(SystemExit, match="exists"):  # never overwrites
        runpy.run_path(str(script), run_name="__main__")
    # --census: the census evidence turned on at the set weights (stored divided by its gain)
    from stereonav.perception.stereovoxelnet.lift import CENSUS_GAIN

    monkeypatch.setattr(sys, "argv", [str(script), str(tmp_path / "plain.pt"), str(tmp_path / "census.pt"),
                                      "--beyond-weight", "4", "--census"])
    runpy.run_path(str(script), run_name="__main__")
    census, cfg, _ = load_checkpoint(tmp_path / "census.pt", expected_method="snn")
    assert cfg.lift_census_evidence and not cfg.lift_ray_evidence
    assert (census.perception.lift.census64.weight.flatten() * CENSUS_GAIN).tolist() == pytest.approx([0.0, -4.0])
    with torch.no_grad():
        c = census.eval().perception(left, right)
    assert torch.equal(a[32], c[32]) and bool((c[64] <= a[64] + 1e-6).all()) and bool((c[64] < a[64] - 1e-3).any())
