"""The image-free ``grid`` modality (collect --modality grid) and DART noise-injected demonstrations."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from stereonav import constants as K
from stereonav.datasets import schema as S
from stereonav.datasets.reader import DatasetReader, EpisodeReader, episode_files
from stereonav.datasets.torch_dataset import DemoDataset
from stereonav.datasets.validate import dataset_info, validate_dataset
from stereonav.datasets.writer import EpisodeWriter, make_meta, write_meta
from stereonav.errors import DatasetError
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec, voxelize_depth
from stereonav.geometry.robot import RobotSpec
from stereonav.pipeline.collect import CollectConfig, prepare_output
from synthetic_dataset import synthetic_frame

CAM = CameraSpec(64, 48)
GRID = GridSpec()
SCENE = "apartment_0"


class _ListQueue(list):
    put = list.append


def _collect_in_process(out, cfg: CollectConfig, index: int = 0, scene: str = SCENE) -> dict:
    """The worker's code for one episode, run in this process (no spawn: seconds, not tens)."""
    from stereonav.pipeline import collect as C

    prepare_output(out, cfg, resume=(out / S.META_FILE).exists())
    C._init_worker(str(out), cfg.to_dict(), _ListQueue())
    try:
        return C.collect_episode(scene, index)
    finally:
        if C._WORKER.get("world") is not None:
            C._WORKER["world"].close()
        C._WORKER.clear()


def _write_grid_episode(root, poses, depth=False):
    keys = S.modality_frame_keys(S.GRID, depth=depth)
    write_meta(root, make_meta(CAM, GRID, RobotSpec(), ["s"], modality=S.GRID, frame_keys=keys))
    rng = np.random.default_rng(0)
    recorded = []
    with EpisodeWriter(root, "s", 0, CAM, GRID, keys=keys) as w:
        for t, pose in enumerate(poses):
            fr = synthetic_frame(CAM, t, rng)
            frame = {"voxels": voxelize_depth(fr["depth"], CAM, GRID), "goal": np.array([2.0 - 0.1 * t, 0.6, 0.8], np.float32),
                     "action": np.array([0.1 * t, -0.2], np.float32), "pose": np.asarray(pose, np.float64)}
            with pytest.raises(ValueError, match="left is given, but this episode does not store it"):
                w.add_frame(left=fr["left"], **frame)
            w.add_frame(**frame, depth=fr["depth"] if depth else None)
            recorded.append(frame)
        w.commit(start=poses[0], goal_xy=(2, 0), geodesic_distance=2.0, light_seed=1, success=True)
    return recorded


POSES = [(1.0, 2.0, np.pi / 2), (1.0, 2.5, np.pi / 2), (0.5, 2.5, np.pi), (0.5, 2.5, -np.pi + 0.1)]


def test_grid_dataset_round_trips_and_serves_its_keys(tmp_path):
    recorded = _write_grid_episode(tmp_path, POSES)
    [path] = episode_files(tmp_path)
    with h5py.File(path, "r") as f:
        assert set(f.keys()) == set(S.modality_frame_keys(S.GRID))  # no images, no depth
    r = EpisodeReader(path)
    for t, fr in enumerate(recorded):
        out = r.frame(t, keys=(K.VOXELS, K.GOAL, K.ACTION, K.POSE, K.ODOMETRY))
        for key in (K.VOXELS, K.GOAL, K.ACTION, K.POSE):
            assert np.array_equal(out[key], fr[key]), key
    # odometry: the poses in the first pose's frame (start at the origin, facing +x)
    odo = r.small(K.ODOMETRY)
    assert np.allclose(odo[0], 0) and np.allclose(odo[1], [0.5, 0, 0]) and np.allclose(odo[2], [0.5, 0.5, np.pi / 2])
    assert np.allclose(odo[3], [0.5, 0.5, np.pi / 2 + 0.1])  # -3π/2 + 0.1, wrapped
    with pytest.raises(KeyError, match="stores no 'left'"):
        r.image(K.LEFT, 0)
    r.close()

    ds = DemoDataset(tmp_path, split="all", keys=(K.VOXELS, K.GOAL, K.ACTION, K.POSE, K.ODOMETRY))
    assert ds.modality == S.GRID and len(ds) == len(POSES)
    sample = ds[2]
    assert np.array_equal(sample[K.VOXELS].numpy(), recorded[2][K.VOXELS])
    assert np.allclose(sample[K.ODOMETRY].numpy(), odo[2])
    for keys, missing in (((K.LEFT, K.GOAL), "left"), ((K.DEPTH,), "depth")):
        with pytest.raises(DatasetError, match=f"asked for {missing}, which this 'grid' dataset does not store"):
            DemoDataset(tmp_path, split="all", keys=keys)
    assert DatasetReader(tmp_path).keys == S.modality_frame_keys(S.GRID)


