"""``stereonav train`` on a tiny synthetic dataset written by the dataset's own writer (real models)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from stereonav.cli.main import main


def _models_available() -> str | None:
    try:
        from stereonav.policy import build_model  # noqa: F401
        from stereonav.policy.checkpoint import load_checkpoint  # noqa: F401
    except ImportError as exc:
        return f"the models are not built yet ({exc})"
    return None


pytestmark = pytest.mark.skipif(_models_available() is not None, reason=str(_models_available()))


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    from stereonav.datasets.synthetic import write_synthetic_dataset
    from stereonav.geometry.camera import CameraSpec

    # 2 scenes × 3 episodes × 4-5 frames at the smoke preset's 96×54; the split puts some in val.
    return write_synthetic_dataset(tmp_path_factory.mktemp("data"), episodes_per_scene=3, frames=4,
                                   camera=CameraSpec(96, 54))


def _train(data: Path, out: Path, *extra: str) -> int:
    return main(["train", "--method", extra[0], "--data", str(data), "--preset", "smoke", "--out", str(out),
                 "--no-progress", *extra[1:]])


def _metrics(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


def test_snn_three_stages_resume_exactly_and_load_for_eval(data, tmp_path, capsys):
    from stereonav.policy.checkpoint import load_checkpoint

    full = tmp_path / "full"
    assert _train(data, full, "snn") == 0
    lines = _metrics(full)
    assert [r["stage"] for r in lines] == ["perception", "policy", "joint"]
    assert any(k.startswith("iou_") for k in lines[0]["val"]) and lines[0]["val_loss"] is not None
    assert any("mse" in k for k in lines[1]["val"])
    config = json.loads((full / "config.json").read_text())
    assert config["method"] == "snn" and config["preset"]["name"] == "smoke"
    assert [s["name"] for s in config["stages"]] == ["perception", "policy", "joint"]
    for rel in ("model.pt", "checkpoints/best.pt", "checkpoints/last.pt", "curves.png"):
        assert (full / rel).is_file(), rel
    loaded = load_checkpoint(full / "model.pt", expected_method="snn")
    assert loaded is not None

    # killed after the first stage, then resumed: the same curve
    part = tmp_path / "part"
    assert _train(data, part, "snn", "--stop-after", "1") == 0
    assert not (part / "model.pt").exists()
    assert _train(data, part, "snn", "--resume") == 0
    assert [(r["train_loss"], r["val_loss"]) for r in _metrics(part)] == [(r["train_loss"], r["val_loss"]) for r in lines]

    # resuming with other flags is refused with one clean line
    capsys.readouterr()
    assert _train(data, part, "snn", "--resume", "--no-modular") == 2
    assert "different configuration" in capsys.readouterr().err
    assert _train(data, full, "snn") == 2  # never overwrite a run without --resume


def test_gt_grid_ablation_at_16(data, tmp_path):
    out = tmp_path / "gt16"
    assert _train(data, out, "gt-grid", "--grid", "16", "--epochs", "policy=2") == 0
    lines = _metrics(out)
    assert [(r["stage"], r["epoch"]) for r in lines] == [("policy", 1), ("policy", 2)]
    config = json.loads((out / "config.json").read_text())
    assert config["grid"] == 16 and config["stages"][0]["grid_n"] == 16
