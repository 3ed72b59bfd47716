"""The depth baselines: image(s) → depth network → depth image → ResNet-18 (1 channel) → (v, ω).

* ``mono-depth``: the left image → :class:`MonoDepthNet` (or Depth Anything V2 via the adapter).
* ``stereo-depth``: the stereo pair → MobileStereoNet-3D disparity → depth ``fx·B / d``.

The ResNet sees ``2·clip(depth, 0, max_depth)/max_depth − 1``. In the ``policy`` stage the depth
network is frozen (eval mode, no gradients), as the paper uses a trained depth model; the trainer
may then let the model keep each frame's depth (:meth:`DepthBaselineModel.cache_frozen_outputs`).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from stereonav.constants import LEFT, RIGHT
from stereonav.perception.monodepth.modeling import MonoDepthNet, log_depth_l1, valid_depth_mask
from stereonav.perception.msnet3d.configuration import MSNet3DConfig
from stereonav.perception.msnet3d.modeling import MSNet3D, disparity_loss
from stereonav.perception.resnet import ResNetEncoder
from stereonav.perception.voxelize import depth_to_voxels
from stereonav.policy.base import NavModel
from stereonav.policy.depth.configuration import DepthBaselineConfig, MonoDepthConfig, StereoDepthConfig
from stereonav.policy.frozen_cache import FrozenOutputCache


class DepthBaselineModel(NavModel):
    config_class = DepthBaselineConfig
    config: DepthBaselineConfig

    depth_inputs: tuple[str, ...] = (LEFT,)
    """The batch keys the depth network reads."""

    def __init__(self, config: DepthBaselineConfig, depth_net: torch.nn.Module, pretrained: bool = True):
        super().__init__(config)
        self.depth_net = depth_net
        self.encoder = ResNetEncoder(1, 256, config.resnet_weights if pretrained else None)
        self.depth_cache: FrozenOutputCache | None = None

    def train(self, mode: bool = True):
        super().train(mode)
        if self.config.stage == "policy":
            self.depth_net.eval()  # frozen: running BN statistics, no dropout
        return self

    def set_stage(self, stage: str) -> DepthBaselineModel:
        self.depth_cache = None  # the depth network may train again
        super().set_stage(stage)
        return self

    def _load_from_state_dict(self, *args, **kwargs):
        self.depth_cache = None  # new weights, new depths
        super()._load_from_state_dict(*args, **kwargs)

    def cache_frozen_outputs(self, max_bytes: int) -> bool:
        """Keep each frame's predicted depth, up to ``max_bytes``, while the stage freezes the depth
        network (the ``policy`` stage); ``0`` drops the cache. True if the cache is on."""
        self.depth_cache = None
        if max_bytes > 0 and self.config.stage == "policy":
            self.depth_cache = FrozenOutputCache(self.depth_inputs, max_bytes)
        return self.depth_cache is not None

    # -- depth -------------------------------------------------------------------------------
    def predict_depth(self, batch: dict) -> torch.Tensor:
        """(B, H, W) metric depth (eval-mode output of the depth network)."""
        raise NotImplementedError

    def depth_loss(self, batch: dict) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        raise NotImplementedError

    def depth_image(self, depth: torch.Tensor) -> torch.Tensor:
        d = depth.float().nan_to_num(self.config.max_depth, self.config.max_depth, 0.0)
        return (2.0 * d.clamp(0.0, self.config.max_depth) / self.config.max_depth - 1.0).unsqueeze(1)

    # -- contract ------------------------------------------------------------------------------
    def frozen_depth(self, batch: dict) -> torch.Tensor:
        """(B, H, W) :meth:`predict_depth` of the frozen depth network, from the cache where it has the frame."""
        with torch.no_grad():
            if self.depth_cache is None:
                return self.predict_depth(batch)
            return self.depth_cache(batch, self.predict_depth, self._device())

    def obstacle_features(self, batch: dict) -> torch.Tensor:
        depth = self.frozen_depth(batch) if self.config.stage == "policy" else self.predict_depth(batch)
        return self.encoder(self.depth_image(depth))

    def perceive(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor | None]:
        """``(h_o, voxels)``; with waypoint guidance the voxels are the predicted depth's
        (:func:`~stereonav.perception.voxelize.depth_to_voxels`), which the guide maps."""
        depth = self.predict_depth(batch)  # (B, H, W)
        h_o = self.encoder(self.depth_image(depth))
        if self.config.guidance != "waypoint":
            return h_o, None
        return h_o, depth_to_voxels(depth, self.config.camera, self.config.grid, self.config.max_depth)

    def forward(self, batch: dict) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        if self.config.stage == "depth":
            loss, logs = self.depth_loss(batch)
        else:
            loss, logs = self.policy_loss(batch, self.obstacle_features(batch))
        logs["loss"] = loss.detach()
        return loss, logs


class MonoDepthModel(DepthBaselineModel):
    config_class = MonoDepthConfig
    config: MonoDepthConfig

    def __init__(self, config: MonoDepthConfig | None = None, pretrained: bool = True):
        config = config or MonoDepthConfig()
        super().__init__(config, _mono_depth_net(config, pretrained), pretrained)

    def predict_depth(self, batch: dict) -> torch.Tensor:
        return self.depth_net(self.image(batch, LEFT))

    def depth_loss(self, batch: dict) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        gt = self.gt_depth(batch)
        pred = self.predict_depth(batch)
        loss = log_depth_l1(pred, gt, self.config.camera.zfar, self.config.max_depth)
        return loss, {"depth_log_l1": loss.detach()}


def _mono_depth_net(config: MonoDepthConfig, pretrained: bool) -> torch.nn.Module:
    if config.depth_model == "unet":
        return MonoDepthNet(config.min_depth, config.max_depth)
    from stereonav.perception.monodepth import depth_anything as da

    kwargs = dict(min_depth=config.min_depth, max_depth=config.max_depth, input_width=config.depth_anything_width)
    if config.depth_model == "depth-anything-tiny":
        return da.DepthAnythingAdapter.from_config(da.tiny_depth_anything_config(), **kwargs)
    assert config.depth_anything_path is not None  # MonoDepthConfig requires it for depth-anything
    if pretrained:
        return da.DepthAnythingAdapter.from_pretrained(config.depth_anything_path, **kwargs)
    # loading a checkpoint: the architecture from the local config, the weights from the checkpoint
    tf = da._transformers()
    model_config = tf.AutoConfig.from_pretrained(config.depth_anything_path, local_files_only=True)
    return da.DepthAnythingAdapter.from_config(model_config, **kwargs)


class StereoDepthModel(DepthBaselineModel):
    config_class = StereoDepthConfig
    config: StereoDepthConfig
    depth_net: MSNet3D
    depth_inputs = (LEFT, RIGHT)

    def __init__(self, config: StereoDepthConfig | None = None, pretrained: bool = True):
        config = config or StereoDepthConfig()
        matcher = config.matcher_camera()
        max_disp = None if config.max_disparity is None else round(config.max_disparity * config.stereo_scale)
        net = MSNet3D(MSNet3DConfig(camera=matcher, max_disparity=max_disp))
        super().__init__(config, net, pretrained)
        self._matcher_size = (matcher.height, matcher.width)
        self._disparity_gain = config.camera.width / matcher.width  # matcher px → full-resolution px

    @property
    def focal_baseline(self) -> float:
        return self.config.camera.fx * self.config.camera.baseline

    @property
    def disparity_range(self) -> float:
        """The matcher's disparity range in full-resolution pixels."""
        return self.depth_net.max_disparity * self._disparity_gain

    def predict_disparity(self, batch: dict):
        """(B, H, W) disparity in full-resolution px (a list of the four outputs in training)."""
        left, right = self.stereo(batch)  # (B, 3, H, W)
        if self.config.stereo_scale == 1.0:
            return self.depth_net(left, right)
        h, w = left.shape[-2:]
        size = self._matcher_size
        disp = self.depth_net(F.interpolate(left, size, mode="area"), F.interpolate(right, size, mode="area"))

        def up(d: torch.Tensor) -> torch.Tensor:  # (B, h', w') → (B, H, W), in full-resolution px
            return F.interpolate(d.unsqueeze(1), (h, w), mode="bilinear", align_corners=False).squeeze(1) * self._disparity_gain

        return [up(d) for d in disp] if isinstance(disp, list) else up(disp)

    def predict_depth(self, batch: dict) -> torch.Tensor:
        disp = self.predict_disparity(batch)
        if isinstance(disp, list):  # training mode returns the four supervised outputs
            disp = disp[-1]
        return self.focal_baseline / disp.float().clamp_min(self.focal_baseline / self.config.max_depth)

    def depth_loss(self, batch: dict) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        gt = self.gt_depth(batch)
        valid = valid_depth_mask(gt, self.config.camera.zfar)
        target = torch.where(valid, self.focal_baseline / gt.clamp_min(1e-6), torch.zeros_like(gt))
        preds = self.predict_disparity(batch)
        preds = preds if isinstance(preds, list) else [preds]
        net = self.depth_net
        loss = disparity_loss(preds, target, self.disparity_range, net.config.loss_weights[-len(preds):])
        return loss, {"disparity_smooth_l1": loss.detach()}
