"""Waypoint guidance (stereonav.expert.guidance): the expert's targets in training, the planner's at deployment."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from stereonav import constants as K
from stereonav.datasets import schema as S
from stereonav.datasets.reader import EpisodeReader, episode_files
from stereonav.expert.agent import ExpertAgent, ExpertConfig
from stereonav.expert.guidance import PathGuide, expert_waypoints
from stereonav.geometry.grid import GridSpec
from stereonav.navigation.occupancy import OccupancyMap
from stereonav.navigation.planner_agent import GroundTruthVoxels, PlannerConfig
from stereonav.pipeline.collect import CollectConfig


def _wall_map() -> OccupancyMap:
    """A 6 m × 4 m room, a wall across x = 3 with a door at y ∈ [3, 3.6]."""
    grid = np.zeros((80, 120), dtype=bool)  # 5 cm cells, rows along y
    grid[[0, -1], :] = True
    grid[:, [0, -1]] = True
    grid[:, 60] = True
    grid[60:72, 60] = False  # the door
    return OccupancyMap(grid, (0.0, 0.0), 0.05)


def test_expert_waypoints_replay_the_experts_targets_and_actions():
    occ = _wall_map()
    start, goal = np.array([1.0, 1.0, 0.0]), np.array([5.0, 1.0])
    expert = ExpertAgent(ExpertConfig())
    expert.reset({"occupancy_map": occ, "pose": start, "goal_xy": goal})
    from stereonav.geometry.robot import integrate_unicycle

    pose, poses, targets = start.copy(), [], []
    for _ in range(120):
        poses.append(pose.copy())
        action = expert.act({}, {"pose": pose})
        targets.append(expert.target.copy())
        pose = integrate_unicycle(pose, float(action[0]), float(action[1]), 0.2)
        if np.linalg.norm(pose[:2] - goal) < 0.25:
            break
    assert np.linalg.norm(pose[:2] - goal) < 0.36  # it got through the door
    wp = expert_waypoints(occ, start, goal, poses)
    assert wp.shape == (len(poses), 3) and wp.dtype == np.float32
    from stereonav.geometry.frames import goal_in_robot_frame

    for p, t, w in zip(poses, targets, wp):
        assert np.allclose(w, goal_in_robot_frame(p, t), atol=1e-6)
    assert wp[:, 0].max() <= ExpertConfig().lookahead + 0.05  # lookahead along the path (+ the robot's offset from it)
    assert np.allclose(wp[:, 1] ** 2 + wp[:, 2] ** 2, 1.0, atol=1e-5)
    # at the start the goal is straight ahead, but the waypoint turns left towards the door (y = 3.3)
    assert wp[0, 2] > 0.3


def _wall_voxels(grid: GridSpec, forward: float, left_from: float, left_to: float) -> np.ndarray:
    """A (n, n, n) grid with a wall ``forward`` metres ahead spanning grid x in [left_from, left_to]."""
    vox = np.zeros(grid.shape, dtype=np.uint8)
    s = grid.voxel_size
    iz = int(forward / s)
    ix0, ix1 = int((left_from - grid.x_min) / s), int((left_to - grid.x_min) / s)
    vox[max(ix0, 0):min(ix1, grid.n), 1:8, iz:iz + 2] = 1
    return vox


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_path_guide_leads_round_a_wall_it_sees(side):
    grid = GridSpec()
    guide = PathGuide(GroundTruthVoxels(), grid=grid, config=PlannerConfig())
    guide.reset({"pose": np.zeros(3)})
    goal = np.array([4.0, 1.0, 0.0], np.float32)  # 4 m straight ahead
    free = guide.waypoint({K.VOXELS: np.zeros(grid.shape, np.uint8), K.GOAL: goal}, {"pose": np.zeros(3)})
    assert free[0] == pytest.approx(0.4, abs=0.02) and free[1] == pytest.approx(1.0, abs=1e-3)

    guide.reset({"pose": np.zeros(3)})
    # a wall 1.5 m ahead, open on the ``side`` (left for +1): the path, and the waypoint, go that way
    lo, hi = (-3.2, 0.8) if side > 0 else (-0.8, 3.2)
    obs = {K.VOXELS: _wall_voxels(grid, 1.5, lo, hi), K.GOAL: goal}
    wp = guide.waypoint(obs, {"pose": np.zeros(3)})
    assert guide.path is not None
    assert wp[0] <= 0.4 + 1e-6
    assert side * wp[2] > 0.2  # θ beyond ~12° towards the opening
    with pytest.raises(TypeError, match="waypoint"):
        guide.act(obs, {"pose": np.zeros(3)})


def _closed_box(grid: GridSpec) -> np.ndarray:
    """A closed 1 m box of voxels round a point 2 m straight ahead: no path to it."""
    box = _wall_voxels(grid, 1.5, -0.5, 0.5) | _wall_voxels(grid, 2.5, -0.5, 0.5)
    s = grid.voxel_size
    iz0, iz1 = int(1.5 / s), int(2.5 / s) + 2
    for x in (-0.5, 0.5):
        ix = int((x - grid.x_min) / s)
        box[ix:ix + 2, 1:8, iz0:iz1] = 1
    return box


@pytest.mark.parametrize("clear", [False, True])
def test_a_guide_that_clears_its_map_when_no_path_forgets_a_phantom_seen_once(clear):
    grid = GridSpec()
    guide = PathGuide(GroundTruthVoxels(), grid=grid, config=PlannerConfig(clear_when_no_path=clear))
    pose = {"pose": np.zeros(3)}
    guide.reset(pose)
    goal = np.array([2.0, 1.0, 0.0], np.float32)  # 2 m straight ahead
    # one frame draws a closed 1 m box round the goal (a phantom: the next frames show nothing there)
    guide.waypoint({K.VOXELS: _closed_box(grid), K.GOAL: goal}, pose)
    assert guide.path is None  # no way in, with or without clearing: this frame itself holds the box
    empty = {K.VOXELS: np.zeros(grid.shape, np.uint8), K.GOAL: goal}
    for _ in range(guide.config.replan_every):  # to the next (periodic) replan
        guide.waypoint(empty, pose)
    if clear:  # that replan failed on the fused map; on this frame's alone the way is open
        assert guide.path is not None and guide.clears == 2
    else:  # the box stays (miss_weight 0: once seen occupied, always)
        assert guide.path is None and guide.clears == 0


def test_guided_model_reads_goal_and_waypoint_and_round_trips(tmp_path):
    from stereonav.policy.checkpoint import load_checkpoint, save_checkpoint
    from stereonav.policy.factory import build_model

    model = build_model("gt-grid", policy_grid=16, guidance="waypoint", norm="layer").eval()
    assert model.policy.goal_encoder.fc[0].in_features == 6
    batch = {K.VOXELS: torch.zeros(2, 64, 64, 64), K.GOAL: torch.tensor([[2.0, 1.0, 0.0]] * 2),
             K.WAYPOINT: torch.tensor([[0.4, 0.0, 1.0], [0.4, 0.0, -1.0]])}
    with torch.inference_mode():
        action = model.predict_action(batch)
    assert action.shape == (2, 2)
    with pytest.raises(KeyError, match="waypoint"):
        model.predict_action({k: v for k, v in batch.items() if k != K.WAYPOINT})
    path = save_checkpoint(tmp_path / "m.pt", model, model.config, "gt-grid")
    loaded, config, _ = load_checkpoint(path, expected_method="gt-grid")
    assert config.guidance == "waypoint"
    with torch.inference_mode():
        assert torch.allclose(loaded.eval().predict_action(batch), action)
    with pytest.raises(ValueError, match="guidance"):
        build_model("gt-grid", guidance="compass")


def test_grid_dataset_serves_the_experts_waypoints_from_a_cache(tmp_path):
    from tests.test_grid_modality import CAM, SCENE, _collect_in_process

    from stereonav.datasets.grid_dataset import WAYPOINT_CACHE, GridDataset

    cfg = CollectConfig(scenes=(SCENE,), episodes_per_scene=1, resolution=CAM.resolution, max_steps=80,
                        modality=S.GRID)
    _collect_in_process(tmp_path, cfg)
    ds = GridDataset(tmp_path, split="all", guidance="waypoint")
    assert K.WAYPOINT in ds.keys and (tmp_path / WAYPOINT_CACHE).is_file()
    [path] = episode_files(tmp_path)
    r = EpisodeReader(path)
    try:
        from stereonav.sim.scenes import MAP_RESOLUTION, get_scene

        grid, origin = get_scene(SCENE).occupancy()
        expected = expert_waypoints(OccupancyMap(grid, origin, MAP_RESOLUTION), r.attrs["start"],
                                    r.attrs["goal_xy"], r.small(K.POSE))
        # the replayed expert acts as the recorded one did, so its targets are the ones it steered to
        occ = OccupancyMap(grid, origin, MAP_RESOLUTION)
        expert = ExpertAgent(ExpertConfig())
        expert.reset({"occupancy_map": occ, "pose": r.attrs["start"], "goal_xy": r.attrs["goal_xy"]})
        replayed = np.stack([expert.act({}, {"pose": p}) for p in r.small(K.POSE)])
        assert np.array_equal(replayed, r.small(K.ACTION))
    finally:
        r.close()
    got = torch.stack([ds[i][K.WAYPOINT] for i in range(len(ds))]).numpy()
    assert np.array_equal(got, expected)
    # the second load reads the cache (a cache for another frame count would be replayed again)
    again = GridDataset(tmp_path, split="all", guidance="waypoint")
    assert torch.equal(again._waypoint, ds._waypoint)
    assert K.WAYPOINT not in GridDataset(tmp_path, split="all")[0]
    from stereonav.datasets.torch_dataset import DemoDataset

    demo = DemoDataset(tmp_path, split="all", keys=(K.VOXELS, K.GOAL, K.ACTION), guidance="waypoint")
    assert all(torch.equal(demo[i][K.WAYPOINT], ds[i][K.WAYPOINT]) for i in range(len(ds)))


def test_guidance_needs_a_method_with_voxels():
    from stereonav.policy.agent import LearnedAgent
    from stereonav.policy.factory import build_model

    model = build_model("resnet", guidance="waypoint", pretrained=False)
    with pytest.raises(ValueError, match="guidance maps voxels"):
        LearnedAgent(model, model.config.camera, model.config.grid)
    snn16 = build_model("snn", guidance="waypoint", policy_grid=16)
    with pytest.raises(ValueError, match="policy_grid=64"):
        LearnedAgent(snn16, snn16.config.camera, snn16.config.grid)


def test_perceive_then_decide_is_predict_action():
    from stereonav.policy.factory import build_model

    torch.manual_seed(0)
    model = build_model("snn", camera=__import__("stereonav.geometry.camera", fromlist=["CameraSpec"]).CameraSpec(96, 54),
                        guidance="waypoint", head="classification", norm="layer").eval()
    batch = {K.LEFT: torch.randint(0, 255, (1, 54, 96, 3), dtype=torch.uint8),
             K.RIGHT: torch.randint(0, 255, (1, 54, 96, 3), dtype=torch.uint8),
             K.GOAL: torch.tensor([[2.0, 0.6, 0.8]]), K.WAYPOINT: torch.tensor([[0.4, 0.0, 1.0]])}
    with torch.inference_mode():
        h_o, voxels = model.perceive(batch)
        assert voxels.shape == (1, 64, 64, 64) and h_o.shape == (1, 256)
        assert torch.equal(model.decide(h_o, batch), model.predict_action(batch))


def test_sgbm_agent_with_guidance_drives_in_closed_loop():
    """The deployment path for a method with its own voxels: SGBM's grid feeds both the policy and the guide."""
    from stereonav.envs import PointNavEnv
    from stereonav.envs.episodes import load_episodes
    from stereonav.geometry.camera import CameraSpec
    from stereonav.policy.agent import LearnedAgent
    from stereonav.policy.factory import build_model

    cam = CameraSpec(96, 54)
    model = build_model("sgbm", camera=cam, guidance="waypoint", norm="layer")
    agent = LearnedAgent(model, cam, model.config.grid)
    env = PointNavEnv("apartment_0", resolution=cam.resolution, max_steps=3)
    try:
        obs, info = env.reset(options={"episode": load_episodes("apartment_0")[0]})
        agent.reset(info)
        for _ in range(3):
            action = agent.act(obs, info)
            assert action.shape == (2,) and np.all(np.isfinite(action))
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        assert agent._guide.steps >= 1
    finally:
        env.close()


