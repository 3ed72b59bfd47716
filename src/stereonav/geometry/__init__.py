"""Pure geometry: camera model, voxel grid, frames. No simulator, no torch."""

from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.frames import goal_in_robot_frame, wrap_angle
from stereonav.geometry.grid import GridSpec, depth_to_points, pool_grid, voxelize_depth, voxelize_points

__all__ = [
    "CameraSpec",
    "GridSpec",
    "depth_to_points",
    "goal_in_robot_frame",
    "pool_grid",
    "voxelize_depth",
    "voxelize_points",
    "wrap_angle",
]
