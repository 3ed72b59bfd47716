"""Configuration of StereoVoxelNet, and the disparity levels its sparse cost volume samples."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

import numpy as np

from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec

SUPPORTED_OUTPUT_GRIDS = (4, 8, 16, 32, 64)
AUTHORS_EXTRACTOR_BLOCKS = (3, 16, 3, 3)
SLIM_EXTRACTOR_BLOCKS = (1, 4, 1, 1)
VOXEL_DECODERS = ("latent", "lift")


@dataclass
class StereoVoxelNetConfig:
    """What a StereoVoxelNet is built for: a camera (its resolution and f·B) and a voxel grid.

    The cost volume's disparity levels depend on both, so a network is built for one camera
    resolution; the camera and the grid are stored in every checkpoint.
    """

    camera: CameraSpec = field(default_factory=CameraSpec)
    grid: GridSpec = field(default_factory=GridSpec)
    """The full-resolution (64³) grid whose depth planes give the disparity levels."""
    output_grid: int = 64
    """Finest decoded grid (64, 16 or 4 for the paper's variants): the decoder stops there."""
    plane_step: int = 4
    """A cost-volume level every ``plane_step`` voxels along z (the authors use 4)."""
    max_disparity: float = 192.0
    """Disparities above this (full-resolution pixels) are skipped, as in the authors' code."""
    feature_stride: int = 4
    """The feature maps are at 1/4 resolution (fixed by the MobileStereoNet extractor)."""
    latent_dim: int = 128
    encoder_pool: tuple[int, int] = (3, 7)
    """The 2-D encoder's output is average-pooled to this (H, W) so the FC input (256·3·7, the
    authors' size) does not depend on the image size."""
    extractor_blocks: tuple[int, int, int, int] = AUTHORS_EXTRACTOR_BLOCKS
    """MobileV1 residual blocks in the extractor's stages 1–4 (the authors': 3, 16, 3, 3); the 16
    blocks at 1/4 resolution are most of a training step's time on a CPU."""
    fc_hidden: int = 512
    """Width of the encoder's two hidden FC layers (the authors': 512; their first FC alone is
    256·3·7·512 = 2.75 M parameters)."""
    input_scale: int = 1
    """Average-pool both images by this factor before the extractor (1: the camera's resolution).
    The network still takes the camera's full-size images; its features are then at 1/(4·s) of
    the camera's pixels and the disparity levels are rounded at that scale (``max_disparity`` stays
    in the camera's pixels). 2 makes the extractor ~4× cheaper and the depth planes coarser
    (levels 0, 1, 2, 3, 5 instead of 0, 1, 2, 3, 4, 6, 10 at 336×188)."""
    latent_norm: bool = False
    """LayerNorm (no affine) on the latent before the decoder. Without it nothing bounds the
    latent's scale: the FC stack has no normalisation and the decoder's BatchNorms make the loss
    blind to that scale, so it drifts (a first-stage running variance of 2.9·10⁷ after the ``cpu``
    reproduction) and the eval-mode statistics lag the train-mode ones."""
    voxel_decoder: str = "latent"
    """How the voxels are drawn. ``latent`` (the authors'): the sparse cost volume → a 2-D encoder
    → a 128-d latent → a 3-D transposed-conv decoder. ``lift``: every voxel centre is projected
    into both images and the correlation of the features there goes through a small 3-D U-Net
    (``lift.py``, docs/models.md); needs a 64³ output grid."""
    lift_half_matching: bool = False
    """With ``lift``: match on the extractor's 1/2-scale map (after its first stage) as well, the
    deep 1/4-scale features upsampled onto it. Twice the disparity resolution for the cost of a
    1×1 convolution: at ``input_scale`` 2 a 64³ voxel at 2 m shifts the right image by 1/16 of a
    1/4-scale cell, and 1/8 of a 1/2-scale one."""

    lift_ray_evidence: bool = False
    """With ``lift``: each voxel also reads, from its pixel's plane sweep made a distribution over
    disparity, the probability that the surface is at its depth and that it lies beyond it
    (free-space evidence that does not depend on the texture's look; ``lift.py``, docs/models.md)."""
    lift_census_evidence: bool = False
    """With ``lift``: each voxel also reads the same two probabilities from a census matching cost of
    the gray images, which nothing learns and a new look does not fool (``lift.py``,
    ``perception/census.py``, docs/models.md)."""

    def __post_init__(self) -> None:
        if isinstance(self.camera, dict):
            self.camera = CameraSpec.from_dict(self.camera)
        if isinstance(self.grid, dict):
            self.grid = GridSpec.from_dict(self.grid)
        self.encoder_pool = cast(tuple[int, int], tuple(int(v) for v in self.encoder_pool))
        blocks = tuple(int(v) for v in self.extractor_blocks)
        if len(blocks) != 4 or min(blocks) < 1:
            raise ValueError(f"extractor_blocks needs 4 positive block counts, got {blocks}")
        self.extractor_blocks = blocks
        if self.fc_hidden < 1:
            raise ValueError(f"fc_hidden must be positive, got {self.fc_hidden}")
        if self.input_scale not in (1, 2, 4):
            raise ValueError(f"input_scale must be 1, 2 or 4, got {self.input_scale}")
        if self.output_grid not in SUPPORTED_OUTPUT_GRIDS:
            raise ValueError(f"output_grid must be one of {SUPPORTED_OUTPUT_GRIDS}, got {self.output_grid}")
        if self.output_grid > self.grid.n:
            raise ValueError(f"output_grid {self.output_grid} is finer than the grid ({self.grid.n}³)")
        if self.voxel_decoder not in VOXEL_DECODERS:
            raise ValueError(f"voxel_decoder must be one of {', '.join(VOXEL_DECODERS)}, got {self.voxel_decoder!r}")
        if self.voxel_decoder == "lift" and (self.output_grid != 64 or self.grid.n != 64):
            raise ValueError("the lift voxel decoder draws 64³ grids: it needs output_grid 64 and a 64³ grid")
        if self.lift_half_matching and self.voxel_decoder != "lift":
            raise ValueError("lift_half_matching needs voxel_decoder 'lift'")
        if self.lift_ray_evidence and self.voxel_decoder != "lift":
            raise ValueError("lift_ray_evidence needs voxel_decoder 'lift'")
        if self.lift_census_evidence and self.voxel_decoder != "lift":
            raise ValueError("lift_census_evidence needs voxel_decoder 'lift'")
        if self.plane_step < 1:
            raise ValueError(f"plane_step must be ≥ 1, got {self.plane_step}")

    @property
    def levels(self) -> list[int]:
        return disparity_levels(self.camera, self.grid, self.plane_step, self.max_disparity,
                                self.feature_stride * self.input_scale)

    @property
    def feature_size(self) -> tuple[int, int]:
        """(h, w) of the extractor's maps: the image pooled by ``input_scale``, then two stride-2 stages."""
        h, w = self.half_feature_size
        return -(-h // 2), -(-w // 2)

    @property
    def half_feature_size(self) -> tuple[int, int]:
        """(h, w) of the extractor's 1/2-scale map: the image pooled by ``input_scale``, then one stride-2 stem."""
        h, w = self.camera.height, self.camera.width
        for step in (self.input_scale, 2):
            h, w = -(-h // step), -(-w // step)
        return h, w

    @property
    def output_sizes(self) -> list[int]:
        """Grid sizes that get a sigmoid head and a loss term (coarse → fine)."""
        return output_sizes(self.output_grid)

    def to_dict(self) -> dict:
        return {
            "camera": self.camera.to_dict(),
            "grid": self.grid.to_dict(),
            "output_grid": self.output_grid,
            "plane_step": self.plane_step,
            "max_disparity": float(self.max_disparity),
            "feature_stride": self.feature_stride,
            "latent_dim": self.latent_dim,
            "encoder_pool": list(self.encoder_pool),
            "extractor_blocks": list(self.extractor_blocks),
            "fc_hidden": self.fc_hidden,
            "input_scale": self.input_scale,
            "latent_norm": self.latent_norm,
            "voxel_decoder": self.voxel_decoder,
            "lift_half_matching": self.lift_half_matching,
            "lift_ray_evidence": self.lift_ray_evidence,
            "lift_census_evidence": self.lift_census_evidence,
        }

    @classmethod
    def from_dict(cls, d: dict) -> StereoVoxelNetConfig:
        return cls(**d)


def output_sizes(output_grid: int) -> list[int]:
    """Heads at 8³, 16³, 32³, 64³ up to ``output_grid``; a 4³ network has its one head at 4³."""
    if output_grid == 4:
        return [4]
    return [s for s in (8, 16, 32, 64) if s <= output_grid]


def disparity_levels(
    camera: CameraSpec,
    grid: GridSpec,
    plane_step: int = 4,
    max_disparity: float = 192.0,
    feature_stride: int = 4,
) -> list[int]:
    """Integer disparities (at feature resolution) at which the sparse cost volume is built.

    StereoVoxelNet's idea: sample the cost volume only where the voxel grid has depth planes.
    Planes every ``plane_step`` voxels from ``z = voxel_size`` to the far end of the grid give
    disparities ``d = fx·B/z`` (full-resolution pixels); those above ``max_disparity`` are
    dropped, the rest are divided by ``feature_stride`` and rounded. Level 0 (infinity) is
    always included, as in the authors' network. Levels that do not fit the feature width are
    dropped. Returns sorted unique values, e.g. ``[0, 1, 2, 3, 4, 6, 10]`` at 336×188.
    """
    feature_width = -(-camera.width // feature_stride)
    levels = {0}
    for z in np.arange(grid.voxel_size, grid.extent, grid.voxel_size * plane_step):
        d = camera.fx * camera.baseline / z
        if d > max_disparity:
            continue
        j = int(round(d / feature_stride))
        if j < feature_width:
            levels.add(j)
    return sorted(levels)
