"""The policy module f_o that every method shares (paper §IV-B): h_o ‖ h_g → MLP → (v, ω).

* :class:`ObstacleEncoder` — h_o from an occupancy grid: four Conv3d layers, channels 4/8/16/32,
  ReLU in between; on 64³ kernel 4, stride 2, no padding (64 → 31 → 14 → 6 → 2), so 32·2³ = 256
  features. The 16³ and 4³ variants change kernels/strides so that they also end at 32×2³.
* :class:`GoalEncoder` — h_g: ``(d, cos θ, sin θ)`` → 16 by one linear layer + ReLU.
* :class:`PolicyHead` — four FC layers; the first three are followed by a normalisation
  (BatchNorm1d in the paper's recipe) + ReLU. The last one is left linear: it predicts ``(v, ω)``
  (the paper's regression; a ReLU there could never output a negative turn rate ω — the paper's
  text puts BN + ReLU after each layer; we read "each" as the hidden ones), or the logits of the
  discretised ``(v, ω)`` bins (:mod:`stereonav.policy.action_head`).
"""

from __future__ import annotations

from typing import cast

import torch
import torch.nn.functional as F
from torch import nn

OBSTACLE_FEATURES = 256
GOAL_FEATURES = 16

# grid size -> [(kernel, stride, padding)] for the four Conv3d layers (channels 4, 8, 16, 32)
_OBSTACLE_LAYERS: dict[int, list[tuple[int, int, int]]] = {
    64: [(4, 2, 0)] * 4,  # 64 → 31 → 14 → 6 → 2
    16: [(3, 1, 1), (4, 2, 1), (4, 2, 1), (4, 2, 1)],  # 16 → 16 → 8 → 4 → 2
    4: [(3, 1, 1), (3, 1, 1), (3, 1, 1), (2, 2, 0)],  # 4 → 4 → 4 → 4 → 2
}
OBSTACLE_CHANNELS = (4, 8, 16, 32)
SUPPORTED_POLICY_GRIDS = tuple(sorted(_OBSTACLE_LAYERS))


class ObstacleEncoder(nn.Module):
    """Occupancy (B, n, n, n) in [0, 1] → h_o (B, 256)."""

    def __init__(self, grid_size: int = 64):
        super().__init__()
        if grid_size not in _OBSTACLE_LAYERS:
            raise ValueError(f"no obstacle encoder for a {grid_size}³ grid; supported: {SUPPORTED_POLICY_GRIDS}")
        self.grid_size = grid_size
        layers: list[nn.Module] = []
        cin = 1
        for i, (cout, (k, s, p)) in enumerate(zip(OBSTACLE_CHANNELS, _OBSTACLE_LAYERS[grid_size])):
            if i:
                layers.append(nn.ReLU(inplace=True))
            layers.append(nn.Conv3d(cin, cout, k, s, p))
            cin = cout
        self.convs = nn.Sequential(*layers)

    def forward(self, grid: torch.Tensor) -> torch.Tensor:
        n = self.grid_size
        if grid.ndim != 4 or tuple(grid.shape[1:]) != (n, n, n):
            raise ValueError(f"obstacle encoder expects a (B, {n}, {n}, {n}) grid, got shape {tuple(grid.shape)}")
        first = cast(nn.Conv3d, self.convs[0])
        x = grid.unsqueeze(1).to(first.weight.dtype)  # (B, 1, n, n, n)
        if first.kernel_size == (4, 4, 4) and first.stride == (2, 2, 2) and first.padding == (0, 0, 0) and n % 2 == 0:
            # The same convolution computed as a 2×2×2 kernel over 2×2×2 blocks folded into 8 channels:
            # oneDNN's 1-channel stride-2 Conv3d is slow, its backward pass ~2.5× slower than this.
            x = F.conv3d(space_to_depth3d(x), fold_stride2_kernel(first.weight), first.bias)
            return self.convs[1:](x).flatten(1)  # (B, 256)
        return self.convs(x).flatten(1)  # (B, 256)


def space_to_depth3d(x: torch.Tensor) -> torch.Tensor:
    """(B, 1, n, n, n) → (B, 8, n/2, n/2, n/2): channel (dx, dy, dz) holds the voxel at offset d of each 2³ block."""
    b, _, n, _, _ = x.shape
    h = n // 2
    return x.reshape(b, h, 2, h, 2, h, 2).permute(0, 2, 4, 6, 1, 3, 5).reshape(b, 8, h, h, h)


