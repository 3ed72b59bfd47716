"""Policy module, every method's model contract, checkpoints and the learned agent."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from stereonav.constants import ACTION, DEPTH, GOAL, LEFT, RIGHT, VOXELS
from stereonav.errors import CheckpointError
from stereonav.geometry import CameraSpec, GridSpec
from stereonav.policy import build_model, learned_methods
from stereonav.policy.agent import LearnedAgent
from stereonav.policy.checkpoint import load_checkpoint, save_checkpoint
from stereonav.policy.modules import ObstacleEncoder, PolicyModule

TINY = CameraSpec(64, 36)


def make_batch(b: int = 2, cam: CameraSpec = TINY, n: int = 64, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {
        LEFT: torch.randint(0, 256, (b, cam.height, cam.width, 3), dtype=torch.uint8, generator=g),
        RIGHT: torch.randint(0, 256, (b, cam.height, cam.width, 3), dtype=torch.uint8, generator=g),
        DEPTH: torch.rand(b, cam.height, cam.width, generator=g) * 5 + 0.5,
        VOXELS: (torch.rand(b, n, n, n, generator=g) < 0.05).to(torch.uint8),
        GOAL: torch.randn(b, 3, generator=g),
        ACTION: torch.randn(b, 2, generator=g),
    }


@pytest.mark.parametrize("n", [64, 16, 4])
def test_obstacle_encoder_gives_256_features_for_each_grid(n):
    enc = ObstacleEncoder(n)
    assert enc(torch.rand(2, n, n, n)).shape == (2, 256)
    with pytest.raises(ValueError, match=f"\\(B, {n}, {n}, {n}\\)"):
        enc(torch.rand(2, n + 1, n + 1, n + 1))


def test_obstacle_encoder_64_is_the_papers_layer_stack():
    convs = [m for m in ObstacleEncoder(64).modules() if isinstance(m, torch.nn.Conv3d)]
    assert [c.out_channels for c in convs] == [4, 8, 16, 32]
    assert all(c.kernel_size == (4, 4, 4) and c.stride == (2, 2, 2) and c.padding == (0, 0, 0) for c in convs)
    with pytest.raises(ValueError, match="no obstacle encoder"):
        ObstacleEncoder(32)


def test_policy_module_shapes_and_signed_turn_rate():
    torch.manual_seed(0)
    policy = PolicyModule()
    out = policy(torch.randn(64, 256), torch.randn(64, 3))
    assert out.shape == (64, 2)
    assert (out[:, 1] < 0).any() and (out[:, 1] > 0).any()  # the last layer is linear
    bns = [m for m in policy.modules() if isinstance(m, torch.nn.BatchNorm1d)]
    assert len(bns) == 3 and len([m for m in policy.head.modules() if isinstance(m, torch.nn.Linear)]) == 4


@pytest.mark.parametrize("method", learned_methods())
def test_every_method_trains_each_stage_and_predicts(method):
    torch.manual_seed(0)
    small = {"snn": {"policy_grid": 4}, "stereo-depth": {"max_disparity": 16}}.get(method, {})
    model = build_model(method, camera=TINY, **small)
    batch = make_batch()
    for stage in model.config.stages:
        model.set_stage(stage).train()
        loss, logs = model(batch)
        assert torch.isfinite(loss) and logs["loss"] == pytest.approx(loss.item())
        if loss.requires_grad:
            loss.backward()
    model.eval()
    with torch.inference_mode():
        action = model.predict_action(batch)
    assert action.shape == (2, 2) and torch.isfinite(action).all()
    with pytest.raises(ValueError, match="stage"):
        model.set_stage("nonsense")


def test_snn_joint_policy_loss_reaches_the_perception_weights():
    torch.manual_seed(0)
    model = build_model("snn", camera=TINY, policy_grid=4, stage="joint").train()
    batch = make_batch()
    preds = model.predict_voxels(batch)
    loss_o, _ = model.policy_loss(batch, model.obstacle_encoder(preds[4]))  # policy loss only
    loss_o.backward()
    first = model.perception.feature_extraction.stem[0].conv[0].weight.grad
    assert first is not None and first.abs().sum() > 0
    assert model.perception.cost_volume.reduce3d[0].weight.grad.abs().sum() > 0
    # the policy stage trains on ground-truth grids only: no gradient into the perception
    model.zero_grad(set_to_none=True)
    model.set_stage("policy")
    model(batch)[0].backward()
    assert all(p.grad is None for p in model.perception.parameters())
    assert model.obstacle_encoder.convs[0].weight.grad is not None


def test_depth_baseline_policy_stage_freezes_the_depth_net():
    model = build_model("mono-depth", camera=TINY, stage="policy").train()
    assert not model.depth_net.training
    model(make_batch())[0].backward()
    assert all(p.grad is None for p in model.depth_net.parameters())
    assert model.encoder.net.conv1.weight.grad is not None


def test_stereo_depth_at_half_scale_matches_small_and_answers_full_resolution():
    cam = CameraSpec(96, 54)
    model = build_model("stereo-depth", camera=cam, stereo_scale=0.5, stage="depth", pretrained=False)
    assert model.config.matcher_camera().resolution == (48, 27)
    # the matcher's range (16 px at 48 px wide) covers 32 full-resolution px: the same nearest depth
    assert model.depth_net.max_disparity == 16 and model.disparity_range == 32
    full = build_model("stereo-depth", camera=cam, stage="depth", pretrained=False)
    assert full.disparity_range == 32  # 192·96/672 rounded up to 16
    batch = make_batch(2, cam)
    outs = model.train().predict_disparity(batch)
    assert len(outs) == 4 and all(tuple(o.shape) == (2, 54, 96) for o in outs)
    model.depth_loss(batch)[0].backward()
    assert all(p.grad is not None for p in model.depth_net.feature_extraction.parameters() if p.requires_grad)
    # a constant matcher disparity of 5 px at half scale is 10 px at full resolution
    model.eval()
    model.depth_net.forward = lambda left, right: torch.full((left.shape[0], *left.shape[-2:]), 5.0)
    disp = model.predict_disparity(batch)
    assert tuple(disp.shape) == (2, 54, 96) and torch.allclose(disp, torch.full_like(disp, 10.0))
    with pytest.raises(ValueError, match="stereo_scale"):
        build_model("stereo-depth", camera=cam, stereo_scale=1.5, pretrained=False)
    with pytest.raises(ValueError, match="multiple of 16"):
        build_model("stereo-depth", camera=cam, stereo_scale=0.5, max_disparity=48, pretrained=False)


def test_wrong_inputs_are_named_clearly():
    model = build_model("snn", camera=TINY, policy_grid=4).eval()
    big = make_batch(cam=CameraSpec(96, 56))
    with pytest.raises(ValueError, match=r"96x56.*built for 64x36"):
        model.predict_action(big)
    batch = make_batch()
    batch[GOAL] = torch.zeros(2, 2)
    with pytest.raises(ValueError, match=r"goal must be \(B, 3\)"):
        model.predict_action(batch)
    batch = make_batch()
    batch[GOAL] = torch.zeros(3, 3)
    with pytest.raises(ValueError, match="2 observations but 3 goals"):
        model.predict_action(batch)
    batch = make_batch(n=32)
    with pytest.raises(ValueError, match=r"\(B, 64, 64, 64\)"):
        model.set_stage("perception")(batch)
    del batch[VOXELS]
    with pytest.raises(KeyError, match="voxels"):
        model(batch)


def test_checkpoint_round_trip_and_mismatches(tmp_path):
    torch.manual_seed(0)
    model = build_model("snn", camera=TINY, policy_grid=16, stage="policy").eval()
    path = save_checkpoint(tmp_path / "ck" / "snn.pt", model, model.config, "snn", extra={"epoch": 3, "val": [0.5]})
    assert [p.name for p in path.parent.iterdir()] == ["snn.pt"]  # no temporary file left behind
    loaded, config, extra = load_checkpoint(path, expected_method="snn", expected_grid=16)
    assert config.to_dict() == model.config.to_dict() and extra == {"epoch": 3, "val": [0.5]}
    batch = make_batch()
    with torch.inference_mode():
        torch.testing.assert_close(loaded.predict_action(batch), model.predict_action(batch))
    with pytest.raises(CheckpointError, match="'snn' checkpoint, expected 'resnet'"):
        load_checkpoint(path, expected_method="resnet")
    with pytest.raises(CheckpointError, match="16³ policy grid, expected 64³"):
        load_checkpoint(path, expected_grid=64)
    with pytest.raises(CheckpointError, match="trained on grid"):
        load_checkpoint(path, expected_grid=GridSpec(n=32))
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        load_checkpoint(tmp_path / "junk.pt")
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "missing.pt")
    with pytest.raises(TypeError, match="plain values"):
        save_checkpoint(tmp_path / "x.pt", model, model.config, "snn", extra={"obj": object()})


def test_checkpoint_with_mismatched_weights_is_refused(tmp_path):
    small = build_model("gt-grid", policy_grid=4)
    path = save_checkpoint(tmp_path / "g.pt", small, small.config, "gt-grid")
    payload = torch.load(path, weights_only=True)
    payload["config"]["policy_grid"] = 16  # config says 16³, the weights are the 4³ encoder's
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match="weights do not fit"):
        load_checkpoint(path)


def test_learned_agent_acts_and_checks_observations():
    model = build_model("snn", camera=TINY, policy_grid=4)
    agent = LearnedAgent(model, TINY, GridSpec())
    assert agent.privileged is False
    rng = np.random.default_rng(0)
    obs = {
        LEFT: rng.integers(0, 256, (36, 64, 3), dtype=np.uint8),
        RIGHT: rng.integers(0, 256, (36, 64, 3), dtype=np.uint8),
        GOAL: np.array([2.0, 1.0, 0.0], dtype=np.float32),
    }
    agent.reset({})
    action = agent.act(obs, {})
    assert action.dtype == np.float32 and action.shape == (2,)
    assert 0.0 <= action[0] <= 0.5 and -1.0 <= action[1] <= 1.0
    with pytest.raises(ValueError, match=r"expected \(H, W, 3\) = \(36, 64, 3\)"):
        agent.act({**obs, LEFT: obs[LEFT][:20]}, {})
    with pytest.raises(ValueError, match="built for 64x36"):
        LearnedAgent(model, CameraSpec(96, 56), GridSpec())
    gt_agent = LearnedAgent(build_model("gt-grid", camera=TINY), TINY, GridSpec())
    with pytest.raises(KeyError, match="VOXELS"):
        gt_agent.act(obs, {})
    vox = (rng.random((64, 64, 64)) < 0.05).astype(np.uint8)
    assert gt_agent.act({**obs, VOXELS: vox}, {}).shape == (2,)
