"""StereoVoxelNet (Li et al., ICRA 2023): stereo images → occupancy voxels, without a disparity map.

Data flow (shapes at 336×188, 64³; ``L`` = number of disparity levels, 7 here)::

    left, right (B, 3, 188, 336) ──shared MobileStereoNet extractor──► (B, 160, 47, 84) each
      └─ preconv 1×1: 160 → 128 → 64 → 32                           ► (B, 32, 47, 84) each
    sparse cost volume: for each level j (from the grid's depth planes, f·B/z at 1/4 scale)
      interleave(left[..., j:], right[..., :-j]) (B, 1, 64, 47, 84-j)
      └─ Conv3d (8,3,3)/8 → (4,3,3)/4 → (2,3,3)/2 (+BN+ReLU), 1×1 conv → one cost map
                                                                    ► (B, L, 47, 84)
    2-D encoder: conv 6×6/2, 4×4/2, 4×4/2 (+ReLU), adaptive avg-pool to 3×7,
      FC 256·3·7 → 512 → 512 → 128                                  ► latent (B, 128)
    3-D decoder: 128×1³ → 4³ → 8³ → 16³ → 32³ → 64³ (ConvTranspose3d/Conv3d + BN + ReLU)
      sigmoid heads at 8³, 16³, 32³, 64³                             ► {8: (B,8,8,8), …, 64: (B,64,64,64)}

Differences from the authors' code, all so that any resolution works and the code is clear:
the encoder's 2nd/3rd convs use stride 2 (not 4) and an adaptive average pool brings the map
to the authors' 3×7 before the FC layers (their FC size and parameter count are kept); the
disparity levels are deduplicated (level 0 is not repeated).

The cost volume is computed for all levels at once on a masked, zero-filled full-width volume
(:meth:`SparseCostVolume.forward`), which in eval mode equals the authors' per-level loop
(:meth:`SparseCostVolume.forward_reference`) exactly; in training mode BatchNorm sees the
levels together instead of one at a time.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from stereonav.perception.blocks import FEATURE_CHANNELS, MobileFeatureExtractor, check_image_size, conv_bn
from stereonav.perception.stereovoxelnet.configuration import StereoVoxelNetConfig
from stereonav.perception.stereovoxelnet.lift import VoxelLift

PRECONV_CHANNELS = 32
HALF_CHANNELS = 32
"""Channels of the extractor's 1/2-scale map (its stem and first stage)."""


