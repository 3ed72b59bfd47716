"""A compact monocular depth U-Net (trained here on ground-truth depth) and its loss.

The paper's baseline used Depth Anything; its weights cannot be downloaded on these machines,
so the default mono-depth network is this U-Net trained from scratch on our rendered depth
(``perception/monodepth/depth_anything.py`` keeps the adapter for users who have the weights).

Output parameterisation: inverse depth ``sigmoid(x) / min_depth``, so near obstacles (large
inverse depth) get the resolution; depth = 1 / max(inverse, 1 / max_depth).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def _conv_bn_relu(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class MonoDepthNet(nn.Module):
    """Normalised RGB (B, 3, H, W) → metric depth (B, H, W), clipped to [min_depth, max_depth]."""

    def __init__(self, min_depth: float = 0.1, max_depth: float = 10.0, widths=(32, 64, 128, 256)):
        super().__init__()
        if not 0 < min_depth < max_depth:
            raise ValueError(f"need 0 < min_depth < max_depth, got {min_depth}, {max_depth}")
        self.min_depth, self.max_depth = float(min_depth), float(max_depth)
        w0, w1, w2, w3 = widths
        self.stem = _conv_bn_relu(3, w0, 2)  # 1/2
        self.down1 = nn.Sequential(_conv_bn_relu(w0, w1, 2), _conv_bn_relu(w1, w1))  # 1/4
        self.down2 = nn.Sequential(_conv_bn_relu(w1, w2, 2), _conv_bn_relu(w2, w2))  # 1/8
        self.down3 = nn.Sequential(_conv_bn_relu(w2, w3, 2), _conv_bn_relu(w3, w3))  # 1/16
        self.up2 = _conv_bn_relu(w3 + w2, w2)
        self.up1 = _conv_bn_relu(w2 + w1, w1)
        self.up0 = _conv_bn_relu(w1 + w0, w0)
        self.out = nn.Conv2d(w0, 1, 3, 1, 1)

    @staticmethod
    def _up_cat(x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
        return torch.cat((x, skip), dim=1)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        h, w = image.shape[-2:]
        s0 = self.stem(image)  # (B, 32, H/2, W/2)
        s1 = self.down1(s0)  # (B, 64, H/4, W/4)
        s2 = self.down2(s1)  # (B, 128, H/8, W/8)
        x = self.down3(s2)  # (B, 256, H/16, W/16)
        x = self.up2(self._up_cat(x, s2))
        x = self.up1(self._up_cat(x, s1))
        x = self.up0(self._up_cat(x, s0))
        x = F.interpolate(self.out(x), size=(h, w), mode="bilinear", align_corners=False)  # (B, 1, H, W)
        inverse = torch.sigmoid(x.squeeze(1).float()) / self.min_depth
        return 1.0 / inverse.clamp_min(1.0 / self.max_depth)


def valid_depth_mask(depth: torch.Tensor, zfar: float) -> torch.Tensor:
    """Pixels with a finite, positive ground-truth depth nearer than the far plane."""
    return torch.isfinite(depth) & (depth > 0) & (depth < zfar * 0.999)


def log_depth_l1(pred: torch.Tensor, target: torch.Tensor, zfar: float, max_depth: float) -> torch.Tensor:
    """Mean |log d̂ − log d| over valid pixels, the target clipped to ``max_depth`` (scale-aware: metric GT)."""
    if pred.shape != target.shape:
        raise ValueError(f"predicted depth {tuple(pred.shape)} and ground truth {tuple(target.shape)} differ")
    mask = valid_depth_mask(target, zfar)
    if not bool(mask.any()):
        return pred.sum() * 0.0
    t = target[mask].clamp(max=max_depth)
    return (pred[mask].clamp_min(1e-3).log() - t.log()).abs().mean()