def test_init_from_copies_matching_weights_and_names_the_rest(tmp_path):
    from stereonav.errors import CheckpointError
    from stereonav.policy.checkpoint import save_checkpoint
    from stereonav.policy.factory import build_model
    from stereonav.train.run import init_weights

    torch.manual_seed(0)
    old = build_model("gt-grid", policy_grid=16)  # the paper's goal encoder: 3 inputs
    path = save_checkpoint(tmp_path / "old.pt", old, old.config, "gt-grid")
    new = build_model("gt-grid", policy_grid=16, guidance="waypoint")
    got = init_weights(new, path, "gt-grid", ["obstacle_encoder", "policy.goal_encoder"])
    assert got["skipped"] == ["policy.goal_encoder.fc.0.weight"]  # (16, 3) vs (16, 6)
    assert all(n.startswith(("obstacle_encoder", "policy.goal_encoder")) for n in got["loaded"])
    for name, tensor in new.obstacle_encoder.state_dict().items():
        assert torch.equal(tensor, old.obstacle_encoder.state_dict()[name])
    assert not torch.equal(new.policy.head.mlp[0].weight, old.policy.head.mlp[0].weight)  # not asked for
    with pytest.raises(CheckpointError, match="'gt-grid' checkpoint, training 'sgbm'"):
        init_weights(build_model("sgbm"), path, "sgbm")
    with pytest.raises(CheckpointError, match="no parameter"):
        init_weights(new, path, "gt-grid", ["perception"])


