"""``build_model(method, config)``: one entry point for every method's network."""

from __future__ import annotations

from typing import Any

from torch import nn

from stereonav.methods import get_method, learned_methods, resolve


def _check(method: str):
    spec = get_method(method)
    if not spec.learned:
        raise ValueError(f"method {method!r} has no network; choose one of {', '.join(learned_methods())}")
    return spec


def config_class(method: str):
    return resolve(_check(method).config)


def model_class(method: str):
    return resolve(_check(method).model)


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
    """The network of ``method`` (any of :func:`stereonav.methods.learned_methods`).

    ``config``: None, a dict or the method's config dataclass; ``overrides`` replace fields
    (e.g. ``camera=CameraSpec(672, 376)``, ``policy_grid=16``, ``stage="perception"``).
    ``pretrained=False`` skips loading external weights (ImageNet, Depth Anything) — checkpoints
    bring their own.
    """
    cfg = make_config(method, config, **overrides)
    cls = model_class(method)
    if get_method(method).pretrained:
        return cls(cfg, pretrained=pretrained)
    return cls(cfg)
