"""ResNet-18 image encoder → h_o (256): the semantic baseline and the depth baselines' encoder.

torchvision's ResNet-18 with ``weights=None`` (ImageNet weights cannot be downloaded here); its
1000-way classifier is replaced by a linear layer 512 → 256. ``weights_path`` loads a local
ImageNet state dict (``resnet18-f37072fd.pth`` from torchvision's model zoo, or any state dict of
``torchvision.models.resnet18``) with ``torch.load(weights_only=True)``; for a 1-channel depth
input the RGB filters of ``conv1`` are summed, the usual way to reuse ImageNet weights on depth.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from stereonav.errors import CheckpointError


class ResNetEncoder(nn.Module):
    """(B, C, H, W) normalised image (C = 3 RGB, or 1 depth) → (B, out_features)."""

    def __init__(self, in_channels: int = 3, out_features: int = 256, weights_path: str | None = None):
        super().__init__()
        from torchvision.models import resnet18

        net = resnet18(weights=None)
        if weights_path:
            load_imagenet_weights(net, weights_path)
        if in_channels != 3:
            old = net.conv1
            net.conv1 = nn.Conv2d(in_channels, 64, 7, 2, 3, bias=False)
            with torch.no_grad():
                summed = old.weight.sum(dim=1, keepdim=True)  # (64, 1, 7, 7)
                net.conv1.weight.copy_(summed.repeat(1, in_channels, 1, 1) / in_channels)
        net.fc = nn.Linear(512, out_features)
        self.net = net
        self.in_channels = in_channels

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.ndim != 4 or x.shape[1] != self.in_channels:
            raise ValueError(f"ResNet encoder expects (B, {self.in_channels}, H, W), got shape {tuple(x.shape)}")
        return self.net(x)  # (B, 256)


def load_imagenet_weights(net: nn.Module, path: str) -> None:
    """Load a local torchvision ResNet-18 state dict into ``net`` (its ``fc`` is replaced afterwards)."""
    p = Path(path)
    if not p.is_file():
        raise CheckpointError(f"ResNet weights file not found: {p}")
    try:
        state = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # a corrupt or non-tensor file
        raise CheckpointError(f"cannot read ResNet weights {p}: {exc}") from exc
    if isinstance(state, dict) and "state_dict" in state:
        state = state["state_dict"]
    try:
        net.load_state_dict(state)
    except RuntimeError as exc:
        raise CheckpointError(f"{p} is not a torchvision ResNet-18 state dict: {str(exc).splitlines()[0]}") from exc
