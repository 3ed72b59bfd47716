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


pytestmark = [pytest.mark.skipif(_models_available() is not None, reason=str(_models_available())),
              pytest.mark.usefixtures("one_thread")]


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    from stereonav.geometry.camera import CameraSpec
    from synthetic_dataset import write_synthetic_dataset

    # 2 scenes × 3 episodes × 3-4 frames at the smoke preset's 96×54; the split puts some in val.
    return write_synthetic_dataset(tmp_path_factory.mktemp("data"), episodes_per_scene=3, frames=3,
                                   camera=CameraSpec(96, 54))


def _train(data: Path, out: Path, *extra: str) -> int:
    # Synthetic scenes have no map to replay the expert's waypoints on (the 'ours' recipe guides the
    # methods with voxels to map: gt-grid, sgbm, snn).
    from stereonav.methods import get_method

    unguided = ["--model-option", "guidance=none"] if get_method(extra[0]).guide is not None else []
    return main(["train", "--method", extra[0], "--data", str(data), "--preset", "smoke", "--out", str(out),
                 "--no-progress", *unguided, *extra[1:]])


def _metrics(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


def test_snn_runs_the_three_stages_and_saves_a_model_for_eval(data, tmp_path):
    from stereonav.policy.checkpoint import load_checkpoint

    out = tmp_path / "snn"
    assert _train(data, out, "snn") == 0
    lines = _metrics(out)
    assert [r["stage"] for r in lines] == ["perception", "policy", "joint"]
    assert {"iou_8", "iou_64"} <= set(lines[0]["val"]) and lines[0]["val_loss"] is not None
    assert any("mse" in k for k in lines[1]["val"]) and {"iou_64"} <= set(lines[2]["val"])
    config = json.loads((out / "config.json").read_text())
    assert config["method"] == "snn" and config["preset"]["name"] == "smoke"
    assert [s["name"] for s in config["stages"]] == ["perception", "policy", "joint"]
    for rel in ("model.pt", "checkpoints/best.pt", "checkpoints/last.pt", "checkpoints/stage-perception.pt",
                "curves.png"):
        assert (out / rel).is_file(), rel
    model, model_config, extra = load_checkpoint(out / "model.pt", expected_method="snn", expected_grid=64)
    assert extra["run"]["method"] == "snn" and not model.training


def test_resume_through_the_cli_continues_exactly(data, tmp_path, capsys):
    """gt-grid (cheap): the real dataset loader and model, killed after 2 of 4 epochs, then resumed."""
    full, part = tmp_path / "full", tmp_path / "part"
    assert _train(data, full, "gt-grid", "--epochs", "policy=4") == 0
    assert _train(data, part, "gt-grid", "--epochs", "policy=4", "--stop-after", "2") == 0
    assert not (part / "model.pt").exists() and len(_metrics(part)) == 2
    assert _train(data, part, "gt-grid", "--epochs", "policy=4", "--resume") == 0
    assert [(r["train_loss"], r["val_loss"]) for r in _metrics(part)] == [
        (r["train_loss"], r["val_loss"]) for r in _metrics(full)]

    capsys.readouterr()
    assert _train(data, part, "gt-grid", "--epochs", "policy=5", "--resume") == 2
    assert "different configuration" in capsys.readouterr().err
    assert _train(data, full, "gt-grid", "--epochs", "policy=4") == 2  # never overwrite without --resume
    assert "--resume" in capsys.readouterr().err


def test_gt_grid_ablation_at_16(data, tmp_path):
    from stereonav.policy.checkpoint import load_checkpoint

    out = tmp_path / "gt16"
    assert _train(data, out, "gt-grid", "--grid", "16") == 0
    assert [(r["stage"], r["epoch"]) for r in _metrics(out)] == [("policy", 1)]
    config = json.loads((out / "config.json").read_text())
    assert config["grid"] == 16 and config["stages"][0]["grid_n"] == 16
    load_checkpoint(out / "model.pt", expected_method="gt-grid", expected_grid=16)


def test_torchrun_two_cpu_processes_on_gloo(data, tmp_path):
    """The real command under torchrun: two gloo processes, one run directory written by rank 0."""
    import os
    import subprocess
    import sys

    out = tmp_path / "ddp"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
           "-m", "stereonav.cli.main", "train", "--method", "gt-grid", "--data", str(data), "--preset", "smoke",
           "--out", str(out), "--epochs", "policy=2", "--device", "cpu", "--no-progress",
           "--model-option", "guidance=none"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    config = json.loads((out / "config.json").read_text())
    assert config["world_size"] == 2
    assert [r["epoch"] for r in _metrics(out)] == [1, 2]
    assert proc.stdout.count("finished") == 1  # only rank 0 reports
    from stereonav.policy.checkpoint import load_checkpoint

    load_checkpoint(out / "model.pt", expected_method="gt-grid")


@pytest.mark.parametrize("method", ["snn", "gt-grid", "resnet", "mono-depth", "stereo-depth", "sgbm"])
def test_every_planned_stage_gets_the_keys_its_model_reads(method):
    """The stage table (stereonav.train.stages) against the real models: one forward per stage."""
    import torch

    from stereonav.bench.train import random_batch
    from stereonav.configs import TrainConfig, get_preset
    from stereonav.geometry.camera import CameraSpec
    from stereonav.geometry.grid import GridSpec
    from stereonav.train.run import build_training_model
    from stereonav.train.stages import plan_stages
    from stereonav.train.trainer import set_model_stage

    torch.manual_seed(0)
    model = build_training_model(method, get_preset("smoke"), CameraSpec(96, 54), GridSpec(), 64)
    model.train()
    for stage in plan_stages(method, TrainConfig(), model=model):
        set_model_stage(model, stage.name)
        batch = random_batch(stage.keys, 2, 96, 54)
        with torch.no_grad():
            loss, logs = model(batch)
        assert torch.isfinite(loss), (method, stage.name)


def test_resnet_weights_flag_is_recorded_and_checked(tmp_path):
    import argparse

    import torchvision

    from stereonav.cli.train import configure, resolve_preset

    parser = argparse.ArgumentParser()
    configure(parser)
    weights = tmp_path / "r18.pth"
    import torch

    torch.save(torchvision.models.resnet18().state_dict(), weights)
    args = parser.parse_args(["--method", "resnet", "--data", "d", "--out", "o", "--resnet-weights", str(weights)])
    assert resolve_preset(args).model.options["resnet_weights"] == str(weights.resolve())
    with pytest.raises(SystemExit, match="no such file"):
        resolve_preset(parser.parse_args(["--method", "resnet", "--data", "d", "--out", "o",
                                          "--resnet-weights", str(tmp_path / "missing.pth")]))
    with pytest.raises(SystemExit, match="for --method resnet"):
        resolve_preset(parser.parse_args(["--method", "snn", "--data", "d", "--out", "o",
                                          "--resnet-weights", str(weights)]))


def test_cpu_preset_matches_stereo_at_half_scale_and_the_command_line_wins():
    import argparse

    from stereonav.cli.train import configure, resolve_preset
    from stereonav.geometry import CameraSpec, GridSpec
    from stereonav.train.run import build_training_model
    from stereonav.train.stages import plan_stages

    parser = argparse.ArgumentParser()
    configure(parser)
    base = ["--data", "d", "--out", "o", "--preset", "cpu"]
    cam, grid = CameraSpec(96, 54), GridSpec()
    preset = resolve_preset(parser.parse_args(["--method", "stereo-depth", *base]))
    assert build_training_model("stereo-depth", preset, cam, grid, 64).config.stereo_scale == 0.5
    assert build_training_model("mono-depth", preset, cam, grid, 64).__class__.__name__ == "MonoDepthModel"
    assert [(s.name, s.epochs) for s in plan_stages("stereo-depth", preset.train)] == [("depth", 2), ("policy", 20)]
    own = resolve_preset(parser.parse_args(["--method", "stereo-depth", *base, "--model-option", "stereo_scale=1.0",
                                            "--epochs", "depth=3"]))
    assert build_training_model("stereo-depth", own, cam, grid, 64).config.stereo_scale == 1.0
    assert [(s.name, s.epochs) for s in plan_stages("stereo-depth", own.train)] == [("depth", 3), ("policy", 20)]


def test_seeds_give_different_runs_and_a_repeated_seed_the_same(data, tmp_path):
    import torch

    assert _train(data, tmp_path / "a", "gt-grid", "--seeds", "0", "1") == 0
    assert _train(data, tmp_path / "b", "gt-grid", "--seeds", "1") == 0
    weights = {name: torch.load(tmp_path / name / "model.pt", weights_only=True)["state_dict"]
               for name in ("a/seed_0", "a/seed_1", "b/seed_1")}
    key = "policy.head.mlp.0.weight"
    assert not torch.equal(weights["a/seed_0"][key], weights["a/seed_1"][key])
    assert all(torch.equal(weights["a/seed_1"][k], weights["b/seed_1"][k]) for k in weights["a/seed_1"])
    assert json.loads((tmp_path / "a" / "seed_1" / "config.json").read_text())["preset"]["train"]["seed"] == 1
    assert _train(data, tmp_path / "c", "gt-grid", "--seeds", "2", "2") == 2
    assert _train(data, tmp_path / "d", "gt-grid", "--seeds", "2", "--seed", "3") == 2


def test_a_guided_policy_on_scenes_without_a_map_is_refused_before_writing(data, tmp_path):
    out = tmp_path / "guided"
    code = main(["train", "--method", "gt-grid", "--data", str(data), "--preset", "smoke", "--out", str(out),
                 "--no-progress"])  # the 'ours' recipe: waypoint guidance
    assert code != 0
    assert not out.exists()


def test_a_model_option_its_config_refuses_is_a_clear_error_before_writing(data, tmp_path, capsys):
    out = tmp_path / "bad_option"
    assert _train(data, out, "snn", "--model-option", "disparity_loss_weight=-1") == 2
    assert "disparity_loss_weight must be ≥ 0" in capsys.readouterr().err
    assert not out.exists()


def test_bf16_is_native_only_with_amx_or_avx512_bf16(tmp_path):
    from stereonav.cpu import has_native_bf16 as cpu_has_native_bf16

    info = tmp_path / "cpuinfo"
    info.write_text("processor : 0\nflags : fpu sse2 avx2 fma\n")
    assert not cpu_has_native_bf16(str(info))
    info.write_text("processor : 0\nflags : fpu avx2 avx512f avx512_bf16 amx_tile amx_bf16\n")
    assert cpu_has_native_bf16(str(info))
    assert cpu_has_native_bf16(str(tmp_path / "missing"))  # unknown: the preset's choice stands
