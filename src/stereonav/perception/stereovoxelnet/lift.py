"""The geometric voxel decoder: every voxel reads the stereo features where it projects.

StereoVoxelNet's decoder draws all 64³ voxels from one 128-d latent, so it has to learn the
camera's projection from data. With the camera known (it is stored in every checkpoint), the
projection can be computed instead: a voxel centre ``(x, y, z)`` in the grid frame (x left, y up
from the floor, z forward; docs/conventions.md) lands in the left image at

    u_l = cx − fx·x / z,    v = cy + fy·(h_cam − y) / z,

and in the right image at ``u_r = u_l − fx·B / z``. A voxel on a surface sees the same feature in
both images there, so the group-wise correlation of the two sampled features (GwcNet's
measure) says how likely it is to be occupied; the 3-D network only has to sharpen and fill in.

Data flow (64³, C = 32 preconv channels at ``h × w``; shapes per sample)::

    feat_l, feat_r (C, h, w) ─1×1─► match (16, h, w) each, context (8, h, w) from the left
    sample match_l at (u_l, v), match_r at (u_r, v) for the 64³ centres
      └─ group-wise correlation, 8 groups                          ► corr (8, 64, 64, 64)
    avg-pool 2³ (corr) ‖ context sampled at the 32³ centres, + a learnt offset per position
      (from the voxel's coordinates and whether it is in view)
      └─ conv 3³ ─────────────────────────────────────────────────► a (16, 32³)
      └─ conv 3³/2, conv 3³ ──────────────────────────────────────► b (32, 16³) ─head─► 16³
      └─ up 2³/2 (b) + a, conv 3³ ────────────────────────────────► c (16, 32³) ─head─► 32³
      └─ up 2³/2 (c) ‖ corr, 1×1×1 ───────────────────────────────► 64³ ─► sigmoid
    8³ = max-pool of 16³

With ``lift_half_matching`` the matching map is the extractor's 1/2-scale map (after its first
stage) through a 1×1 conv, plus the deep 16 channels upsampled onto it: twice the disparity
resolution, the same number of samples.

The 64³ head reads the 64³ correlation itself, so depth is resolved at the finest voxel even
though the 3-D convolutions run at 32³ and 16³ (the costly part of a 3-D network on a CPU).

With ``ray_evidence`` each voxel also reads where its pixel's own match lies along the ray. The
:meth:`VoxelLift.plane_sweep` at every matching-map cell is turned into a distribution over its
disparity levels (softmax at a learnt temperature), and each voxel samples two numbers from it at
its pixel: the probability that the surface is at the voxel's disparity, and the probability
that it lies beyond the voxel's back face (the line of sight runs through the voxel: free-space
evidence). A voxel's own correlation says how alike the two images are there, which a texture
can make high along a whole ray; these two say whether the voxel's depth beats the other depths
of its ray, which does not depend on the texture's look. Both enter through zero-initialised 1×1
convolutions (at the stem and at the 64³ head), so a checkpoint without them loads and starts
from the same outputs::

    sweep (L, h_m, w_m) ─softmax over L─► p;  beyond[ℓ] = Σ_{j<ℓ} p_j
    at the 32³ / 64³ centres: p at the centre's disparity, beyond at its back face's ► (2, n³)
      32³ └─ 1×1 ─► + stem input;   64³ └─ 1×1 ─► + 64³ logits

With ``census_evidence`` each voxel reads the same two numbers from a second sweep that nothing
learns: the census cost of the two gray images (:mod:`stereonav.perception.census`), on the
images the extractor sees, at the same disparity levels and matching-map cells. A learnt feature
matches well only in the looks it was trained on; in the novel look the census sweep peaks at the
true level on 0.64 of the cells that hold a surface within 2 m, the learnt sweep on 0.08–0.20
(docs/training.md, "A matching cost the new look cannot fool"). It enters through zero-initialised
1×1 convolutions of its own, their outputs times :data:`CENSUS_GAIN` so that a fine-tune can move
them::

    gray_l, gray_r (1, H/s, W/s) ─census 7×7, Hamming per level, 3×3-cell mean─► cost (L, h_m, w_m)
      softmax over L of −cost / T_c ─► (p, beyond) ─► the 32³ and 64³ samples as above
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec, left_pixel
from stereonav.perception.census import census_kernels, census_sweep, census_transform

MATCH_CHANNELS = 16
CORRELATION_GROUPS = 8
CONTEXT_CHANNELS = 8
WIDTH = 16
FINE_CHANNELS = 4
SWEEP_MAX_DISPARITY = 96.0
"""Image pixels: the largest disparity of the plane sweep the matching loss reads (0.21 m away
with f·B = 20.16 px·m at 336×188); its levels are spaced half a matching-map cell."""
RAY_TEMPERATURE = 0.3
"""Start of the learnt temperature of ``ray_evidence``'s softmax over the sweep: the matching loss's
(docs/training.md, "Teaching the lift to match")."""
CENSUS_RADIUS = 3
"""Census window 7×7: 48 bits per pixel."""
CENSUS_WINDOW = 3
"""The census cost is averaged over 3 × 3 matching-map cells around each cell (24 × 24 camera
pixels at ``input_scale`` 2): in a pilot on the novel look a single cell's peak was right for 0.53
of the near cells, a 3 × 3 mean's for 0.63."""
CENSUS_TEMPERATURE = 0.05
"""Start of the learnt temperature of ``census_evidence``'s softmax, in units of the mean Hamming
distance (0–1)."""
CENSUS_GAIN = 10.0
"""The census convolutions' outputs are multiplied by this. Adam moves a weight by about the learning
rate per step, whatever its gradient, so a weight that starts at zero reaches only ~0.4 in a
fine-tune of 1,260 steps at 3·10⁻⁴: the learnt sweep's path, trained that way, was left at +0.07
(docs/training.md). With the gain the census path moves ten times as fast."""
OCCUPIED_PRIOR_LOGIT = -2.0
"""Heads start at sigmoid(−2) ≈ 0.12: 1–3 % of the voxels are occupied, so a start at 0.5 spends
the first steps only on pushing everything down."""


