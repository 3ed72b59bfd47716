"""Policy recipes: how the shared policy module is built and trained, by name (docs/policy.md).

A recipe is applied on top of a preset (``stereonav train --recipe NAME``): its ``model`` fields go
into the method's model config (the command line's ``--model-option`` wins), and for the methods
whose policy trains on ground-truth grids alone (``gt-grid``) its ``grid_train`` fields replace the
preset's optimisation settings (the command line's flags win). Image methods keep their preset's
optimisation: a batch of 128 stereo pairs does not fit this machine's memory for SNN.

* ``paper`` — the paper's policy: memoryless, MSE regression of (v, ω), BatchNorm, the preset's
  optimisation (the ``cpu`` preset: batch 8, every 10th frame, 20 epochs, lr 1e-3 constant).
* ``ours`` — what the lever study measured to work (docs/policy.md): LayerNorm instead of
  BatchNorm, a classification head over joint (v, ω) bins, waypoint guidance for every method
  with voxels to map (the policy also reads a waypoint on the planner's A* path over its
  odometry-fused map: :mod:`stereonav.expert.guidance`), and for training on ground-truth grids
  (``gt-grid``, and SNN's policy stage) batches of 128 over every frame with a cosine schedule
  and weight decay.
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
    guide_model: dict = field(default_factory=dict)
    """Model config fields for the methods with voxels to map (``MethodSpec.guide``: ``gt-grid``,
    ``sgbm``, ``snn``, and the depth baselines, from their predicted depth), e.g. ``guidance``."""
    grid_train: dict = field(default_factory=dict)
    """TrainConfig fields for training on ground-truth grids alone, per preset name (the ``smoke``
    preset, sized for tests, keeps its own): the whole run of :func:`grid_methods`, and the
    stages of other methods that read ground-truth grids alone (SNN's ``policy`` stage, through
    ``TrainConfig.stage_overrides``; its epoch fields apply as they are)."""


RECIPES: dict[str, PolicyRecipe] = {
    "paper": PolicyRecipe("paper", "the paper's policy: memoryless, MSE regression, BatchNorm, the preset's optimisation"),
    "ours": PolicyRecipe(
        "ours",
        "LayerNorm, joint (v, ω) classification; on ground-truth grids waypoint guidance and batch 128 over "
        "every frame, cosine lr, weight decay 1e-4, 8 epochs",
        model={"norm": "layer", "head": "classification"},
        guide_model={"guidance": "waypoint"},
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


def grid_stages(method: str) -> tuple[str, ...]:
    """The stages of ``method`` that read ground-truth grids and no images (SNN's ``policy``)."""
    from stereonav.constants import DEPTH, LEFT, RIGHT, VOXELS
    from stereonav.methods import get_method

    images = {LEFT, RIGHT, DEPTH}
    return tuple(s.name for s in get_method(method).stages if VOXELS in s.keys and not images & set(s.keys))


def apply_recipe(preset, method: str, recipe: str | PolicyRecipe, train_overrides: dict | None = None,
                 model_overrides: dict | None = None):
    """``preset`` with ``recipe`` applied for ``method``; the explicit overrides win over the recipe.

    The explicit ``train_overrides`` (the command line's flags) win over the recipe's stage
    settings too: ``--batch-size 8`` is the batch of every stage.
    """
    from stereonav.configs.presets import STAGE_FIELDS
    from stereonav.methods import get_method

    recipe = get_recipe(recipe) if isinstance(recipe, str) else recipe
    grid = method in grid_methods()
    guided = get_method(method).guide is not None
    options = {**recipe.model, **(recipe.guide_model if guided else {}), **preset.model.options,
               **(model_overrides or {})}
    grid_train = recipe.grid_train.get(preset.name, {})
    explicit = train_overrides or {}
    if grid:
        train = {**grid_train, **explicit}
    elif names := grid_stages(method) if grid_train else ():
        # the grid settings for those stages only, under the preset's own stage settings and the flags
        stage_fields = {k: v for k, v in grid_train.items() if k in STAGE_FIELDS and k not in explicit}
        own = preset.train.stage_overrides
        stages = {**own, **{name: {**stage_fields, **own.get(name, {})} for name in names}}
        epochs = {k: v for k, v in grid_train.items() if k.endswith("_epochs")}
        train = {**epochs, "stage_overrides": stages, **explicit}
    else:
        train = dict(explicit)
    return preset.replace(train=train, model=dict(options=options), recipe=recipe.name)
