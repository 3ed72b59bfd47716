"""SGBM baseline: the stereo pair → OpenCV SGBM voxels (no learning) → obstacle encoder → (v, ω).

Only the obstacle encoder and the policy learn. SGBM runs on the CPU in numpy, one sample at a
time (~3 ms at 336×188), so the voxels are not differentiable and need no gradient.
"""

from __future__ import annotations

import numpy as np
import torch

from stereonav.constants import LEFT, RIGHT
from stereonav.perception.blocks import check_image_size, images_to_tensor
from stereonav.perception.losses import max_pool_grid
from stereonav.perception.sgbm import sgbm_voxels
from stereonav.policy.base import NavModel, require
from stereonav.policy.modules import ObstacleEncoder
from stereonav.policy.sgbm.configuration import SGBMConfig


def to_uint8_hwc(images: torch.Tensor, name: str) -> np.ndarray:
    """Any accepted image batch → uint8 (B, H, W, 3) numpy (what OpenCV wants)."""
    x = images_to_tensor(images, name)  # (B, 3, H, W) in [0, 1]
    return (x.clamp(0, 1) * 255.0).round().to(torch.uint8).permute(0, 2, 3, 1).cpu().numpy()


class SGBMModel(NavModel):
    config_class = SGBMConfig

    def __init__(self, config: SGBMConfig | None = None):
        config = config or SGBMConfig()
        super().__init__(config)
        self.params = config.sgbm_params()
        self.obstacle_encoder = ObstacleEncoder(config.policy_grid)

    def sgbm_grid(self, batch: dict) -> torch.Tensor:
        """(B, n, n, n) float occupancy from SGBM on the full-resolution grid."""
        cam, grid = self.config.camera, self.config.grid
        left, right = require(batch, LEFT), require(batch, RIGHT)
        lefts, rights = to_uint8_hwc(left, LEFT), to_uint8_hwc(right, RIGHT)
        for name, imgs in ((LEFT, lefts), (RIGHT, rights)):
            check_image_size(torch.empty(imgs.shape[0], 3, *imgs.shape[1:3]), cam.height, cam.width, name)
        grids = [sgbm_voxels(lft, rgt, cam, grid, self.params) for lft, rgt in zip(lefts, rights)]
        return torch.from_numpy(np.stack(grids)).to(self._device()).float()

    def obstacle_features(self, batch: dict) -> torch.Tensor:
        return self.perceive(batch)[0]

    def perceive(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor | None]:
        full = self.sgbm_grid(batch)  # (B, n, n, n)
        return self.obstacle_encoder(max_pool_grid(full, self.config.policy_grid)), full
