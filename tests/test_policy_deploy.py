"""The learned policy as deployed: BatchNorm's eval mode agrees with its batch statistics once they
are recalibrated, and in closed loop a policy turns toward goals on both sides (docs/policy.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from stereonav.geometry.camera import CameraSpec
from stereonav.policy import build_model
from stereonav.train.trainer import recalibrate_batchnorm


def _goals(n: int, rng: np.random.Generator) -> torch.Tensor:
    theta = rng.uniform(-math.pi, math.pi, n)
    d = rng.uniform(0.5, 5.0, n)
    return torch.tensor(np.stack([d, np.cos(theta), np.sin(theta)], 1), dtype=torch.float32)


def _labels(goal: torch.Tensor) -> torch.Tensor:
    """A goal-seeking teacher: turn toward the goal, drive when it is ahead."""
    theta = torch.atan2(goal[:, 2], goal[:, 1])
    return torch.stack([torch.where(theta.abs() < 0.5, 0.4, 0.0), (1.5 * theta).clamp(-1, 1)], 1)


def _goal_only_policy(steps: int, batch_size: int, lr: float, seed: int = 0):
    """A gt-grid model whose MLP ignores h_o (its weights on h_o held at zero), trained on goals only.

    Trains the policy module alone on batches of ``batch_size`` (h_o = 0), BatchNorm in train mode.
    """
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = build_model("gt-grid", norm="batch", camera=CameraSpec(96, 54))  # small frames: a fast env
    first = model.policy.head.mlp[0]
    with torch.no_grad():
        first.weight[:, :256] = 0.0
    mask = torch.ones_like(first.weight)
    mask[:, :256] = 0.0
    first.weight.register_hook(lambda g: g * mask)
    opt = torch.optim.Adam(model.policy.parameters(), lr=lr)
    model.train()
    for _ in range(steps):
        goal = _goals(batch_size, rng)
        out = model.policy(torch.zeros(batch_size, 256), goal)
        loss = torch.nn.functional.mse_loss(out, _labels(goal))
        opt.zero_grad()
        loss.backward()
        opt.step()
    return model


class _GoalBatches(torch.utils.data.Dataset):
    def __init__(self, goals):
        self.goals = goals

    def __len__(self):
        return len(self.goals)

    def __getitem__(self, i):
        return {"goal": self.goals[i]}


class _PolicyOnly(torch.nn.Module):
    """The stage forward that recalibration runs: the policy MLP on h_o = 0."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, batch):
        goal = batch["goal"]
        return self.model.policy(torch.zeros(len(goal), 256), goal).sum() * 0, {}


def test_eval_mode_agrees_with_batch_statistics_after_recalibration():
    model = _goal_only_policy(steps=300, batch_size=8, lr=1e-3)  # the paper's small batch, lr 1e-3
    rng = np.random.default_rng(123)
    held_out = _goals(512, rng)
    h_o = torch.zeros(512, 256)

    def predict(train_mode: bool) -> torch.Tensor:
        model.train(train_mode)
        with torch.no_grad():
            for m in model.modules():
                if isinstance(m, torch.nn.BatchNorm1d):
                    m.momentum = 0.0 if train_mode else m.momentum  # batch statistics, nothing updated
            out = model.policy(h_o, held_out)
            for m in model.modules():
                if isinstance(m, torch.nn.BatchNorm1d):
                    m.momentum = 0.1
        return out

    batch_stats = predict(True)  # the held-out set as one batch: its own statistics
    before = (predict(False) - batch_stats).abs().mean()  # PyTorch's running averages of the last batches
    train_goals = _goals(4000, np.random.default_rng(7))
    wrapper = _PolicyOnly(model).train()
    assert recalibrate_batchnorm(wrapper, _GoalBatches(train_goals), 4000, 256, seed=0, device=torch.device("cpu")) == 3
    recalibrated = predict(False)
    after = (recalibrated - batch_stats).abs()
    assert after.max() < 0.08 and after.mean() < 0.02  # of an action range of 0.5 m/s and 2 rad/s
    assert after.mean() < before


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_closed_loop_policy_turns_toward_goals_on_both_sides(tmp_path, side):
    """Through the whole deployment path: checkpoint → LearnedAgent (eval mode, BatchNorm folded)
    → the env; a goal 60° to the left (right) makes the robot turn left (right)."""
    from stereonav.envs import PointNavEnv
    from stereonav.envs.episode import Episode
    from stereonav.envs.episodes import load_episodes
    from stereonav.pipeline.agents import make_agent
    from stereonav.policy.checkpoint import save_checkpoint
    from stereonav.train.trainer import recalibrate_batchnorm as recal

    model = _goal_only_policy(steps=250, batch_size=8, lr=1e-3)
    recal(_PolicyOnly(model).train(), _GoalBatches(_goals(2000, np.random.default_rng(1))), 2000, 256,
          seed=0, device=torch.device("cpu"))
    path = save_checkpoint(tmp_path / "goal_only.pt", model, model.config, "gt-grid")
    agent = make_agent("gt-grid", path)

    start = load_episodes("apartment_0")[0].start
    bearing = start[2] + side * math.radians(60)
    goal = (start[0] + 2.0 * math.cos(bearing), start[1] + 2.0 * math.sin(bearing))
    episode = Episode("apartment_0", "turn", start, goal, geodesic_distance=2.0)
    env = PointNavEnv("apartment_0", resolution=(96, 54), with_voxels=True, end_on_collision=False, max_steps=10)
    try:
        obs, info = env.reset(options={"episode": episode})
        agent.reset(info)
        omegas = []
        for _ in range(4):
            action = agent.act(obs, info)
            omegas.append(float(action[1]))
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        turned = math.atan2(math.sin(info["pose"][2] - start[2]), math.cos(info["pose"][2] - start[2]))
    finally:
        env.close()
    assert all(side * w > 0.3 for w in omegas), omegas
    assert side * turned > 0.3
