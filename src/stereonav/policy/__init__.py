"""Learned navigation models: every method's network, checkpoints and the agent that runs them.

Public API::

    from stereonav.policy import build_model
    model = build_model("snn", camera=CameraSpec(336, 188))   # or a config dict / dataclass
    loss, logs = model(batch)                                  # training, per config.stage
    actions = model.predict_action(batch)                      # (B, 2) inference

    from stereonav.policy.checkpoint import save_checkpoint, load_checkpoint
    from stereonav.policy.agent import LearnedAgent

Methods: those of :func:`stereonav.methods.learned_methods` (one sub-package each).
"""

from stereonav.methods import learned_methods
from stereonav.policy.factory import build_model, config_class, make_config

__all__ = ["build_model", "config_class", "learned_methods", "make_config"]