def test_validate_and_info_understand_the_grid_modality(tmp_path):
    _write_grid_episode(tmp_path / "a", POSES)
    report = validate_dataset(tmp_path / "a")
    assert report.ok, [str(p) for p in report.errors]
    info = dataset_info(tmp_path / "a")
    assert info["modality"] == S.GRID and K.LEFT not in info["frame_keys"] and info["frames"] == len(POSES)

    # with depth asked for, depth is stored, served and validated
    _write_grid_episode(tmp_path / "b", POSES, depth=True)
    assert validate_dataset(tmp_path / "b").ok
    assert DemoDataset(tmp_path / "b", split="all", keys=(K.DEPTH,))[0][K.DEPTH].shape == (CAM.height, CAM.width)

    # an episode that lacks a dataset the modality stores is named
    [path] = episode_files(tmp_path / "a")
    with h5py.File(path, "a") as f:
        del f[K.ODOMETRY]
    problems = [str(p) for p in validate_dataset(tmp_path / "a").errors]
    assert any("'odometry' is missing" in p for p in problems), problems

    # a stereo dataset from before modalities existed: stereo, odometry derived from the poses
    legacy = tmp_path / "legacy"
    _write_grid_episode(legacy, POSES)
    meta = json.loads((legacy / S.META_FILE).read_text())
    meta.pop("modality")
    meta.pop("frame_keys")
    (legacy / S.META_FILE).write_text(json.dumps(meta))
    assert S.dataset_modality(meta) == S.STEREO and K.ODOMETRY in S.available_keys(meta)
    problems = [str(p) for p in validate_dataset(legacy).errors]
    assert any("'left' is missing" in p for p in problems), problems


def test_depth_only_rendering_equals_the_stereo_depth():
    from stereonav.envs import PointNavEnv
    from stereonav.sim.world import World

    world = World(CAM)
    world.load(SCENE)
    try:
        env = PointNavEnv(scene=SCENE, resolution=CAM.resolution, with_depth=True, world=world)
        free = np.argwhere(~env.occupancy_map.grid)
        rng = np.random.default_rng(3)
        for r, c in free[rng.choice(len(free), 4, replace=False)]:
            x, y = env.occupancy_map.cell_to_world(np.array([r, c]))
            world.set_pose((x, y, rng.uniform(-np.pi, np.pi)))
            full = world.render(depth=True)
            assert np.array_equal(world.render_depth(), full[K.DEPTH])
            assert np.array_equal(world.render(depth=True)[K.LEFT], full[K.LEFT])  # shading restored
        grid_env = PointNavEnv(scene=SCENE, resolution=CAM.resolution, with_depth=True, world=world, rgb=False)
        obs, _ = grid_env.reset(seed=0)
        assert set(obs) == {K.GOAL, K.DEPTH} and K.LEFT not in grid_env.observation_space.spaces
        with pytest.raises(ValueError, match="rgb=False"):
            PointNavEnv(scene=SCENE, resolution=CAM.resolution, world=world, rgb=False)
    finally:
        world.close()