def projection_grid(camera: CameraSpec, grid: GridSpec, n: int, feature_size: tuple[int, int],
                    feature_stride: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Where the centres of the ``n³`` grid land in the feature maps, as ``grid_sample`` coordinates.

    Returns the left and right sampling grids, each (n·n, n, 2) in [-1, 1] (``align_corners=False``
    over a map of ``h × w`` cells of ``feature_stride`` pixels, indexed ``[x·n + y, z]``), and the
    in-view mask (n, n, n): 1 where the centre falls inside both images.
    """
    h, w = feature_size
    size = grid.extent / n
    c = (torch.arange(n, dtype=torch.float64) + 0.5) * size
    x = (grid.x_min + c).view(n, 1, 1)  # left of the optical axis
    y = c.view(1, n, 1)  # height above the floor
    z = c.view(1, 1, n)  # forward
    u_left, v = left_pixel(x, y, z, camera)  # (n, 1, n), (1, n, n)
    u_right = u_left - camera.fx * camera.baseline / z
    u_left, u_right, v = (t.expand(n, n, n) for t in (u_left, u_right, v))
    covered_w, covered_h = w * feature_stride, h * feature_stride  # the maps may cover a padded image

    def normalised(u: torch.Tensor) -> torch.Tensor:
        gx = (2.0 * u + 1.0) / covered_w - 1.0
        gy = (2.0 * v + 1.0) / covered_h - 1.0
        return torch.stack((gx, gy), dim=-1).reshape(n * n, n, 2).float()

    inside = ((u_right >= 0) & (u_left <= camera.width - 1) & (v >= 0) & (v <= camera.height - 1)).float()
    return normalised(u_left), normalised(u_right), inside


def ray_grids(camera: CameraSpec, grid: GridSpec, n: int, left: torch.Tensor, disparities: list[float]
              ) -> tuple[torch.Tensor, torch.Tensor]:
    """``grid_sample`` coordinates (1, n, n, n, 3) into a (B, C, L, h, w) volume over the sweep's L
    levels, for the ``n³`` centres: at each centre's left pixel (``left``, :func:`projection_grid`'s)
    and at the level of its centre's disparity, and at the level of its back face's
    (``fx·B / (z + s/2)``), both as fractional level indices (``align_corners=False``)."""
    size = grid.extent / n
    z = (torch.arange(n, dtype=torch.float64) + 0.5) * size
    step = disparities[1] - disparities[0]
    levels = len(disparities)

    def level_coord(depth: torch.Tensor) -> torch.Tensor:
        index = (camera.fx * camera.baseline / depth - disparities[0]) / step  # fractional level
        return ((2.0 * index + 1.0) / levels - 1.0).float()

    uv = left.view(n, n, n, 2)  # [x, y, z] order: projection_grid's rows are x·n + y
    grids = []
    for depth in (z, z + size / 2):
        g = level_coord(depth).view(1, 1, n, 1).expand(n, n, n, 1)
        grids.append(torch.cat((uv, g), dim=-1)[None])
    return grids[0], grids[1]


def census_geometry(match_stride: int, disparities: list[float], image_scale: int) -> tuple[int, list[int]]:
    """The census sweep on the 1/``image_scale`` images: pixels per matching-map cell, and the
    whole-pixel shifts of the sweep's ``disparities`` (camera pixels)."""
    cell = match_stride / image_scale
    shifts = [d / image_scale for d in disparities]
    if cell != int(cell) or any(v != int(v) for v in shifts):
        raise ValueError(f"a census sweep needs whole-pixel cells and shifts on the 1/{image_scale} images; "
                         f"a matching cell is {match_stride} camera pixels")
    return int(cell), [int(v) for v in shifts]


