"""Monocular depth: a compact U-Net trained on our ground-truth depth, and a Depth Anything V2 adapter."""
