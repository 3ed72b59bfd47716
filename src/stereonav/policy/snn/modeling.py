"""StereoNavNet: stereo images → StereoVoxelNet occupancy → obstacle features → (v, ω).

Stages (``config.stage``, switch with :meth:`NavModel.set_stage`):

* ``perception`` — L_p only: multi-level soft IoU of the predicted grids against the ground truth
  max-pooled to each level (8³, 16³, 32³, 64³ for the 64³ network).
* ``policy`` — the policy on ground-truth grids (max-pooled to ``policy_grid``), MSE only; the
  perception is not run.
* ``joint`` — L = L_p + α·L_o with the policy fed the predicted (soft) finest grid, so the policy
  loss back-propagates into the perception weights.
"""

from __future__ import annotations

import torch

from stereonav.constants import DEPTH
from stereonav.methods import get_method
from stereonav.perception.losses import disparity_level_loss, disparity_level_targets, multilevel_iou_loss
from stereonav.perception.stereovoxelnet.modeling import StereoVoxelNet
from stereonav.policy.base import NavModel
from stereonav.policy.modules import ObstacleEncoder
from stereonav.policy.snn.configuration import SNNConfig


class SNNModel(NavModel):
    config_class = SNNConfig
    config: SNNConfig

    def __init__(self, config: SNNConfig | None = None):
        config = config or SNNConfig()
        super().__init__(config)
        self.perception = StereoVoxelNet(config.perception_config())
        self.obstacle_encoder = ObstacleEncoder(config.policy_grid)

    @property
    def output_sizes(self) -> list[int]:
        return self.perception.config.output_sizes

    def predict_voxels(self, batch: dict, only_finest: bool = False) -> dict[int, torch.Tensor]:
        """{size: (B, s, s, s) occupancy probability} from the stereo pair."""
        left, right = self.stereo(batch)
        return self.perception(left, right, only_finest=only_finest)

    def obstacle_features(self, batch: dict) -> torch.Tensor:
        return self.perceive(batch)[0]

    def batch_keys(self, stage: str) -> tuple[str, ...]:
        """The method's keys for ``stage``, plus the depth images when the disparity loss is on."""
        keys = get_method(self.config.method).stage(stage).keys
        if self.config.disparity_loss_weight > 0 and stage != "policy":
            keys = (*keys, DEPTH)
        return keys

    def _disparity_loss(self, batch: dict, cost: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The auxiliary cross-entropy of the cost maps (B, L, h, w) against the batch's depth."""
        cam = self.config.camera
        levels, stride = self.perception.cost_levels()
        target = disparity_level_targets(self.gt_depth(batch), cam.fx * cam.baseline, levels, stride,
                                         (int(cost.shape[-2]), int(cost.shape[-1])))
        return disparity_level_loss(cost, target, self.config.disparity_temperature)

    def perceive(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor | None]:
        grid = self.predict_voxels(batch, only_finest=True)[self.config.policy_grid]  # (B, s, s, s)
        full = grid if self.config.policy_grid == self.config.grid.n else None
        return self.obstacle_encoder(grid), full  # (B, 256)

    def _level_weights(self) -> dict[int, float] | None:
        if self.config.level_weights is None:
            return None
        return dict(zip(self.output_sizes, self.config.level_weights))

    def forward(self, batch: dict) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        stage = self.config.stage
        logs: dict[str, torch.Tensor] = {}
        if stage == "policy":
            h_o = self.obstacle_encoder(self.voxels(batch, self.config.policy_grid))
            loss, logs = self.policy_loss(batch, h_o)
        else:
            voxels = self.voxels(batch)  # checked before the (expensive) perception runs
            preds, cost = self.perception.forward_with_cost(*self.stereo(batch),
                                                            sweep=self.config.disparity_loss_weight > 0)
            bce_weight = self.config.bce_weight if self.config.perception_loss == "iou+bce" else 0.0
            loss_p, logs = multilevel_iou_loss(preds, voxels, self._level_weights(), bce_weight=bce_weight,
                                               bce_pos_weight=self.config.bce_pos_weight)
            logs["loss_perception"] = loss_p.detach()
            if self.config.disparity_loss_weight > 0 and cost is not None:
                loss_d, accuracy = self._disparity_loss(batch, cost)
                logs["disparity_ce"], logs["disparity_accuracy"] = loss_d.detach(), accuracy.detach()
                loss_p = loss_p + self.config.disparity_loss_weight * loss_d
            loss = loss_p
            if stage == "joint":
                h_o = self.obstacle_encoder(preds[self.config.policy_grid])
                loss_o, policy_logs = self.policy_loss(batch, h_o)
                logs.update(policy_logs)
                loss = loss_p + self.config.alpha * loss_o
        logs["loss"] = loss.detach()
        return loss, logs