def fold_stride2_kernel(weight: torch.Tensor) -> torch.Tensor:
    """A (C, 1, 4, 4, 4) stride-2 kernel → the (C, 8, 2, 2, 2) kernel over :func:`space_to_depth3d` blocks.

    Kernel tap k = 2a + d reads block a (of the output's 2 blocks) at offset d, hence the exact identity
    ``conv3d(x, w, stride=2) == conv3d(space_to_depth3d(x), fold_stride2_kernel(w))``.
    """
    c = weight.shape[0]
    return weight.reshape(c, 2, 2, 2, 2, 2, 2).permute(0, 2, 4, 6, 1, 3, 5).reshape(c, 8, 2, 2, 2)


class GoalEncoder(nn.Module):
    """(d, cos θ, sin θ) (B, 3) → h_g (B, 16); with waypoint guidance the goal's and the waypoint's, (B, 6)."""

    def __init__(self, out_features: int = GOAL_FEATURES, in_features: int = 3):
        super().__init__()
        if in_features not in (3, 6):
            raise ValueError(f"the goal encoder reads 3 (goal) or 6 (goal ‖ waypoint) values, got {in_features}")
        self.in_features = in_features
        self.fc = nn.Sequential(nn.Linear(in_features, out_features), nn.ReLU(inplace=True))

    def forward(self, goal: torch.Tensor) -> torch.Tensor:
        if goal.ndim != 2 or goal.shape[1] != self.in_features:
            raise ValueError(f"goal must be (B, {self.in_features}) = (d, cos θ, sin θ)"
                             f"{' ‖ waypoint' if self.in_features == 6 else ''}, got shape {tuple(goal.shape)}")
        return self.fc(goal.to(cast(nn.Linear, self.fc[0]).weight.dtype))


NORMS = ("batch", "layer", "none")
"""Normalisation after each hidden FC layer: ``batch`` (BatchNorm1d, the paper), ``layer``
(LayerNorm: the same function in training and deployment, no running statistics), ``none``."""


def _norm(kind: str, features: int) -> nn.Module:
    if kind == "batch":
        return nn.BatchNorm1d(features)
    if kind == "layer":
        return nn.LayerNorm(features)
    if kind == "none":
        return nn.Identity()
    raise ValueError(f"unknown policy normalisation {kind!r}; choose one of {', '.join(NORMS)}")


class PolicyHead(nn.Module):
    """h_o ‖ h_g → ``out_features``: FC+norm+ReLU ×3, then a linear FC (2 = (v, ω), or the bins' logits)."""

    def __init__(
        self, obstacle_features: int = OBSTACLE_FEATURES, goal_features: int = GOAL_FEATURES, hidden=(256, 128, 64),
        out_features: int = 2, norm: str = "batch",
    ):
        super().__init__()
        if len(hidden) != 3:
            raise ValueError(f"the policy MLP has four FC layers: give 3 hidden sizes, got {list(hidden)}")
        layers: list[nn.Module] = []
        cin = obstacle_features + goal_features
        for h in hidden:
            layers += [nn.Linear(cin, h), _norm(norm, h), nn.ReLU(inplace=True)]
            cin = h
        layers.append(nn.Linear(cin, out_features))
        self.mlp = nn.Sequential(*layers)

    def forward(self, h_o: torch.Tensor, h_g: torch.Tensor) -> torch.Tensor:
        return self.mlp(torch.cat((h_o, h_g.to(h_o.dtype)), dim=1))  # (B, out_features)


class PolicyModule(nn.Module):
    """f_o: (h_o, goal) → action output. Owns the goal encoder and the MLP (the obstacle encoder is per method)."""

    def __init__(self, obstacle_features: int = OBSTACLE_FEATURES, goal_features: int = GOAL_FEATURES,
                 hidden=(256, 128, 64), out_features: int = 2, norm: str = "batch", goal_inputs: int = 3):
        super().__init__()
        self.goal_encoder = GoalEncoder(goal_features, goal_inputs)
        self.head = PolicyHead(obstacle_features, goal_features, hidden, out_features, norm)

    def forward(self, h_o: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.head(h_o, self.goal_encoder(goal))
