"""Episode sampling and the fixed, versioned evaluation episodes shipped with the package.

Sampling (Habitat-style): start and goal uniformly on free floor (with clearance), geodesic
distance in [2, 10] m, reachable; episodes whose geodesic/Euclidean ratio is below 1.1 are
rejected with probability ``easy_reject`` so that the set is not dominated by straight lines
(Habitat's PointNav generator does the same). The start heading is uniform.

The fixed evaluation episodes live in ``stereonav/assets/episodes/<VERSION>/<scene>.json``;
``scripts/make_episodes.py`` regenerates them deterministically.
"""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path

import numpy as np

from stereonav.atomic import write_json
from stereonav.envs.episode import Episode
from stereonav.errors import StereoNavError
from stereonav.geometry.robot import ROBOT_RADIUS

EPISODES_VERSION = "v1"
MIN_GEODESIC = 2.0
MAX_GEODESIC = 10.0
EASY_RATIO = 1.1
START_CLEARANCE = 0.12  # extra free space around start and goal, metres


def _seed_from_name(name: str) -> int:
    import zlib

    return zlib.crc32(name.encode())


def sample_episode(
    scene: str,
    occ,
    rng: np.random.Generator,
    episode_id: str,
    min_geodesic: float = MIN_GEODESIC,
    max_geodesic: float = MAX_GEODESIC,
    easy_reject: float = 0.5,
    max_tries: int = 2000,
) -> Episode:
    """One reachable episode on ``occ`` (OccupancyMap), drawn with ``rng``."""
    from stereonav.navigation.geodesic import geodesic_distance, sample_free_point

    for _ in range(max_tries):
        start = sample_free_point(occ, rng, robot_radius=ROBOT_RADIUS, clearance=START_CLEARANCE)
        goal = sample_free_point(occ, rng, robot_radius=ROBOT_RADIUS, clearance=START_CLEARANCE)
        euclid = float(np.hypot(*(goal - start)))
        if euclid < 0.5 * min_geodesic or euclid > max_geodesic:
            continue
        geo = geodesic_distance(occ, start, goal, robot_radius=ROBOT_RADIUS)
        if not (min_geodesic <= geo <= max_geodesic):
            continue
        if geo / euclid < EASY_RATIO and rng.random() < easy_reject:
            continue
        yaw = float(rng.uniform(-math.pi, math.pi))
        return Episode(
            scene=scene,
            episode_id=episode_id,
            start=(round(float(start[0]), 4), round(float(start[1]), 4), round(yaw, 4)),
            goal=(round(float(goal[0]), 4), round(float(goal[1]), 4)),
            geodesic_distance=round(geo, 4),
            light_seed=int(rng.integers(0, 2**31 - 1)),
        )
    raise StereoNavError(f"could not sample a reachable episode in scene {scene!r} after {max_tries} tries")


def generate_episodes(scene: str, occ, n: int, seed: int | None = None, stream: str = "eval") -> list[Episode]:
    """``n`` episodes for ``scene``, deterministic from (scene, stream, seed).

    ``stream`` separates evaluation episodes from demonstration episodes so they never share draws.
    """
    base = _seed_from_name(f"{stream}:{scene}") if seed is None else seed
    rng = np.random.default_rng(base)
    return [sample_episode(scene, occ, rng, episode_id=f"{i:03d}") for i in range(n)]


def _episodes_dir():
    return resources.files("stereonav") / "assets" / "episodes" / EPISODES_VERSION


def load_episodes(scene: str) -> list[Episode]:
    """The shipped fixed evaluation episodes of a named scene."""
    path = _episodes_dir() / f"{scene}.json"
    if not path.is_file():
        raise StereoNavError(
            f"no fixed episodes for scene {scene!r} (looked for {path}); procedural scenes are sampled with "
            "generate_episodes()"
        )
    data = json.loads(path.read_text())
    if data.get("version") != EPISODES_VERSION:
        raise StereoNavError(f"{path}: episodes version {data.get('version')!r}, expected {EPISODES_VERSION!r}")
    return [Episode.from_dict(e) for e in data["episodes"]]


