"""The policy recipe's parts: action heads, normalisation, BatchNorm recalibration, lr schedule, fused memory."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch import nn

from stereonav.configs import TrainConfig
from stereonav.geometry.fusion import GridFusion, fuse_episode, robot_to_grid_indices, world_to_robot3
from stereonav.geometry.grid import GridSpec
from stereonav.geometry.robot import RobotSpec
from stereonav.policy import build_model
from stereonav.policy.action_head import ActionBins, decode, head_loss
from stereonav.policy.modules import PolicyModule
from stereonav.train.trainer import epoch_lr, recalibrate_batchnorm

GRID = GridSpec()


# -- the classification head ----------------------------------------------------------------------
def test_bins_encode_decode_round_trip_and_nearest():
    bins = ActionBins(5, 9)
    values = bins.values()
    assert values.shape == (45, 2)
    # every bin centre encodes to itself
    assert torch.equal(bins.encode(values), torch.arange(45))
    # a hand-computed case: v = 0.3 → nearest of (0, .125, .25, .375, .5) is 0.25 (index 2);
    # ω = -0.6 → nearest of (-1, -.75, ..., 1) is -0.5 (index 2): bin 2·9 + 2 = 20
    assert int(bins.encode(torch.tensor([[0.3, -0.6]]))[0]) == 20
    assert values[20].tolist() == pytest.approx([0.25, -0.5])


def test_classification_decodes_within_the_robot_limits():
    robot = RobotSpec()
    bins = ActionBins(5, 9)
    logits = torch.randn(1000, bins.size) * 10
    actions = decode("classification", bins, logits)
    assert actions.shape == (1000, 2)
    assert (actions[:, 0] >= 0).all() and (actions[:, 0] <= robot.v_max + 1e-6).all()
    assert (actions[:, 1].abs() <= robot.w_max + 1e-6).all()
    # out-of-range labels are clamped into the grid, never an invalid class
    assert bins.encode(torch.tensor([[9.0, -9.0], [-1.0, 9.0]])).tolist() == [4 * 9 + 0, 8]


def test_classification_loss_is_cross_entropy_on_the_nearest_bin():
    bins = ActionBins(5, 9)
    target = torch.tensor([[0.0, 1.0], [0.5, 0.0]])  # turn in place left; drive straight
    logits = torch.full((2, bins.size), -20.0)
    logits[0, bins.encode(target[:1])[0]] = 20.0
    logits[1, bins.encode(target[1:])[0]] = 20.0
    loss, logs = head_loss("classification", bins, logits, target)
    assert float(loss) < 1e-6 and logs["bin_accuracy"] == 1.0 and logs["mse"] == pytest.approx(0.0)


def test_a_classification_policy_learns_both_modes_where_regression_averages():
    """Same input, two labels (turn in place / drive): the mean is neither; arg-max picks one."""
    torch.manual_seed(0)
    goal = torch.tensor([[2.0, 1.0, 0.0]]).repeat(10, 1)
    h_o = torch.zeros(10, 256)
    target = torch.tensor([[0.0, 1.0]] * 6 + [[0.5, 0.0]] * 4)
    bins = ActionBins(5, 9)
    out = {}
    for head, outputs in (("regression", 2), ("classification", bins.size)):
        policy = PolicyModule(out_features=outputs, norm="none")
        opt = torch.optim.Adam(policy.parameters(), lr=3e-3)
        for _ in range(200):
            loss, _ = head_loss(head, bins, policy(h_o, goal), target)
            opt.zero_grad()
            loss.backward()
            opt.step()
        with torch.no_grad():
            out[head] = decode(head, bins, policy(h_o[:1], goal[:1]))[0]
    assert out["classification"].tolist() == pytest.approx([0.0, 1.0])  # the majority mode, exactly
    v, w = out["regression"].tolist()
    assert 0.1 < v < 0.4 and 0.3 < w < 0.9  # the average of the two modes: neither turns nor drives


@pytest.mark.parametrize("norm", ["batch", "layer", "none"])
def test_norm_choice_builds_and_layer_norm_has_no_mode_dependence(norm):
    model = build_model("gt-grid", norm=norm)
    kinds = {type(m) for m in model.policy.head.mlp}
    assert (nn.BatchNorm1d in kinds) == (norm == "batch")
    assert (nn.LayerNorm in kinds) == (norm == "layer")
    if norm != "batch":
        batch = {"voxels": (torch.rand(3, 64, 64, 64) < 0.02).to(torch.uint8), "goal": torch.randn(3, 3)}
        model.train()
        with torch.no_grad():
            a = model.predict_action(batch)
        model.eval()
        with torch.no_grad():
            b = model.predict_action(batch)
        assert torch.allclose(a, b)


def test_unknown_head_norm_memory_are_refused():
    for field, value in (("head", "mixture"), ("norm", "group"), ("memory", "lstm")):
        with pytest.raises(ValueError, match=field if field != "norm" else "normalisation"):
            build_model("gt-grid", **{field: value})


# -- BatchNorm recalibration ----------------------------------------------------------------------
class _Toy(nn.Module):
    def __init__(self):
        super().__init__()
        self.fc = nn.Linear(1, 4)
        self.bn = nn.BatchNorm1d(4)
        self.unused = nn.BatchNorm1d(4)  # never on the forward path

    def forward(self, batch):
        y = self.bn(self.fc(batch["x"]))
        return y.sum() * 0, {}


def test_recalibration_gives_the_exact_statistics_and_leaves_unused_layers_alone():
    torch.manual_seed(0)
    model = _Toy().train()
    model.unused.running_mean.fill_(7.0)
    x = torch.randn(500, 1) * 3 + 2
    ds = [{"x": v} for v in x]
    n = recalibrate_batchnorm(model, ds, samples=500, batch_size=50, seed=0, device=torch.device("cpu"))
    assert n == 1
    with torch.no_grad():
        h = model.fc(x)
    assert torch.allclose(model.bn.running_mean, h.mean(0), atol=1e-5)
    # cumulative average of per-batch unbiased variances ≈ the population variance
    assert torch.allclose(model.bn.running_var, h.var(0), rtol=0.05)
    assert torch.all(model.unused.running_mean == 7.0)
    assert model.bn.momentum == 0.1  # restored


def test_epoch_lr_schedules():
    cfg = TrainConfig(lr=1e-3)
    assert epoch_lr(cfg, 5, 10) == 1e-3
    cos = TrainConfig(lr=1e-3, lr_schedule="cosine")
    assert epoch_lr(cos, 0, 10) == pytest.approx(1e-3)
    assert epoch_lr(cos, 5, 10) == pytest.approx(0.5e-3)
    assert epoch_lr(cos, 9, 10) == pytest.approx(1e-3 * 0.5 * (1 + math.cos(math.pi * 0.9)))
    with pytest.raises(ValueError, match="lr_schedule"):
        epoch_lr(TrainConfig(lr_schedule="step"), 0, 1)


# -- fused memory ---------------------------------------------------------------------------------
def _wall_observation(pose, fov=math.pi / 4):
    """The 64³ grid of a wall at world x = 3 m (y ∈ [-1, 1], heights 0.1–1 m) seen within ±fov."""
    pts = np.array([[3.0, y, h] for y in np.arange(-1.0, 1.0, 0.02) for h in np.arange(0.1, 1.0, 0.05)])
    rob = world_to_robot3(pts, pose)
    rob = rob[(rob[:, 0] > 0) & (np.abs(np.arctan2(rob[:, 1], rob[:, 0])) < fov)]
    idx = robot_to_grid_indices(rob, GRID, 0.06)
    vox = np.zeros(GRID.shape, np.uint8)
    vox[idx[:, 0], idx[:, 1], idx[:, 2]] = 1
    return vox


def test_fused_grid_of_a_static_scene_is_invariant_to_the_path_to_a_pose():
    final = (1.0, 0.0, 0.0)
    # two paths that look at the whole wall on the way, then arrive at the same pose
    path_a = [(0.0, 0.0, 0.6), (0.0, 0.0, -0.6), (0.5, 0.3, 0.2), final]
    path_b = [(0.2, -0.2, -0.6), (0.4, 0.1, 0.6), (0.8, 0.0, -0.1), final]
    a = fuse_episode(np.stack([_wall_observation(p) for p in path_a]), np.array(path_a))[-1]
    b = fuse_episode(np.stack([_wall_observation(p) for p in path_b]), np.array(path_b))[-1]
    reordered = fuse_episode(np.stack([_wall_observation(p) for p in path_a[-2::-1] + [final]]),
                             np.array(path_a[-2::-1] + [final]))[-1]
    assert np.array_equal(a, reordered)  # the same observations in another order
    # the same wall seen along another path: the same cells, up to the re-binning at cell borders
    assert abs(int(a.sum()) - int(b.sum())) <= 0.05 * a.sum()
    assert (a & b).sum() >= 0.9 * a.sum()


def test_fusion_remembers_what_left_the_view_and_respects_the_horizon():
    start, turned = (0.0, 0.0, 0.0), (0.0, 0.0, 1.2)  # looking at the wall, then away from it
    fusion = GridFusion(GRID, 0.06)
    seen = fusion.update(_wall_observation(start), start)
    later = fusion.update(_wall_observation(turned), turned)
    assert _wall_observation(turned).sum() < 0.3 * seen.sum()  # little of the wall is in view now
    assert later.sum() >= 0.5 * seen.sum()  # the remembered part is still in the grid
    short = GridFusion(GRID, 0.06, horizon=1)
    short.update(_wall_observation(start), start)
    assert short.update(_wall_observation(turned), turned).sum() == _wall_observation(turned).sum()
    with pytest.raises(ValueError, match="horizon"):
        GridFusion(GRID, 0.06, horizon=0)


def test_obstacle_encoder_fast_first_layer_is_the_same_convolution():
    from stereonav.policy.modules import ObstacleEncoder

    torch.manual_seed(0)
    enc = ObstacleEncoder(64)
    x = (torch.rand(2, 64, 64, 64) < 0.05).float()
    reference = enc.convs(x.unsqueeze(1)).flatten(1)  # the plain Conv3d stack
    assert torch.allclose(enc(x), reference, atol=1e-5)


# -- named recipes ----------------------------------------------------------------------------------
def test_recipes_paper_changes_nothing_ours_sets_the_head_and_the_command_line_wins():
    from stereonav.configs import get_preset
    from stereonav.configs.recipes import apply_recipe

    cpu = get_preset("cpu")
    paper = apply_recipe(cpu, "gt-grid", "paper")
    assert paper.train == cpu.train and paper.model.options == cpu.model.options and paper.recipe == "paper"
    ours = apply_recipe(cpu, "gt-grid", "ours")
    assert ours.model.options["head"] == "classification" and ours.model.options["norm"] == "layer"
    assert ours.train.batch_size == 128 and ours.train.frame_stride == 1
    for image_method in ("sgbm", "resnet", "stereo-depth"):  # image methods keep the preset's optimisation
        assert apply_recipe(cpu, image_method, "ours").train == cpu.train
    snn = apply_recipe(cpu, "snn", "ours")  # ... but SNN's policy stage reads ground-truth grids alone
    assert snn.model.options["head"] == "classification"
    assert (snn.train.batch_size, snn.train.frame_stride, snn.train.perception_epochs) == (8, 10, 20)
    policy = snn.train.for_stage("policy")
    assert (policy.batch_size, policy.frame_stride, policy.lr_schedule) == (128, 1, "cosine")
    assert snn.train.policy_epochs == ours.train.policy_epochs == 8
    assert snn.train.for_stage("joint") is snn.train
    assert snn.train.for_stage("perception").lr_schedule == "cosine"  # the preset's own stage override
    flagged = apply_recipe(cpu, "snn", "ours", train_overrides={"batch_size": 4})  # a flag is every stage's
    assert flagged.train.for_stage("policy").batch_size == 4 and flagged.train.for_stage("policy").frame_stride == 1
    mine = apply_recipe(cpu, "gt-grid", "ours", train_overrides={"batch_size": 32}, model_overrides={"norm": "batch"})
    assert mine.train.batch_size == 32 and mine.model.options["norm"] == "batch"
    smoke = get_preset("smoke")
    assert apply_recipe(smoke, "gt-grid", "ours").train == smoke.train  # sized for tests
    with pytest.raises(ValueError, match="recipe"):
        apply_recipe(cpu, "gt-grid", "best")


def test_ours_guides_every_method_with_voxels_to_map_and_no_other():
    from stereonav.configs import get_preset
    from stereonav.configs.recipes import apply_recipe

    cpu = get_preset("cpu")
    # the depth baselines map the voxels of their predicted depth; resnet has nothing to map
    for method, guided in (("gt-grid", True), ("sgbm", True), ("snn", True), ("resnet", False),
                           ("mono-depth", True), ("stereo-depth", True)):
        options = apply_recipe(cpu, method, "ours").model.options
        assert (options.get("guidance") == "waypoint") is guided, method
        assert "guidance" not in apply_recipe(cpu, method, "paper").model.options
    assert apply_recipe(cpu, "snn", "ours", model_overrides={"guidance": "none"}).model.options["guidance"] == "none"


def test_stage_overrides_name_a_stage_and_fields_that_may_differ():
    from stereonav.configs import TrainConfig

    cfg = TrainConfig(batch_size=8, stage_overrides={"policy": {"batch_size": 128, "lr": 3e-4}})
    assert (cfg.for_stage("policy").batch_size, cfg.for_stage("policy").lr) == (128, 3e-4)
    assert cfg.for_stage("perception") is cfg and cfg.for_stage("policy").stage_overrides == {}
    with pytest.raises(ValueError, match="unknown stage 'polcy'"):
        TrainConfig(stage_overrides={"polcy": {"batch_size": 1}})
    with pytest.raises(ValueError, match="policy_epochs cannot differ per stage"):
        TrainConfig(stage_overrides={"policy": {"policy_epochs": 1}})
