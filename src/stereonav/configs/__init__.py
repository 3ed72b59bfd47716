"""Typed configuration presets (``smoke`` / ``cpu`` / ``paper``); see docs/training.md for what each sizes."""

from stereonav.configs.presets import (
    PRESET_NAMES,
    DataConfig,
    EvalConfig,
    ModelConfig,
    Preset,
    TrainConfig,
    from_dict,
    get_preset,
    to_dict,
)

__all__ = [
    "PRESET_NAMES",
    "DataConfig",
    "EvalConfig",
    "ModelConfig",
    "Preset",
    "TrainConfig",
    "from_dict",
    "get_preset",
    "to_dict",
]
