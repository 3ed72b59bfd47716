"""GT Grid: ground-truth voxels → the SNN obstacle encoder → the policy (the paper's upper bound)."""
