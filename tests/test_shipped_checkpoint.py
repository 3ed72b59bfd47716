"""The SNN checkpoint that ships in the package (the default of `stereonav demo` / `eval --method snn`)."""

import numpy as np
import pytest
import torch

from stereonav import constants as K
from stereonav.errors import CheckpointError
from stereonav.pipeline.agents import make_agent, shipped_checkpoint
from stereonav.policy.checkpoint import load_checkpoint


def test_shipped_snn_loads_with_weights_only_and_acts():
    path = shipped_checkpoint("snn")
    assert path.stat().st_size <= 20e6
    payload = torch.load(path, map_location="cpu", weights_only=True)  # untrusted-input loading works
    assert payload["method"] == "snn"
    # fp16 storage must not overflow: a BatchNorm running variance above 65,504 stored as fp16 is
    # inf and silently zeroes its channels (the checkpoint shipped before session 3 had one)
    bad = [k for k, v in payload["state_dict"].items() if v.is_floating_point() and not torch.isfinite(v).all()]
    assert bad == []
    agent = make_agent("snn")
    assert agent.camera.resolution == (336, 188) and agent.grid.n == 64
    rng = np.random.default_rng(0)
    obs = {
        K.LEFT: rng.integers(0, 255, (188, 336, 3), dtype=np.uint8),
        K.RIGHT: rng.integers(0, 255, (188, 336, 3), dtype=np.uint8),
        K.GOAL: np.array([3.0, 1.0, 0.0], np.float32),
    }
    info = {"pose": np.zeros(3)}  # the shipped SNN is waypoint-guided: it maps with wheel odometry
    agent.reset(info)
    a = agent.act(obs, info)
    assert a.shape == (2,) and np.all(np.isfinite(a))
    assert 0.0 <= a[0] <= 0.5 and -1.0 <= a[1] <= 1.0
    with pytest.raises(ValueError, match="shape"):
        agent.act({**obs, K.LEFT: obs[K.LEFT][:100]}, info)
    with pytest.raises(KeyError, match="pose"):
        agent.act(obs, {})


def test_shipped_checkpoint_is_refused_as_another_model():
    with pytest.raises(CheckpointError, match="snn"):
        load_checkpoint(shipped_checkpoint("snn"), expected_method="gt-grid")
    with pytest.raises(CheckpointError, match="16"):
        load_checkpoint(shipped_checkpoint("snn"), expected_grid=16)
    with pytest.raises(CheckpointError, match="no checkpoint ships"):
        shipped_checkpoint("resnet")


def test_shipped_ground_truth_grid_policy_is_the_guided_recipe_and_drives_round_a_wall():
    """The shipped gt-grid policy (docs/policy.md, `ours`): it loads, reads a waypoint, and on a
    goal 4 m ahead behind a wall open to the left it turns left (towards the guide's path)."""
    path = shipped_checkpoint("gt-grid")
    assert path.stat().st_size <= 5e6
    model, config, _ = load_checkpoint(path, expected_method="gt-grid")
    assert (config.guidance, config.head, config.norm) == ("waypoint", "classification", "layer")
    agent = make_agent("gt-grid")
    vox = np.zeros((64, 64, 64), np.uint8)
    vox[:40, 1:8, 15:17] = 1  # a wall 1.5 m ahead from the right edge to 0.8 m left of the camera axis
    agent.reset({"pose": np.zeros(3)})
    pose, turned = np.zeros(3), 0.0
    for _ in range(3):
        a = agent.act({K.VOXELS: vox, K.GOAL: np.array([4.0, 1.0, 0.0], np.float32)}, {"pose": pose})
        assert a.shape == (2,) and np.all(np.isfinite(a))
        turned += float(a[1])
    assert turned > 0.3  # ω > 0: left, round the open end
