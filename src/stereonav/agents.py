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

from stereonav.geometry.camera import CameraSpec


@runtime_checkable
class Agent(Protocol):
    privileged: bool
    """If True the caller adds the scene's global ``OccupancyMap`` as ``info["occupancy_map"]`` at reset."""

    # read-only: an attribute or a property satisfies them
    @property
    def needs(self) -> tuple[str, ...]:
        """Observations the environment must render besides the stereo pair and the goal (``VOXELS``, ``DEPTH``)."""
        ...

    @property
    def camera(self) -> CameraSpec | None:
        """The camera it was built for; None for an agent that reads no images (the expert)."""
        ...

    def reset(self, info: dict[str, Any]) -> None: ...

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray: ...
