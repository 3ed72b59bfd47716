"""The base class of every method's network: the training/inference contract the trainer relies on.

Batch format (keys from :mod:`stereonav.constants`):

* ``LEFT`` / ``RIGHT``: RGB images, uint8 (0–255) or float (0–1), (B, 3, H, W) or (B, H, W, 3);
  converted inside (:func:`stereonav.perception.blocks.images_to_tensor`), then ImageNet-normalised.
* ``DEPTH``: (B, H, W) float metres (ground truth; ``inf``/``≥ zfar`` = no return).
* ``VOXELS``: (B, n, n, n) uint8/float ground-truth occupancy on the config's grid.
* ``GOAL``: (B, 3) float ``(d, cos θ, sin θ)``; ``ACTION``: (B, 2) float expert ``(v, ω)``.

``forward(batch) -> (loss, logs)`` trains whatever ``stage`` says; ``predict_action(batch)``
returns (B, 2) actions (it needs only the observation keys of the method).
"""

from __future__ import annotations

import torch
from torch import nn

from stereonav.constants import ACTION, DEPTH, GOAL, LEFT, RIGHT, VOXELS, WAYPOINT
from stereonav.perception.blocks import check_image_size, imagenet_normalize, images_to_tensor
from stereonav.perception.losses import max_pool_grid
from stereonav.policy.action_head import decode, head_loss, head_outputs
from stereonav.policy.configuration import PolicyConfig
from stereonav.policy.modules import PolicyModule


def require(batch: dict, key: str) -> torch.Tensor:
    if key not in batch:
        raise KeyError(f"batch has no {key!r} entry (keys: {sorted(batch)})")
    value = batch[key]
    if not isinstance(value, torch.Tensor):
        value = torch.as_tensor(value)
    return value


