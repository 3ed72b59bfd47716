"""The PointNav Gymnasium environment and its episodes."""

import gymnasium as gym

from stereonav.envs.episode import Episode
from stereonav.envs.pointnav import PointNavEnv

ENV_ID = "stereonav/PointNav-v0"

if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="stereonav.envs.pointnav:PointNavEnv")

__all__ = ["ENV_ID", "Episode", "PointNavEnv"]
