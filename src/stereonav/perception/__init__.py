"""Perception front-ends: StereoVoxelNet, MobileStereoNet-3D, monocular depth, ResNet-18, SGBM.

Each learned network lives in its own folder with its config dataclass beside its module
(``<name>/configuration.py``, ``<name>/modeling.py``). Nothing heavy is imported here.
"""