def test_odometry_noise_reaches_the_guide_and_is_refused_where_nothing_maps(tmp_path):
    from stereonav.errors import StereoNavError
    from stereonav.pipeline.agents import make_agent
    from stereonav.policy.checkpoint import save_checkpoint
    from stereonav.policy.factory import build_model

    guided = build_model("gt-grid", policy_grid=16, guidance="waypoint")
    path = save_checkpoint(tmp_path / "guided.pt", guided, guided.config, "gt-grid")
    agent = make_agent("gt-grid", path, odometry_noise=(0.05, 0.02))
    assert agent._guide.odometry.noise == (0.05, 0.02)
    assert make_agent("gt-grid", path)._guide.odometry.noise == (0.0, 0.0)
    assert make_agent("planner", odometry_noise=(0.05, 0.02)).odometry.noise == (0.05, 0.02)
    plain = build_model("gt-grid", policy_grid=16)
    plain_path = save_checkpoint(tmp_path / "plain.pt", plain, plain.config, "gt-grid")
    with pytest.raises(StereoNavError, match="not waypoint-guided"):
        make_agent("gt-grid", plain_path, odometry_noise=(0.05, 0.02))
    with pytest.raises(StereoNavError, match=">= 0"):
        make_agent("planner", odometry_noise=(-0.1, 0.0))


