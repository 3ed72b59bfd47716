"""A non-default camera (a narrower field of view) goes collect → train → eval whole, through the CLI."""

from __future__ import annotations

import json

import pytest

from stereonav.cli.main import main
from stereonav.geometry.camera import CameraSpec


def test_a_narrow_camera_travels_from_the_dataset_to_the_evaluation(tmp_path):
    import torch

    from stereonav.errors import StereoNavError
    from stereonav.evaluation.runner import evaluate
    from stereonav.pipeline.agents import make_agent
    from stereonav.policy.checkpoint import load_checkpoint

    torch.set_num_threads(1)
    narrow = CameraSpec(96, 54, hfov_deg=70.0, mount_height=0.45)
    data, run, ev = tmp_path / "data", tmp_path / "run", tmp_path / "eval"
    assert main(["collect", "--preset", "smoke", "--scenes", "apartment_0", "--workers", "1", "--out", str(data),
                 "--camera", "hfov_deg=70", "--camera", "mount_height=0.45", "--no-progress"]) == 0
    meta = json.loads((data / "meta.json").read_text())
    assert CameraSpec.from_dict(meta["camera"]) == narrow
    assert meta["intrinsics"][0][0] == pytest.approx(narrow.fx)  # a narrower view: a longer focal length
    assert narrow.fx > CameraSpec(96, 54).fx

    assert main(["train", "--method", "gt-grid", "--data", str(data), "--preset", "smoke", "--out", str(run),
                 "--epochs", "policy=1", "--no-progress"]) == 0
    _, config, _ = load_checkpoint(run / "model.pt")
    assert config.camera == narrow

    assert main(["eval", "--method", "gt-grid", "--checkpoint", str(run / "model.pt"), "--preset", "smoke",
                 "--scenes", "apartment_0", "--out", str(ev), "--no-progress"]) == 0
    summary = json.loads((ev / "summary.json").read_text())
    assert CameraSpec.from_dict(summary["camera"]) == narrow and summary["max_steps"] == 40

    agent = make_agent("gt-grid", run / "model.pt")
    with pytest.raises(StereoNavError, match="was built for camera"):  # the default camera is refused
        evaluate(lambda: agent, "gt-grid", ["apartment_0"], 1, tmp_path / "wrong", camera=CameraSpec(96, 54),
                 progress=False)


def test_camera_fields_on_the_command_line_are_checked():
    with pytest.raises(SystemExit):
        main(["collect", "--preset", "smoke", "--out", "/nonexistent", "--camera", "fov=70"])
