"""SGBM baseline: OpenCV StereoSGBM → depth → voxels → the SNN obstacle encoder → the policy."""
