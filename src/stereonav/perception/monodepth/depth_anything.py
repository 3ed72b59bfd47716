"""Adapter to Depth Anything V2 through 🤗 transformers (extra ``stereonav[depth-anything]``).

For users who have the weights locally (``DepthAnythingAdapter.from_pretrained(DIR)``, loaded
with ``local_files_only=True``: nothing is downloaded). The relative models predict affine-
invariant inverse depth; a learnable scale and shift (trained in the baselines' ``depth`` stage,
the backbone frozen by default) map it to metric inverse depth. Metric models
(``depth_estimation_type="metric"``) predict metres directly.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from stereonav.errors import CheckpointError


def _transformers():
    try:
        import transformers
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "the Depth Anything adapter needs transformers: pip install 'stereonav[depth-anything]'"
        ) from exc
    return transformers


class DepthAnythingAdapter(nn.Module):
    """Normalised RGB (B, 3, H, W) → metric depth (B, H, W) with a Depth Anything V2 model inside."""

    def __init__(self, model: nn.Module, min_depth: float = 0.1, max_depth: float = 10.0,
                 input_width: int = 518, freeze_backbone: bool = True):
        super().__init__()
        self.model = model
        cfg: Any = model.config  # a transformers PretrainedConfig
        self.patch = int(cfg.patch_size if isinstance(cfg.patch_size, int) else cfg.patch_size[0])
        self.metric = getattr(cfg, "depth_estimation_type", "relative") == "metric"
        self.min_depth, self.max_depth = float(min_depth), float(max_depth)
        self.input_width = int(input_width)
        # inverse depth (1/m) = exp(log_scale) · relative + shift
        self.log_scale = nn.Parameter(torch.zeros(()))
        self.shift = nn.Parameter(torch.zeros(()))
        if freeze_backbone:
            for p in self.model.parameters():
                p.requires_grad_(False)

    @classmethod
    def from_config(cls, config, **kwargs) -> DepthAnythingAdapter:
        """A randomly initialised model from a ``DepthAnythingConfig`` (tests, or training from scratch)."""
        tf = _transformers()
        return cls(tf.DepthAnythingForDepthEstimation(config), **kwargs)

    @classmethod
    def from_pretrained(cls, path: str, **kwargs) -> DepthAnythingAdapter:
        """Local weights only, e.g. a snapshot of ``depth-anything/Depth-Anything-V2-Small-hf``."""
        tf = _transformers()
        try:
            model = tf.AutoModelForDepthEstimation.from_pretrained(path, local_files_only=True)
        except (OSError, ValueError) as exc:
            raise CheckpointError(f"cannot load Depth Anything weights from {path}: {exc}") from exc
        return cls(model, **kwargs)

    def _resize(self, image: torch.Tensor) -> torch.Tensor:
        h, w = image.shape[-2:]
        new_w = max(self.patch, round(self.input_width / self.patch) * self.patch)
        new_h = max(self.patch, round(h * new_w / w / self.patch) * self.patch)
        return F.interpolate(image, size=(new_h, new_w), mode="bilinear", align_corners=False)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        h, w = image.shape[-2:]
        pred = self.model(pixel_values=self._resize(image)).predicted_depth  # (B, h', w')
        pred = F.interpolate(pred.unsqueeze(1).float(), size=(h, w), mode="bilinear", align_corners=False)[:, 0]
        if self.metric:
            return pred.clamp(self.min_depth, self.max_depth)
        inverse = torch.exp(self.log_scale) * pred + self.shift
        return 1.0 / inverse.clamp(1.0 / self.max_depth, 1.0 / self.min_depth)


def tiny_depth_anything_config():
    """A few-thousand-parameter random config for offline tests of the adapter."""
    tf = _transformers()
    backbone = tf.Dinov2Config(hidden_size=32, num_hidden_layers=4, num_attention_heads=2, mlp_ratio=2,
                               image_size=56, patch_size=14, out_features=["stage1", "stage2", "stage3", "stage4"],
                               reshape_hidden_states=False)
    return tf.DepthAnythingConfig(backbone_config=backbone, reassemble_hidden_size=32,
                                  neck_hidden_sizes=[8, 16, 32, 32], fusion_hidden_size=16, head_hidden_size=8)
