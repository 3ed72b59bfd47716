"""Configuration of MobileStereoNet-3D (Shamsafar et al., WACV 2022)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

from stereonav.geometry.camera import CameraSpec


@dataclass
class MSNet3DConfig:
    camera: CameraSpec = field(default_factory=CameraSpec)
    max_disparity: int | None = None
    """Disparity range in full-resolution pixels; None = the authors' 192 at 672 px wide, scaled with
    the width and rounded up to a multiple of 16 (96 at 336×188)."""
    num_groups: int = 40
    hourglass_channels: int = 32
    loss_weights: tuple[float, float, float, float] = (0.5, 0.5, 0.7, 1.0)
    """Smooth-L1 weights of the four outputs in training (the authors' values)."""

    def __post_init__(self) -> None:
        if isinstance(self.camera, dict):
            self.camera = CameraSpec.from_dict(self.camera)
        self.loss_weights = cast(tuple[float, float, float, float], tuple(float(w) for w in self.loss_weights))
        if self.max_disparity is not None and self.max_disparity % 16:
            raise ValueError(f"max_disparity must be a multiple of 16 (the hourglasses halve D/4 twice), got {self.max_disparity}")

    @property
    def disparity_range(self) -> int:
        if self.max_disparity is not None:
            return int(self.max_disparity)
        scaled = 192 * self.camera.width / 672
        return max(16, int(-(-scaled // 16) * 16))
