"""StereoVoxelNet: stereo → occupancy voxels through a sparse, grid-aligned cost volume."""
