"""ONNX export (stereonav export) and the ONNX Runtime agent (eval --runtime onnx): parity with PyTorch."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

pytest.importorskip("onnxruntime")

from stereonav import constants as K  # noqa: E402
from stereonav.errors import CheckpointError, StereoNavError  # noqa: E402
from stereonav.geometry.camera import CameraSpec  # noqa: E402
from stereonav.policy.checkpoint import save_checkpoint  # noqa: E402
from stereonav.policy.export import OnnxModel, export_onnx  # noqa: E402
from stereonav.policy.factory import build_model  # noqa: E402

CAM = CameraSpec(96, 54)


def _export_cli(tmp_path, method, ckpt, frames=2):
    """The command, in a child process (tracing after EGL rendering in one process crashes)."""
    out = tmp_path / f"{method}_onnx"
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-m", "stereonav.cli.main", "export", "--method", method, "--checkpoint",
                           str(ckpt), "--out", str(out), "--parity-frames", str(frames)],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out, proc.stdout


def test_snn_export_matches_pytorch_on_rendered_frames(tmp_path):
    torch.manual_seed(0)
    model = build_model("snn", camera=CAM, guidance="waypoint", head="classification", norm="layer").eval()
    ckpt = save_checkpoint(tmp_path / "snn.pt", model, model.config, "snn")
    out, printed = _export_cli(tmp_path, "snn", ckpt)
    meta = json.loads((out / "export.json").read_text())
    assert meta["perceive"] == {"inputs": ["left", "right"], "outputs": ["h_o", "voxels"]}
    assert meta["decide"]["inputs"] == ["h_o", "goal", "waypoint"]
    p = meta["parity"]
    assert p["frames"] == 2 and p["actions_equal"] == 2, p
    assert p["max_abs_h_o"] < 1e-3 and p["max_abs_voxels"] < 1e-3, p
    assert "actions equal" in printed

    onnx_model = OnnxModel(out)
    assert onnx_model.config.guidance == "waypoint" and onnx_model.config.camera == CAM
    rng = np.random.default_rng(1)
    batch = {K.LEFT: torch.from_numpy(rng.integers(0, 255, (1, 54, 96, 3), dtype=np.uint8)),
             K.RIGHT: torch.from_numpy(rng.integers(0, 255, (1, 54, 96, 3), dtype=np.uint8)),
             K.GOAL: torch.tensor([[2.0, 0.6, 0.8]]), K.WAYPOINT: torch.tensor([[0.4, 0.0, 1.0]])}
    with torch.inference_mode():
        h_t, v_t = model.perceive(batch)
        a_t = model.decide(h_t, batch)
    h_o, v_o = onnx_model.perceive(batch)
    assert torch.allclose(h_t, h_o, atol=1e-3) and torch.allclose(v_t, v_o, atol=1e-3)
    assert torch.equal(onnx_model.decide(h_o, batch), a_t)
    assert set(onnx_model.predict_voxels(batch)) == {64}
    with pytest.raises(KeyError, match="waypoint"):
        onnx_model.decide(h_o, {K.GOAL: batch[K.GOAL]})
    if importlib.util.find_spec("openvino") is not None:  # the same export under OpenVINO (.[openvino])
        # in a child process: OpenVINO loaded into a process that has rendered with MuJoCo's EGL
        # (earlier tests in this one) crashes it
        np.savez(tmp_path / "batch.npz", **{k: v.numpy() for k, v in batch.items()})
        code = ("import sys, numpy as np, torch; from stereonav.policy.export import OnnxModel; "
                "b = {k: torch.from_numpy(v) for k, v in np.load(sys.argv[2]).items()}; "
                "m = OnnxModel(sys.argv[1], engine='openvino', threads=1); h, v = m.perceive(b); "
                "np.savez(sys.argv[3], h=h.numpy(), v=v.numpy(), a=m.decide(h, b).numpy())")
        proc = subprocess.run([sys.executable, "-c", code, str(out), str(tmp_path / "batch.npz"),
                               str(tmp_path / "ov.npz")], capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        ov = np.load(tmp_path / "ov.npz")
        assert np.allclose(h_t.numpy(), ov["h"], atol=1e-3) and np.allclose(v_t.numpy(), ov["v"], atol=1e-3)
        assert np.array_equal(a_t.numpy(), ov["a"])
    with pytest.raises(ValueError, match="engine"):
        OnnxModel(out, engine="tensorrt")


def test_onnx_agent_drives_as_the_torch_agent(tmp_path):
    from stereonav.envs import PointNavEnv
    from stereonav.envs.episodes import load_episodes
    from stereonav.pipeline.agents import make_agent

    torch.manual_seed(0)
    model = build_model("gt-grid", camera=CAM, policy_grid=16, guidance="waypoint", head="classification",
                        norm="layer").eval()
    ckpt = save_checkpoint(tmp_path / "gt.pt", model, model.config, "gt-grid")
    agents = {"torch": make_agent("gt-grid", ckpt), "onnx": make_agent("gt-grid", ckpt, runtime="onnx")}
    actions = {}
    for name, agent in agents.items():
        env = PointNavEnv("apartment_0", resolution=CAM.resolution, with_voxels=True, max_steps=4)
        try:
            obs, info = env.reset(options={"episode": load_episodes("apartment_0")[0]})
            agent.reset(info)
            acts = []
            for _ in range(4):
                acts.append(agent.act(obs, info))
                obs, _, terminated, truncated, info = env.step(acts[-1])
                if terminated or truncated:
                    break
            actions[name] = np.stack(acts)
        finally:
            env.close()
    assert np.allclose(actions["torch"], actions["onnx"], atol=1e-5)
    with pytest.raises(CheckpointError, match="runtime onnx"):
        make_agent("gt-grid", tmp_path)  # a directory is an export, for the onnx runtime only


def test_a_guided_depth_baseline_exports_the_voxels_its_guide_maps(tmp_path):
    """The depth → voxels step (scatter) is inside perceive.onnx, and matches PyTorch voxel for voxel."""
    from stereonav.policy.export import example_inputs

    torch.manual_seed(0)
    model = build_model("mono-depth", camera=CAM, guidance="waypoint", norm="layer", head="classification",
                        pretrained=False).eval()
    batch = example_inputs(model.config, "mono-depth")
    manifest = export_onnx(model, "mono-depth", tmp_path / "md", parity_batches=[batch])
    assert manifest["perceive"]["outputs"] == ["h_o", "voxels"]
    _, voxels = OnnxModel(tmp_path / "md").perceive(batch)
    assert voxels.shape == (1, 64, 64, 64) and float(voxels.sum()) > 0
    assert manifest["parity"]["max_abs_voxels"] == 0.0 and manifest["parity"]["actions_equal"] == 1


def test_export_refuses_what_it_cannot_do(tmp_path):
    with pytest.raises(StereoNavError, match="OpenCV"):
        export_onnx(build_model("sgbm"), "sgbm", tmp_path / "x")
    (tmp_path / "taken").mkdir()
    with pytest.raises(StereoNavError, match="exists"):
        export_onnx(build_model("gt-grid", policy_grid=4), "gt-grid", tmp_path / "taken")
    with pytest.raises(CheckpointError, match="not an ONNX export"):
        OnnxModel(tmp_path / "taken")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]  # nothing half-written


def test_runtime_benchmark_times_every_runtime_against_eager():
    from stereonav.bench.runtimes import RUNTIMES, format_table, time_runtimes

    lat = time_runtimes({"method": "gt-grid", "width": 96, "height": 54, "policy_grid": 4}, rounds=1, calls=2)
    assert set(lat) == set(RUNTIMES)
    assert lat["eager_fp32"]["ratio_to_eager_fp32"] == 1.0
    timed = [r for r in RUNTIMES if not isinstance(lat[r], str)]  # openvino is optional: "unavailable: …"
    assert set(RUNTIMES) - set(timed) <= {"openvino", "opt_bf16"}
    from stereonav.cpu import has_amx_bf16

    assert ("opt_bf16" in timed) == has_amx_bf16()  # emulated bf16 is skipped, and says so
    if not has_amx_bf16():
        assert lat["opt_bf16"].startswith("skipped: no AMX-BF16")
    assert all(lat[r]["hz"] > 0 and lat[r]["rounds"] == 1 for r in timed)
    table = format_table({"threads": 2, "load_average_start": 1.0, "load_average_end": 1.0,
                          "rows": [{"model": "m", "resolution": "96x54", "latency": lat}]})
    assert "×1.00" in table and table.count("|") > 8
