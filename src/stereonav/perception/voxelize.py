"""Depth images → occupancy grids in torch: the voxels a depth baseline's guide maps.

The same back-projection and binning as :func:`stereonav.geometry.grid.voxelize_depth` (which the
ground-truth voxels come from), written with tensor ops only so that it runs inside a model's
``perceive`` and exports to ONNX with it: a pixel at depth ``z`` lands at
``x = -(u - cx)·z/fx`` (left), ``y = h - (v - cy)·z/fy`` (up from the floor), ``z`` (forward), in
voxel ``floor((x - x_min)/s), floor(y/s), floor(z/s)``; pixels off the grid, at or beyond
``0.999·max_depth``, non-finite or lower than the floor clearance mark no voxel
(docs/conventions.md for the frames).
"""

from __future__ import annotations

import torch

from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec


def depth_to_voxels(depth: torch.Tensor, camera: CameraSpec, grid: GridSpec,
                    max_depth: float | None = None) -> torch.Tensor:
    """(B, H, W) metric depth → (B, n, n, n) occupancy, 1.0 where any pixel's point falls, else 0.0.

    ``max_depth`` (default ``camera.zfar``): depths at or beyond ``0.999·max_depth`` are dropped,
    as :func:`~stereonav.geometry.grid.depth_to_points` drops the far plane."""
    if depth.dim() != 3 or tuple(depth.shape[1:]) != (camera.height, camera.width):
        raise ValueError(f"depth must be (B, H, W) = (B, {camera.height}, {camera.width}), got {tuple(depth.shape)}")
    max_depth = camera.zfar if max_depth is None else float(max_depth)
    n, s = grid.n, grid.voxel_size
    z = depth.float()
    b = z.shape[0]
    u = torch.arange(camera.width, dtype=torch.float32, device=z.device)
    v = torch.arange(camera.height, dtype=torch.float32, device=z.device)
    left = (-(u - camera.cx) / camera.fx)[None, None, :]  # (1, 1, W): x per metre of depth
    down = ((v - camera.cy) / camera.fy)[None, :, None]  # (1, H, 1): y below the camera per metre
    x = left * z
    y = camera.mount_height - down * z
    valid = torch.isfinite(z) & (z > 0) & (z < max_depth * 0.999) & (y >= grid.floor_clearance)
    ix = torch.floor((x - grid.x_min) / s)
    iy = torch.floor(y / s)
    iz = torch.floor(z / s)
    inside = valid & (ix >= 0) & (ix < n) & (iy >= 0) & (iy < n) & (iz >= 0) & (iz < n)
    flat = (ix * n + iy) * n + iz  # the numpy grid's [ix, iy, iz] in C order
    dump = float(n ** 3)  # one slot past the grid for the pixels that mark nothing
    flat = torch.where(inside, flat, torch.full_like(flat, dump)).long().reshape(b, -1)
    occ = torch.zeros(b, n ** 3 + 1, dtype=torch.float32, device=z.device)
    occ = occ.scatter(1, flat, torch.ones_like(flat, dtype=torch.float32))
    return occ[:, : n ** 3].reshape(b, n, n, n)
