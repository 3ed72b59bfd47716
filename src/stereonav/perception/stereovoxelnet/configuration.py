"""Configuration of StereoVoxelNet, and the disparity levels its sparse cost volume samples."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec

SUPPORTED_OUTPUT_GRIDS = (4, 8, 16, 32, 64)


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

    def __post_init__(self) -> None:
        if isinstance(self.camera, dict):
            self.camera = CameraSpec.from_dict(self.camera)
        if isinstance(self.grid, dict):
            self.grid = GridSpec.from_dict(self.grid)
        self.encoder_pool = tuple(int(v) for v in self.encoder_pool)
        if self.output_grid not in SUPPORTED_OUTPUT_GRIDS:
            raise ValueError(f"output_grid must be one of {SUPPORTED_OUTPUT_GRIDS}, got {self.output_grid}")
        if self.output_grid > self.grid.n:
            raise ValueError(f"output_grid {self.output_grid} is finer than the grid ({self.grid.n}³)")
        if self.plane_step < 1:
            raise ValueError(f"plane_step must be ≥ 1, got {self.plane_step}")

    @property
    def levels(self) -> list[int]:
        return disparity_levels(self.camera, self.grid, self.plane_step, self.max_disparity, self.feature_stride)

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
        }

    @classmethod
    def from_dict(cls, d: dict) -> "StereoVoxelNetConfig":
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
