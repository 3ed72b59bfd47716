"""The frozen depth cache: a depth baseline's policy stage computes each frame's depth once."""

from __future__ import annotations

import pytest
import torch
from torch.utils.data import Dataset

from stereonav.configs import TrainConfig
from stereonav.constants import ACTION, GOAL, LEFT, RIGHT
from stereonav.geometry import CameraSpec
from stereonav.policy import build_model
from stereonav.policy.frozen_cache import FrozenOutputCache, sample_keys
from stereonav.train.stages import Stage
from stereonav.train.trainer import _cache_frozen_outputs, fit

TINY = CameraSpec(64, 36)

pytestmark = pytest.mark.usefixtures("one_thread")


def images(n: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (n, TINY.height, TINY.width, 3), dtype=torch.uint8, generator=g)


class Counting:
    """``fn(batch)`` = the batch's left images' mean per sample, counting the samples it was asked for."""

    def __init__(self):
        self.samples = 0

    def __call__(self, batch: dict) -> torch.Tensor:
        self.samples += batch[LEFT].shape[0]
        return batch[LEFT].float().mean(dim=(1, 2, 3))[:, None] * torch.ones(1, 5)  # (B, 5)


def test_the_cache_computes_only_unseen_samples_and_returns_the_same_rows():
    left, right = images(4, 0), images(4, 1)
    fn, cache = Counting(), FrozenOutputCache((LEFT, RIGHT), max_bytes=1 << 20)
    first = cache({LEFT: left[:3], RIGHT: right[:3], GOAL: torch.zeros(3, 3)}, fn)
    assert fn.samples == 3 and len(cache) == 3
    # two frames seen before (in another order) and one new: fn sees the new one alone
    mixed = cache({LEFT: left[[3, 1, 0]], RIGHT: right[[3, 1, 0]], GOAL: torch.zeros(3, 3)}, fn)
    assert fn.samples == 4 and (cache.hits, cache.misses) == (2, 4)
    assert torch.equal(mixed[1], first[1]) and torch.equal(mixed[2], first[0])
    assert torch.equal(mixed, Counting()({LEFT: left[[3, 1, 0]]}))
    # the same left image with another right image is another frame
    cache({LEFT: left[:1], RIGHT: right[3:4]}, fn)
    assert fn.samples == 5


def test_the_cache_keeps_rows_within_its_budget_and_recomputes_the_rest():
    left = images(3, 0)
    fn = Counting()
    cache = FrozenOutputCache((LEFT,), max_bytes=2 * 5 * 4)  # two rows of five float32
    out = cache({LEFT: left}, fn)
    assert len(cache) == 2 and cache.nbytes == 40 and out.shape == (3, 5)
    cache({LEFT: left}, fn)
    assert fn.samples == 4  # the third row, again
    with pytest.raises(ValueError, match="byte budget"):
        FrozenOutputCache((LEFT,), max_bytes=0)


def test_a_key_tells_images_of_another_dtype_or_size_apart():
    a = torch.zeros(1, 4, 4, 3, dtype=torch.uint8)
    assert sample_keys({LEFT: a}, (LEFT,)) != sample_keys({LEFT: a.float()}, (LEFT,))
    assert sample_keys({LEFT: a}, (LEFT,)) != sample_keys({LEFT: torch.zeros(1, 4, 3, 4, dtype=torch.uint8)}, (LEFT,))
    with pytest.raises(ValueError, match="batch size"):
        sample_keys({LEFT: a, RIGHT: torch.zeros(2, 4, 4, 3)}, (LEFT, RIGHT))


def _batch(n: int, seed: int) -> dict:
    g = torch.Generator().manual_seed(seed + 100)
    return {LEFT: images(n, seed), RIGHT: images(n, seed + 1), GOAL: torch.randn(n, 3, generator=g),
            ACTION: torch.randn(n, 2, generator=g)}


@pytest.mark.parametrize("method", ["mono-depth", "stereo-depth"])
def test_a_depth_baseline_caches_its_frozen_depth_in_the_policy_stage_only(method):
    model = build_model(method, camera=TINY, stage="depth", pretrained=False, guidance="none")
    assert not model.cache_frozen_outputs(1 << 20)  # the depth network trains in this stage
    model.set_stage("policy").train()
    assert model.cache_frozen_outputs(1 << 20)
    batch = _batch(3, 0)
    loss, _ = model(batch)
    loss.backward()
    assert all(p.grad is None for p in model.depth_net.parameters())
    assert model.encoder.net.conv1.weight.grad is not None
    assert model.depth_cache is not None and len(model.depth_cache) == 3
    with torch.no_grad():
        cached = model.frozen_depth(batch)
        model.depth_cache = None
        fresh = model.frozen_depth(batch)
    assert torch.allclose(cached, fresh, atol=1e-5)
    # new weights or a new stage drop what the old weights computed
    model.cache_frozen_outputs(1 << 20)
    model(batch)
    model.load_state_dict(model.state_dict())
    assert model.depth_cache is None
    model.cache_frozen_outputs(1 << 20)
    model.set_stage("depth")
    assert model.depth_cache is None


class Frames(Dataset):
    def __init__(self, n: int, seed: int):
        self.batch = _batch(n, seed)

    def __len__(self) -> int:
        return self.batch[GOAL].shape[0]

    def __getitem__(self, i: int) -> dict:
        return {k: v[i] for k, v in self.batch.items()}


def _fit_mono_depth(tmp_path, **train) -> tuple[list[float], int]:
    """Train mono-depth's policy stage 2 epochs on 10 + 4 frames; its losses and how many
    samples the depth network saw in that stage."""
    torch.manual_seed(0)
    model = build_model("mono-depth", camera=TINY, stage="policy", pretrained=False, guidance="none")
    seen = {"samples": 0}
    net_forward = model.depth_net.forward

    def counting(x):
        seen["samples"] += x.shape[0]
        return net_forward(x)

    model.depth_net.forward = counting
    frames, val = Frames(10, 0), Frames(4, 5)
    cfg = TrainConfig(batch_size=4, lr=1e-3, progress=False, **train)
    summary = fit(model, [Stage("policy", 2, (LEFT, GOAL, ACTION))], lambda stage: (frames, val), cfg, tmp_path)
    assert summary["finished"] and model.depth_cache is None  # the trained model leaves without it
    return [r["train_loss"] for r in summary["history"]], seen["samples"]


def test_training_with_the_cache_runs_the_depth_network_once_per_frame_for_the_same_losses(tmp_path):
    cached, cached_samples = _fit_mono_depth(tmp_path / "cached")
    plain, plain_samples = _fit_mono_depth(tmp_path / "plain", frozen_cache_gib=0)
    assert plain_samples == 2 * (10 + 4)
    assert cached_samples == 10 + 4
    assert cached == pytest.approx(plain, rel=1e-4)


def test_the_trainer_leaves_the_cache_off_under_photometric_augmentation():
    model = build_model("mono-depth", camera=TINY, stage="policy", pretrained=False, guidance="none")
    _cache_frozen_outputs(model, TrainConfig())
    assert model.depth_cache is not None and model.depth_cache.max_bytes == 4 * 2**30
    _cache_frozen_outputs(model, TrainConfig(photometric_augmentation=0.2))  # new images every epoch
    assert model.depth_cache is None
    _cache_frozen_outputs(model, TrainConfig(frozen_cache_gib=0))
    assert model.depth_cache is None
    with pytest.raises(ValueError, match="frozen_cache_gib"):
        TrainConfig(frozen_cache_gib=-1)