def interleave(left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
    """(…, C, H, W) × 2 → (…, 2C, H, W) with channels L0, R0, L1, R1, …"""
    stacked = torch.stack((left, right), dim=-3)  # (..., C, 2, H, W)
    return stacked.flatten(-4, -3)


class SparseCostVolume(nn.Module):
    """Interleaved left/right features at a few disparities, reduced by Conv3d to one map per level."""

    levels: torch.Tensor

    def __init__(self, levels: list[int], channels: int = PRECONV_CHANNELS):
        super().__init__()
        if 2 * channels != 64:
            raise ValueError("the Conv3d reduction (8·4·2 = 64) needs 32 feature channels per image")
        self.register_buffer("levels", torch.tensor(levels, dtype=torch.long), persistent=False)
        self._levels = list(levels)
        self.reduce3d = nn.Sequential(
            nn.Conv3d(1, 8, (8, 3, 3), (8, 1, 1), (0, 1, 1), bias=False),
            nn.BatchNorm3d(8),
            nn.ReLU(inplace=True),
            nn.Conv3d(8, 16, (4, 3, 3), (4, 1, 1), (0, 1, 1), bias=False),
            nn.BatchNorm3d(16),
            nn.ReLU(inplace=True),
            nn.Conv3d(16, 8, (2, 3, 3), (2, 1, 1), (0, 1, 1), bias=False),
            nn.BatchNorm3d(8),
            nn.ReLU(inplace=True),
        )
        self.to_cost = nn.Sequential(conv_bn(8, 1, 1), nn.ReLU(inplace=True))

    def _masked_volume(self, feat_l: torch.Tensor, feat_r: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """All levels as one batch: (B·L, 1, 2C, H, W) and the valid-column mask (B·L, 1, 1, 1, W)."""
        b, c, h, w = feat_l.shape
        cols = torch.arange(w, device=feat_l.device)
        mask = (cols[None, :] >= self.levels[:, None]).to(feat_l.dtype)  # (L, W)
        lefts = feat_l[:, None] * mask[None, :, None, None, :]  # (B, L, C, H, W)
        rights = torch.stack([F.pad(feat_r[..., : w - j], (j, 0)) if j else feat_r for j in self._levels], dim=1)
        volume = interleave(lefts, rights).reshape(b * len(self._levels), 1, 2 * c, h, w)
        mask = mask.repeat(b, 1).view(b * len(self._levels), 1, 1, 1, w)
        return volume, mask

    def forward(self, feat_l: torch.Tensor, feat_r: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) × 2 → (B, L, H, W) costs; columns x < j of level j are zero."""
        b, _, h, w = feat_l.shape
        x, mask = self._masked_volume(feat_l, feat_r)
        for layer in self.reduce3d:
            x = layer(x)
            if isinstance(layer, nn.ReLU):
                x = x * mask  # the next 3×3 conv must see zeros left of column j, as on the crop
        x = x.squeeze(2)  # (B·L, 8, H, W)
        x = self.to_cost(x) * mask.view(-1, 1, 1, w)  # (B·L, 1, H, W)
        return x.view(b, len(self._levels), h, w)

    def forward_reference(self, feat_l: torch.Tensor, feat_r: torch.Tensor) -> torch.Tensor:
        """The authors' loop, one level at a time on cropped features; the specification of :meth:`forward`."""
        b, _, h, w = feat_l.shape
        volume = feat_l.new_zeros(b, len(self._levels), h, w)
        for i, j in enumerate(self._levels):
            left = feat_l[..., j:]
            right = feat_r[..., : w - j]
            x = self.reduce3d(interleave(left, right).unsqueeze(1)).squeeze(2)  # (B, 8, H, W-j)
            volume[:, i, :, j:] = self.to_cost(x)[:, 0]
        return volume


class CostEncoder(nn.Module):
    """The cost volume as an L-channel image → a latent vector (B, latent_dim)."""

    def __init__(self, levels: int, latent_dim: int, pool: tuple[int, int], hidden: int = 512, latent_norm: bool = False):
        super().__init__()
        self.convs = nn.Sequential(
            nn.Conv2d(levels, 64, 6, 2, 2),
            nn.ReLU(inplace=True),
            nn.Conv2d(64, 128, 4, 2, 1),
            nn.ReLU(inplace=True),
            nn.Conv2d(128, 256, 4, 2, 1),
            nn.ReLU(inplace=True),
        )
        self.pool = nn.AdaptiveAvgPool2d(pool)
        self.fc = nn.Sequential(
            nn.Linear(256 * pool[0] * pool[1], hidden),
            nn.ReLU(inplace=True),
            nn.Linear(hidden, hidden),
            nn.ReLU(inplace=True),
            nn.Linear(hidden, latent_dim),
            nn.ReLU(inplace=True),
        )
        # No affine: a learnt gain would hand the decoder's BatchNorms the scale drift back.
        self.norm = nn.LayerNorm(latent_dim, elementwise_affine=False) if latent_norm else nn.Identity()

    def forward(self, cost: torch.Tensor) -> torch.Tensor:
        x = self.pool(self.convs(cost))  # (B, 256, 3, 7)
        return self.norm(self.fc(x.flatten(1)))  # (B, latent)


def _up_block(cin: int, cout: int, k_up: int, pad_up: int, k_conv: int) -> nn.Sequential:
    return nn.Sequential(
        nn.ConvTranspose3d(cin, cout, k_up, 2, pad_up, bias=False),
        nn.BatchNorm3d(cout),
        nn.ReLU(inplace=True),
        nn.Conv3d(cout, cout, k_conv, bias=False),
        nn.BatchNorm3d(cout),
        nn.ReLU(inplace=True),
    )


def _head(cin: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv3d(cin, 1, 1, bias=False), nn.Sigmoid())


class VoxelDecoder(nn.Module):
    """latent (B, D) → occupancy probabilities {size: (B, s, s, s)}, coarse to fine, up to ``output_grid``."""

    # (in, out, up kernel, up padding, conv kernel): 1 → 4 → 8 → 16 → 32
    _STAGES = ((None, 64, 5, 0, 2), (64, 32, 5, 1, 2), (32, 16, 6, 1, 3), (16, 8, 6, 1, 3))
    _STAGE_SIZE = (4, 8, 16, 32)

    def __init__(self, latent_dim: int, output_grid: int, output_sizes: list[int]):
        super().__init__()
        self.latent_dim = latent_dim
        self.output_sizes = list(output_sizes)
        self.stages = nn.ModuleList()
        self.heads = nn.ModuleDict()
        for (cin, cout, k_up, p_up, k_conv), size in zip(self._STAGES, self._STAGE_SIZE):
            if size > output_grid:
                break
            self.stages.append(_up_block(cin or latent_dim, cout, k_up, p_up, k_conv))
            if size in self.output_sizes:
                self.heads[str(size)] = _head(cout)
        if output_grid == 64:  # 32³ → 64³: one transposed conv straight to a sigmoid
            self.final: nn.Sequential | None = nn.Sequential(nn.ConvTranspose3d(8, 1, 6, 2, 2), nn.Sigmoid())
        else:
            self.final = None

    def forward(self, latent: torch.Tensor, only_finest: bool = False) -> dict[int, torch.Tensor]:
        x = latent.view(latent.shape[0], self.latent_dim, 1, 1, 1)
        outs: dict[int, torch.Tensor] = {}
        finest = self.output_sizes[-1]
        for stage, size in zip(self.stages, self._STAGE_SIZE):
            x = stage(x)  # (B, C, size, size, size)
            if str(size) in self.heads and (not only_finest or size == finest):
                outs[size] = self.heads[str(size)](x).squeeze(1)
        if self.final is not None:
            outs[64] = self.final(x).squeeze(1)
        return outs


class StereoVoxelNet(nn.Module):
    """Perception module f_p: normalised stereo images → {grid size: occupancy probability}."""

    def __init__(self, config: StereoVoxelNetConfig | None = None):
        super().__init__()
        self.config = config or StereoVoxelNetConfig()
        levels = self.config.levels
        self.feature_extraction = MobileFeatureExtractor(relu_after_stem=True, blocks=self.config.extractor_blocks)
        self.preconv = nn.Sequential(
            conv_bn(FEATURE_CHANNELS, 128, 1),
            nn.ReLU(inplace=True),
            conv_bn(128, 64, 1),
            nn.ReLU(inplace=True),
            nn.Conv2d(64, PRECONV_CHANNELS, 1),
        )
        self.lift: VoxelLift | None = None
        if self.config.voxel_decoder == "lift":
            _init_weights(self)
            half = self.config.half_feature_size if self.config.lift_half_matching else None
            self.lift = VoxelLift(self.config.camera, self.config.grid, self.config.feature_size,
                                  self.config.feature_stride * self.config.input_scale, PRECONV_CHANNELS,
                                  half_size=half, half_channels=HALF_CHANNELS,
                                  ray_evidence=self.config.lift_ray_evidence,
                                  census_evidence=self.config.lift_census_evidence,
                                  image_scale=self.config.input_scale)
            return
        self.cost_volume = SparseCostVolume(levels)
        self.encoder = CostEncoder(len(levels), self.config.latent_dim, self.config.encoder_pool,
                                   hidden=self.config.fc_hidden, latent_norm=self.config.latent_norm)
        self.decoder = VoxelDecoder(self.config.latent_dim, self.config.output_grid, self.config.output_sizes)
        _init_weights(self)

    def cost_levels(self) -> tuple[list[float], int]:
        """The disparity of each level of :meth:`forward_with_cost`'s cost maps, in cells of those
        maps, and the image pixels per cell (what :func:`~stereonav.perception.losses.disparity_level_targets` takes)."""
        if self.lift is not None:
            stride = self.lift.match_stride
            return [d / stride for d in self.lift.sweep_disparities], stride
        return [float(v) for v in self.config.levels], self.config.feature_stride * self.config.input_scale

    def features(self, left: torch.Tensor, right: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Both images through the shared extractor in one batch: (B, 32, H/4s, W/4s) each, s = input_scale."""
        return self.features_with_half(left, right)[0]

    def features_with_half(
        self, left: torch.Tensor, right: torch.Tensor
    ) -> tuple[tuple[torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]]:
        """:meth:`features`, and the extractor's 1/2-scale maps (B, 32, H/2s, W/2s) of each image."""
        b = left.shape[0]
        images = torch.cat((left, right), dim=0)  # (2B, 3, H, W)
        scale = self.config.input_scale
        if scale > 1:
            images = F.avg_pool2d(images, scale, ceil_mode=True)  # (2B, 3, ⌈H/s⌉, ⌈W/s⌉)
        half, deep = self.feature_extraction.forward_with_half(images)
        feats = self.preconv(deep)
        return (feats[:b], feats[b:]), (half[:b], half[b:])

    def gray_images(self, left: torch.Tensor, right: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The two normalised images as the extractor sees them (pooled by ``input_scale``), averaged over
        the colour channels: (B, 1, ⌈H/s⌉, ⌈W/s⌉) each, for the lift's census evidence."""
        gray = torch.cat((left, right), dim=0).mean(dim=1, keepdim=True)  # (2B, 1, H, W)
        scale = self.config.input_scale
        if scale > 1:
            gray = F.avg_pool2d(gray, scale, ceil_mode=True)
        return gray[: left.shape[0]], gray[left.shape[0]:]

    def forward(self, left: torch.Tensor, right: torch.Tensor, only_finest: bool = False) -> dict[int, torch.Tensor]:
        """Normalised (B, 3, H, W) × 2 → {size: (B, s, s, s)} probabilities in [0, 1]."""
        return self.forward_with_cost(left, right, only_finest)[0]

    def forward_with_cost(
        self, left: torch.Tensor, right: torch.Tensor, only_finest: bool = False, sweep: bool = False
    ) -> tuple[dict[int, torch.Tensor], torch.Tensor | None]:
        """:meth:`forward`, and the cost maps (B, L, h, w) an auxiliary disparity loss reads: the
        sparse cost volume (H/4s × W/4s) of the latent decoder, or with the lift decoder its
        :meth:`~VoxelLift.plane_sweep` when ``sweep`` (None otherwise: it costs a pass of its own)."""
        if self.lift is not None:
            cam = self.config.camera  # the lift's sampling grids are fixed to this camera's images
            check_image_size(left, cam.height, cam.width, "left image")
            check_image_size(right, cam.height, cam.width, "right image")
            (feat_l, feat_r), halves = self.features_with_half(left, right)
            gray = self.gray_images(left, right) if self.lift.census_evidence else None
            return self.lift.forward_with_sweep(feat_l, feat_r, halves, only_finest=only_finest, sweep=sweep,
                                                gray=gray)
        feat_l, feat_r = self.features(left, right)
        cost = self.cost_volume(feat_l, feat_r)  # (B, L, H/4s, W/4s)
        latent = self.encoder(cost)  # (B, 128)
        return self.decoder(latent, only_finest=only_finest), cost


def _init_weights(module: nn.Module) -> None:
    """He-style normal init for convs, unit BN, zero linear bias (the authors' scheme)."""
    for m in module.modules():
        if isinstance(m, (nn.Conv2d, nn.Conv3d)):
            n = m.out_channels
            for k in m.kernel_size:
                n *= k
            nn.init.normal_(m.weight, 0.0, (2.0 / n) ** 0.5)
        elif isinstance(m, (nn.BatchNorm2d, nn.BatchNorm3d)):
            nn.init.ones_(m.weight)
            nn.init.zeros_(m.bias)
        elif isinstance(m, nn.Linear) and m.bias is not None:
            nn.init.zeros_(m.bias)
