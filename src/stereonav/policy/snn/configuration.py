"""Configuration of StereoNavNet (SNN): StereoVoxelNet perception + the shared policy module."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, cast

from stereonav.perception.losses import PERCEPTION_LOSSES
from stereonav.perception.stereovoxelnet.configuration import AUTHORS_EXTRACTOR_BLOCKS, StereoVoxelNetConfig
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
    """Disparities above this (full-resolution pixels) get no cost-volume level (the authors' 192)."""
    latent_dim: int = 128
    """Width of the perception's latent between the cost encoder and the voxel decoder."""
    encoder_pool: tuple[int, int] = (3, 7)
    """(H, W) the cost encoder's map is average-pooled to before its FC layers (the authors' size)."""
    level_weights: tuple[float, ...] | None = None
    """Weights of the IoU terms, coarse → fine; None = equal, summing to 1 (the authors' 0.25 × 4)."""
    extractor_blocks: tuple[int, int, int, int] = AUTHORS_EXTRACTOR_BLOCKS
    """Residual blocks of the 2-D extractor's four stages (the authors': 3, 16, 3, 3; docs/training.md)."""
    fc_hidden: int = 512
    """Width of the cost encoder's hidden FC layers (the authors': 512)."""
    input_scale: int = 1
    """Perception runs on the images average-pooled by this factor (1, 2 or 4)."""
    latent_norm: bool = False
    """LayerNorm on the perception's latent, which keeps the decoder's BatchNorm statistics bounded."""
    voxel_decoder: str = "latent"
    """``latent`` (the authors' decoder from a 128-d latent) or ``lift`` (each voxel reads the
    correlation of the stereo features where it projects; docs/models.md)."""
    lift_half_matching: bool = False
    """With the ``lift`` decoder: also match on the extractor's 1/2-scale map (twice the disparity resolution)."""
    lift_ray_evidence: bool = False
    """With the ``lift`` decoder: each voxel also reads whether its depth is where its pixel's plane
    sweep peaks, and whether the sweep sees beyond it (free space; docs/models.md)."""
    lift_census_evidence: bool = False
    """With the ``lift`` decoder: each voxel also reads the same from a census matching cost of the
    gray images, fixed, not learnt, so a new look does not fool it (docs/models.md)."""
    perception_loss: str = "iou"
    """L_p: ``iou`` (the paper's multi-level soft IoU) or ``iou+bce`` (plus a positive-weighted
    binary cross-entropy on every level, for the 1–3 % occupancy)."""
    bce_weight: float = 1.0
    """Weight of the BCE term of ``iou+bce`` against the IoU term."""
    bce_pos_weight: float = 10.0
    """Weight of an occupied voxel against a free one in the BCE term."""
    disparity_loss_weight: float = 0.0
    """λ_d of an auxiliary loss on the cost volume (0 = off, the paper's): a cross-entropy asking
    each pixel's cost maps to peak at the level nearest its ground-truth disparity, so the matching
    stage is taught geometry directly instead of only through the 128-d latent (docs/training.md).
    With the ``lift`` decoder the cost maps are its plane sweep: the correlation its voxels read,
    at every half cell of disparity. Training then also reads the dataset's depth images."""
    disparity_temperature: float = 0.1
    """The disparity loss reads ``cost / disparity_temperature`` as logits. The cost maps end in a
    BatchNorm and a ReLU, so they spread by ~0.3; at a temperature of 1 a softmax over 5 levels
    stays near uniform (cross-entropy ≈ log 5) until the BatchNorm's gain has grown, which a
    fine-tune at lr 2·10⁻⁴ does not reach (docs/training.md)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.encoder_pool = cast(tuple[int, int], tuple(int(v) for v in self.encoder_pool))
        if self.perception_loss not in PERCEPTION_LOSSES:
            raise ValueError(f"unknown perception loss {self.perception_loss!r}; choose one of {', '.join(PERCEPTION_LOSSES)}")
        if self.disparity_loss_weight < 0:
            raise ValueError(f"disparity_loss_weight must be ≥ 0, got {self.disparity_loss_weight}")
        if self.disparity_temperature <= 0:
            raise ValueError(f"disparity_temperature must be positive, got {self.disparity_temperature}")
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
            extractor_blocks=self.extractor_blocks,
            fc_hidden=self.fc_hidden,
            input_scale=self.input_scale,
            latent_norm=self.latent_norm,
            voxel_decoder=self.voxel_decoder,
            lift_half_matching=self.lift_half_matching,
            lift_ray_evidence=self.lift_ray_evidence,
            lift_census_evidence=self.lift_census_evidence,
        )
