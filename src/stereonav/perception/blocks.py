"""Building blocks shared by the stereo networks (StereoVoxelNet and MobileStereoNet-3D).

The 2-D feature extractor follows MobileStereoNet (Shamsafar et al., WACV 2022), which
StereoVoxelNet reuses: MobileNetV2 inverted residuals down to 1/2 resolution, MobileNetV1
(depthwise-separable) residual stages down to 1/4, and the concatenation of the last three
stages at 1/4 resolution (64 + 128 + 128 = 320 channels in MobileStereoNet; StereoVoxelNet
halves them to 32 + 64 + 64 = 160). Written from the papers and the
architecture facts of the public code; the layout of the layers is the same so the cost
(parameters, MACs) is comparable to the authors' numbers.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

SVN_WIDTHS = (32, 64, 64)
"""StereoVoxelNet's halved extractor: l2 ‖ l3 ‖ l4 = 32 + 64 + 64 = 160 channels."""
MSNET_WIDTHS = (64, 128, 128)
"""MobileStereoNet's original extractor: 64 + 128 + 128 = 320 channels."""
FEATURE_CHANNELS = sum(SVN_WIDTHS)

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def conv_bn(cin: int, cout: int, kernel: int, stride: int = 1, pad: int = 0, dilation: int = 1, groups: int = 1):
    """Conv2d (no bias) + BatchNorm2d; ``pad`` is replaced by ``dilation`` when dilated (keeps the size)."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, kernel, stride, dilation if dilation > 1 else pad, dilation, groups=groups, bias=False),
        nn.BatchNorm2d(cout),
    )


def conv_bn_3d(cin: int, cout: int, kernel, stride=1, pad=0):
    return nn.Sequential(nn.Conv3d(cin, cout, kernel, stride, pad, bias=False), nn.BatchNorm3d(cout))


class DepthwiseSeparable(nn.Sequential):
    """Depthwise 3×3 + BN + ReLU6, pointwise 1×1 + BN (+ ReLU6): MobileNetV1's unit."""

    def __init__(self, cin: int, cout: int, stride: int, pad: int, dilation: int, final_relu: bool = True):
        layers = [
            nn.Conv2d(cin, cin, 3, stride, dilation if dilation > 1 else pad, dilation, groups=cin, bias=False),
            nn.BatchNorm2d(cin),
            nn.ReLU6(inplace=True),
            nn.Conv2d(cin, cout, 1, 1, 0, bias=False),
            nn.BatchNorm2d(cout),
        ]
        if final_relu:
            layers.append(nn.ReLU6(inplace=True))
        super().__init__(*layers)


class MobileV1Residual(nn.Module):
    """Two depthwise-separable units with a (projected) identity shortcut."""

    def __init__(self, cin: int, cout: int, stride: int, downsample: nn.Module | None, pad: int, dilation: int):
        super().__init__()
        self.conv1 = DepthwiseSeparable(cin, cout, stride, pad, dilation)
        self.conv2 = DepthwiseSeparable(cout, cout, 1, pad, dilation, final_relu=False)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.conv2(self.conv1(x))
        shortcut = x if self.downsample is None else self.downsample(x)
        return out + shortcut


class MobileV2Residual(nn.Module):
    """MobileNetV2 inverted residual: 1×1 expand, 3×3 depthwise, 1×1 linear projection."""

    def __init__(self, cin: int, cout: int, stride: int, expansion: float, dilation: int = 1):
        super().__init__()
        hidden = int(cin * expansion)
        self.use_residual = stride == 1 and cin == cout
        layers: list[nn.Module] = []
        if expansion != 1:
            layers += [nn.Conv2d(cin, hidden, 1, bias=False), nn.BatchNorm2d(hidden), nn.ReLU6(inplace=True)]
        layers += [
            nn.Conv2d(hidden, hidden, 3, stride, dilation, dilation, groups=hidden, bias=False),
            nn.BatchNorm2d(hidden),
            nn.ReLU6(inplace=True),
            nn.Conv2d(hidden, cout, 1, bias=False),
            nn.BatchNorm2d(cout),
        ]
        self.conv = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.conv(x) if self.use_residual else self.conv(x)


class MobileV2Residual3D(nn.Module):
    """The 3-D inverted residual block of MobileStereoNet-3D's cost aggregation.

    In the authors' code the identity shortcut never fires (their test compares an int stride to
    a tuple), so by default neither does ours: ``residual=True`` enables it.
    """

    def __init__(self, cin: int, cout: int, stride: int, expansion: float, residual: bool = False):
        super().__init__()
        hidden = round(cin * expansion)
        self.use_residual = residual and stride == 1 and cin == cout
        layers: list[nn.Module] = []
        if expansion != 1:
            layers += [nn.Conv3d(cin, hidden, 1, bias=False), nn.BatchNorm3d(hidden), nn.ReLU6(inplace=True)]
        layers += [
            nn.Conv3d(hidden, hidden, 3, stride, 1, groups=hidden, bias=False),
            nn.BatchNorm3d(hidden),
            nn.ReLU6(inplace=True),
            nn.Conv3d(hidden, cout, 1, bias=False),
            nn.BatchNorm3d(cout),
        ]
        self.conv = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.conv(x) if self.use_residual else self.conv(x)


