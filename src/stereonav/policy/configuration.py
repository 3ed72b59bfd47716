"""The configuration every method shares; each method's folder extends it.

A config is a dataclass of plain values plus a :class:`CameraSpec` and a :class:`GridSpec`;
``to_dict()`` gives only dicts/lists/str/numbers/None so that a checkpoint can store it and be
read back with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar, cast

from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.fusion import MEMORIES
from stereonav.geometry.grid import GridSpec


@dataclass
class PolicyConfig:
    """Fields common to every method: the sensor, the grid, the policy MLP, the training stage."""

    method: ClassVar[str] = ""
    stages: ClassVar[tuple[str, ...]] = ("policy",)

    camera: CameraSpec = field(default_factory=CameraSpec)
    """The camera the model is built for (resolution, f·B); images of another size are refused."""
    grid: GridSpec = field(default_factory=GridSpec)
    """The dataset's full-resolution voxel grid (64³ at 0.1 m by default)."""
    policy_grid: int = 64
    """Grid size the obstacle encoder consumes (64, 16 or 4; coarser ones are max-pooled)."""
    hidden: tuple[int, int, int] = (256, 128, 64)
    """Hidden widths of the policy MLP's first three FC layers."""
    goal_features: int = 16
    """Width of the goal encoder's output h_g (the paper's 16)."""
    norm: str = "batch"
    """Normalisation after each hidden FC layer of the policy MLP: ``batch`` (BatchNorm1d, the
    paper), ``layer`` (LayerNorm) or ``none`` (docs/policy.md)."""
    head: str = "regression"
    """The action head: ``regression`` (MSE on (v, ω), the paper) or ``classification`` (joint
    (v, ω) bins, cross-entropy, arg-max decoding; :mod:`stereonav.policy.action_head`)."""
    v_bins: int = 5
    """Bins of v over [0, v_max] of the classification head."""
    w_bins: int = 9
    """Bins of ω over [-w_max, w_max] of the classification head."""
    memory: str = "none"
    """What the obstacle encoder reads: ``none`` (this step's grid, the paper) or ``fused`` (the
    grids of the episode so far, fused with odometry: :mod:`stereonav.geometry.fusion`). Only for
    the methods whose policy reads a voxel grid at inference (``gt-grid``)."""
    memory_horizon: int | None = None
    """``fused`` memory: remember the obstacles of the last this-many steps (None = the whole episode)."""
    guidance: str = "none"
    """What the policy reads besides the goal: ``none`` (the paper) or ``waypoint`` (a point a
    short way along a path to the goal: the expert's target in training, the planner's A* on the
    odometry-fused map of the method's own voxels at deployment; :mod:`stereonav.expert.guidance`).
    For the methods with voxels: ``gt-grid``, ``snn`` (its 64³ policy grid) and ``sgbm``."""
    waypoint_dropout: float = 0.0
    """Under waypoint guidance: the fraction of training samples whose waypoint is replaced by the
    no-path token (0, 0, 0), which the guide then gives while its A* has no path, instead of the
    straight line to the goal (docs/policy.md, "When the guide has no path"). 0: never, and the
    guide gives the straight line."""
    alpha: float = 0.1
    """Weight of the behaviour-cloning MSE in the joint loss L = L_p + α·L_o."""
    stage: str = "policy"
    """What forward(batch) trains; one of ``stages``."""

    def __post_init__(self) -> None:
        if isinstance(self.camera, dict):
            self.camera = CameraSpec.from_dict(self.camera)
        if isinstance(self.grid, dict):
            self.grid = GridSpec.from_dict(self.grid)
        self.hidden = cast(tuple[int, int, int], tuple(int(h) for h in self.hidden))
        if self.grid.n % self.policy_grid:
            raise ValueError(f"policy_grid {self.policy_grid} must divide the grid size {self.grid.n}")
        from stereonav.policy.action_head import HEADS
        from stereonav.policy.modules import NORMS

        if self.head not in HEADS:
            raise ValueError(f"unknown action head {self.head!r}; choose one of {', '.join(HEADS)}")
        if self.norm not in NORMS:
            raise ValueError(f"unknown policy normalisation {self.norm!r}; choose one of {', '.join(NORMS)}")
        if self.memory not in MEMORIES:
            raise ValueError(f"unknown memory {self.memory!r}; choose one of {', '.join(MEMORIES)}")
        from stereonav.constants import GUIDANCES

        if self.guidance not in GUIDANCES:
            raise ValueError(f"unknown guidance {self.guidance!r}; choose one of {', '.join(GUIDANCES)}")
        if not 0.0 <= self.waypoint_dropout < 1.0:
            raise ValueError(f"waypoint_dropout is a fraction of samples in [0, 1), got {self.waypoint_dropout}")
        if self.waypoint_dropout and self.guidance != "waypoint":
            raise ValueError(f"waypoint_dropout drops the waypoint of waypoint guidance; guidance is {self.guidance!r}")
        if self.stage not in self.stages:
            raise ValueError(f"stage {self.stage!r} is not one of {self.stages} for method {self.method!r}")

    @property
    def action_bins(self):
        from stereonav.policy.action_head import ActionBins

        return ActionBins(self.v_bins, self.w_bins)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, (CameraSpec, GridSpec)):
                value = value.to_dict()
            elif isinstance(value, tuple):
                value = list(value)
            out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PolicyConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"unknown {cls.__name__} fields: {sorted(unknown)}")
        return cls(**d)
