"""The soft-IoU occupancy loss of StereoVoxelNet / StereoNavNet, and grid pooling for its targets."""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F


def soft_iou(pred: torch.Tensor, target: torch.Tensor, smooth: float = 1.0) -> torch.Tensor:
    """Soft intersection-over-union ``(Σ p·g + s) / (Σ (p + g − p·g) + s)`` over the whole batch.

    ``pred`` holds probabilities, ``target`` 0/1 (or soft) occupancies of the same shape. The sums
    run over every voxel of every sample, as in the authors' code; ``smooth`` (1) keeps an empty
    prediction of an empty grid at IoU 1.
    """
    if pred.shape != target.shape:
        raise ValueError(f"prediction shape {tuple(pred.shape)} does not match target shape {tuple(target.shape)}")
    pred = pred.float()
    target = target.float()
    intersection = (pred * target).sum()
    union = (pred + target - pred * target).sum()
    return (intersection + smooth) / (union + smooth)


def soft_iou_loss(pred: torch.Tensor, target: torch.Tensor, smooth: float = 1.0) -> torch.Tensor:
    """``1 − soft_iou``: the paper's L_p for one grid level."""
    return 1.0 - soft_iou(pred, target, smooth)


def max_pool_grid(voxels: torch.Tensor, n: int) -> torch.Tensor:
    """Max-pool occupancy (B, N, N, N) to (B, n, n, n); the torch twin of ``geometry.grid.pool_grid``."""
    if voxels.ndim != 4 or not (voxels.shape[1] == voxels.shape[2] == voxels.shape[3]):
        raise ValueError(f"voxels must be (B, N, N, N), got shape {tuple(voxels.shape)}")
    big = int(voxels.shape[-1])
    if big % n:
        raise ValueError(f"cannot pool a {big}³ grid to {n}³: {n} does not divide {big}")
    if big == n:
        return voxels.float()
    return F.max_pool3d(voxels.float().unsqueeze(1), kernel_size=big // n).squeeze(1)


def weighted_bce(pred: torch.Tensor, target: torch.Tensor, pos_weight: float) -> torch.Tensor:
    """Mean of ``−[w·g·log p + (1 − g)·log(1 − p)]`` over every voxel, ``w`` = ``pos_weight``.

    ``pred`` holds probabilities (the heads end in a sigmoid), clamped to [1e-6, 1 − 1e-6] so an
    overconfident voxel gives a finite loss. With 1–3 % of voxels occupied, an unweighted BCE is
    minimised by predicting almost nothing; ``w`` ≈ 10 brings the occupied voxels' share of the
    loss to about a fifth.
    """
    if pred.shape != target.shape:
        raise ValueError(f"prediction shape {tuple(pred.shape)} does not match target shape {tuple(target.shape)}")
    p = pred.float().clamp(1e-6, 1.0 - 1e-6)
    g = target.float()
    return -(pos_weight * g * torch.log(p) + (1.0 - g) * torch.log1p(-p)).mean()


PERCEPTION_LOSSES = ("iou", "iou+bce")


def disparity_level_targets(
    depth: torch.Tensor, fx_baseline: float, levels: Sequence[float], feature_stride: int, size: tuple[int, int],
) -> torch.Tensor:
    """The cost-volume level nearest each feature pixel's ground-truth disparity: (B, h, w) long.

    ``depth`` (B, H, W) in metres (``inf``, ``nan`` or ≤ 0 = no return) becomes the disparity at
    feature resolution ``fx·B / (z·feature_stride)`` (0 for no return, which is level 0's
    "infinitely far"), average-pooled to ``size`` = (h, w), and each pixel takes the index into
    ``levels`` of the level closest to it. With f·B = 20.16 (336×188, 0.12 m) and a stride of 8,
    a wall at 2.52 m has disparity 1: among levels (0, 1, 2, 3, 5) its target is index 1.
    """
    if depth.ndim != 3:
        raise ValueError(f"depth must be (B, H, W), got shape {tuple(depth.shape)}")
    z = depth.float()
    valid = torch.isfinite(z) & (z > 0)
    disparity = torch.where(valid, fx_baseline / (z.clamp_min(1e-6) * feature_stride), torch.zeros_like(z))
    disparity = F.adaptive_avg_pool2d(disparity.unsqueeze(1), size).squeeze(1)  # (B, h, w)
    lv = torch.as_tensor(levels, dtype=disparity.dtype, device=disparity.device)
    return (disparity.unsqueeze(-1) - lv).abs().argmin(dim=-1)


def disparity_level_loss(
    cost: torch.Tensor, target: torch.Tensor, temperature: float = 1.0
) -> tuple[torch.Tensor, torch.Tensor]:
    """Cross-entropy of the cost maps (B, L, h, w), read as per-pixel logits ``cost / temperature``
    over the L levels, against :func:`disparity_level_targets`; also returns the share of pixels
    whose largest cost is at the target level (for logging)."""
    if cost.ndim != 4 or target.shape != (cost.shape[0], *cost.shape[2:]):
        raise ValueError(f"cost (B, L, h, w) {tuple(cost.shape)} and target (B, h, w) {tuple(target.shape)} disagree")
    if temperature <= 0:
        raise ValueError(f"temperature must be positive, got {temperature}")
    loss = F.cross_entropy(cost.float() / temperature, target)
    accuracy = (cost.argmax(dim=1) == target).float().mean()
    return loss, accuracy


def multilevel_iou_loss(
    preds: dict[int, torch.Tensor], voxels: torch.Tensor, weights: dict[int, float] | None = None,
    bce_weight: float = 0.0, bce_pos_weight: float = 10.0,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Σ_levels w_s · [(1 − IoU(pred_s, G_s)) + λ·BCE_w(pred_s, G_s)], G_s = maxpool_s(GT).

    Equal level weights summing to 1 by default: the authors weight their four levels 0.25 each
    (``model_loss`` in their code), with λ = 0 (the paper's L_p). λ = ``bce_weight`` adds
    :func:`weighted_bce` at every level. Returns the loss and per-level IoUs for logging
    (``iou_8``, ``iou_64``, …, and ``bce`` when λ > 0).
    """
    if not preds:
        raise ValueError("no predicted grid levels")
    weights = weights or {s: 1.0 / len(preds) for s in preds}
    total = voxels.new_zeros((), dtype=torch.float32)
    bce_total = voxels.new_zeros((), dtype=torch.float32)
    logs: dict[str, torch.Tensor] = {}
    for size, pred in preds.items():
        target = max_pool_grid(voxels, size)
        iou = soft_iou(pred, target)
        term = 1.0 - iou
        if bce_weight > 0:
            bce = weighted_bce(pred, target, bce_pos_weight)
            term = term + bce_weight * bce
            bce_total = bce_total + weights[size] * bce.detach()
        total = total + weights[size] * term
        logs[f"iou_{size}"] = iou.detach()
    if bce_weight > 0:
        logs["bce"] = bce_total
    return total, logs