def _drive_beside(agent, shadow, env, steps: int, shadow_voxels, also=None):
    """Drive ``agent`` in ``env`` (apartment_0's first episode, a fixed command) while ``shadow`` (a
    PathGuide) maps the same steps from ``shadow_voxels(obs)``; the two guides' maps must be equal.
    ``also``: another PathGuide with a perception of its own, driven beside on the same steps."""
    from stereonav.envs.episodes import load_episodes

    obs, info = env.reset(options={"episode": load_episodes("apartment_0")[0]})
    agent.reset(info)
    shadow.reset(info)
    if also is not None:
        also.reset(info)
    for _ in range(steps):
        agent.act(obs, info)
        shadow.waypoint(obs, info, voxels=shadow_voxels(obs))
        if also is not None:
            also.waypoint(obs, info)
        obs, _, terminated, truncated, info = env.step(np.array([0.3, 0.4], dtype=np.float32))
        if terminated or truncated:
            break
    assert shadow.map.hits.sum() > 0
    assert np.array_equal(agent._guide.map.hits, shadow.map.hits)
    assert np.array_equal(agent._guide.map.misses, shadow.map.misses)
    return obs, info


def test_an_oracle_guide_maps_the_ground_truth_while_the_policy_reads_its_own_voxels(tmp_path):
    """guide_voxels="ground-truth": the guide's map is exactly a ground-truth PathGuide's on the same steps."""
    from stereonav.envs import PointNavEnv
    from stereonav.errors import StereoNavError
    from stereonav.expert.guidance import make_path_guide
    from stereonav.geometry.camera import CameraSpec
    from stereonav.pipeline.agents import make_agent
    from stereonav.policy.agent import LearnedAgent
    from stereonav.policy.checkpoint import save_checkpoint
    from stereonav.policy.factory import build_model

    cam = CameraSpec(96, 54)
    model = build_model("sgbm", camera=cam, guidance="waypoint", norm="layer")
    agent = LearnedAgent(model, cam, model.config.grid, guide_voxels="ground-truth")
    assert K.VOXELS in agent.needs and K.VOXELS not in LearnedAgent(model, cam, model.config.grid).needs
    shadow = make_path_guide(None, "gt", cam, model.config.grid)
    env = PointNavEnv("apartment_0", resolution=cam.resolution, max_steps=4, with_voxels=True)
    try:
        obs, info = _drive_beside(agent, shadow, env, 4, lambda o: np.asarray(o[K.VOXELS]))
        del obs[K.VOXELS]
        with pytest.raises(KeyError, match="VOXELS"):
            agent.act(obs, info)
    finally:
        env.close()
    plain = build_model("sgbm", camera=cam, norm="layer")
    path = save_checkpoint(tmp_path / "plain.pt", plain, plain.config, "sgbm")
    with pytest.raises(StereoNavError, match="not waypoint-guided"):
        make_agent("sgbm", path, guide_voxels="ground-truth")
    with pytest.raises(StereoNavError, match="guide-voxels"):
        make_agent("planner", guide_voxels="ground-truth")


def test_map_options_set_the_guide_s_and_the_planner_s_map_and_are_checked(tmp_path):
    from stereonav.errors import StereoNavError
    from stereonav.navigation.planner_agent import PERCEPTION_DEFAULTS
    from stereonav.pipeline.agents import make_agent
    from stereonav.policy.checkpoint import save_checkpoint
    from stereonav.policy.factory import build_model

    guided = build_model("sgbm", guidance="waypoint", norm="layer")
    path = save_checkpoint(tmp_path / "guided.pt", guided, guided.config, "sgbm")
    default = make_agent("sgbm", path)._guide.config
    assert default.occupancy_threshold == 0.5
    assert default.miss_weight == PERCEPTION_DEFAULTS["sgbm"]["miss_weight"]
    tuned = make_agent("sgbm", path, map_options={"occupancy_threshold": 0.7, "miss_weight": 2.0, "max_range": 2.5})
    cfg = tuned._guide.config
    assert (cfg.occupancy_threshold, cfg.miss_weight, cfg.max_range) == (0.7, 2.0, 2.5)
    assert make_agent("planner", perception="sgbm", map_options={"miss_weight": 3.0}).config.miss_weight == 3.0
    with pytest.raises(StereoNavError, match="unknown map option wobble.*miss_weight"):
        make_agent("sgbm", path, map_options={"wobble": 1})
    with pytest.raises(StereoNavError, match=r"occupancy_threshold must be in \(0, 1\)"):
        make_agent("sgbm", path, map_options={"occupancy_threshold": 1.5})
    with pytest.raises(StereoNavError, match="unknown map option"):
        make_agent("planner", map_options={"robot": None})
    plain = build_model("sgbm", norm="layer")
    plain_path = save_checkpoint(tmp_path / "plain.pt", plain, plain.config, "sgbm")
    with pytest.raises(StereoNavError, match="no guide to set"):
        make_agent("sgbm", plain_path, map_options={"miss_weight": 1.0})
    with pytest.raises(StereoNavError, match="map-option is for the planner"):
        make_agent("expert", map_options={"miss_weight": 1.0})