def episodes_for_scene(scene: str, n: int | None = None, world=None) -> list[Episode]:
    """Fixed episodes for a named scene; sampled deterministically from the name for a procedural one."""
    if scene.startswith("procedural:"):
        eps = _sampled_episodes(scene, n or 10, world, stream="eval")
    else:
        eps = load_episodes(scene)
    return eps if n is None else eps[:n]


VALIDATION_STREAM = "val"
"""Seed stream of validation episodes: disjoint draws from the fixed test episodes (``eval``) and the
demonstrations (``demo``)."""
VALIDATION_PROCEDURAL = tuple(f"procedural:{style}:{seed}" for style, seed in
                              (("apartment", 9100), ("apartment", 9101), ("office", 9110), ("office", 9111),
                               ("cafe", 9120), ("cafe", 9121)))
"""Procedural validation scenes, two of every style (offices and cafés included); their layouts
come from seeds no named scene uses, their textures and meshes from every pool."""
VALIDATION_NOVEL_LOOK = tuple(f"{name}:novel" for name in VALIDATION_PROCEDURAL)
"""The same six layouts built with the novel asset pool only: the look of the novel test scenes
(their textures and meshes), of which the mixed-pool scenes above hold only a part. A learned
perception's failure in new scenes comes with that look (docs/models.md, "New layouts, or a new look?")."""
VALIDATION_NOVEL_LOOK_2 = tuple(f"procedural:{style}:{seed}:novel" for style, seed in
                                (("apartment", 9200), ("apartment", 9201), ("office", 9210), ("office", 9211),
                                 ("cafe", 9220), ("cafe", 9221)))
"""A second novel-look pool, on six other layouts (seeds no other scene uses): where a recipe
picked on :data:`VALIDATION_NOVEL_LOOK` is checked before the test episodes, so that a gain found on
those six layouts is not taken for a gain in the look."""
VALIDATION_SCENE_SETS = ("val", "val-novel-look", "val-novel-look-2")
"""Names ``stereonav eval --scenes`` takes for the validation scenes (with ``--episode-set val``)."""
EPISODE_SETS = ("test", "val")
"""``test``: the 130 fixed episodes (final numbers only); ``val``: validation episodes, for choosing
recipes and checkpoints (docs/policy.md)."""


def validation_scenes(scene_set: str = "val") -> list[str]:
    """The scenes of a validation set: ``val``, the 5 seen scenes and :data:`VALIDATION_PROCEDURAL`;
    ``val-novel-look``, :data:`VALIDATION_NOVEL_LOOK`; ``val-novel-look-2``, :data:`VALIDATION_NOVEL_LOOK_2`."""
    from stereonav.sim.scenes import scenes_for_split

    if scene_set == "val":
        return scenes_for_split("seen") + list(VALIDATION_PROCEDURAL)
    if scene_set == "val-novel-look":
        return list(VALIDATION_NOVEL_LOOK)
    if scene_set == "val-novel-look-2":
        return list(VALIDATION_NOVEL_LOOK_2)
    raise ValueError(f"unknown validation scene set {scene_set!r}; known: {', '.join(VALIDATION_SCENE_SETS)}")


def validation_episodes_for_scene(scene: str, n: int, world=None) -> list[Episode]:
    """``n`` validation episodes of ``scene``, sampled from the ``val`` stream (never the test episodes)."""
    return _sampled_episodes(scene, n, world, stream=VALIDATION_STREAM)


def _sampled_episodes(scene: str, n: int, world, stream: str) -> list[Episode]:
    """``n`` episodes of ``scene`` drawn from ``stream`` on its map (``world`` loads it; one is made if None)."""
    if world is None:
        from stereonav.sim.world import World

        world = World()
    world.load(scene)
    return generate_episodes(scene, world.occupancy_map(), n, stream=stream)


def save_episodes(path: Path, scene: str, episodes: list[Episode]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {"version": EPISODES_VERSION, "scene": scene, "episodes": [e.to_dict() for e in episodes]}
    write_json(path, payload)
