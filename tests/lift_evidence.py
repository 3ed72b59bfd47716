"""A check shared by the tests of the lift's evidence paths (the ray evidence, the census): an
extended lift loads a plain one's weights and starts with the same voxels."""

from __future__ import annotations

import torch

from stereonav.perception.stereovoxelnet.modeling import StereoVoxelNet


def loads_with_the_same_voxels(plain: StereoVoxelNet, extended: StereoVoxelNet,
                               new_keys: list[str]) -> tuple[torch.Tensor, torch.Tensor]:
    """``plain``'s weights load into ``extended``, whose only other tensors are ``new_keys``, and in
    eval mode both give the same voxels of a random pair; returns that pair."""
    missing = extended.load_state_dict(plain.state_dict(), strict=False).missing_keys
    assert sorted(missing) == new_keys
    left, right = torch.rand(1, 3, 54, 96), torch.rand(1, 3, 54, 96)
    plain.eval(), extended.eval()
    with torch.no_grad():
        a, b = plain(left, right), extended(left, right)
    assert all(torch.equal(a[s], b[s]) for s in a)
    return left, right