def test_an_sgbm_guide_maps_sgbm_s_voxels_of_the_same_pair():
    """guide_voxels="sgbm": the guide's map is exactly an SGBM PathGuide's on the same steps."""
    from stereonav.envs import PointNavEnv
    from stereonav.expert.guidance import make_path_guide
    from stereonav.geometry.camera import CameraSpec
    from stereonav.navigation.planner_agent import SGBMVoxels
    from stereonav.policy.agent import LearnedAgent
    from stereonav.policy.factory import build_model

    cam = CameraSpec(96, 54)
    model = build_model("snn", camera=cam, guidance="waypoint", norm="layer", voxel_decoder="lift")
    agent = LearnedAgent(model, cam, model.config.grid, guide_voxels="sgbm")
    assert K.VOXELS not in agent.needs  # SGBM needs only the stereo pair
    shadow = make_path_guide(SGBMVoxels(cam, model.config.grid), "sgbm", cam, model.config.grid)
    env = PointNavEnv("apartment_0", resolution=cam.resolution, max_steps=3)
    try:
        _drive_beside(agent, shadow, env, 3, lambda o: None)
    finally:
        env.close()


def _first_episode() -> dict:
    """reset options for apartment_0's first episode (a bare reset draws one at random)."""
    from stereonav.envs.episodes import load_episodes

    return {"episode": load_episodes("apartment_0")[0]}


def _untrained_lift_in_apartment_0():
    """→ (camera, an untrained guided lift SNN at 96×54, its grid, an apartment_0 environment of 3 steps,
    the model's 64³ probabilities of an observation, a threshold at the median of the first frame's)."""
    from stereonav.envs import PointNavEnv
    from stereonav.geometry.camera import CameraSpec
    from stereonav.policy.agent import LearnedAgent
    from stereonav.policy.factory import build_model

    cam = CameraSpec(96, 54)
    torch.manual_seed(0)
    model = build_model("snn", camera=cam, guidance="waypoint", norm="layer", voxel_decoder="lift").eval()
    grid = model.config.grid
    probe = LearnedAgent(model, cam, grid, optimize=False, bf16=False)

    def own(obs) -> np.ndarray:
        with torch.inference_mode():
            return model.predict_voxels(probe.batch(obs))[grid.n][0].float().numpy()

    env = PointNavEnv("apartment_0", resolution=cam.resolution, max_steps=3)
    # an untrained head predicts ~0.5 everywhere: its median splits the grid in two
    threshold = float(np.median(own(env.reset(options=_first_episode())[0])))
    return cam, model, grid, env, own, threshold


def test_an_agreement_guide_maps_only_the_predicted_voxels_sgbm_also_holds():
    """guide_voxels="agree": the guide's map is a PathGuide's fed (own voxels > threshold) ∧ SGBM's voxels."""
    from stereonav.expert.guidance import make_path_guide
    from stereonav.navigation.planner_agent import SGBMVoxels
    from stereonav.policy.agent import LearnedAgent
    from stereonav.policy.factory import build_model

    cam, model, grid, env, own, threshold = _untrained_lift_in_apartment_0()
    sgbm = SGBMVoxels(cam, grid)
    counts = {"sgbm": 0, "both": 0}
    try:
        agent = LearnedAgent(model, cam, grid, guide_voxels="agree", optimize=False, bf16=False,
                             guide_options={"occupancy_threshold": threshold})

        def both(obs) -> np.ndarray:
            theirs = sgbm(obs).astype(bool)
            kept = (own(obs) > threshold) & theirs
            counts["sgbm"] += int(theirs.sum())
            counts["both"] += int(kept.sum())
            return kept.astype(np.uint8)

        _drive_beside(agent, make_path_guide(None, "sgbm", cam, grid), env, 3, both)
    finally:
        env.close()
    assert 0 < counts["both"] < counts["sgbm"]  # the agreement drops some of SGBM's voxels, keeps some
    with pytest.raises(ValueError, match="predicts none"):
        LearnedAgent(build_model("gt-grid", guidance="waypoint"), guide_voxels="agree")


@pytest.mark.parametrize("guide_voxels", ["sgbm-carve", "sgbm-carve-fallback", "sgbm-union-fallback",
                                         "sgbm-near-union-fallback"])
