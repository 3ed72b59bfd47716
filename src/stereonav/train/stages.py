"""Which stages train which method, for how many epochs, on which batch keys.

The paper's modular recipe for SNN (§IV-C): the perception module alone (soft-IoU on the
ground-truth voxels), then the policy alone on ground-truth grids (MSE), then joint fine-tuning
with L = L_p + α·L_o. ``--no-modular`` keeps only the last stage, from scratch (the ablation of
Table "modular"). ``--grid 16|4`` is the grid-size ablation (Table "vary_grid"): for ``snn`` the
same three stages with a network that decodes, and a policy that reads, 16³ / 4³ grids (its
policy stage on ground-truth grids of that size, max-pooled from 64³) — the paper's MACs column
shrinks with the grid, so its perception does too; for ``gt-grid`` the policy alone on
ground-truth grids of that size (the upper bound at each grid size).

Baselines share the policy module and differ in perception: the depth baselines first fit their
depth network to ground-truth depth / disparity, then the policy; the others train the policy
(with their encoder) directly.
"""

from __future__ import annotations

from dataclasses import dataclass

from stereonav.configs import TrainConfig
from stereonav.geometry.grid import POLICY_GRID_SIZES
from stereonav.methods import STAGE_NAMES, get_method, learned_methods

GRID_SIZES = POLICY_GRID_SIZES


@dataclass(frozen=True)
class Stage:
    """One stage of a training plan."""

    name: str
    """What the model optimises: ``perception`` | ``policy`` | ``joint`` | ``depth``."""
    epochs: int
    """Epochs of this stage."""
    keys: tuple[str, ...]
    """Batch keys the stage reads (the dataset loads only these)."""
    grid_n: int = 64
    """Voxels per side of the grid the model predicts / reads (the ablation's 16 or 4); the batch
    always carries the dataset's full grid, which the model max-pools."""

    def __post_init__(self) -> None:
        if self.name not in STAGE_NAMES:
            raise ValueError(f"unknown stage {self.name!r}; expected one of {', '.join(STAGE_NAMES)}")
        if self.epochs < 0:
            raise ValueError(f"stage {self.name!r} has a negative epoch count ({self.epochs})")


def method_keys(method: str) -> tuple[str, ...]:
    """Every batch key some stage of ``method`` reads: what a dataset must hold to train it fully.

    An ``snn`` trained with its image stages at zero epochs still needs images to be of any use
    (its perception would be untrained), so this is what the dataset is checked against.
    """
    return get_method(method).keys()


def stage_keys(method: str, stage: str, model=None) -> tuple[str, ...]:
    """The batch keys for ``stage`` of ``method``: the model's own answer if it has one, else its spec's."""
    fn = getattr(model, "batch_keys", None)
    if callable(fn):
        return tuple(fn(stage))
    return get_method(method).stage(stage).keys


def stage_epochs(train: TrainConfig, fields: tuple[str, ...]) -> int:
    """The epoch count of a stage: the first of its ``TrainConfig`` fields that is set."""
    for name in fields:
        value = getattr(train, name)
        if value is not None:
            return int(value)
    raise ValueError(f"none of the epoch fields {', '.join(fields)} is set")


def plan_stages(
    method: str, train: TrainConfig, *, modular: bool = True, grid_n: int = 64, model=None
) -> list[Stage]:
    """The stages that train ``method``, in order; stages with zero epochs are left out.

    >>> [s.name for s in plan_stages("snn", TrainConfig())]
    ['perception', 'policy', 'joint']
    """
    spec = get_method(method)
    if not spec.learned:
        raise ValueError(f"cannot train method {method!r}; trainable: {', '.join(learned_methods())}")
    if grid_n not in GRID_SIZES:
        raise ValueError(f"grid size must be one of {GRID_SIZES}, got {grid_n}")
    if grid_n not in spec.grid_sizes:
        raise ValueError(f"--grid {grid_n} is the grid-size ablation of "
                         f"{', '.join(m for m in learned_methods() if grid_n in get_method(m).grid_sizes)}; "
                         f"{method!r} has no voxel grid")
    stages = spec.stages
    if not modular:
        if spec.unmodular_stages is None:
            raise ValueError(f"--no-modular is the ablation of "
                             f"{', '.join(m for m in learned_methods() if get_method(m).unmodular_stages)} "
                             f"(joint stage only); {method!r} has one recipe")
        stages = tuple(s for s in stages if s.name in spec.unmodular_stages)
    plan = [(s.name, stage_epochs(train, s.epochs)) for s in stages]
    return [Stage(name=n, epochs=e, keys=stage_keys(method, n, model), grid_n=grid_n) for n, e in plan if e > 0]
