"""Configuration of StereoNavNet (SNN): StereoVoxelNet perception + the shared policy module."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from stereonav.perception.stereovoxelnet.configuration import StereoVoxelNetConfig
from stereonav.policy.configuration import PolicyConfig


@dataclass
class SNNConfig(PolicyConfig):
    """``policy_grid`` is also the finest grid the perception decodes (64, 16 or 4: the paper's Table IV)."""

    method: ClassVar[str] = "snn"
    stages: ClassVar[tuple[str, ...]] = ("perception", "policy", "joint")

    stage: str = "joint"
    plane_step: int = 4
    """A cost-volume level every ``plane_step`` voxels of depth (the authors' 4)."""
    max_disparity: float = 192.0
    latent_dim: int = 128
    encoder_pool: tuple[int, int] = (3, 7)
    level_weights: tuple[float, ...] | None = None
    """Weights of the IoU terms, coarse → fine; None = equal, summing to 1 (the authors' 0.25 × 4)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.encoder_pool = tuple(int(v) for v in self.encoder_pool)
        if self.level_weights is not None:
            self.level_weights = tuple(float(w) for w in self.level_weights)
            n_levels = len(self.perception_config().output_sizes)
            if len(self.level_weights) != n_levels:
                raise ValueError(f"level_weights needs {n_levels} values for a {self.policy_grid}³ grid")

    def perception_config(self) -> StereoVoxelNetConfig:
        return StereoVoxelNetConfig(
            camera=self.camera,
            grid=self.grid,
            output_grid=self.policy_grid,
            plane_step=self.plane_step,
            max_disparity=self.max_disparity,
            latent_dim=self.latent_dim,
            encoder_pool=self.encoder_pool,
        )