def test_a_carving_guide_maps_the_predicted_voxels_less_those_sgbm_sees_through(guide_voxels):
    """guide_voxels="sgbm-carve": the guide's map is an own-voxel PathGuide's fed (own voxels > threshold)
    less :func:`~stereonav.perception.sgbm.seen_through` of SGBM's disparity of the same pair;
    "sgbm-carve-fallback" maps the same, with SGBM's map beside it (the fallback of sgbm-fallback);
    "sgbm-union-fallback" maps the carved voxels together with SGBM's, with SGBM's map beside;
    "sgbm-near-union-fallback" the same with SGBM's voxels only in columns within NEAR_UNION_MAX_RANGE."""
    from stereonav.constants import NEAR_UNION_MAX_RANGE
    from stereonav.expert.guidance import make_path_guide
    from stereonav.geometry.grid import column_ranges
    from stereonav.navigation.planner_agent import SGBMVoxels
    from stereonav.perception.sgbm import SGBMParams, disparity_voxels, seen_through, sgbm_disparity
    from stereonav.policy.agent import LearnedAgent
    from stereonav.policy.factory import build_model

    cam, model, grid, env, own, threshold = _untrained_lift_in_apartment_0()
    counts = {"own": 0, "kept": 0, "sgbm far": 0}
    near = (column_ranges(grid) <= NEAR_UNION_MAX_RANGE)[:, None, :]  # (n, 1, n)
    try:
        options = {"occupancy_threshold": threshold}
        agent = LearnedAgent(model, cam, grid, guide_voxels=guide_voxels, optimize=False, bf16=False,
                             guide_options=options)

        def carved(obs) -> np.ndarray:
            mine = own(obs) > threshold
            disparity = sgbm_disparity(obs[K.LEFT], obs[K.RIGHT], SGBMParams.for_camera(cam))
            kept = mine & ~seen_through(mine, disparity, cam, grid)
            counts["own"] += int(mine.sum())
            counts["kept"] += int(kept.sum())
            theirs = disparity_voxels(disparity, cam, grid).astype(bool)
            counts["sgbm far"] += int((theirs & ~near).sum())
            if guide_voxels == "sgbm-union-fallback":
                return (kept | theirs).astype(np.uint8)
            if guide_voxels == "sgbm-near-union-fallback":
                return (kept | (theirs & near)).astype(np.uint8)
            return kept.astype(np.uint8)

        sgbm = make_path_guide(SGBMVoxels(cam, grid), "sgbm", cam, grid, overrides=options)
        _drive_beside(agent, make_path_guide(None, "snn", cam, grid, overrides=options), env, 3, carved,
                      also=sgbm)
    finally:
        env.close()
    assert 0 < counts["kept"] < counts["own"]  # the carving drops some predicted voxels, keeps some
    assert counts["sgbm far"] > 0  # the near union leaves out voxels the whole union holds
    if guide_voxels == "sgbm-carve":
        assert agent._second is None
    else:  # SGBM's map beside, made from the carving's disparity: the map of an SGBM guide of its own
        assert agent._second is not None and agent._second.map.hits.sum() > 0
        assert np.array_equal(agent._second.map.hits, sgbm.map.hits)
        assert np.array_equal(agent._second.map.misses, sgbm.map.misses)
    with pytest.raises(ValueError, match="predicts none"):
        LearnedAgent(build_model("gt-grid", guidance="waypoint"), guide_voxels=guide_voxels)


class _TwoMapRig:
    """An untrained guided lift SNN agent with a two-map guide (``agree-map`` or ``sgbm-fallback``),
    its waypoints recorded, beside a separate own-voxel guide and SGBM guide for comparison."""

    def __init__(self, guide_voxels: str) -> None:
        from stereonav.envs import PointNavEnv
        from stereonav.expert.guidance import make_path_guide
        from stereonav.geometry.camera import CameraSpec
        from stereonav.navigation.planner_agent import SGBMVoxels
        from stereonav.policy.agent import LearnedAgent
        from stereonav.policy.factory import build_model

        cam = CameraSpec(96, 54)
        torch.manual_seed(0)
        self.model = build_model("snn", camera=cam, guidance="waypoint", norm="layer", voxel_decoder="lift").eval()
        grid = self.grid = self.model.config.grid
        self.env = PointNavEnv("apartment_0", resolution=cam.resolution, max_steps=3)
        self._probe = LearnedAgent(self.model, cam, grid, optimize=False, bf16=False)
        # an untrained head predicts ~0.5 everywhere: its median splits the grid in two
        first = self.probabilities(self.env.reset(options=_first_episode())[0])
        self.options = {"occupancy_threshold": float(np.median(first))}
        self.agent = LearnedAgent(self.model, cam, grid, guide_voxels=guide_voxels, optimize=False, bf16=False,
                                  guide_options=self.options)
        self.waypoints: list[np.ndarray] = []
        step = self.agent._waypoint

        def recorded(obs, info, voxels):
            self.waypoints.append(step(obs, info, voxels))
            return self.waypoints[-1]

        self.agent._waypoint = recorded
        self.sgbm = make_path_guide(SGBMVoxels(cam, grid), "sgbm", cam, grid, overrides=self.options)
        self.own = make_path_guide(None, "snn", cam, grid, overrides=self.options)

    def own_map_finds_no_path(self) -> None:
        """From now on the agent's own map's A* finds no path (its path is dropped after each replan)."""
        guide = self.agent._guide
        replan = guide._maybe_replan

        def no_path(*args):
            replan(*args)
            guide.path = None  # as when A* finds none on the own map

        guide._maybe_replan = no_path

    def probabilities(self, obs) -> np.ndarray:
        with torch.inference_mode():
            return self.model.predict_voxels(self._probe.batch(obs))[self.grid.n][0].float().numpy()

    def own_voxels(self, obs) -> np.ndarray:
        return (self.probabilities(obs) > self.options["occupancy_threshold"]).astype(np.uint8)

    def drive(self, steps: int, check, second=None) -> None:
        """``steps`` steps of a fixed command; ``check(obs, info)`` after the agent acted on each.
        ``second``: the separate guide whose map the agent's second one must equal (default SGBM's)."""
        second = self.sgbm if second is None else second
        try:
            obs, info = self.env.reset(options=_first_episode())
            for guide in (self.agent, self.sgbm, self.own):
                guide.reset(info)
            for _ in range(steps):
                self.agent.act(obs, info)
                check(obs, info)
                assert np.array_equal(self.agent._second.map.hits, second.map.hits)
                assert np.array_equal(self.agent._guide.map.hits, self.own.map.hits)
                obs, _, terminated, truncated, info = self.env.step(np.array([0.3, 0.4], dtype=np.float32))
        finally:
            self.env.close()


