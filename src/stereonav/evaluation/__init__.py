"""Evaluation: episode runs, per-scene tables and the report (the metrics themselves are the task's, :mod:`stereonav.envs.metrics`).

Kept import-light: submodules that need the simulator or torch are imported where used.
"""

from stereonav.envs.metrics import (
    SUCCESS_DISTANCE,
    aggregate,
    aggregate_by_split,
    episode_metrics,
    is_success,
    navigation_error,
    spl,
)

__all__ = [
    "SUCCESS_DISTANCE",
    "aggregate",
    "aggregate_by_split",
    "episode_metrics",
    "is_success",
    "navigation_error",
    "spl",
]
