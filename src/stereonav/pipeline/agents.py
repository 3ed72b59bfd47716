"""Method name (+ checkpoint) → an Agent, for ``stereonav eval`` and ``stereonav demo``."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import cast

from stereonav.agents import Agent
from stereonav.constants import GUIDE_VOXELS
from stereonav.errors import CheckpointError, StereoNavError
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec
from stereonav.methods import get_method, method_names, resolve


def shipped_methods() -> tuple[str, ...]:
    """Methods with a checkpoint inside the package (``MethodSpec.shipped``): SNN, the paper's method,
    and the ground-truth-grid policy of the default recipe (docs/policy.md), simulation only."""
    return method_names(lambda m: m.shipped is not None)


def shipped_checkpoint(method: str = "snn") -> Path:
    """The checkpoint inside the package for ``method``."""
    spec = get_method(method) if method in method_names() else None
    if spec is None or spec.shipped is None:
        raise CheckpointError(f"no checkpoint ships for method {method!r} (only {', '.join(shipped_methods())}): "
                              "pass --checkpoint PATH")
    path = Path(str(resources.files("stereonav") / "assets" / "checkpoints" / spec.shipped))
    if not path.is_file():
        raise CheckpointError(f"the shipped {method} checkpoint is missing ({path}); pass --checkpoint PATH")
    return path


RUNTIMES = ("torch", "onnx", "openvino")
"""How a learned agent's network runs: PyTorch (optimised, bf16 where faster), or its ONNX export
under ONNX Runtime or OpenVINO (fp32)."""


def make_agent(method: str, checkpoint: str | Path | None = None, camera: CameraSpec | None = None,
               perception: str | None = None, odometry_noise: tuple[float, float] | None = None,
               runtime: str = "torch", guide_voxels: str = "own", map_options: dict | None = None) -> Agent:
    """The agent of any registered method (:mod:`stereonav.methods`).

    ``camera``: the sensor of a method that has no checkpoint to bring its own (the planner on
    ground truth or SGBM; default ``CameraSpec()``); a learned model runs with its checkpoint's.
    ``perception`` (one of the method's ``perceptions``: the planner's ``gt`` | ``sgbm`` | ``snn``,
    default ``gt``) picks the voxels of a method that takes a source; other methods take none.

    ``odometry_noise = (σ_t, σ_r)``: drift of the wheel odometry that the planner and the
    waypoint-guided policies map with (:class:`~stereonav.navigation.planner_agent.WheelOdometry`);
    refused for an agent that uses none.

    ``guide_voxels``: what a waypoint-guided learned agent's guide maps
    (:data:`~stereonav.constants.GUIDE_VOXELS`): ``"ground-truth"`` the environment's voxels (an
    oracle ablation), ``"sgbm"`` SGBM's, ``"agree"``, ``"agree-map"`` and ``"sgbm-fallback"`` its
    own together with SGBM's, ``"strict-fallback"`` its own at two thresholds.

    ``map_options``: :class:`~stereonav.navigation.planner_agent.PlannerConfig` fields (its
    ``occupancy_threshold``, ``miss_weight``, ...) of the map and A* of the planner, or of a
    waypoint-guided learned agent's guide, over the defaults for its voxels (``PERCEPTION_DEFAULTS``).

    ``runtime="onnx"`` / ``"openvino"``: ``checkpoint`` is an export directory (``stereonav export``),
    or a checkpoint that is exported first into a temporary directory (:mod:`stereonav.policy.export`).
    """
    from stereonav.errors import StereoNavError

    if method not in method_names():
        raise StereoNavError(f"unknown method {method!r}; choose one of {', '.join(method_names())}")
    spec = get_method(method)
    if odometry_noise is not None and (len(odometry_noise) != 2 or min(odometry_noise) < 0):
        raise StereoNavError(f"--odometry-noise takes two standard deviations >= 0, got {list(odometry_noise)}")
    if perception is not None and perception not in spec.perceptions:
        takers = method_names(lambda m: bool(m.perceptions))
        raise StereoNavError(f"--perception is for {', '.join(takers)} only; {method!r} perceives as it was trained"
                             if not spec.perceptions else
                             f"unknown {method} perception {perception!r}; choose from {', '.join(spec.perceptions)}")
    if not spec.learned:
        if guide_voxels != "own":
            raise StereoNavError(f"--guide-voxels is for waypoint-guided learned agents, not {method!r}")
        if map_options and method != "planner":
            raise StereoNavError(f"--map-option is for the planner and waypoint-guided learned agents, not {method!r}")
        assert spec.agent is not None  # the registry refuses a method with neither
        factory = resolve(spec.agent)
        extra = {"map_options": map_options} if map_options else {}
        return factory(checkpoint=checkpoint, camera=camera, perception=perception, odometry_noise=odometry_noise,
                       **extra)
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
    if guide_voxels not in GUIDE_VOXELS:
        raise StereoNavError(f"unknown --guide-voxels {guide_voxels!r}; choose one of {', '.join(GUIDE_VOXELS)}")
    if guide_voxels != "own" and getattr(model.config, "guidance", "none") != "waypoint":
        raise StereoNavError(f"{path} is not waypoint-guided: it has no guide to give {guide_voxels} voxels")
    # the ONNX runtimes run the export as it is (fp32); torch gets the optimised copy (bf16 where faster)
    onnx = runtime != "torch"
    try:
        return LearnedAgent(model, optimize=not onnx, bf16=False if onnx else None, odometry_noise=odometry_noise,
                            guide_voxels=guide_voxels, guide_options=map_options)
    except ValueError as exc:
        if not map_options:
            raise
        raise StereoNavError(f"--map-option: {exc}") from exc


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


def make_planner_agent(perception: str = "gt", checkpoint=None, camera: CameraSpec | None = None,
                       config=None, overrides: dict | None = None):
    """The ``planner`` method on one perception source (``PLANNER_PERCEPTIONS``).

    ``config`` defaults to the source's ``PERCEPTION_DEFAULTS`` with ``overrides`` (``PlannerConfig``
    fields: ``--map-option``, the odometry noise) on top (:func:`~stereonav.navigation.planner_agent.planner_config`).

    ``snn`` reads its grids from an SNN checkpoint (``checkpoint``, default the shipped one) and
    runs with that checkpoint's camera; ``gt`` and ``sgbm`` with ``camera`` (default ``CameraSpec()``).
    """
    from stereonav.navigation.planner_agent import (
        PERCEPTIONS,
        GroundTruthVoxels,
        PlannerAgent,
        SGBMVoxels,
        SNNVoxels,
        planner_config,
    )

    if perception not in PERCEPTIONS:
        raise StereoNavError(f"unknown planner perception {perception!r}; choose from {', '.join(PERCEPTIONS)}")
    if perception != "snn" and checkpoint is not None:
        raise StereoNavError(f"the planner with perception {perception!r} takes no checkpoint (only 'snn' does)")
    camera = camera or CameraSpec()
    grid = GridSpec()
    if config is None:
        try:
            config = planner_config(perception, overrides)
        except ValueError as exc:
            raise StereoNavError(f"--map-option: {exc}" if set(overrides or {}) - {"odometry_noise"} else str(exc)) from exc
    source: GroundTruthVoxels | SGBMVoxels | SNNVoxels
    if perception == "gt":
        source = GroundTruthVoxels()
    elif perception == "sgbm":
        source = SGBMVoxels(camera, grid)
    else:
        from stereonav.policy.checkpoint import load_checkpoint

        path = Path(checkpoint) if checkpoint else shipped_checkpoint("snn")
        if not path.is_file():
            raise CheckpointError(f"checkpoint not found: {path}")
        model, _config, _extra = load_checkpoint(path, expected_method="snn")
        camera, grid = model.config.camera, model.config.grid
        source = SNNVoxels(model, config.occupancy_threshold)
    return PlannerAgent(source, camera, grid, config)


def make_planner_eval_agent(checkpoint=None, camera: CameraSpec | None = None, perception: str | None = None,
                            odometry_noise: tuple[float, float] | None = None, map_options: dict | None = None):
    """The ``planner`` method's agent factory (its :class:`~stereonav.methods.MethodSpec`).

    ``map_options``: :class:`PlannerConfig` fields over the perception source's defaults."""
    overrides = dict(map_options or {})
    if odometry_noise is not None:  # PlannerConfig checks that it is a pair
        overrides["odometry_noise"] = cast(tuple[float, float], tuple(odometry_noise))
    return make_planner_agent(perception or "gt", checkpoint, camera, overrides=overrides)