def census_cost_of(gray_l: torch.Tensor, gray_r: torch.Tensor, kernels: torch.Tensor, cell: int, shifts: list[int],
                   size: tuple[int, int]) -> torch.Tensor:
    """The lift's census sweep (B, L, h_m, w_m) of two gray images (B, 1, H/s, W/s): the census of
    ``kernels`` (``census_kernels(CENSUS_RADIUS)``: 7×7), the mean Hamming distance per level, averaged
    over 3 × 3 cells."""
    return census_sweep(census_transform(gray_l, kernels), census_transform(gray_r, kernels), shifts, cell,
                        CENSUS_WINDOW, size)


def _zero_conv(cin: int, cout: int) -> nn.Conv3d:
    """A 1×1×1 conv that starts at zero, weights and bias: an evidence path that a checkpoint without
    it loads into with the same outputs."""
    conv = nn.Conv3d(cin, cout, 1)
    nn.init.zeros_(conv.weight)
    assert conv.bias is not None
    nn.init.zeros_(conv.bias)
    return conv


def _conv3(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv3d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm3d(cout), nn.ReLU(inplace=True))


def _head(cin: int) -> nn.Conv3d:
    head = nn.Conv3d(cin, 1, 1)
    assert head.bias is not None
    nn.init.constant_(head.bias, OCCUPIED_PRIOR_LOGIT)
    return head


