"""Photometric augmentation of stereo pairs for training (``train.photometric_augmentation``).

A scene's look (its textures, its light) is what a perception trained on five scenes learns by
heart; geometry is what it should learn. Each training sample gets a random photometric change:

* **shared by both images** (the pair must still match): brightness gain ``b ~ U(1 - s, 1 + s)``,
  contrast about the image mean ``c ~ U(1 - s, 1 + s)``, a per-channel colour gain
  ``g_k ~ U(1 - s/2, 1 + s/2)`` and a gamma ``γ = exp(U(-s/2, s/2))``;
* **per image** (two real cameras never agree exactly): a gain ``U(1 - s/10, 1 + s/10)``.

``s`` is the strength (0 = off). Geometry is untouched, so the voxel target stays exact. The
augmentation runs on the batch, before the forward pass, and never at validation.
"""

from __future__ import annotations

import torch

from stereonav import constants as K
from stereonav.perception.blocks import images_to_tensor


def _uniform(generator: torch.Generator | None, shape, lo: float, hi: float) -> torch.Tensor:
    return torch.rand(shape, generator=generator) * (hi - lo) + lo


def photometric_augment(batch: dict, strength: float, generator: torch.Generator | None = None) -> dict:
    """A copy of ``batch`` whose ``left`` / ``right`` images (uint8 or float, NCHW or NHWC) are
    float (B, 3, H, W) in [0, 1] after a random photometric change of ``strength`` (module doc).
    A batch without both images, or ``strength`` 0, comes back as it is."""
    if strength < 0:
        raise ValueError(f"photometric augmentation strength must be ≥ 0, got {strength}")
    if strength == 0 or K.LEFT not in batch or K.RIGHT not in batch:
        return batch
    left = images_to_tensor(batch[K.LEFT], K.LEFT)  # (B, 3, H, W)
    right = images_to_tensor(batch[K.RIGHT], K.RIGHT)  # (B, 3, H, W)
    b = left.shape[0]
    s = float(strength)
    brightness = _uniform(generator, (b, 1, 1, 1), 1 - s, 1 + s)
    contrast = _uniform(generator, (b, 1, 1, 1), 1 - s, 1 + s)
    colour = _uniform(generator, (b, 3, 1, 1), 1 - s / 2, 1 + s / 2)
    gamma = torch.exp(_uniform(generator, (b, 1, 1, 1), -s / 2, s / 2))
    own = _uniform(generator, (2, b, 1, 1, 1), 1 - s / 10, 1 + s / 10)

    def change(img: torch.Tensor, gain: torch.Tensor, mean: torch.Tensor) -> torch.Tensor:
        out = (img - mean) * contrast + mean  # contrast about the pair's mean grey
        out = (out * brightness * colour * gain).clamp(0, 1)
        return out.pow(gamma)

    mean = 0.5 * (left.mean(dim=(1, 2, 3), keepdim=True) + right.mean(dim=(1, 2, 3), keepdim=True))  # (B, 1, 1, 1)
    out = dict(batch)
    out[K.LEFT] = change(left, own[0], mean)
    out[K.RIGHT] = change(right, own[1], mean)
    return out