@pytest.mark.parametrize("own_has_path", [True, False])
def test_an_sgbm_fallback_guide_follows_sgbm_s_path_only_where_its_own_map_has_none(own_has_path):
    """guide_voxels="sgbm-fallback": two maps, the agent's own and SGBM's, fused every step; the
    waypoint is the own map's unless A* finds no path on it (forced here), then SGBM's map's."""
    rig = _TwoMapRig("sgbm-fallback")
    if not own_has_path:
        rig.own_map_finds_no_path()
    last: dict[str, np.ndarray] = {}

    def check(obs, info):
        last["sgbm"] = rig.sgbm.waypoint(obs, info)
        last["own"] = rig.own.waypoint(obs, info, voxels=rig.own_voxels(obs))
        np.testing.assert_allclose(rig.waypoints[-1], last["own" if own_has_path else "sgbm"])

    rig.drive(3, check)
    assert rig.sgbm.map.hits.sum() > 0 and rig.own.map.hits.sum() > 0
    assert not np.allclose(last["sgbm"], last["own"])  # the two maps lead to different waypoints


@pytest.mark.parametrize("own_has_path", [True, False])
def test_a_strict_fallback_guide_follows_its_stricter_map_s_path_only_where_the_own_map_has_none(own_has_path):
    """guide_voxels="strict-fallback": two maps of the agent's own voxels, at the guide's threshold and
    at a stricter one, fused every step; the waypoint is the first's unless A* finds none on it."""
    from dataclasses import replace

    from stereonav.constants import STRICT_FALLBACK_THRESHOLD
    from stereonav.expert.guidance import make_path_guide

    rig = _TwoMapRig("strict-fallback")
    agent = rig.agent
    assert agent._second.config.occupancy_threshold == STRICT_FALLBACK_THRESHOLD
    # the untrained head's probabilities sit near 0.5: a stricter cut at their 80th percentile, so
    # that the second map holds some cells and fewer than the own one
    first = rig.probabilities(rig.env.reset(options=_first_episode())[0])
    strict = float(np.quantile(first, 0.8))
    agent._second.config = replace(agent._second.config, occupancy_threshold=strict)
    reference = make_path_guide(None, "snn", rig.own.camera, rig.grid, overrides={**rig.options,
                                                                                  "occupancy_threshold": strict})
    if not own_has_path:
        rig.own_map_finds_no_path()
    last: dict[str, np.ndarray] = {}
    reference.reset(rig.env.reset(options=_first_episode())[1])

    def check(obs, info):
        last["strict"] = reference.waypoint(obs, info, voxels=(rig.probabilities(obs) > strict).astype(np.uint8))
        last["own"] = rig.own.waypoint(obs, info, voxels=rig.own_voxels(obs))
        np.testing.assert_allclose(rig.waypoints[-1], last["own" if own_has_path else "strict"])
        assert np.array_equal(agent._second.map.hits, reference.map.hits)

    rig.drive(3, check, second=reference)
    assert 0 < reference.map.hits.sum() < rig.own.map.hits.sum()
    with pytest.raises(ValueError, match="predicts none"):
        from stereonav.policy.agent import LearnedAgent
        from stereonav.policy.factory import build_model

        LearnedAgent(build_model("gt-grid", guidance="waypoint"), guide_voxels="strict-fallback")
    with pytest.raises(ValueError, match="must be below it"):
        LearnedAgent(rig.model, rig.own.camera, rig.grid, guide_voxels="strict-fallback", optimize=False, bf16=False,
                     guide_options={"occupancy_threshold": 0.8})


def test_a_map_agreement_guide_plans_on_the_cells_both_fused_maps_hold():
    """guide_voxels="agree-map": the own and an SGBM map are fused every step as separate guides
    would, and A* plans on their intersection (a guide handed that map gives the same waypoint)."""
    from stereonav.expert.guidance import make_path_guide

    rig = _TwoMapRig("agree-map")
    sgbm, own = rig.sgbm, rig.own
    last: dict = {}

    def check(obs, info):
        sgbm.update(obs, info)
        last["voxels"], last["obs"], last["info"] = rig.own_voxels(obs), obs, info
        np.testing.assert_allclose(rig.waypoints[-1], own.waypoint(obs, info, voxels=last["voxels"], confirm=sgbm))

    rig.drive(3, check)
    both = own.map.occupied(own.config.miss_weight) & sgbm.map.occupied(sgbm.config.miss_weight)
    assert 0 < both.sum() < own.map.occupied(own.config.miss_weight).sum()  # the agreement drops some own cells
    with pytest.raises(ValueError, match="same size"):
        own.waypoint(last["obs"], last["info"], voxels=last["voxels"],
                     confirm=make_path_guide(None, "snn", grid=rig.grid, overrides={"map_size": 10.0}))


