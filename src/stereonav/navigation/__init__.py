"""2-D navigation on the scene's top-down occupancy map: inflation, A* geodesics, paths."""

from stereonav.navigation.occupancy import OccupancyMap

__all__ = ["OccupancyMap"]
