"""StereoNavNet (SNN): StereoVoxelNet perception + the shared policy module."""
