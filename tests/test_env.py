"""The PointNav Gymnasium environment on a real scene at a small resolution."""

import math

import gymnasium as gym
import numpy as np
import pytest

import stereonav.envs  # noqa: F401  (registers the env id)
from stereonav import constants as K
from stereonav.envs import ENV_ID, Episode, PointNavEnv

RES = (64, 48)
SCENE = "apartment_0"


@pytest.fixture(scope="module")
def env():
    e = PointNavEnv(scene=SCENE, resolution=RES, with_depth=True, with_voxels=True)
    yield e
    e.close()


def _free_episode(env, goal_offset=(3.0, 0.0), yaw=0.0):
    from stereonav.navigation.geodesic import geodesic_distance, sample_free_point

    occ = env.occupancy_map
    rng = np.random.default_rng(1)
    for _ in range(500):
        s = sample_free_point(occ, rng, robot_radius=0.18, clearance=0.3)
        g = s + np.asarray(goal_offset)
        if occ.is_free(g):
            geo = geodesic_distance(occ, s, g)
            if math.isfinite(geo):
                return Episode(SCENE, "t", (float(s[0]), float(s[1]), yaw), (float(g[0]), float(g[1])), geo, 3)
    pytest.skip("no free pair found")


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    e = gym.make(ENV_ID, scene=SCENE, resolution=RES, with_voxels=True, max_steps=20)
    check_env(e.unwrapped, skip_render_check=True)
    e.close()


def test_observation_layout(env):
    obs, info = env.reset(seed=3)
    assert obs[K.LEFT].shape == (48, 64, 3) and obs[K.LEFT].dtype == np.uint8
    assert obs[K.RIGHT].shape == (48, 64, 3)
    assert obs[K.DEPTH].shape == (48, 64) and obs[K.DEPTH].dtype == np.float32
    assert obs[K.VOXELS].shape == (64, 64, 64)
    d, c, s = obs[K.GOAL]
    assert d == pytest.approx(info["distance_to_goal"], rel=1e-5)
    assert c * c + s * s == pytest.approx(1.0, abs=1e-5)
    assert info["geodesic_distance_to_goal"] >= info["distance_to_goal"] - 1e-6
    assert env.observation_space.contains(obs)


def test_fixed_episode_replays_identically(env):
    ep = _free_episode(env)
    o1, i1 = env.reset(options={"episode": ep})
    a = np.array([0.3, 0.2], np.float32)
    o1b = env.step(a)[0]
    o2, i2 = env.reset(options={"episode": ep.to_dict()})
    o2b = env.step(a)[0]
    np.testing.assert_array_equal(o1[K.LEFT], o2[K.LEFT])
    np.testing.assert_array_equal(o1b[K.RIGHT], o2b[K.RIGHT])
    np.testing.assert_allclose(i1["pose"], ep.start)


def test_bad_actions(env):
    env.reset(options={"episode": _free_episode(env)})
    with pytest.raises(ValueError, match="finite"):
        env.step([np.nan, 0.0])
    with pytest.raises(ValueError, match="finite"):
        env.step([0.1, np.inf])
    # out of range: clipped to v = 0.5 m/s → 0.1 m in one 0.2 s step, ω = 1 rad/s
    p0 = env.pose
    _, _, _, _, info = env.step([10.0, 5.0])
    moved = math.hypot(*(info["pose"][:2] - p0[:2]))
    assert moved <= 0.1 + 1e-9
    assert abs(info["pose"][2] - p0[2]) == pytest.approx(0.2, abs=1e-9)


def test_collision_is_refused_and_ends_the_episode(env):
    # drive straight at the nearest obstacle until the step is refused
    occ = env.occupancy_map
    ep = _free_episode(env)
    rc = occ.world_to_cell(np.asarray(ep.start[:2]))
    blocked = np.argwhere(occ.grid)
    nearest = blocked[np.argmin(np.hypot(*(blocked - rc).T))]
    target = occ.cell_to_world(nearest)
    yaw = math.atan2(target[1] - ep.start[1], target[0] - ep.start[0])
    ep = Episode(SCENE, "c", (ep.start[0], ep.start[1], yaw), (ep.start[0] - 50, ep.start[1]), 99.0, 0)
    env.reset(options={"episode": ep})
    for _ in range(100):
        before = env.pose
        _, _, term, trunc, info = env.step([0.5, 0.0])
        if info["collided"]:
            np.testing.assert_allclose(info["pose"], before)  # the step was refused
            assert term and info["collisions"] == 1 and not info["success"]
            assert info["spl"] == 0.0 and info["navigation_error"] > 0
            return
    pytest.fail("never collided while driving at the nearest wall")


def test_success_and_spl(env):
    ep = _free_episode(env, goal_offset=(0.5, 0.0), yaw=0.0)
    env.reset(options={"episode": ep})
    for _ in range(10):
        _, _, term, trunc, info = env.step([0.5, 0.0])
        if term:
            break
    assert info["success"] and term and not trunc
    assert info["navigation_error"] == 0.0
    assert 0.0 < info["spl"] <= 1.0
    assert info["path_length"] == pytest.approx(0.2, abs=1e-6)  # two 0.1 m steps reach 0.3 m < 0.36 m


def test_truncation_at_step_limit():
    e = PointNavEnv(scene=SCENE, resolution=RES, max_steps=3)
    e.reset(seed=0)
    outs = [e.step([0.0, 0.5]) for _ in range(3)]
    assert [o[3] for o in outs] == [False, False, True]
    assert "spl" in outs[-1][4]
    e.close()


def test_unknown_scene_lists_names():
    from stereonav.errors import UnknownSceneError

    with pytest.raises(UnknownSceneError, match=SCENE):
        PointNavEnv(scene="no_such_scene")
