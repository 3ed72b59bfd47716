"""``stereonav bench --compile``: the modes of the perception training step, measured and tabled."""

from __future__ import annotations

import torch
from torch import nn

from stereonav.bench import compile as bench


def test_to_channels_last_converts_2d_and_3d_conv_weights():
    m = nn.Sequential(nn.Conv2d(3, 4, 3), nn.Conv3d(4, 4, 3), nn.ConvTranspose3d(4, 2, 3), nn.Linear(4, 4))
    bench.to_channels_last(m)
    assert m[0].weight.is_contiguous(memory_format=torch.channels_last)
    assert not m[0].weight.is_contiguous()
    for conv in (m[1], m[2]):
        assert conv.weight.is_contiguous(memory_format=torch.channels_last_3d) and not conv.weight.is_contiguous()
    assert m[3].weight.is_contiguous()


def test_eager_and_channels_last_compute_the_same_step_and_table():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        r = bench.measure(batch_size=1, steps=1, modes=("eager", "channels-last"))
    finally:
        torch.set_num_threads(before)
    eager, cl = r["modes"]
    assert eager["mode"] == "eager" and cl["mode"] == "channels-last"
    assert eager["vs_eager"] == 1.0 and cl["samples_per_s"] > 0
    # the same weights and batch: the memory layout does not change the losses beyond rounding
    assert torch.allclose(torch.tensor(eager["losses"]), torch.tensor(cl["losses"]), rtol=1e-3)
    r = {"resolution": [336, 188], "threads": 1, **r}
    r["modes"].append({"mode": "compile", "error": "RuntimeError: no compiler"})
    table = bench.format_table(r)
    assert "| eager |" in table and "| channels-last |" in table and "unavailable: RuntimeError" in table
