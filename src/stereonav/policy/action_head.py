"""How the policy's last layer turns into a command ``(v, ω)``: regression or discretised bins.

The expert either drives (v > 0, small ω) or turns on the spot (v = 0, |ω| large). An MSE
regression of one ``(v, ω)`` averages the two modes where both are plausible and drives into the
wall at ``v ≈ 0.3`` while turning half as fast as it should (docs/results.md). A classification
over joint ``(v, ω)`` bins can put its mass on one mode; decoding takes the most probable bin.

* ``regression`` (the paper): 2 outputs, MSE against the expert's ``(v, ω)``.
* ``classification``: ``v_bins × w_bins`` logits over the grid ``v ∈ linspace(0, v_max, v_bins)``
  × ``ω ∈ linspace(-w_max, w_max, w_bins)``; the label is the bin nearest the expert's action
  (each axis scaled by its range); loss = cross-entropy; the command is the centre of the arg-max
  bin, so it is always inside the robot's limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from stereonav.geometry.robot import RobotSpec

HEADS = ("regression", "classification")


@dataclass(frozen=True)
class ActionBins:
    """The joint ``(v, ω)`` grid of the classification head; bin ``k`` = (v index k // w_bins, ω index k % w_bins)."""

    v_bins: int = 5
    w_bins: int = 9
    v_max: float = RobotSpec.v_max
    w_max: float = RobotSpec.w_max

    def __post_init__(self) -> None:
        if self.v_bins < 2 or self.w_bins < 2:
            raise ValueError(f"need at least 2 bins per axis, got v_bins={self.v_bins}, w_bins={self.w_bins}")

    @property
    def size(self) -> int:
        return self.v_bins * self.w_bins

    def values(self, device=None) -> torch.Tensor:
        """(K, 2) the ``(v, ω)`` centre of every bin."""
        v = torch.linspace(0.0, self.v_max, self.v_bins, device=device)
        w = torch.linspace(-self.w_max, self.w_max, self.w_bins, device=device)
        return torch.stack(torch.meshgrid(v, w, indexing="ij"), dim=-1).reshape(-1, 2)

    def encode(self, action: torch.Tensor) -> torch.Tensor:
        """(B, 2) actions → (B,) the index of the nearest bin (per axis, clamped to the limits)."""
        v = (action[:, 0].clamp(0.0, self.v_max) / self.v_max * (self.v_bins - 1)).round().long()
        w = ((action[:, 1].clamp(-self.w_max, self.w_max) + self.w_max) / (2 * self.w_max)
             * (self.w_bins - 1)).round().long()
        return v * self.w_bins + w

    def decode(self, logits: torch.Tensor) -> torch.Tensor:
        """(B, K) logits → (B, 2) the ``(v, ω)`` of the most probable bin."""
        return self.values(logits.device)[logits.argmax(dim=1)]


def head_outputs(head: str, bins: ActionBins) -> int:
    if head == "regression":
        return 2
    if head == "classification":
        return bins.size
    raise ValueError(f"unknown action head {head!r}; choose one of {', '.join(HEADS)}")


def head_loss(head: str, bins: ActionBins, output: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, dict]:
    """The behaviour-cloning loss of the head's ``output`` against the expert's ``(v, ω)`` (B, 2).

    Logs ``mse`` of the decoded command for every head, so that runs of both heads compare.
    """
    output = output.float()
    if head == "regression":
        mse = F.mse_loss(output, target)
        return mse, {"mse": mse.detach()}
    labels = bins.encode(target)
    ce = F.cross_entropy(output, labels)
    with torch.no_grad():
        decoded = bins.decode(output)
        mse = F.mse_loss(decoded, target)
        acc = (output.argmax(dim=1) == labels).float().mean()
    return ce, {"ce": ce.detach(), "mse": mse, "bin_accuracy": acc}


def decode(head: str, bins: ActionBins, output: torch.Tensor) -> torch.Tensor:
    """The head's output (B, 2 or K) → commands (B, 2)."""
    return output.float() if head == "regression" else bins.decode(output)
