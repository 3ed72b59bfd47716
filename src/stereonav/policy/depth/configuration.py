"""Configurations of the two depth baselines (mono-depth, stereo-depth)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from stereonav.policy.configuration import PolicyConfig

MONO_DEPTH_MODELS = ("unet", "depth-anything", "depth-anything-tiny")


@dataclass
class DepthBaselineConfig(PolicyConfig):
    """``depth`` stage: train the depth network on ground truth; ``policy``: freeze it, train ResNet + policy."""

    stages: ClassVar[tuple[str, ...]] = ("depth", "policy")

    stage: str = "depth"
    min_depth: float = 0.1
    max_depth: float = 10.0
    """Depths are clipped here and divided by it before the ResNet (indoor scenes: 10 m)."""
    resnet_weights: str | None = None


@dataclass
class MonoDepthConfig(DepthBaselineConfig):
    method: ClassVar[str] = "mono-depth"

    depth_model: str = "unet"
    """``unet`` (trained here), ``depth-anything`` (local weights at ``depth_anything_path``) or
    ``depth-anything-tiny`` (random tiny config, for tests)."""
    depth_anything_path: str | None = None
    depth_anything_width: int = 518

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.depth_model not in MONO_DEPTH_MODELS:
            raise ValueError(f"depth_model must be one of {MONO_DEPTH_MODELS}, got {self.depth_model!r}")
        if self.depth_model == "depth-anything" and not self.depth_anything_path:
            raise ValueError("depth_model 'depth-anything' needs depth_anything_path (local weights)")


@dataclass
class StereoDepthConfig(DepthBaselineConfig):
    method: ClassVar[str] = "stereo-depth"

    max_disparity: int | None = None
    """MobileStereoNet-3D's disparity range (full-resolution px); None = 192·W/672 rounded up to 16."""
