"""The shipped, versioned evaluation episodes."""

import math

import numpy as np
import pytest

from stereonav.envs.episodes import EPISODES_VERSION, generate_episodes, load_episodes
from stereonav.navigation import OccupancyMap
from stereonav.navigation.geodesic import geodesic_distance
from stereonav.sim.scenes import SCENE_NAMES, get_scene


@pytest.fixture(scope="module")
def all_episodes():
    return {s: load_episodes(s) for s in SCENE_NAMES}


def test_ten_reachable_episodes_per_scene(all_episodes):
    assert len(all_episodes) == 13
    for scene, eps in all_episodes.items():
        assert len(eps) == 10
        assert len({e.episode_id for e in eps}) == 10
        occ = OccupancyMap(*get_scene(scene).occupancy(0.05))
        for e in eps:
            assert e.scene == scene
            assert 2.0 <= e.geodesic_distance <= 10.0
            # stored geodesic is what the shared function computes now (the files are not stale)
            assert geodesic_distance(occ, e.start[:2], e.goal) == pytest.approx(e.geodesic_distance, abs=0.05)


def test_episodes_need_planning(all_episodes):
    ratios = [
        e.geodesic_distance / math.hypot(e.goal[0] - e.start[0], e.goal[1] - e.start[1])
        for eps in all_episodes.values()
        for e in eps
    ]
    assert np.mean(np.array(ratios) >= 1.2) >= 0.30


def test_generation_is_deterministic_and_streams_differ():
    occ = OccupancyMap(*get_scene("apartment_3").occupancy(0.05))
    a = generate_episodes("apartment_3", occ, 3)
    b = generate_episodes("apartment_3", occ, 3)
    c = generate_episodes("apartment_3", occ, 3, stream="demo")
    assert a == b
    assert a[0].start != c[0].start


def test_unknown_scene_has_no_episodes():
    from stereonav.errors import StereoNavError

    with pytest.raises(StereoNavError, match="no fixed episodes"):
        load_episodes("procedural:office:5")
    assert EPISODES_VERSION == "v1"
