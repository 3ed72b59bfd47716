"""Training: the modular SNN recipe and the baselines' (stages), the loop (trainer), DDP, curves."""

from stereonav.train.stages import GRID_SIZES, STAGE_NAMES, Stage, plan_stages, stage_keys

__all__ = ["GRID_SIZES", "STAGE_NAMES", "Stage", "plan_stages", "stage_keys"]