class NavModel(nn.Module):
    """A perception front-end feeding h_o (256) into the shared :class:`PolicyModule`."""

    config_class = PolicyConfig

    def __init__(self, config: PolicyConfig):
        super().__init__()
        if not isinstance(config, self.config_class):
            raise TypeError(f"{type(self).__name__} needs a {self.config_class.__name__}, got {type(config).__name__}")
        self.config = config
        self.policy = PolicyModule(goal_features=config.goal_features, hidden=config.hidden,
                                   out_features=head_outputs(config.head, config.action_bins), norm=config.norm,
                                   goal_inputs=6 if config.guidance == "waypoint" else 3)

    # ---- stage ------------------------------------------------------------------------------
    @property
    def method(self) -> str:
        return self.config.method

    @property
    def stage(self) -> str:
        return self.config.stage

    def set_stage(self, stage: str) -> NavModel:
        if stage not in self.config.stages:
            raise ValueError(f"stage {stage!r} is not one of {self.config.stages} for method {self.method!r}")
        self.config.stage = stage
        self.train(self.training)  # re-apply which sub-modules are frozen
        return self

    # ---- inputs -----------------------------------------------------------------------------
    def image(self, batch: dict, key: str = LEFT) -> torch.Tensor:
        """(B, 3, H, W) ImageNet-normalised float, after checking the size against the camera."""
        images = images_to_tensor(require(batch, key), name=key)
        check_image_size(images, self.config.camera.height, self.config.camera.width, key)
        return imagenet_normalize(images.to(self._device()))

    def stereo(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        left, right = self.image(batch, LEFT), self.image(batch, RIGHT)
        if left.shape != right.shape:
            raise ValueError(f"left {tuple(left.shape)} and right {tuple(right.shape)} images differ in shape")
        return left, right

    def goal(self, batch: dict) -> torch.Tensor:
        """(B, 3) goal, or (B, 6) goal ‖ waypoint under waypoint guidance (stereonav.expert.guidance);
        in training, ``waypoint_dropout`` of the waypoints are the no-path token (0, 0, 0)."""
        goal = require(batch, GOAL).float().to(self._device())
        if goal.ndim != 2 or goal.shape[1] != 3:
            raise ValueError(f"{GOAL} must be (B, 3) = (d, cos θ, sin θ), got shape {tuple(goal.shape)}")
        if self.config.guidance == "waypoint":
            waypoint = require(batch, WAYPOINT).float().to(self._device())
            if waypoint.shape != goal.shape:
                raise ValueError(f"{WAYPOINT} must be (B, 3) like {GOAL}, got shape {tuple(waypoint.shape)}")
            if self.training and self.config.waypoint_dropout > 0:
                # the no-path token the guide gives while its A* has no path (PathGuide.aim)
                keep = torch.rand(waypoint.shape[0], 1, device=waypoint.device) >= self.config.waypoint_dropout
                waypoint = waypoint * keep  # (B, 3)
            goal = torch.cat((goal, waypoint), dim=1)  # (B, 6)
        return goal

    def action(self, batch: dict) -> torch.Tensor:
        action = require(batch, ACTION).float().to(self._device())
        if action.ndim != 2 or action.shape[1] != 2:
            raise ValueError(f"{ACTION} must be (B, 2) = (v, ω), got shape {tuple(action.shape)}")
        return action

    def gt_depth(self, batch: dict) -> torch.Tensor:
        """Ground-truth depth (B, H, W) in metres, after checking the size against the camera."""
        depth = require(batch, DEPTH).float().to(self._device())
        cam = self.config.camera
        if depth.ndim != 3 or tuple(depth.shape[1:]) != (cam.height, cam.width):
            raise ValueError(f"{DEPTH} must be (B, {cam.height}, {cam.width}), got shape {tuple(depth.shape)}")
        return depth

    def voxels(self, batch: dict, size: int | None = None) -> torch.Tensor:
        """Ground-truth occupancy (B, n, n, n) on the config's grid, max-pooled to ``size``."""
        voxels = require(batch, VOXELS)
        n = self.config.grid.n
        if voxels.ndim != 4 or tuple(voxels.shape[1:]) != (n, n, n):
            raise ValueError(
                f"{VOXELS} must be (B, {n}, {n}, {n}) for this model's {n}³ grid, got shape {tuple(voxels.shape)}"
            )
        voxels = voxels.to(self._device()).float()
        return voxels if size is None else max_pool_grid(voxels, size)

    def _device(self) -> torch.device:
        return next(self.parameters()).device

    # ---- the contract -----------------------------------------------------------------------
    def obstacle_features(self, batch: dict) -> torch.Tensor:
        """h_o (B, 256) from the observation (method-specific)."""
        raise NotImplementedError

    def _act(self, h_o: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """The head's raw output: (B, 2) for regression, (B, K) bin logits for classification."""
        if h_o.shape[0] != goal.shape[0]:
            raise ValueError(f"batch sizes differ: {h_o.shape[0]} observations but {goal.shape[0]} goals")
        return self.policy(h_o, goal)

    def perceive(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor | None]:
        """``(h_o, voxels)``: the obstacle features and the (B, n, n, n) occupancy they were computed
        from on the full grid (None where the method has none; ground truth for ``gt-grid`` is the
        caller's own). Waypoint guidance maps these voxels between :meth:`perceive` and :meth:`decide`."""
        return self.obstacle_features(batch), None

    def decide(self, h_o: torch.Tensor, batch: dict) -> torch.Tensor:
        """(B, 2) actions from the obstacle features and the batch's goal (and waypoint)."""
        return decode(self.config.head, self.config.action_bins, self._act(h_o, self.goal(batch)))

    def predict_action(self, batch: dict) -> torch.Tensor:
        """(B, 2) actions from the observation; call under ``torch.inference_mode()`` and ``eval()``."""
        h_o, _ = self.perceive(batch)
        return self.decide(h_o, batch)

    def policy_loss(self, batch: dict, h_o: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        pred = self._act(h_o, self.goal(batch))
        target = self.action(batch)
        if pred.shape[0] != target.shape[0]:
            raise ValueError(f"batch sizes differ: {pred.shape[0]} predictions vs {target.shape[0]} actions")
        return head_loss(self.config.head, self.config.action_bins, pred, target)

    def forward(self, batch: dict) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Default: behaviour cloning of the whole network (the ``policy`` stage)."""
        loss, logs = self.policy_loss(batch, self.obstacle_features(batch))
        logs["loss"] = loss.detach()
        return loss, logs
