"""ResNet baseline: the left RGB image (ImageNet-normalised) → ResNet-18 → h_o (256) → (v, ω)."""

from __future__ import annotations

import torch

from stereonav.constants import LEFT
from stereonav.perception.resnet import ResNetEncoder
from stereonav.policy.base import NavModel
from stereonav.policy.resnet.configuration import ResNetConfig


class ResNetModel(NavModel):
    config_class = ResNetConfig

    def __init__(self, config: ResNetConfig | None = None, pretrained: bool = True):
        config = config or ResNetConfig()
        super().__init__(config)
        self.encoder = ResNetEncoder(3, 256, config.resnet_weights if pretrained else None)

    def obstacle_features(self, batch: dict) -> torch.Tensor:
        return self.encoder(self.image(batch, LEFT))
