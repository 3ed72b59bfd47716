"""A PointNav episode: where the robot starts, where the goal is, how far it is by the shortest path."""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Episode:
    scene: str
    """Scene name (one of the 13, or ``procedural:STYLE:SEED``)."""
    episode_id: str
    """Unique within the scene, e.g. ``"000"``."""
    start: tuple[float, float, float]
    """Start pose (x, y, yaw) in the world frame."""
    goal: tuple[float, float]
    """Goal position (x, y) in the world frame."""
    geodesic_distance: float
    """Shortest collision-free path length from start to goal, metres (A* on the inflated map)."""
    light_seed: int = 0
    """Seed of the episode's randomised lights (same for every method)."""

    def to_dict(self) -> dict:
        d = asdict(self)
        d["start"] = list(self.start)
        d["goal"] = list(self.goal)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Episode:
        return cls(
            scene=str(d["scene"]),
            episode_id=str(d["episode_id"]),
            start=tuple(float(v) for v in d["start"]),  # type: ignore[arg-type]
            goal=tuple(float(v) for v in d["goal"]),  # type: ignore[arg-type]
            geodesic_distance=float(d["geodesic_distance"]),
            light_seed=int(d.get("light_seed", 0)),
        )