def test_grid_collection_equals_the_stereo_one_without_images(tmp_path):
    base = dict(scenes=(SCENE,), episodes_per_scene=1, resolution=CAM.resolution, max_steps=150)
    stereo = _collect_in_process(tmp_path / "stereo", CollectConfig(**base))
    grid = _collect_in_process(tmp_path / "grid", CollectConfig(**base, modality=S.GRID))
    assert stereo["frames"] == grid["frames"] > 1
    meta = json.loads((tmp_path / "grid" / S.META_FILE).read_text())
    assert meta["modality"] == S.GRID and meta["config"]["modality"] == S.GRID
    assert meta["frame_keys"] == list(S.modality_frame_keys(S.GRID))
    [a], [b] = episode_files(tmp_path / "stereo"), episode_files(tmp_path / "grid")
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        assert K.LEFT in fa and K.LEFT not in fb and K.DEPTH not in fb
        for key in (K.VOXELS, K.GOAL, K.ACTION, K.POSE, K.ODOMETRY):
            assert np.array_equal(fa[key][()], fb[key][()]), key
    assert validate_dataset(tmp_path / "grid").ok
    # --resume of a grid dataset with the default (stereo) modality is refused, naming the field
    with pytest.raises(DatasetError, match="modality"):
        prepare_output(tmp_path / "grid", CollectConfig(**base), resume=True)


def test_training_an_image_method_on_a_grid_dataset_fails_before_writing(tmp_path):
    from stereonav.configs import get_preset
    from stereonav.train.run import train_method

    _write_grid_episode(tmp_path / "data", POSES)
    preset = get_preset("cpu")
    for method, missing in (("snn", "left, right"), ("mono-depth", "left, depth"), ("sgbm", "left, right")):
        out = tmp_path / f"run_{method}"
        with pytest.raises(DatasetError, match=f"training '{method}' needs {missing}, which this 'grid' dataset"):
            train_method(method=method, data=tmp_path / "data", out=out, preset=preset, device="cpu")
        assert not out.exists()


def test_resume_accepts_a_dataset_made_before_the_new_fields(tmp_path):
    cfg = CollectConfig(scenes=(SCENE,), episodes_per_scene=1, resolution=CAM.resolution)
    prepare_output(tmp_path, cfg, resume=False)
    meta = json.loads((tmp_path / S.META_FILE).read_text())
    for key in ("modality", "store_depth", "dart_noise", "expert_controller", "camera"):
        meta["config"].pop(key, None)
    (tmp_path / S.META_FILE).write_text(json.dumps(meta))
    prepare_output(tmp_path, cfg, resume=True)  # the old dataset was stereo, noise-free: the same
    meta["config"].pop("camera", None)  # a resume may write it back; the camera is still the meta's own
    (tmp_path / S.META_FILE).write_text(json.dumps(meta))
    from stereonav.geometry.camera import CameraSpec

    with pytest.raises(DatasetError, match="camera"):
        prepare_output(tmp_path, CollectConfig(scenes=(SCENE,), episodes_per_scene=1,
                                               camera=CameraSpec(*CAM.resolution, hfov_deg=70.0)), resume=True)
    with pytest.raises(DatasetError, match="dart_noise"):
        prepare_output(tmp_path, CollectConfig(scenes=(SCENE,), episodes_per_scene=1, resolution=CAM.resolution,
                                               dart_noise=(0.1, 0.2)), resume=True)


def test_config_checks():
    with pytest.raises(ValueError, match="modality"):
        CollectConfig(scenes=(SCENE,), episodes_per_scene=1, modality="rgb")
    with pytest.raises(ValueError, match="store_depth"):
        CollectConfig(scenes=(SCENE,), episodes_per_scene=1, store_depth=True)
    with pytest.raises(ValueError, match="dart_noise"):
        CollectConfig(scenes=(SCENE,), episodes_per_scene=1, dart_noise=(0.1, -1.0))
    assert CollectConfig(scenes=(SCENE,), episodes_per_scene=1, modality=S.GRID, store_depth=True).frame_keys() == (
        K.DEPTH, K.VOXELS, K.GOAL, K.ACTION, K.POSE, K.ODOMETRY, S.STEP)


def test_dagger_on_a_grid_dataset_refuses_a_model_that_drives_from_images(tmp_path):
    import torch

    from stereonav.errors import StereoNavError
    from stereonav.pipeline.collect import collect
    from stereonav.policy import build_model
    from stereonav.policy.checkpoint import save_checkpoint

    base = dict(scenes=(SCENE,), episodes_per_scene=1, resolution=CAM.resolution, modality=S.GRID)
    prepare_output(tmp_path, CollectConfig(**base), resume=False)
    torch.manual_seed(0)
    model = build_model("snn", camera=CAM)
    ckpt = save_checkpoint(tmp_path / "snn.pt", model, model.config, "snn")
    with pytest.raises(StereoNavError, match=r"'snn' model drives from left, right images; this is an image-free"):
        collect(tmp_path, CollectConfig(**base, dagger_checkpoint=str(ckpt)), workers=1, progress=False)
    assert episode_files(tmp_path) == []


