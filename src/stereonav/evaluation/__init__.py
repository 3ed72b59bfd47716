"""Evaluation: episode runs, per-scene tables and the report (the metrics themselves are the task's, :mod:`stereonav.envs.metrics`).

Kept import-light: submodules that need the simulator or torch are imported where used.
"""

from stereonav.envs.metrics import (
    SUCCESS_DISTANCE,
    aggregate,
    episode_metrics,
    is_success,
    navigation_error,
    spl,
    summarize,
)

__all__ = [
    "SUCCESS_DISTANCE",
    "aggregate",
    "summarize",
    "episode_metrics",
    "is_success",
    "navigation_error",
    "spl",
]
