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


def make_agent(method: str, checkpoint: str | Path | None = None, resolution: tuple[int, int] | None = None,
               perception: str | None = None, odometry_noise: tuple[float, float] | None = None) -> Agent:
    """``perception`` (``gt`` | ``sgbm`` | ``snn``, default ``gt``) picks the planner's voxels; other methods take none.

    ``odometry_noise = (σ_t, σ_r)``: drift of the wheel odometry that the planner and the
    waypoint-guided policies map with (:class:`~stereonav.navigation.planner_agent.WheelOdometry`);
    refused for an agent that uses none.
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

    path = Path(checkpoint) if checkpoint else shipped_checkpoint(method)
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    model, _config, _extra = load_checkpoint(path, expected_method=method)
    if odometry_noise is not None and getattr(model.config, "guidance", "none") != "waypoint":
        raise StereoNavError(f"{path} is not waypoint-guided and maps nothing with odometry: --odometry-noise "
                             "is for the planner and guided policies")
    agent = LearnedAgent(model, model.config.camera, model.config.grid, odometry_noise=odometry_noise)
    # what the evaluation loop must render for it (the gt-grid upper bound reads ground-truth voxels)
    agent.needs = (VOXELS,) if agent.needs_voxels else ()
    agent.resolution = model.config.camera.resolution
    return agent
