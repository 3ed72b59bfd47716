"""The one interface every method implements, learned or privileged.

The evaluation loop and the collector drive any agent the same way::

    agent.reset(info)            # info from env.reset(); privileged agents also get "occupancy_map"
    action = agent.act(obs, info)  # (v, ω) float32, called once per control step

A learned agent must use only ``obs`` (stereo images and the goal; the paper's setting);
``info`` carries privileged ground truth (``pose``, ``goal_xy``, the map) for the expert.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Agent(Protocol):
    privileged: bool
    """If True the caller adds the scene's global ``OccupancyMap`` as ``info["occupancy_map"]`` at reset."""

    def reset(self, info: dict[str, Any]) -> None: ...

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray: ...