class MobileFeatureExtractor(nn.Module):
    """MobileStereoNet's shared 2-D feature extractor: (B, 3, H, W) → (B, ΣC, ⌈H/4⌉, ⌈W/4⌉).

    ``widths`` are the channels of stages 2–4 (their concatenation is the output):
    :data:`SVN_WIDTHS` (160 channels, StereoVoxelNet) or :data:`MSNET_WIDTHS` (320, MobileStereoNet).
    ``relu_after_stem`` adds the ReLUs between the three stem blocks (StereoVoxelNet's variant).
    ``blocks`` are the residual blocks of stages 1–4 (MobileStereoNet's 3, 16, 3, 3).
    """

    def __init__(self, relu_after_stem: bool = False, expansion: float = 3.0, widths=SVN_WIDTHS,
                 blocks: tuple[int, int, int, int] = (3, 16, 3, 3)):
        super().__init__()
        stem: list[nn.Module] = []
        for cin, stride in ((3, 2), (32, 1), (32, 1)):
            stem.append(MobileV2Residual(cin, 32, stride, expansion))
            if relu_after_stem:
                stem.append(nn.ReLU(inplace=True))
        self.stem = nn.Sequential(*stem)
        self._inplanes = 32
        b1, b2, b3, b4 = blocks
        self.layer1 = self._make_stage(32, blocks=b1, stride=1, pad=1, dilation=1)
        w2, w3, w4 = widths
        self.out_channels = w2 + w3 + w4
        self.layer2 = self._make_stage(w2, blocks=b2, stride=2, pad=1, dilation=1)
        self.layer3 = self._make_stage(w3, blocks=b3, stride=1, pad=1, dilation=1)
        self.layer4 = self._make_stage(w4, blocks=b4, stride=1, pad=1, dilation=2)

    def _make_stage(self, planes: int, blocks: int, stride: int, pad: int, dilation: int) -> nn.Sequential:
        downsample = None
        if stride != 1 or self._inplanes != planes:
            downsample = conv_bn(self._inplanes, planes, 1, stride)
        layers = [MobileV1Residual(self._inplanes, planes, stride, downsample, pad, dilation)]
        self._inplanes = planes
        layers += [MobileV1Residual(planes, planes, 1, None, pad, dilation) for _ in range(blocks - 1)]
        return nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.forward_with_half(x)[1]

    def forward_with_half(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The 1/2-scale map after stage 1 (B, 32, H/2, W/2), and :meth:`forward`'s output."""
        half = self.layer1(self.stem(x))  # (B, 32, H/2, W/2)
        l2 = self.layer2(half)  # (B, w2, H/4, W/4)
        l3 = self.layer3(l2)  # (B, w3, H/4, W/4)
        l4 = self.layer4(l3)  # (B, w4, H/4, W/4)
        return half, torch.cat((l2, l3, l4), dim=1)  # (B, w2 + w3 + w4, H/4, W/4)


def images_to_tensor(images: torch.Tensor, name: str = "image") -> torch.Tensor:
    """Bring a batch of RGB images to float (B, 3, H, W) in [0, 1].

    Accepts uint8 (values 0–255) or floating tensors (values already in [0, 1]), laid out either
    channels-first (B, 3, H, W) or channels-last (B, H, W, 3) — the dataset stores uint8 NHWC and
    the conversion happens here, so the loader can stay zero-copy. A layout is channels-last when
    the last axis has 3 entries and axis 1 does not.
    """
    if not isinstance(images, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(images).__name__}")
    if images.ndim != 4:
        raise ValueError(f"{name} must have 4 dims (B, 3, H, W) or (B, H, W, 3), got shape {tuple(images.shape)}")
    if images.shape[1] != 3 and images.shape[-1] == 3:
        images = images.permute(0, 3, 1, 2)  # (B, H, W, 3) -> (B, 3, H, W)
    if images.shape[1] != 3:
        raise ValueError(f"{name} must have 3 colour channels, got shape {tuple(images.shape)}")
    if images.dtype == torch.uint8:
        return images.float().div_(255.0)
    if not images.is_floating_point():
        raise TypeError(f"{name} must be uint8 or floating point, got {images.dtype}")
    return images.float()


def imagenet_normalize(images01: torch.Tensor) -> torch.Tensor:
    """(B, 3, H, W) in [0, 1] → ImageNet-normalised, as the authors' loaders and torchvision expect."""
    mean = images01.new_tensor(IMAGENET_MEAN).view(1, 3, 1, 1)
    std = images01.new_tensor(IMAGENET_STD).view(1, 3, 1, 1)
    return (images01 - mean) / std


def check_image_size(images: torch.Tensor, height: int, width: int, name: str) -> None:
    """Raise a ValueError naming expected vs got when (B, 3, H, W) does not match the model's camera."""
    if tuple(images.shape[-2:]) != (height, width):
        raise ValueError(
            f"{name} has size {images.shape[-1]}x{images.shape[-2]} (WxH) but the model was built for "
            f"{width}x{height}; build the model for this camera resolution"
        )


def pad_to_multiple(x: torch.Tensor, multiple: int) -> tuple[torch.Tensor, int, int]:
    """Zero-pad (…, H, W) on the top and the right to multiples of ``multiple``; returns the pads."""
    h, w = x.shape[-2:]
    top = (-h) % multiple
    right = (-w) % multiple
    if top or right:
        x = F.pad(x, (0, right, top, 0))
    return x, top, right
