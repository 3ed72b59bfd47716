"""GT Grid: the observation's ground-truth ``VOXELS`` (max-pooled to ``policy_grid``) → h_o → (v, ω).

It needs ``VOXELS`` at inference too (a privileged observation of the scene's geometry, not of
the map); there is no perception to learn.
"""

from __future__ import annotations

import torch

from stereonav.policy.base import NavModel
from stereonav.policy.gt_grid.configuration import GTGridConfig
from stereonav.policy.modules import ObstacleEncoder


class GTGridModel(NavModel):
    config_class = GTGridConfig

    def __init__(self, config: GTGridConfig | None = None):
        config = config or GTGridConfig()
        super().__init__(config)
        self.obstacle_encoder = ObstacleEncoder(config.policy_grid)

    def obstacle_features(self, batch: dict) -> torch.Tensor:
        return self.obstacle_encoder(self.voxels(batch, self.config.policy_grid))
