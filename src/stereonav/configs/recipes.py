"""Policy recipes: how the shared policy module is built and trained, by name (docs/policy.md).

A recipe is applied on top of a preset (``stereonav train --recipe NAME``): its ``model`` fields go
into the method's model config (the command line's ``--model-option`` wins), and for the methods
whose policy trains on ground-truth grids alone (``gt-grid``) its ``grid_train`` fields replace the
preset's optimisation settings (the command line's flags win). Image methods keep their preset's
optimisation: a batch of 128 stereo pairs does not fit this machine's memory for SNN.

* ``paper`` — the paper's policy: memoryless, MSE regression of (v, ω), BatchNorm, the preset's
  optimisation (the ``cpu`` preset: batch 8, every 10th frame, 20 epochs, lr 1e-3 constant).
* ``ours`` — what the lever study measured to work (docs/policy.md): LayerNorm instead of
  BatchNorm, a classification head over joint (v, ω) bins, and on ground-truth grids waypoint
  guidance (the policy also reads a waypoint on the planner's A* path over its odometry-fused
  map: :mod:`stereonav.expert.guidance`) and batches of 128 over every frame with a cosine
  schedule and weight decay.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from stereonav.methods import method_names


def grid_methods() -> tuple[str, ...]:
    """Methods whose policy reads ground-truth grids at training and inference (no images)."""
    return method_names(lambda m: m.ground_truth_grid)


@dataclass(frozen=True)
class PolicyRecipe:
    name: str
    description: str
    model: dict = field(default_factory=dict)
    """Model config fields for every method (``head``, ``norm``, ...)."""
    grid_model: dict = field(default_factory=dict)
    """Model config fields for :func:`grid_methods` only (e.g. ``memory``, which fuses ground-truth grids)."""
    grid_train: dict = field(default_factory=dict)
    """TrainConfig fields for :func:`grid_methods` only, per preset name (the ``smoke`` preset, sized for
    tests, keeps its own)."""


RECIPES: dict[str, PolicyRecipe] = {
    "paper": PolicyRecipe("paper", "the paper's policy: memoryless, MSE regression, BatchNorm, the preset's optimisation"),
    "ours": PolicyRecipe(
        "ours",
        "LayerNorm, joint (v, ω) classification; on ground-truth grids waypoint guidance and batch 128 over "
        "every frame, cosine lr, weight decay 1e-4, 8 epochs",
        model={"norm": "layer", "head": "classification"},
        grid_model={"guidance": "waypoint"},
        grid_train={preset: {"batch_size": 128, "frame_stride": 1, "lr_schedule": "cosine", "weight_decay": 1e-4,
                             "policy_epochs": 8, "amp": False} for preset in ("cpu", "paper")},
    ),
}
RECIPE_NAMES = tuple(RECIPES)
DEFAULT_RECIPE = "ours"


def get_recipe(name: str) -> PolicyRecipe:
    try:
        return RECIPES[name]
    except KeyError:
        raise ValueError(f"unknown policy recipe {name!r}; choose one of {', '.join(RECIPES)}") from None


def apply_recipe(preset, method: str, recipe: str | PolicyRecipe, train_overrides: dict | None = None,
                 model_overrides: dict | None = None):
    """``preset`` with ``recipe`` applied for ``method``; the explicit overrides win over the recipe."""
    recipe = get_recipe(recipe) if isinstance(recipe, str) else recipe
    grid = method in grid_methods()
    options = {**recipe.model, **(recipe.grid_model if grid else {}), **preset.model.options, **(model_overrides or {})}
    train = {**(recipe.grid_train.get(preset.name, {}) if grid else {}), **(train_overrides or {})}
    return preset.replace(train=train, model=dict(options=options), recipe=recipe.name)
