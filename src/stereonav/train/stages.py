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
from stereonav.constants import ACTION, DEPTH, GOAL, LEFT, RIGHT, VOXELS

STAGE_NAMES = ("perception", "policy", "joint", "depth")
GRID_SIZES = (64, 16, 4)
TRAINABLE_METHODS = ("snn", "gt-grid", "resnet", "mono-depth", "stereo-depth", "sgbm")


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


# The batch keys each (method, stage) needs. A model may override these by defining
# ``batch_keys(stage) -> tuple[str, ...]`` (see :func:`stage_keys`).
_KEYS: dict[tuple[str, str], tuple[str, ...]] = {
    ("snn", "perception"): (LEFT, RIGHT, VOXELS),
    ("snn", "policy"): (VOXELS, GOAL, ACTION),  # ground-truth grids stand in for the perception's
    ("snn", "joint"): (LEFT, RIGHT, VOXELS, GOAL, ACTION),
    ("gt-grid", "policy"): (VOXELS, GOAL, ACTION),
    ("resnet", "policy"): (LEFT, GOAL, ACTION),
    ("mono-depth", "depth"): (LEFT, DEPTH),
    ("mono-depth", "policy"): (LEFT, GOAL, ACTION),
    ("stereo-depth", "depth"): (LEFT, RIGHT, DEPTH),
    ("stereo-depth", "policy"): (LEFT, RIGHT, GOAL, ACTION),
    ("sgbm", "policy"): (LEFT, RIGHT, GOAL, ACTION),
}


def method_keys(method: str) -> tuple[str, ...]:
    """Every batch key some stage of ``method`` reads: what a dataset must hold to train it fully.

    An ``snn`` trained with its image stages at zero epochs still needs images to be of any use
    (its perception would be untrained), so this is what the dataset is checked against.
    """
    keys = [k for (m, _), ks in _KEYS.items() if m == method for k in ks]
    return tuple(dict.fromkeys(keys))


def stage_keys(method: str, stage: str, model=None) -> tuple[str, ...]:
    """The batch keys for ``stage`` of ``method``: the model's own answer if it has one, else the table."""
    fn = getattr(model, "batch_keys", None)
    if callable(fn):
        return tuple(fn(stage))
    try:
        return _KEYS[(method, stage)]
    except KeyError:
        raise ValueError(f"method {method!r} has no stage {stage!r}") from None


def plan_stages(
    method: str, train: TrainConfig, *, modular: bool = True, grid_n: int = 64, model=None
) -> list[Stage]:
    """The stages that train ``method``, in order; stages with zero epochs are left out.

    >>> [s.name for s in plan_stages("snn", TrainConfig())]
    ['perception', 'policy', 'joint']
    """
    if method not in TRAINABLE_METHODS:
        raise ValueError(f"cannot train method {method!r}; trainable: {', '.join(TRAINABLE_METHODS)}")
    if grid_n not in GRID_SIZES:
        raise ValueError(f"grid size must be one of {GRID_SIZES}, got {grid_n}")
    if grid_n != 64 and method not in ("snn", "gt-grid"):
        raise ValueError(f"--grid {grid_n} is the grid-size ablation of snn / gt-grid; {method!r} has no voxel grid")
    if not modular and method != "snn":
        raise ValueError("--no-modular is the SNN ablation (joint stage only); other methods have one recipe")

    if method == "snn":
        names = (
            [("perception", train.perception_epochs), ("policy", train.policy_epochs), ("joint", train.joint_epochs)]
            if modular
            else [("joint", train.joint_epochs)]
        )
    elif method in ("mono-depth", "stereo-depth"):
        depth_epochs = train.depth_epochs
        if method == "stereo-depth" and train.stereo_depth_epochs is not None:
            depth_epochs = train.stereo_depth_epochs
        names = [("depth", depth_epochs), ("policy", train.policy_epochs)]
    else:
        names = [("policy", train.policy_epochs)]

    return [
        Stage(name=n, epochs=e, keys=stage_keys(method, n, model), grid_n=grid_n) for n, e in names if e > 0
    ]
