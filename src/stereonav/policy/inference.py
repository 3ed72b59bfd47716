"""Fast CPU inference for the trained models, computing the same function (to bf16 tolerance).

``optimize_for_inference(model)`` returns a copy that

1. folds every BatchNorm into the preceding convolution (exact in eval mode);
2. rewrites StereoVoxelNet's cost volume as grouped Conv2d layers and the decoder's stride-2
   ConvTranspose3d layers as dense Conv3d + 3-D pixel shuffle (exact, see ``perception/fast.py``);
3. stores the 2-D convolutions channels-last (oneDNN's fast layout on x86);
4. optionally runs under bf16 autocast (AMX tiles on Sapphire-Rapids-class CPUs);
5. optionally (``compile=True``) compiles the perception network with TorchInductor, which fuses
   the element-wise tails (ReLU6, residual adds, masks) into the oneDNN convolutions. The first
   call then takes tens of seconds (compilation); later calls are faster.

The copy keeps the model's interface (``config``, ``predict_action``, ``predict_voxels``), so a
:class:`~stereonav.policy.agent.LearnedAgent` or the benchmark can use it directly. Numbers in
docs/models.md.
"""

from __future__ import annotations

import copy
from typing import Any

import torch
from torch import nn

from stereonav.perception.fast import FastSparseCostVolume, fold_batchnorm, replace_conv_transpose3d


def _channels_last_2d(module: nn.Module) -> None:
    for m in module.modules():
        if isinstance(m, nn.Conv2d):
            m.weight.data = m.weight.data.contiguous(memory_format=torch.channels_last)


class InferenceModel(nn.Module):
    """A frozen, optimised copy of a model with the same ``predict_*`` interface."""

    def __init__(self, model: nn.Module, bf16: bool):
        super().__init__()
        # a NavModel, duck-typed: predict_voxels exists only on the methods that predict voxels
        self.model: Any = model
        self.bf16 = bool(bf16)

    @property
    def config(self):
        return self.model.config

    def train(self, mode: bool = True):
        if mode:
            raise RuntimeError("an optimised inference model cannot be trained; train the original")
        return super().train(False)

    def _run(self, fn, batch):
        with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.bf16):
            return fn(batch)

    def predict_action(self, batch: dict) -> torch.Tensor:
        return self._run(self.model.predict_action, batch).float()

    def perceive(self, batch: dict):
        return self._run(self.model.perceive, batch)

    def decide(self, h_o: torch.Tensor, batch: dict) -> torch.Tensor:
        return self._run(lambda b: self.model.decide(h_o, b), batch).float()

    def predict_voxels(self, batch: dict, only_finest: bool = True) -> dict[int, torch.Tensor]:
        out = self._run(lambda b: self.model.predict_voxels(b, only_finest=only_finest), batch)
        return {k: v.float() for k, v in out.items()}

    def forward(self, batch: dict) -> torch.Tensor:
        return self.predict_action(batch)


def optimize_for_inference(model: nn.Module, bf16: bool = True, channels_last: bool = True,
                           rewrite: bool = True, compile: bool = False) -> InferenceModel:
    """An optimised eval-mode copy of ``model`` (the original is untouched)."""
    fast = copy.deepcopy(model).eval()
    for p in fast.parameters():
        p.requires_grad_(False)
    fold_batchnorm(fast)
    perception = getattr(fast, "perception", None)
    if rewrite and perception is not None and hasattr(perception, "cost_volume"):
        perception.cost_volume = FastSparseCostVolume(perception.cost_volume)
        replace_conv_transpose3d(perception.decoder)
    if channels_last:
        _channels_last_2d(fast)
    if compile:
        target = "perception" if perception is not None else None
        if target is not None:
            setattr(fast, target, torch.compile(getattr(fast, target), dynamic=False))
    return InferenceModel(fast, bf16).eval()
