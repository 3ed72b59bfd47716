"""What a method says about itself: :class:`MethodSpec` and the parts it is made of.

Plain frozen dataclasses with no heavy imports, so that the command line, the training plan, the
agent factory, the benchmarks, the reproduction and the report can all read the same facts
without importing torch. Classes are named by ``"module:attribute"`` strings and imported only
when they are built (:func:`resolve`).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any

STAGE_NAMES = ("perception", "policy", "joint", "depth")
"""Every training stage a method may have (what ``config.stage`` switches between)."""


@dataclass(frozen=True)
class StageSpec:
    """One training stage of a method."""

    name: str
    """``perception`` | ``policy`` | ``joint`` | ``depth``."""
    epochs: tuple[str, ...]
    """The :class:`~stereonav.configs.TrainConfig` field(s) holding its epoch count; the first that
    is not None wins (stereo-depth's ``stereo_depth_epochs`` falls back on ``depth_epochs``)."""
    keys: tuple[str, ...]
    """The batch keys it reads (the dataset loads only these)."""

    def __post_init__(self) -> None:
        if self.name not in STAGE_NAMES:
            raise ValueError(f"unknown stage {self.name!r}; expected one of {', '.join(STAGE_NAMES)}")
        if not self.epochs:
            raise ValueError(f"stage {self.name!r} names no epoch field")


@dataclass(frozen=True)
class RunSpec:
    """One agent the reproduction trains (or, for a classical method, only evaluates)."""

    name: str
    """Directory name under train/ and eval/ (and the method label in the report)."""
    method: str
    """The method trained."""
    modular: bool = True
    grid_n: int = 64
    report_as: str | None = None
    """Method name in the main table, or None for an ablation-only run."""
    perception: str | None = None
    """The planner's voxel source (``gt`` | ``sgbm`` | ``snn``); None for the learned methods."""
    checkpoint_from: str | None = None
    """Evaluate with another run's model.pt (the planner on SNN's grids reads the ``snn`` run's)."""
    recipe: str | None = None
    """The policy recipe of this run (:mod:`stereonav.configs.recipes`); None = the reproduction's."""
    seed: int | None = None
    """The training seed; None = the preset's. Extra seeds of a run are copies named ``RUN-seedS``."""
    seed_of: str | None = None
    """For such a copy: the run it repeats with another seed (its row in ``report/seeds.md``)."""
    trained: bool = True
    """False for the classical planner: nothing to collect or train for it."""


@dataclass(frozen=True)
class ReportRow:
    """A name results are recorded under (a method, or ``planner-<source>``) and how reports show it."""

    name: str
    label: str
    """Column label in the tables (the paper's where it has one: RN, DA, MS, SNN, GT)."""
    color: str
    """Matplotlib colour in the figures."""
    reference: bool = False
    """Privileged (reads ground truth): listed for reference, never bolded as the best."""


@dataclass(frozen=True)
class MethodSpec:
    """Everything the pipeline needs to know about one method; registered with
    :func:`stereonav.methods.register`, one module per method (``docs/architecture.md``)."""

    name: str
    """The ``--method`` name."""
    summary: str
    """One line for ``--help`` and the docs."""
    model: str | None = None
    """``"module:Class"`` of its network (an ``nn.Module`` built from the config); None for a
    method with nothing to train (expert, planner)."""
    config: str | None = None
    """``"module:Class"`` of its config dataclass (a :class:`~stereonav.policy.configuration.PolicyConfig`)."""
    stages: tuple[StageSpec, ...] = ()
    """The training stages, in order (the modular recipe)."""
    unmodular_stages: tuple[str, ...] | None = None
    """The stages ``--no-modular`` keeps (from scratch); None: the method has no such ablation."""
    observes: tuple[str, ...] = ()
    """What the agent reads at inference besides the goal (image / depth / voxel keys)."""
    bf16: bool = False
    """Its network runs faster in bf16 autocast on a CPU with AMX (docs/models.md)."""
    pretrained: bool = False
    """It loads external pretrained weights when built (``build_model(pretrained=...)``)."""
    grid_sizes: tuple[int, ...] = (64,)
    """Policy grid sizes it can train with (``--grid``: the grid-size ablation)."""
    ground_truth_grid: bool = False
    """Its policy reads ground-truth grids at training and inference (the recipes' grid settings)."""
    guide: str | None = None
    """The planner settings its waypoint guidance maps with (it has voxels to map); None: no guidance."""
    exportable: bool = False
    """``stereonav export`` can write its network to ONNX."""
    shipped: str | None = None
    """File name of the checkpoint inside the package (``assets/checkpoints``), if one ships."""
    agent: str | None = None
    """``"module:callable"`` building the agent of a method with no network:
    ``callable(checkpoint=, perception=, odometry_noise=, resolution=)``."""
    perceptions: tuple[str, ...] = ()
    """The voxel sources ``--perception`` may pick (the planner's); empty: it takes none."""
    seeded: bool = False
    """Cheap enough for several training seeds in a ``cpu`` reproduction (``reproduce --seeds``)."""
    paper_label: str | None = None
    """Its column in the paper's tables, if the paper has it."""
    rows: tuple[ReportRow, ...] = ()
    """The names its results are reported under (one per planner perception)."""
    runs: tuple[RunSpec, ...] = ()
    """Its runs in the reproduction."""
    options: dict[str, Any] = field(default_factory=dict)
    """Free-form extras a method's own code reads (kept out of the common fields)."""

    @property
    def learned(self) -> bool:
        """It has a network that ``stereonav train`` trains."""
        return self.model is not None

    @property
    def stage_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.stages)

    def stage(self, name: str) -> StageSpec:
        for s in self.stages:
            if s.name == name:
                return s
        raise ValueError(f"method {self.name!r} has no stage {name!r}")

    def keys(self) -> tuple[str, ...]:
        """Every batch key some stage reads: what a dataset must hold to train it fully."""
        return tuple(dict.fromkeys(k for s in self.stages for k in s.keys))


def resolve(target: str) -> Any:
    """``"package.module:attribute"`` → the attribute (imported now)."""
    module, sep, attr = target.partition(":")
    if not sep:
        raise ValueError(f"expected 'module:attribute', got {target!r}")
    return getattr(importlib.import_module(module), attr)
