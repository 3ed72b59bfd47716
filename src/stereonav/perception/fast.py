"""Exact re-expressions of layers for fast CPU inference (same function, cheaper kernels).

Used by :func:`stereonav.policy.inference.optimize_for_inference`; every rewrite here is checked
against the original module in ``tests/test_models_fast.py``:

* :func:`fold_batchnorm` — Conv/ConvTranspose followed by an eval-mode BatchNorm inside an
  ``nn.Sequential`` becomes one conv with a bias (the BN becomes ``Identity``).
* :class:`SubPixelConvTranspose3d` — a stride-2, even-kernel ConvTranspose3d as a dense Conv3d
  producing the 8 output phases, a 3-D pixel shuffle and a crop (oneDNN's dense Conv3d is much
  faster on CPU than its transposed convolution).
* :class:`GroupedCostReduction` — the cost volume's Conv3d stack (kernels (8,3,3)/8, (4,3,3)/4,
  (2,3,3)/2 along the interleaved-channel axis) as grouped Conv2d layers on a 4-D tensor, which
  can run channels-last in bf16.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

if TYPE_CHECKING:
    from stereonav.perception.stereovoxelnet.modeling import SparseCostVolume

_CONVS = (nn.Conv2d, nn.Conv3d, nn.ConvTranspose3d, nn.ConvTranspose2d)
_BNS = (nn.BatchNorm2d, nn.BatchNorm3d)


def fold_batchnorm(module: nn.Module) -> nn.Module:
    """In place: fold every (conv, BN) pair that sits side by side in an ``nn.Sequential``. Eval mode only."""
    for child in module.modules():
        if not isinstance(child, nn.Sequential):
            continue
        names = list(child._modules)
        for a, b in zip(names, names[1:]):
            conv, bn = child._modules[a], child._modules[b]
            if isinstance(conv, _CONVS) and isinstance(bn, _BNS) and bn.track_running_stats:
                transpose = isinstance(conv, (nn.ConvTranspose2d, nn.ConvTranspose3d))
                child._modules[a] = fuse_conv_bn_eval(conv.eval(), bn.eval(), transpose=transpose)
                child._modules[b] = nn.Identity()
    return module


class SubPixelConvTranspose3d(nn.Module):
    """``ConvTranspose3d(stride=2, kernel=k even, padding=p, output_padding=0)`` as Conv3d + pixel shuffle.

    Per axis, output ``o`` gets the taps ``t ≡ (o + p) mod 2``: phase ``r`` is a correlation of the
    input (padded by k/2 − 1) with the kernel taps ``w[2(K−1−s) + r]``, ``K = k/2``; the phases are
    interleaved and ``p`` samples cropped from each end.
    """

    def __init__(self, convt: nn.ConvTranspose3d):
        super().__init__()
        k = convt.kernel_size[0]
        if (
            convt.stride != (2, 2, 2)
            or len(set(convt.kernel_size)) != 1
            or k % 2
            or convt.output_padding != (0, 0, 0)
            or convt.groups != 1
            or convt.dilation != (1, 1, 1)
            or isinstance(convt.padding, str)
            or len(set(convt.padding)) != 1
        ):
            raise ValueError(f"unsupported ConvTranspose3d for the sub-pixel rewrite: {convt}")
        w = convt.weight.detach()  # (cin, cout, k, k, k)
        cin, cout = w.shape[:2]
        K = k // 2
        idx = torch.tensor([[2 * (K - 1 - s) + r for s in range(K)] for r in range(2)])  # (2, K)
        # v[cout, ra, rb, rc, cin, a, b, c] = w[cin, cout, idx[ra, a], idx[rb, b], idx[rc, c]]
        v = w[:, :, idx[:, :, None, None, None, None], idx[None, None, :, :, None, None], idx[None, None, None, None, :, :]]
        # v: (cin, cout, 2, K, 2, K, 2, K) -> (cout, 2, 2, 2, cin, K, K, K)
        v = v.permute(1, 2, 4, 6, 0, 3, 5, 7).reshape(cout * 8, cin, K, K, K)
        self.conv = nn.Conv3d(cin, cout * 8, K, padding=K - 1, bias=False)
        self.conv.weight.data.copy_(v)
        self.bias = None if convt.bias is None else nn.Parameter(convt.bias.detach().clone())
        self.cout, self.crop = cout, convt.padding[0]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = self.conv(x)  # (B, cout·8, D', H', W'), D' = D + K − 1
        b, _, d, h, w = z.shape
        z = z.view(b, self.cout, 2, 2, 2, d, h, w).permute(0, 1, 5, 2, 6, 3, 7, 4)
        y = z.reshape(b, self.cout, 2 * d, 2 * h, 2 * w)
        p = self.crop
        if p:
            y = y[:, :, p:-p, p:-p, p:-p]
        if self.bias is not None:
            y = y + self.bias.view(1, -1, 1, 1, 1).to(y.dtype)
        return y


def replace_conv_transpose3d(module: nn.Module) -> nn.Module:
    """In place: every supported ConvTranspose3d → :class:`SubPixelConvTranspose3d`."""
    for name, child in list(module.named_children()):
        if isinstance(child, nn.ConvTranspose3d):
            try:
                setattr(module, name, SubPixelConvTranspose3d(child))
            except ValueError:
                pass
        else:
            replace_conv_transpose3d(child)
    return module


class GroupedCostReduction(nn.Module):
    """The cost volume's (folded) Conv3d stack + 1×1 reduction as Conv2d layers on (N, 64, H, W).

    Conv3d(1→8, (8,3,3), stride (8,1,1)) over the 64 interleaved channels is a grouped Conv2d with
    8 groups of 8 channels sharing one kernel; its output channels come out ordered (depth, channel).
    Conv3d(8→16, (4,3,3), /4) is then a 2-group Conv2d over 32 channels each; Conv3d(16→8, (2,3,3), /2)
    a plain Conv2d over all 32. The column mask is applied after every ReLU as in the original.
    """

    def __init__(self, reduce3d: nn.Sequential, to_cost: nn.Sequential):
        super().__init__()
        convs = [m for m in reduce3d if isinstance(m, nn.Conv3d)]
        if [m for m in reduce3d if isinstance(m, _BNS)]:
            raise ValueError("fold the BatchNorms first (fold_batchnorm)")
        self.convs = nn.ModuleList()
        groups_in = 64  # depth entries of the input volume (1 channel each)
        cin = 1
        for conv in convs:
            kd = conv.kernel_size[0]
            groups = groups_in // kd
            w = conv.weight.detach()  # (cout, cin, kd, 3, 3)
            cout = w.shape[0]
            # input channel order (depth, channel) within a group: (kd, cin) -> flatten
            w2 = w.permute(0, 2, 1, 3, 4).reshape(cout, kd * cin, 3, 3)
            c2 = nn.Conv2d(groups * kd * cin, groups * cout, 3, 1, 1, groups=groups, bias=True)
            c2.weight.data.copy_(w2.repeat(groups, 1, 1, 1))
            bias = conv.bias.detach() if conv.bias is not None else torch.zeros(cout)
            assert c2.bias is not None  # bias=True
            c2.bias.data.copy_(bias.repeat(groups))
            self.convs.append(c2)
            groups_in, cin = groups, cout
        if groups_in != 1:
            raise ValueError("the Conv3d stack must reduce the 64 interleaved channels to one depth")
        self.to_cost = to_cost  # (folded) 1×1 Conv2d 8 → 1 + ReLU

    def forward(self, volume: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """volume (N, 64, H, W) interleaved, mask (N, 1, 1, W) → costs (N, 1, H, W)."""
        x = volume
        for conv in self.convs:
            x = F.relu(conv(x)) * mask
        return self.to_cost(x) * mask


class FastSparseCostVolume(nn.Module):
    """Drop-in for :class:`SparseCostVolume` in eval mode: the 4-D grouped-conv formulation."""

    def __init__(self, cost_volume: SparseCostVolume):
        super().__init__()
        self.levels = list(cost_volume._levels)
        self.reduce = GroupedCostReduction(cost_volume.reduce3d, cost_volume.to_cost)

    def forward(self, feat_l: torch.Tensor, feat_r: torch.Tensor) -> torch.Tensor:
        b, c, h, w = feat_l.shape
        n_levels = len(self.levels)
        cols = torch.arange(w, device=feat_l.device)
        levels = torch.tensor(self.levels, device=feat_l.device)
        mask = (cols[None, :] >= levels[:, None]).to(feat_l.dtype)  # (L, W)
        lefts = feat_l[:, None] * mask[None, :, None, None, :]  # (B, L, C, H, W)
        rights = torch.stack([F.pad(feat_r[..., : w - j], (j, 0)) if j else feat_r for j in self.levels], dim=1)
        volume = torch.stack((lefts, rights), dim=3).reshape(b * n_levels, 2 * c, h, w)  # L0 R0 L1 R1 …
        volume = volume.contiguous(memory_format=torch.channels_last)
        mask = mask.repeat(b, 1).view(b * n_levels, 1, 1, w)
        return self.reduce(volume, mask).view(b, n_levels, h, w)
