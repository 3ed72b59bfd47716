"""Configuration of the ResNet (semantic) baseline."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from stereonav.policy.configuration import PolicyConfig


@dataclass
class ResNetConfig(PolicyConfig):
    method: ClassVar[str] = "resnet"
    stages: ClassVar[tuple[str, ...]] = ("policy",)

    resnet_weights: str | None = None
    """Local path of torchvision's ImageNet ResNet-18 state dict (``--resnet-weights``); None = random init."""
