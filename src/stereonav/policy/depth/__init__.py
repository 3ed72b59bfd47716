"""Depth baselines: a depth network (monocular or stereo) → depth image → ResNet-18 → the shared policy."""
