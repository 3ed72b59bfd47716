"""stereonav: learned PointNav from a stereo camera with auxiliary occupancy voxels (StereoNavNet)."""

__version__ = "0.1.0"
