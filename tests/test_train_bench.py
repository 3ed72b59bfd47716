"""``stereonav bench --train``: the measuring code on the cheapest case, and the table."""

from __future__ import annotations

import pytest
import torch

from stereonav.bench import train as bench
from stereonav.constants import ACTION, GOAL, LEFT, VOXELS


def test_random_batch_has_the_dataset_layout():
    b = bench.random_batch((LEFT, VOXELS, GOAL, ACTION), 3, 40, 20)
    assert b[LEFT].shape == (3, 3, 20, 40) and b[LEFT].dtype == torch.uint8
    assert b[VOXELS].shape == (3, 64, 64, 64) and set(b[VOXELS].unique().tolist()) <= {0, 1}
    assert torch.allclose(b[GOAL][:, 1] ** 2 + b[GOAL][:, 2] ** 2, torch.ones(3))
    assert (b[ACTION][:, 0] >= 0).all() and (b[ACTION][:, 0] <= 0.5).all() and (b[ACTION][:, 1].abs() <= 1).all()


def test_run_measures_fp32_and_bf16_and_formats_a_table():
    pytest.importorskip("stereonav.policy.gt_grid")
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        r = bench.run(quick=True, cases=(("gt-grid", "policy", 4), ("no-such-method", "policy", 4)))
    finally:
        torch.set_num_threads(before)
    ok, missing = r["cases"]
    assert ok["fp32_samples_per_s"] > 0 and ok["bf16_samples_per_s"] > 0
    assert ok["speedup"] == pytest.approx(ok["fp32_step_s"] / ok["bf16_step_s"])
    assert len(ok["fp32_losses"]) == len(ok["bf16_losses"]) == 3  # warm-up + 2 steps
    assert "error" in missing
    table = bench.format_table(r)
    assert "| gt-grid | policy | 4 |" in table and "unavailable" in table


def test_methods_filter_keeps_only_those_cases(monkeypatch):
    seen = []
    monkeypatch.setattr(bench, "measure_case", lambda m, s, b, steps, variant="authors": seen.append((m, s, variant))
                        or {"method": m, "stage": s, "batch_size": b, "variant": variant, "error": "not timed"})
    bench.run(quick=False, methods=("gt-grid",))
    assert seen == [("gt-grid", "policy", "authors")]
    seen.clear()
    r = bench.run(quick=False, methods=("snn",))  # the full run also times the selectable perception designs
    assert [v for m, s, v in seen if s == "perception"] == list(bench.PERCEPTION_VARIANTS)
    assert "| snn | perception (slim half-res) | 8 |" in bench.format_table(r)


def test_bench_cli_rejects_an_unknown_method():
    import pytest

    from stereonav.cli.main import main

    with pytest.raises(SystemExit, match="unknown method"):
        main(["bench", "--models", "--methods", "no-such"])