# -- DART ------------------------------------------------------------------------------------------
def test_dart_executes_noisy_actions_and_stores_the_experts_labels(tmp_path):
    from stereonav.datasets.reader import read_meta
    from stereonav.expert import ExpertAgent
    from stereonav.expert.agent import ExpertConfig
    from stereonav.geometry.robot import integrate_unicycle
    from stereonav.sim.world import World

    sigma = (0.1, 0.6)
    cfg = CollectConfig(scenes=(SCENE,), episodes_per_scene=1, resolution=CAM.resolution, max_steps=300,
                        modality=S.GRID, dart_noise=sigma)
    _collect_in_process(tmp_path / "a", cfg)
    [path] = episode_files(tmp_path / "a")
    r = EpisodeReader(path)
    poses, labels, attrs = r.small(K.POSE), r.small(K.ACTION), r.attrs
    r.close()
    assert np.allclose(attrs["dart_noise"], sigma) and read_meta(tmp_path / "a")["config"]["dart_noise"] == list(sigma)
    assert attrs["success"] and len(poses) > 10

    # the motion executed is not the label's ...
    robot = RobotSpec(control_period=cfg.control_period)
    predicted = np.array([integrate_unicycle(p, *a, robot.control_period) for p, a in zip(poses[:-1], labels[:-1])])
    off = np.hypot(*(predicted[:, :2] - poses[1:, :2]).T) + np.abs(np.angle(np.exp(1j * (predicted[:, 2] - poses[1:, 2]))))
    assert np.mean(off > 1e-3) > 0.8, off

    # ... and the label is what the expert outputs at each state it was in (replayed on the stored poses)
    world = World(CAM, robot)
    world.load(SCENE)
    try:
        expert = ExpertAgent(ExpertConfig(controller=cfg.expert_controller))
        expert.reset({"occupancy_map": world.occupancy_map(), "pose": poses[0], "goal_xy": attrs["goal_xy"]})
        replayed = np.array([robot.clip_action(expert.act({}, {"pose": p})) for p in poses], dtype=np.float32)
    finally:
        world.close()
    assert np.array_equal(replayed, labels)

    # the noise is a function of (seed, scene, episode): a second collection is the same episode
    _collect_in_process(tmp_path / "b", cfg)
    [again] = episode_files(tmp_path / "b")
    with h5py.File(again, "r") as f:
        assert np.array_equal(f[K.POSE][()], poses) and np.array_equal(f[K.ACTION][()], labels)


# -- extra training scenes ---------------------------------------------------------------------------
def test_extra_scenes_are_seen_style_deterministic_and_new(tmp_path):
    from stereonav.errors import StereoNavError, UnknownSceneError
    from stereonav.pipeline.collect import resolve_scenes
    from stereonav.sim.scenes import EXTRA_SPLIT, SCENE_NAMES, get_scene

    assert resolve_scenes(["seen", "extra:2", "proc_apartment_1"])[-2:] == ["proc_apartment_0", "proc_apartment_1"]
    with pytest.raises(StereoNavError, match="extra:N"):
        resolve_scenes(["extra:many"])
    for bad in ("proc_apartment_01", "proc_apartment_10000", "proc_office_1"):
        with pytest.raises(UnknownSceneError):
            get_scene(bad)
    layout = lambda spec: (spec.bounds, tuple(r.rect for r in spec.room_list))  # noqa: E731
    named = {layout(get_scene(n)) for n in SCENE_NAMES}
    for k in range(3):
        spec = get_scene(f"proc_apartment_{k}")
        assert spec.split == EXTRA_SPLIT and spec.style == "apartment"
        assert layout(spec) not in named  # never one of the 13 named layouts
    done = _collect_in_process(tmp_path, CollectConfig(scenes=("proc_apartment_0",), episodes_per_scene=1,
                                                       resolution=CAM.resolution, modality=S.GRID),
                               scene="proc_apartment_0")
    assert done["key"] == "proc_apartment_0/00000" and validate_dataset(tmp_path).ok