class VoxelLift(nn.Module):
    """Left/right features (B, C, h, w) → occupancy probabilities {8, 16, 32, 64: (B, s, s, s)}."""

    grid_left: torch.Tensor
    grid_right: torch.Tensor
    grid_left_coarse: torch.Tensor
    in_view_coarse: torch.Tensor
    ray_at64: torch.Tensor
    ray_beyond64: torch.Tensor
    ray_at32: torch.Tensor
    ray_beyond32: torch.Tensor
    coords: torch.Tensor
    census_bits: torch.Tensor

    def __init__(self, camera: CameraSpec, grid: GridSpec, feature_size: tuple[int, int], feature_stride: int,
                 channels: int, half_size: tuple[int, int] | None = None, half_channels: int = 32,
                 ray_evidence: bool = False, census_evidence: bool = False, image_scale: int = 1):
        super().__init__()
        if grid.n != 64:
            raise ValueError(f"the lift decoder draws a 64³ grid, got a {grid.n}³ grid spec")
        self.n = grid.n
        self.half_size = half_size
        if half_size is None:
            left, right, _ = projection_grid(camera, grid, self.n, feature_size, feature_stride)
        else:  # the matching map is the 1/2-scale one, with the deep features upsampled onto it
            left, right, _ = projection_grid(camera, grid, self.n, half_size, feature_stride // 2)
            self.match_half = nn.Conv2d(half_channels, MATCH_CHANNELS, 1)
        self.match_stride = feature_stride if half_size is None else feature_stride // 2
        """Image pixels per matching-map cell."""
        step = self.match_stride / 2.0
        self.sweep_disparities = [step * i for i in range(int(SWEEP_MAX_DISPARITY / step) + 1)]
        """Image-pixel disparities of :meth:`plane_sweep`'s levels: 0, half a cell, …, ``SWEEP_MAX_DISPARITY``."""
        coarse_left, _, coarse_inside = projection_grid(camera, grid, self.n // 2, feature_size, feature_stride)
        # Derived from the camera and grid (stored in the checkpoint), so not saved as weights.
        self.register_buffer("grid_left", left, persistent=False)
        self.register_buffer("grid_right", right, persistent=False)
        self.register_buffer("grid_left_coarse", coarse_left, persistent=False)
        self.register_buffer("in_view_coarse", coarse_inside[None, None], persistent=False)  # (1, 1, 32, 32, 32)
        axis = torch.linspace(-1.0, 1.0, self.n // 2)
        self.register_buffer("coords", torch.stack(torch.meshgrid(axis, axis, axis, indexing="ij"))[None],
                             persistent=False)  # (1, 3, 32, 32, 32): the network knows height and range
        self.match = nn.Conv2d(channels, MATCH_CHANNELS, 1)
        self.context = nn.Conv2d(channels, CONTEXT_CHANNELS, 1)
        # Where a voxel is (height, range, in view) matters as much as what it sees: a learnt
        # offset per position, computed once per call from the fixed coordinates.
        self.position = nn.Conv3d(4, CORRELATION_GROUPS + CONTEXT_CHANNELS, 1)
        self.stem = _conv3(CORRELATION_GROUPS + CONTEXT_CHANNELS, WIDTH)
        self.down = nn.Sequential(_conv3(WIDTH, 2 * WIDTH, stride=2), _conv3(2 * WIDTH, 2 * WIDTH))
        self.up = nn.ConvTranspose3d(2 * WIDTH, WIDTH, 2, 2)
        self.refine = _conv3(WIDTH, WIDTH)
        self.up_fine = nn.ConvTranspose3d(WIDTH, FINE_CHANNELS, 2, 2)
        self.head16, self.head32 = _head(2 * WIDTH), _head(WIDTH)
        self.head64 = _head(FINE_CHANNELS + CORRELATION_GROUPS)
        self.ray_evidence = ray_evidence
        self.census_evidence = census_evidence
        if ray_evidence or census_evidence:
            coarse_match_left, _, _ = (projection_grid(camera, grid, self.n // 2, half_size, feature_stride // 2)
                                       if half_size is not None else (coarse_left, None, None))
            at64, beyond64 = ray_grids(camera, grid, self.n, left, self.sweep_disparities)
            at32, beyond32 = ray_grids(camera, grid, self.n // 2, coarse_match_left, self.sweep_disparities)
            for name, t in (("ray_at64", at64), ("ray_beyond64", beyond64), ("ray_at32", at32),
                            ("ray_beyond32", beyond32)):
                self.register_buffer(name, t, persistent=False)
        if ray_evidence:
            self.ray_log_scale = nn.Parameter(torch.tensor(float(-torch.log(torch.tensor(RAY_TEMPERATURE)))))
            self.ray32 = _zero_conv(2, CORRELATION_GROUPS + CONTEXT_CHANNELS)  # start as the decoder without them
            self.ray64 = _zero_conv(2, 1)
        if census_evidence:
            self.census_cell, self.census_shifts = census_geometry(self.match_stride, self.sweep_disparities, image_scale)
            # derived from the radius, so not saved as weights
            self.register_buffer("census_bits", census_kernels(CENSUS_RADIUS), persistent=False)
            self.census_log_scale = nn.Parameter(torch.tensor(float(-torch.log(torch.tensor(CENSUS_TEMPERATURE)))))
            self.census32 = _zero_conv(2, CORRELATION_GROUPS + CONTEXT_CHANNELS)
            self.census64 = _zero_conv(2, 1)

    def _sample(self, feat: torch.Tensor, where: torch.Tensor, n: int) -> torch.Tensor:
        """(B, C, h, w) sampled at (n·n, n, 2) → (B, C, n, n, n); zeros outside the image."""
        b = feat.shape[0]
        out = F.grid_sample(feat, where.expand(b, -1, -1, -1), mode="bilinear", padding_mode="zeros",
                            align_corners=False)  # (B, C, n·n, n)
        return out.view(b, feat.shape[1], n, n, n)

    def _matching_map(self, feat: torch.Tensor, half: torch.Tensor | None) -> torch.Tensor:
        """(B, 16, h, w) from the deep features, or (B, 16, 2h, 2w) with the 1/2-scale map added
        (``half`` is ignored by a decoder built without half matching)."""
        match = self.match(feat)
        if self.half_size is None:
            return match
        if half is None:
            raise ValueError("this lift decoder matches on the 1/2-scale maps too; pass them")
        up = F.interpolate(match, size=self.half_size, mode="bilinear", align_corners=False)
        return up + self.match_half(half)

    def plane_sweep(self, feat_l: torch.Tensor, feat_r: torch.Tensor,
                    halves: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
        """The voxels' matching measure in image space: (B, L, h_m, w_m), at every matching-map cell
        the mean over the 16 channels of ``match_l(u, v) · match_r(u − d, v)`` for each of the L
        :attr:`sweep_disparities` d (bilinear, zeros outside the right image).

        A voxel reads the same products at its own disparity, so a loss asking each pixel's sweep
        to peak at its true disparity (``disparity_loss_weight``) teaches the lift to match
        instead of guessing occupancy from appearance (docs/training.md).
        """
        half_l, half_r = halves if halves is not None else (None, None)
        return self._sweep(self._matching_map(feat_l, half_l), self._matching_map(feat_r, half_r))

    def _sweep(self, match_l: torch.Tensor, match_r: torch.Tensor) -> torch.Tensor:
        """:meth:`plane_sweep` of the two matching maps (B, 16, h_m, w_m)."""
        b, c, h, w = match_l.shape
        levels = len(self.sweep_disparities)
        shift = torch.tensor(self.sweep_disparities, dtype=match_l.dtype, device=match_l.device) / self.match_stride
        cols = torch.arange(w, dtype=match_l.dtype, device=match_l.device)
        rows = torch.arange(h, dtype=match_l.dtype, device=match_l.device)
        gx = (2.0 * (cols[None, :] - shift[:, None]) + 1.0) / w - 1.0  # (L, w)
        gy = (2.0 * rows + 1.0) / h - 1.0  # (h,)
        where = torch.stack((gx[:, None, :].expand(levels, h, w), gy[None, :, None].expand(levels, h, w)), dim=-1)
        shifted = F.grid_sample(match_r, where.reshape(1, levels * h, w, 2).expand(b, -1, -1, -1), mode="bilinear",
                                padding_mode="zeros", align_corners=False).view(b, c, levels, h, w)
        return (match_l[:, :, None] * shifted).mean(dim=1)  # (B, L, h_m, w_m)

    def correlation(self, feat_l: torch.Tensor, feat_r: torch.Tensor,
                    halves: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
        """Group-wise correlation of the two images' features at every 64³ voxel: (B, 8, 64, 64, 64)."""
        half_l, half_r = halves if halves is not None else (None, None)
        return self._correlation(self._matching_map(feat_l, half_l), self._matching_map(feat_r, half_r))

    def _correlation(self, map_l: torch.Tensor, map_r: torch.Tensor) -> torch.Tensor:
        """:meth:`correlation` of the two matching maps (B, 16, h_m, w_m)."""
        n = self.n
        match_l = self._sample(map_l, self.grid_left, n)  # (B, 16, 64, 64, 64)
        match_r = self._sample(map_r, self.grid_right, n)
        b = match_l.shape[0]
        prod = (match_l * match_r).view(b, CORRELATION_GROUPS, MATCH_CHANNELS // CORRELATION_GROUPS, n, n, n)
        return prod.mean(dim=2)

    def ray_features(self, sweep: torch.Tensor, n: int) -> torch.Tensor:
        """(B, L, h_m, w_m) sweep → (B, 2, n, n, n): per voxel, the probability that its pixel's
        surface is at the voxel's disparity, and that it lies beyond the voxel's back face
        (``ray_evidence``; zeros outside the image)."""
        return self._sample_ray(self._ray_distribution(sweep), n)

    def _ray_distribution(self, sweep: torch.Tensor, log_scale: torch.Tensor | None = None
                          ) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, L, h_m, w_m) sweep → (p, beyond), each (B, L, h_m, w_m): the softmax over the levels of
        ``sweep · exp(log_scale)`` (the learnt ``ray_log_scale`` by default), and the mass at smaller
        disparities than each level (farther than it)."""
        p = torch.softmax(sweep * (self.ray_log_scale if log_scale is None else log_scale).exp(), dim=1)
        return p, torch.cumsum(p, dim=1) - p

    def census_cost(self, gray_l: torch.Tensor, gray_r: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
        """The census sweep of the two gray images (B, 1, H/s, W/s) at :attr:`sweep_disparities`, one value
        per matching-map cell of ``size``: (B, L, h_m, w_m), the mean Hamming distance (0 = the same bits)."""
        return census_cost_of(gray_l, gray_r, self.census_bits, self.census_cell, self.census_shifts, size)

    def _sample_ray(self, distribution: tuple[torch.Tensor, torch.Tensor], n: int) -> torch.Tensor:
        """:meth:`_ray_distribution`'s (p, beyond) sampled at the ``n³`` centres → (B, 2, n, n, n)."""
        p, beyond = distribution
        at_grid, beyond_grid = (self.ray_at64, self.ray_beyond64) if n == self.n else (self.ray_at32, self.ray_beyond32)
        b = p.shape[0]

        def sample(volume: torch.Tensor, where: torch.Tensor) -> torch.Tensor:
            return F.grid_sample(volume[:, None], where.expand(b, -1, -1, -1, -1), mode="bilinear",
                                 padding_mode="zeros", align_corners=False)  # (B, 1, n, n, n)

        return torch.cat((sample(p, at_grid), sample(beyond, beyond_grid)), dim=1)

    def forward(self, feat_l: torch.Tensor, feat_r: torch.Tensor,
                halves: tuple[torch.Tensor, torch.Tensor] | None = None,
                only_finest: bool = False, gray: tuple[torch.Tensor, torch.Tensor] | None = None
                ) -> dict[int, torch.Tensor]:
        """Deep features (B, C, h, w) of each image (and, with half matching, their 1/2-scale maps;
        with census evidence, the gray images the extractor saw, (B, 1, H/s, W/s) each)."""
        return self.forward_with_sweep(feat_l, feat_r, halves, only_finest, gray=gray)[0]

    def forward_with_sweep(self, feat_l: torch.Tensor, feat_r: torch.Tensor,
                           halves: tuple[torch.Tensor, torch.Tensor] | None = None, only_finest: bool = False,
                           sweep: bool = False, gray: tuple[torch.Tensor, torch.Tensor] | None = None
                           ) -> tuple[dict[int, torch.Tensor], torch.Tensor | None]:
        """:meth:`forward`, and the :meth:`plane_sweep` (B, L, h_m, w_m) when ``sweep`` (None otherwise;
        a decoder with ``ray_evidence`` computes it anyway, once for both)."""
        half_l, half_r = halves if halves is not None else (None, None)
        map_l, map_r = self._matching_map(feat_l, half_l), self._matching_map(feat_r, half_r)  # (B, 16, h_m, w_m)
        cost = self._sweep(map_l, map_r) if sweep or self.ray_evidence else None
        corr = self._correlation(map_l, map_r)  # (B, 8, 64³)
        context = self._sample(self.context(feat_l), self.grid_left_coarse, self.n // 2)  # (B, 8, 32³)
        where = torch.cat((self.coords, self.in_view_coarse), dim=1)  # (1, 4, 32³)
        stem_in = torch.cat((F.avg_pool3d(corr, 2), context), dim=1) + self.position(where)  # (B, 16, 32³)
        ray = None
        if self.ray_evidence:
            assert cost is not None
            ray = self._ray_distribution(cost)  # once for the 32³ and the 64³ samples
            stem_in = stem_in + self.ray32(self._sample_ray(ray, self.n // 2))
        census = None
        if self.census_evidence:
            if gray is None:
                raise ValueError("this lift decoder reads census evidence; pass the gray images")
            size = (int(map_l.shape[-2]), int(map_l.shape[-1]))
            census = self._ray_distribution(-self.census_cost(*gray, size), self.census_log_scale)
            stem_in = stem_in + CENSUS_GAIN * self.census32(self._sample_ray(census, self.n // 2))
        a = self.stem(stem_in)  # (B, 16, 32³)
        coarse = self.down(a)  # (B, 32, 16³)
        mid = self.refine(self.up(coarse) + a)  # (B, 16, 32³)
        logits64 = self.head64(torch.cat((self.up_fine(mid), corr), dim=1))  # (B, 1, 64³)
        if ray is not None:
            logits64 = logits64 + self.ray64(self._sample_ray(ray, self.n))
        if census is not None:
            logits64 = logits64 + CENSUS_GAIN * self.census64(self._sample_ray(census, self.n))
        outs = {64: torch.sigmoid(logits64).squeeze(1)}
        if not only_finest:
            p16 = torch.sigmoid(self.head16(coarse)).squeeze(1)
            outs = {8: F.max_pool3d(p16[:, None], 2).squeeze(1), 16: p16,
                    32: torch.sigmoid(self.head32(mid)).squeeze(1), **outs}
        return outs, cost if sweep else None
