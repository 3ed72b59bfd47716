"""MobileStereoNet-3D: stereo → disparity (→ depth), the paper's stereo-depth baseline.

Data flow (336×188, D = 96 disparities)::

    left, right → MobileStereoNet extractor (64/128/128, no stem ReLUs) → (B, 320, H/4, W/4) each
    group-wise correlation, 40 groups of 8 channels, D/4 levels → (B, 40, D/4, H/4, W/4)
    dres0, dres1 (3-D inverted residuals) → 3 stacked 3-D hourglasses → classifiers → (B, 1, D/4, H/4, W/4)
    trilinear upsampling to (D, H, W), softmax over D, soft-argmin → disparity (B, H, W)

Images are zero-padded on the top/right to multiples of 16 (the hourglasses halve twice at 1/4
scale) and the output is cropped back. Training returns the four supervised outputs
(smooth-L1, weights 0.5/0.5/0.7/1.0 as in the authors' code); eval returns the last one only.
"""

from __future__ import annotations

from typing import cast

import torch
import torch.nn.functional as F
from torch import nn

from stereonav.perception.blocks import (
    MSNET_WIDTHS,
    MobileFeatureExtractor,
    MobileV2Residual3D,
    conv_bn_3d,
    pad_to_multiple,
)
from stereonav.perception.msnet3d.configuration import MSNet3DConfig


def groupwise_correlation_volume(left: torch.Tensor, right: torch.Tensor, levels: int, groups: int) -> torch.Tensor:
    """(B, C, H, W) × 2 → (B, G, D, H, W): mean of channel products per group at each disparity."""
    b, c, h, w = left.shape
    if c % groups:
        raise ValueError(f"{c} feature channels do not split into {groups} groups")
    volume = left.new_zeros(b, groups, levels, h, w)
    for d in range(levels):
        if d >= w:
            break
        prod = left[..., d:] * right[..., : w - d]  # (B, C, H, W-d)
        volume[:, :, d, :, d:] = prod.view(b, groups, c // groups, h, w - d).mean(dim=2)
    return volume


def soft_argmin(cost: torch.Tensor) -> torch.Tensor:
    """(B, D, H, W) costs (higher = better match) → expected disparity (B, H, W)."""
    prob = F.softmax(cost, dim=1)
    disp = torch.arange(cost.shape[1], dtype=prob.dtype, device=prob.device).view(1, -1, 1, 1)
    return (prob * disp).sum(dim=1)


class Hourglass3D(nn.Module):
    def __init__(self, channels: int, expansion: float = 2.0):
        super().__init__()
        c = channels
        self.conv1 = MobileV2Residual3D(c, 2 * c, 2, expansion)
        self.conv2 = MobileV2Residual3D(2 * c, 2 * c, 1, expansion)
        self.conv3 = MobileV2Residual3D(2 * c, 4 * c, 2, expansion)
        self.conv4 = MobileV2Residual3D(4 * c, 4 * c, 1, expansion)
        self.conv5 = nn.Sequential(nn.ConvTranspose3d(4 * c, 2 * c, 3, 2, 1, output_padding=1, bias=False), nn.BatchNorm3d(2 * c))
        self.conv6 = nn.Sequential(nn.ConvTranspose3d(2 * c, c, 3, 2, 1, output_padding=1, bias=False), nn.BatchNorm3d(c))
        self.redir1 = MobileV2Residual3D(c, c, 1, expansion)
        self.redir2 = MobileV2Residual3D(2 * c, 2 * c, 1, expansion)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        c2 = self.conv2(self.conv1(x))  # 1/2
        c4 = self.conv4(self.conv3(c2))  # 1/4
        c5 = F.relu(self.conv5(c4) + self.redir2(c2), inplace=True)
        return F.relu(self.conv6(c5) + self.redir1(x), inplace=True)


def _classifier(c: int) -> nn.Sequential:
    return nn.Sequential(conv_bn_3d(c, c, 3, 1, 1), nn.ReLU(inplace=True), nn.Conv3d(c, 1, 3, 1, 1, bias=False))


class MSNet3D(nn.Module):
    """Normalised stereo (B, 3, H, W) × 2 → disparity (B, H, W) in pixels (list of 4 in training)."""

    def __init__(self, config: MSNet3DConfig | None = None):
        super().__init__()
        self.config = config or MSNet3DConfig()
        c, g = self.config.hourglass_channels, self.config.num_groups
        self.max_disparity = self.config.disparity_range
        self.feature_extraction = MobileFeatureExtractor(relu_after_stem=False, widths=MSNET_WIDTHS)
        self.dres0 = nn.Sequential(MobileV2Residual3D(g, c, 1, 3), MobileV2Residual3D(c, c, 1, 3))
        self.dres1 = nn.Sequential(MobileV2Residual3D(c, c, 1, 3), MobileV2Residual3D(c, c, 1, 3))
        self.hourglasses = nn.ModuleList([Hourglass3D(c) for _ in range(3)])
        self.classifiers = nn.ModuleList([_classifier(c) for _ in range(4)])
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.Conv3d)):
                n = m.out_channels
                for k in m.kernel_size:
                    n *= k
                nn.init.normal_(m.weight, 0.0, (2.0 / n) ** 0.5)

    def _regress(self, cost: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
        cost = F.interpolate(cost, (self.max_disparity, *size), mode="trilinear", align_corners=False)
        return soft_argmin(cost.squeeze(1))

    def forward(self, left: torch.Tensor, right: torch.Tensor):
        h, w = left.shape[-2:]
        left, top, right_pad = pad_to_multiple(left, 16)
        right, _, _ = pad_to_multiple(right, 16)
        hp, wp = left.shape[-2:]
        b = left.shape[0]
        feats = self.feature_extraction(torch.cat((left, right), dim=0))  # (2B, 320, Hp/4, Wp/4)
        volume = groupwise_correlation_volume(feats[:b], feats[b:], self.max_disparity // 4, self.config.num_groups)
        cost0 = self.dres0(volume)
        cost0 = self.dres1(cost0) + cost0
        outs = []
        x = cost0
        for hg in self.hourglasses:
            x = hg(x)
            outs.append(x)
        crop = lambda d: d[:, top : top + h, :w]  # noqa: E731 - undo the top/right padding
        if self.training:
            costs = [cost0, *outs]
            return [crop(self._regress(clf(c), (hp, wp))) for clf, c in zip(self.classifiers, costs)]
        return crop(self._regress(self.classifiers[3](outs[-1]), (hp, wp)))


def disparity_loss(preds: list[torch.Tensor], target: torch.Tensor, max_disparity: float, weights) -> torch.Tensor:
    """Σ w_i · smooth-L1(pred_i, gt) over pixels with 0 < gt < max_disparity (MobileStereoNet's loss)."""
    mask = torch.isfinite(target) & (target > 0) & (target < max_disparity)
    # sum() starts from 0: a Tensor as long as preds is not empty
    if not bool(mask.any()):
        return cast(torch.Tensor, sum(p.sum() * 0.0 for p in preds))
    return cast(torch.Tensor, sum(w * F.smooth_l1_loss(p[mask], target[mask]) for w, p in zip(weights, preds)))
