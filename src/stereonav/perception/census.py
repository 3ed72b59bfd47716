"""Census matching: a stereo cost that a surface's look cannot fool, as a fixed part of a network.

The census transform (Zabih and Woodfill, 1994) replaces each pixel by the bits "is this neighbour
darker than me?" over a square window; two pixels match where few bits differ (the Hamming
distance). Only the order of the intensities counts, so a new texture, brightness or colour
changes what is matched but not how well a surface matches itself. A learnt feature is tuned to
the looks it was trained on (docs/models.md, "What closes the way in the new look").

Everything here is a tensor op (one convolution, shifts, an average pool), so it runs inside the
exported network:

    gray (B, 1, H, W) ─conv with ±1 kernels, > 0─► bits (B, K, H, W), K = (2r + 1)² − 1
    for each disparity d: mean over K of |bits_l(u) − bits_r(u − d)|       ► (B, L, H, W) in [0, 1]
    average over a window of ``window`` cells, one value per cell          ► (B, L, h, w)
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

UNMATCHED_COST = 0.5
"""Cost where the match would lie left of the right image: what two unrelated census words give."""


def census_kernels(radius: int) -> torch.Tensor:
    """(K, 1, 2r + 1, 2r + 1) kernels, one per neighbour: +1 at the neighbour, −1 at the centre."""
    side = 2 * radius + 1
    kernels = []
    for i in range(side * side):
        if i == side * side // 2:
            continue
        k = torch.zeros(side * side)
        k[i] = 1.0
        k[side * side // 2] = -1.0
        kernels.append(k.view(1, side, side))
    return torch.stack(kernels)


def census_transform(gray: torch.Tensor, kernels: torch.Tensor) -> torch.Tensor:
    """(B, 1, H, W) intensities → (B, K, H, W) bits (1.0 where the neighbour is brighter than the
    pixel); the border is padded by replication, so a bit there compares the edge with itself."""
    radius = kernels.shape[-1] // 2
    padded = F.pad(gray, (radius, radius, radius, radius), mode="replicate")
    return (F.conv2d(padded, kernels) > 0).to(gray.dtype)


def census_sweep(bits_l: torch.Tensor, bits_r: torch.Tensor, shifts: list[int], cell: int, window: int,
                 size: tuple[int, int]) -> torch.Tensor:
    """Census cost per cell at each disparity: (B, L, h, w), lower is a better match.

    ``bits_*`` (B, K, H, W) from :func:`census_transform`; ``shifts`` the L disparities in pixels
    of these images; ``cell`` pixels per output cell; the cost is averaged over ``window`` × ``window``
    cells centred on each (``window`` odd) and cut to ``size`` = (h, w). A pixel whose match would
    lie outside the right image costs :data:`UNMATCHED_COST`.
    """
    if window < 1 or window % 2 == 0:
        raise ValueError(f"the census window must be a positive odd number of cells, got {window}")
    w = bits_l.shape[-1]
    costs = []
    for d in shifts:
        if d <= 0:
            costs.append((bits_l - bits_r).abs().mean(dim=1))
            continue
        shifted = bits_r[..., : w - d]  # the right pixel u − d, for u ≥ d
        inside = (bits_l[..., d:] - shifted).abs().mean(dim=1)  # (B, H, W − d)
        costs.append(F.pad(inside, (d, 0), value=UNMATCHED_COST))
    cost = torch.stack(costs, dim=1)  # (B, L, H, W)
    k = cell * window
    pooled = F.avg_pool2d(cost, k, stride=cell, padding=(k - cell) // 2, ceil_mode=True, count_include_pad=False)
    h, wc = size
    if pooled.shape[-2] < h or pooled.shape[-1] < wc:
        raise ValueError(f"a census over {tuple(cost.shape[-2:])} pixels in cells of {cell} gives "
                         f"{tuple(pooled.shape[-2:])} cells, fewer than the {size} asked for")
    return pooled[..., :h, :wc]