@pytest.mark.parametrize("method", ["mono-depth", "stereo-depth"])
def test_a_depth_baseline_s_guide_maps_the_voxels_of_its_predicted_depth(method):
    """A waypoint-guided depth baseline: its guide's map is a PathGuide's fed the predicted depth's voxels."""
    from stereonav.envs import PointNavEnv
    from stereonav.expert.guidance import make_path_guide
    from stereonav.geometry.camera import CameraSpec
    from stereonav.perception.voxelize import depth_to_voxels
    from stereonav.policy.agent import LearnedAgent
    from stereonav.policy.factory import build_model

    cam = CameraSpec(96, 54)
    torch.manual_seed(0)
    model = build_model(method, camera=cam, guidance="waypoint", norm="layer", pretrained=False).eval()
    unguided = build_model(method, camera=cam, norm="layer", pretrained=False).eval()
    agent = LearnedAgent(model, cam, model.config.grid, optimize=False, bf16=False)
    shadow = make_path_guide(None, "depth", cam, model.config.grid)

    def predicted_voxels(obs):
        with torch.inference_mode():
            depth = model.predict_depth(agent.batch(obs))
        return depth_to_voxels(depth, cam, model.config.grid, model.config.max_depth)[0].numpy().astype(np.uint8)

    env = PointNavEnv("apartment_0", resolution=cam.resolution, max_steps=3)
    try:
        obs, info = _drive_beside(agent, shadow, env, 3, predicted_voxels)
        with torch.inference_mode():
            assert unguided.perceive(agent.batch(obs))[1] is None  # no guide, no voxels to compute
    finally:
        env.close()


@pytest.mark.parametrize("token", [False, True])
def test_a_guide_without_a_path_gives_the_straight_line_or_the_no_path_token(token):
    from stereonav.expert.guidance import NO_PATH_WAYPOINT

    grid = GridSpec()
    guide = PathGuide(GroundTruthVoxels(), grid=grid, config=PlannerConfig(), no_path_token=token)
    pose = {"pose": np.zeros(3)}
    goal = np.array([2.0, 1.0, 0.0], np.float32)  # 2 m straight ahead, inside the box
    guide.reset(pose)
    free = guide.waypoint({K.VOXELS: np.zeros(grid.shape, np.uint8), K.GOAL: goal}, pose)
    assert guide.path is not None and free[0] == pytest.approx(0.4, abs=0.02)  # a path: the same either way
    guide.reset(pose)
    wp = guide.waypoint({K.VOXELS: _closed_box(grid), K.GOAL: goal}, pose)
    assert guide.path is None
    if token:
        assert np.array_equal(wp, NO_PATH_WAYPOINT)
    else:  # on the straight line to the goal, pulled back short of the wall 1.5 m ahead
        assert wp[1] == pytest.approx(1.0, abs=1e-3) and 0 < wp[0] < 1.5
    near = np.array([0.1, 1.0, 0.0], np.float32)  # inside stop_distance: the goal itself, path or not
    assert np.allclose(guide.waypoint({K.VOXELS: _closed_box(grid), K.GOAL: near}, pose), near)


def test_waypoint_dropout_hides_that_share_of_waypoints_in_training_only():
    from stereonav.policy.factory import build_model

    model = build_model("gt-grid", policy_grid=16, guidance="waypoint", norm="layer", waypoint_dropout=0.25)
    n = 4000
    batch = {K.GOAL: torch.tensor([[2.0, 1.0, 0.0]]).repeat(n, 1), K.WAYPOINT: torch.tensor([[0.4, 0.0, 1.0]]).repeat(n, 1)}
    torch.manual_seed(0)
    hidden = (model.train().goal(batch)[:, 3:] == 0).all(dim=1).float().mean().item()
    assert hidden == pytest.approx(0.25, abs=0.03)  # 3σ of a binomial share over 4,000 samples
    assert torch.equal(model.eval().goal(batch)[:, 3:], batch[K.WAYPOINT])  # deployment reads the guide's
    with pytest.raises(ValueError, match="waypoint_dropout"):
        build_model("gt-grid", guidance="none", waypoint_dropout=0.25)
    with pytest.raises(ValueError, match="waypoint_dropout"):
        build_model("gt-grid", guidance="waypoint", waypoint_dropout=1.0)


@pytest.mark.parametrize("dropout", [0.0, 0.25])
def test_a_policy_trained_with_waypoint_dropout_gets_guides_that_give_the_no_path_token(dropout):
    from stereonav.policy.agent import LearnedAgent
    from stereonav.policy.factory import build_model

    model = build_model("snn", guidance="waypoint", norm="layer", waypoint_dropout=dropout)
    for guide_voxels in ("own", "sgbm-fallback"):
        agent = LearnedAgent(model, guide_voxels=guide_voxels, optimize=False, bf16=False)
        guides = [g for g in (agent._guide, agent._second) if g is not None]
        assert len(guides) == (2 if guide_voxels == "sgbm-fallback" else 1)
        assert all(g.no_path_token == (dropout > 0) for g in guides)
