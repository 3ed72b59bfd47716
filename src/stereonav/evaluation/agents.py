"""Method name (+ checkpoint) → an Agent, for ``stereonav eval`` and ``stereonav demo``."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from stereonav.agents import Agent
from stereonav.constants import VOXELS
from stereonav.errors import CheckpointError

SHIPPED_SNN = "snn_cpu.pt"
SHIPPED = {"snn": SHIPPED_SNN, "gt-grid": "gt_grid_cpu.pt"}
"""The checkpoints inside the package: SNN (the paper's method) and the ground-truth-grid policy
of the default recipe (docs/policy.md), which needs ground-truth voxels, so simulation only."""


def shipped_checkpoint(method: str = "snn") -> Path:
    """The checkpoint inside the package for ``method`` (:data:`SHIPPED`)."""
    if method not in SHIPPED:
        raise CheckpointError(f"no checkpoint ships for method {method!r} (only {', '.join(SHIPPED)}): "
                              "pass --checkpoint PATH")
    path = Path(str(resources.files("stereonav") / "assets" / "checkpoints" / SHIPPED[method]))
    if not path.is_file():
        raise CheckpointError(f"the shipped {method} checkpoint is missing ({path}); pass --checkpoint PATH")
    return path


RUNTIMES = ("torch", "onnx", "openvino")
"""How a learned agent's network runs: PyTorch (optimised, bf16 where faster), or its ONNX export
under ONNX Runtime or OpenVINO (fp32)."""


def make_agent(method: str, checkpoint: str | Path | None = None, resolution: tuple[int, int] | None = None,
               perception: str | None = None, odometry_noise: tuple[float, float] | None = None,
               runtime: str = "torch") -> Agent:
    """``perception`` (``gt`` | ``sgbm`` | ``snn``, default ``gt``) picks the planner's voxels; other methods take none.

    ``odometry_noise = (σ_t, σ_r)``: drift of the wheel odometry that the planner and the
    waypoint-guided policies map with (:class:`~stereonav.navigation.planner_agent.WheelOdometry`);
    refused for an agent that uses none.

    ``runtime="onnx"`` / ``"openvino"``: ``checkpoint`` is an export directory (``stereonav export``),
    or a checkpoint that is exported first into a temporary directory (:mod:`stereonav.policy.export`).
    """
    from stereonav.errors import StereoNavError

    if odometry_noise is not None and (len(odometry_noise) != 2 or min(odometry_noise) < 0):
        raise StereoNavError(f"--odometry-noise takes two standard deviations >= 0, got {list(odometry_noise)}")
    if method == "planner":
        from stereonav.navigation.planner_agent import PERCEPTION_DEFAULTS, PlannerConfig, make_planner_agent

        config = None
        if odometry_noise is not None:
            config = PlannerConfig(**PERCEPTION_DEFAULTS[perception or "gt"], odometry_noise=tuple(odometry_noise))
        return make_planner_agent(perception or "gt", checkpoint, resolution, config=config)
    if perception is not None:
        raise StereoNavError(f"--perception is for the planner only; {method!r} perceives as it was trained")
    if method == "expert":
        if odometry_noise is not None:
            raise StereoNavError("the expert reads the true pose: --odometry-noise is for the planner and guided policies")
        from stereonav.expert import ExpertAgent

        return ExpertAgent()
    from stereonav.policy.agent import LearnedAgent
    from stereonav.policy.checkpoint import load_checkpoint

    if runtime not in RUNTIMES:
        raise StereoNavError(f"unknown runtime {runtime!r}; choose one of {', '.join(RUNTIMES)}")
    path = Path(checkpoint) if checkpoint else shipped_checkpoint(method)
    if runtime in ("onnx", "openvino"):
        model = _onnx_model(method, path, engine="openvino" if runtime == "openvino" else "onnxruntime")
    elif path.is_dir():
        raise CheckpointError(f"{path} is a directory: an ONNX export runs with --runtime onnx or openvino; "
                              "torch needs a .pt")
    elif not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    else:
        model, _config, _extra = load_checkpoint(path, expected_method=method)
    if odometry_noise is not None and getattr(model.config, "guidance", "none") != "waypoint":
        raise StereoNavError(f"{path} is not waypoint-guided and maps nothing with odometry: --odometry-noise "
                             "is for the planner and guided policies")
    # the ONNX runtimes run the export as it is (fp32); torch gets the optimised copy (bf16 where faster)
    onnx = runtime != "torch"
    agent = LearnedAgent(model, model.config.camera, model.config.grid, optimize=not onnx,
                         bf16=False if onnx else None, odometry_noise=odometry_noise)
    # what the evaluation loop must render for it (the gt-grid upper bound reads ground-truth voxels)
    agent.needs = (VOXELS,) if agent.needs_voxels else ()
    agent.resolution = model.config.camera.resolution
    return agent


def _onnx_model(method: str, path: Path, engine: str = "onnxruntime"):
    """The ONNX model of an export directory, or of a checkpoint exported first (to a temporary directory)."""
    import subprocess
    import sys
    import tempfile

    from stereonav.errors import StereoNavError
    from stereonav.policy.checkpoint import load_checkpoint
    from stereonav.policy.export import OnnxModel

    if path.is_dir():
        model = OnnxModel(path, engine=engine)
    elif path.is_file():
        load_checkpoint(path, expected_method=method)  # a clear error for a wrong checkpoint, before tracing
        # Traced in a child process: tracing after MuJoCo's EGL rendering in the same process
        # crashes (stereonav.policy.export), and the caller may have rendered already.
        out = Path(tempfile.mkdtemp(prefix="stereonav-onnx-")) / "export"
        proc = subprocess.run([sys.executable, "-m", "stereonav.cli.main", "export", "--method", method,
                               "--checkpoint", str(path), "--out", str(out), "--parity-frames", "0"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise StereoNavError(f"exporting {path} to ONNX failed: {proc.stderr.strip().splitlines()[-1:]}")
        model = OnnxModel(out, engine=engine)
    else:
        raise CheckpointError(f"checkpoint not found: {path}")
    if model.method != method:
        raise CheckpointError(f"{path} is an export of {model.method!r}, expected {method!r}")
    return model
