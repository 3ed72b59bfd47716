"""``build_model(method, config)``: one entry point for every method's network."""

from __future__ import annotations

import importlib
from typing import Any

from torch import nn

# method -> (module, config class, model class)
_REGISTRY: dict[str, tuple[str, str, str]] = {
    "snn": ("stereonav.policy.snn", "SNNConfig", "SNNModel"),
    "gt-grid": ("stereonav.policy.gt_grid", "GTGridConfig", "GTGridModel"),
    "resnet": ("stereonav.policy.resnet", "ResNetConfig", "ResNetModel"),
    "mono-depth": ("stereonav.policy.depth", "MonoDepthConfig", "MonoDepthModel"),
    "stereo-depth": ("stereonav.policy.depth", "StereoDepthConfig", "StereoDepthModel"),
    "sgbm": ("stereonav.policy.sgbm", "SGBMConfig", "SGBMModel"),
}
LEARNED_METHODS = tuple(_REGISTRY)


def _check(method: str) -> tuple[str, str, str]:
    if method not in _REGISTRY:
        raise ValueError(f"unknown method {method!r}; choose one of {', '.join(_REGISTRY)}")
    return _REGISTRY[method]


def config_class(method: str):
    package, cfg, _ = _check(method)
    return getattr(importlib.import_module(f"{package}.configuration"), cfg)


def model_class(method: str):
    package, _, model = _check(method)
    return getattr(importlib.import_module(f"{package}.modeling"), model)


def make_config(method: str, config: Any = None, **overrides):
    """A method's config from None (defaults), a plain dict (e.g. from a checkpoint) or the dataclass."""
    cls = config_class(method)
    if config is None:
        config = cls(**overrides)
    elif isinstance(config, dict):
        config = cls.from_dict({**config, **overrides})
    elif isinstance(config, cls):
        if overrides:
            config = cls.from_dict({**config.to_dict(), **overrides})
    else:
        raise TypeError(f"config for {method!r} must be None, a dict or a {cls.__name__}, got {type(config).__name__}")
    return config


def build_model(method: str, config: Any = None, pretrained: bool = True, **overrides) -> nn.Module:
    """The network of ``method`` (snn, gt-grid, resnet, mono-depth, stereo-depth, sgbm).

    ``config``: None, a dict or the method's config dataclass; ``overrides`` replace fields
    (e.g. ``camera=CameraSpec(672, 376)``, ``policy_grid=16``, ``stage="perception"``).
    ``pretrained=False`` skips loading external weights (ImageNet, Depth Anything) — checkpoints
    bring their own.
    """
    cfg = make_config(method, config, **overrides)
    cls = model_class(method)
    if method in ("resnet", "mono-depth", "stereo-depth"):
        return cls(cfg, pretrained=pretrained)
    return cls(cfg)
