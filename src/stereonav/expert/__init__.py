"""The privileged expert (A* on the global map + a path-following controller) and a kinematic rollout on a map."""

from stereonav.expert.agent import ExpertAgent, ExpertConfig
from stereonav.expert.rollout import rollout_on_map

__all__ = ["ExpertAgent", "ExpertConfig", "rollout_on_map"]
