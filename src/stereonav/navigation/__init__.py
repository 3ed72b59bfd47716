"""2-D navigation on the scene's top-down occupancy map: inflation, A* geodesics, paths."""

from stereonav.navigation.geodesic import (
    NoPathError,
    distance_field,
    geodesic_distance,
    inflate,
    line_of_sight,
    plan_path,
    sample_free_point,
)
from stereonav.navigation.occupancy import OccupancyMap

__all__ = [
    "NoPathError",
    "OccupancyMap",
    "distance_field",
    "geodesic_distance",
    "inflate",
    "line_of_sight",
    "plan_path",
    "sample_free_point",
]
