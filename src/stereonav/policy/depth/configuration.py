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
    stereo_scale: float = 1.0
    """Scale of the pair that MobileStereoNet-3D matches: 1 = as published; 0.5 (the ``cpu``
    preset) matches 168×94 for a 336×188 camera, with the disparity range scaled alike (the same
    nearest depth), and upsamples the disparity back (values × 1/scale). About 5× cheaper on a CPU;
    the depth is coarser."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 < float(self.stereo_scale) <= 1.0:
            raise ValueError(f"stereo_scale must be in (0, 1], got {self.stereo_scale}")
        self.stereo_scale = float(self.stereo_scale)
        if self.max_disparity is not None and round(self.max_disparity * self.stereo_scale) % 16:
            raise ValueError(f"max_disparity × stereo_scale must be a multiple of 16 (the matcher's range), "
                             f"got {self.max_disparity} × {self.stereo_scale}")

    def matcher_camera(self):
        """The camera of the images the matcher sees (the model's camera, scaled by ``stereo_scale``)."""
        cam = self.camera
        if self.stereo_scale == 1.0:
            return cam
        return cam.with_resolution(max(16, round(cam.width * self.stereo_scale)), max(16, round(cam.height * self.stereo_scale)))
