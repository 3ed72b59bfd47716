"""The demonstration-dataset format: encodings, atomic writer, reader, validation, torch Dataset, CLI."""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest
import torch

from stereonav import constants as K
from stereonav.datasets import schema as S
from stereonav.datasets.reader import DatasetReader, EpisodeReader, episode_files
from stereonav.datasets.torch_dataset import DemoDataset
from stereonav.datasets.validate import dataset_info, validate_dataset
from stereonav.datasets.writer import EpisodeWriter, make_meta, write_meta
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec, pool_grid, voxelize_depth
from stereonav.geometry.robot import RobotSpec
from synthetic_dataset import synthetic_frame, write_synthetic_dataset

CAM = CameraSpec(64, 48)
GRID = GridSpec()


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return write_synthetic_dataset(tmp_path_factory.mktemp("ds") / "demo", episodes_per_scene=5, frames=4, camera=CAM)


def _copy(dataset, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(dataset, dst)
    return dst


# -- encodings ------------------------------------------------------------------------------------
def test_depth_encoding_millimetres():
    d = np.array([[1.2344, 0.0, np.inf], [np.nan, -1.0, 20.0]], dtype=np.float32)
    mm = S.encode_depth(d)
    assert mm.dtype == np.uint16
    assert mm.tolist() == [[1234, 0, 0], [0, 0, 20000]]
    back = S.decode_depth(mm)
    assert back.dtype == np.float32
    assert back[0, 0] == pytest.approx(1.234) and back[1, 2] == pytest.approx(20.0)


def test_voxel_packing_is_exact_and_compact():
    occ = (np.random.default_rng(1).random((64, 64, 64)) < 0.05).astype(np.uint8)
    bits = S.pack_voxels(occ)
    assert bits.shape == (64**3 // 8,) and bits.dtype == np.uint8  # 32 KB
    assert np.array_equal(S.unpack_voxels(bits, 64), occ)
    one = np.zeros((4, 4, 4), np.uint8)
    one[0, 0, 1] = 1  # second bit of the first byte, big-endian bit order
    assert S.pack_voxels(one)[0] == 0b0100_0000
    with pytest.raises(ValueError, match="cubic"):
        S.pack_voxels(np.zeros((4, 4, 2)))


def test_split_rule_is_80_20_and_stable():
    for scene in ("apartment_0", "apartment_1", "studio"):
        splits = [S.split_of(scene, i) for i in range(100)]
        assert splits.count(K.VAL) == 20
        # adding episodes never moves the first ones
        assert [S.split_of(scene, i) for i in range(10)] == splits[:10]
        assert all(splits[i] == splits[i + 5] for i in range(95))  # exactly one in every five


def test_episode_filenames_roundtrip():
    for scene in ("apartment_0", "procedural:office:7"):
        name = S.episode_filename(scene, S.episode_id(12))
        assert S.parse_episode_filename(name) == (scene, "00012")
    assert S.parse_episode_filename(".apartment_0__00001.h5.tmp") is None
    with pytest.raises(ValueError):
        S.episode_filename("bad/scene", "00001")


# -- writer / reader -----------------------------------------------------------------------------
def _write_one(root, scene="s", index=0, frames=3, action=(0.2, -0.5)):
    write_meta(root, make_meta(CAM, GRID, RobotSpec(), [scene]))
    rng = np.random.default_rng(index)
    recorded = []
    with EpisodeWriter(root, scene, index, CAM, GRID) as w:
        for t in range(frames):
            fr = synthetic_frame(CAM, t, rng)
            fr["voxels"] = voxelize_depth(fr["depth"], CAM, GRID)
            fr.update(goal=np.array([2.0 - t, 0.6, 0.8], np.float32), action=np.array(action, np.float32),
                      pose=np.array([t, 2 * t, 0.1], np.float64))
            w.add_frame(**fr)
            recorded.append(fr)
        path = w.commit(start=(0, 0, 0.1), goal_xy=(2, 0), geodesic_distance=2.0, light_seed=7, success=True)
    return path, recorded


def test_writer_reader_roundtrip_is_lossless(tmp_path):
    path, recorded = _write_one(tmp_path)
    assert path.name == "s__00000.h5" and path.exists()
    r = EpisodeReader(path)
    assert len(r) == 3 and r.scene == "s" and r.episode_id == "00000"
    for t, fr in enumerate(recorded):
        out = r.frame(t, keys=S.FRAME_KEYS)
        assert np.array_equal(out[K.LEFT], fr["left"]) and np.array_equal(out[K.RIGHT], fr["right"])
        assert np.array_equal(out[K.VOXELS], fr["voxels"])
        assert np.max(np.abs(out[K.DEPTH] - fr["depth"])) <= 0.0005 + 1e-6  # rounded to the millimetre
        assert np.array_equal(out[K.GOAL], fr["goal"]) and np.array_equal(out[K.ACTION], fr["action"])
        assert np.array_equal(out[K.POSE], fr["pose"]) and out[S.STEP] == t
    assert np.array_equal(r.voxels(1, 16), pool_grid(recorded[1]["voxels"], 16))
    assert r.attrs["split"] == S.split_of("s", 0) and r.attrs["light_seed"] == 7
    with pytest.raises(IndexError):
        r.frame(3)
    r.close()


def test_writer_is_atomic(tmp_path):
    write_meta(tmp_path, make_meta(CAM, GRID, RobotSpec(), ["s"]))
    fr = synthetic_frame(CAM, 0, np.random.default_rng(0))
    frame = dict(fr, voxels=np.zeros(GRID.shape, np.uint8), goal=np.array([1, 1, 0]), action=np.zeros(2), pose=np.zeros(3))
    w = EpisodeWriter(tmp_path, "s", 3, CAM, GRID)
    w.add_frame(**frame)
    # mid-episode: only the hidden temporary file exists and no reader sees an episode
    assert w.tmp_path.exists() and not w.path.exists()
    assert episode_files(tmp_path) == []
    w.abort()
    assert not w.tmp_path.exists()
    with pytest.raises(RuntimeError, match="boom"):
        with EpisodeWriter(tmp_path, "s", 4, CAM, GRID) as w2:
            w2.add_frame(**frame)
            raise RuntimeError("boom")
    assert list((tmp_path / S.EPISODES_DIR).iterdir()) == []
    with pytest.raises(ValueError, match="left image"):
        with EpisodeWriter(tmp_path, "s", 5, CAM, GRID) as w3:
            w3.add_frame(**dict(frame, left=np.zeros((10, 10, 3), np.uint8)))
    _write_one(tmp_path, index=1)
    with pytest.raises(FileExistsError):
        EpisodeWriter(tmp_path, "s", 1, CAM, GRID)


def test_reader_index_and_splits(dataset):
    with DatasetReader(dataset) as ds:
        assert len(ds.episodes()) == 10
        keys = [e.key for e in ds.episodes()]
        assert len(set(keys)) == 10
        for e in ds.episodes():
            assert e.split == S.split_of(e.scene, e.index)
        assert {e.split for e in ds.episodes("val")} == {K.VAL}
        assert len(ds.episodes("train")) + len(ds.episodes("val")) == 10
        split_json = json.loads((dataset / S.SPLIT_FILE).read_text())
        assert sorted(split_json[K.VAL]) == sorted(e.key for e in ds.episodes("val"))


# -- validation ----------------------------------------------------------------------------------
def test_validate_accepts_a_good_dataset(dataset):
    report = validate_dataset(dataset)
    assert report.ok, [str(p) for p in report.errors]
    assert report.episodes == 10 and report.frames == sum(4 + i % 2 for i in range(5)) * 2


def test_validate_names_a_truncated_file(dataset, tmp_path):
    root = _copy(dataset, tmp_path)
    victim = episode_files(root)[3]
    data = victim.read_bytes()
    victim.write_bytes(data[: len(data) // 2])
    report = validate_dataset(root)
    assert not report.ok
    (bad,) = report.errors
    assert bad.file.endswith(victim.name)
    scene, ep_id = S.parse_episode_filename(victim.name)
    assert bad.episode == f"{scene}/{ep_id}"
    assert "truncated or corrupt" in bad.message or "corrupt" in bad.message


def test_validate_finds_corrupt_image_data(dataset, tmp_path):
    root = _copy(dataset, tmp_path)
    victim = episode_files(root)[0]
    with h5py.File(victim, "r") as f:
        offset = f[K.LEFT].id.get_chunk_info(1).byte_offset
    with open(victim, "r+b") as fh:  # scribble over the compressed bytes of one image
        fh.seek(offset + 10)
        fh.write(b"\xff" * 200)
    report = validate_dataset(root)
    assert not report.ok
    assert any(p.file.endswith(victim.name) and "corrupt" in p.message for p in report.errors)


def test_validate_checks_values(tmp_path):
    path, _ = _write_one(tmp_path, action=(0.9, 0.0))  # v above the robot's 0.5 m/s
    report = validate_dataset(tmp_path)
    assert any("outside the robot's limits" in p.message and p.episode == "s/00000" for p in report.errors)
    with h5py.File(path, "r+") as f:
        f[K.GOAL][1] = [np.nan, 1.0, 0.0]
    report = validate_dataset(tmp_path)
    assert any("non-finite" in p.message and "step 1" in p.message for p in report.errors)


def test_validate_finds_duplicate_ids_and_missing_meta(dataset, tmp_path):
    root = _copy(dataset, tmp_path)
    first = episode_files(root)[0]
    shutil.copy(first, first.with_name(first.name.replace("__0000", "__0009")))
    report = validate_dataset(root)
    assert any("duplicate episode id" in p.message for p in report.errors)
    assert any("file name says" in p.message for p in report.errors)
    (root / S.META_FILE).unlink()
    report = validate_dataset(root)
    assert not report.ok and report.errors[0].file == S.META_FILE


def test_info_counts(dataset):
    info = dataset_info(dataset)
    assert info["episodes"] == 10 and info["resolution"] == [64, 48]
    assert sum(c["episodes"] for c in info["per_scene"].values()) == 10
    assert info["per_split"][K.TRAIN]["frames"] + info["per_split"][K.VAL]["frames"] == info["frames"]
    assert 0 < info["bytes_per_frame"] < info["size_bytes"]


# -- torch Dataset -------------------------------------------------------------------------------
def test_demo_dataset_samples(dataset):
    ds = DemoDataset(dataset, split="all")
    assert ds._handles._open == {}  # nothing opened until a sample is asked for
    assert len(ds) == dataset_info(dataset)["frames"]
    s = ds[len(ds) - 1]
    assert set(s) == set(S.TRAINING_KEYS)
    assert s[K.LEFT].shape == (3, 48, 64) and s[K.LEFT].dtype == torch.uint8
    assert s[K.VOXELS].shape == (64, 64, 64) and s[K.VOXELS].dtype == torch.uint8
    assert s[K.GOAL].dtype == torch.float32 and s[K.GOAL].shape == (3,)
    assert s[K.ACTION].dtype == torch.float32 and s[K.ACTION].shape == (2,)
    # the last flat index is the last frame of the last episode
    last = ds.episodes[-1]
    assert ds.locate(len(ds) - 1) == (len(ds.episodes) - 1, last.num_frames - 1)
    ref = EpisodeReader(last.path).frame(last.num_frames - 1)
    assert np.array_equal(s[K.LEFT].permute(1, 2, 0).numpy(), ref[K.LEFT])
    with pytest.raises(IndexError):
        ds[len(ds)]


def test_demo_dataset_pooled_grids_depth_and_layout(dataset):
    full = DemoDataset(dataset, split="train", keys=(K.VOXELS,))
    for n in (16, 4):
        pooled = DemoDataset(dataset, split="train", keys=(K.VOXELS, K.DEPTH, K.LEFT), grid_n=n, image_layout="hwc")
        s = pooled[2]
        assert s[K.VOXELS].shape == (n, n, n)
        assert np.array_equal(s[K.VOXELS].numpy(), pool_grid(full[2][K.VOXELS].numpy(), n))
        assert s[K.DEPTH].shape == (48, 64) and s[K.DEPTH].dtype == torch.float32
        assert s[K.LEFT].shape == (48, 64, 3)
    with pytest.raises(ValueError, match="grid_n"):
        DemoDataset(dataset, grid_n=48)
    with pytest.raises(ValueError, match="unknown sample keys"):
        DemoDataset(dataset, keys=("rgb",))


def test_demo_dataset_splits_partition_frames(dataset):
    tr, va, al = (DemoDataset(dataset, split=s) for s in (K.TRAIN, K.VAL, "all"))
    assert len(tr) + len(va) == len(al) and len(va) > 0
    assert {e.key for e in tr.episodes}.isdisjoint({e.key for e in va.episodes})


def test_demo_dataset_in_dataloader_workers(dataset):
    ds = DemoDataset(dataset, split="all", keys=(K.GOAL, K.ACTION, K.VOXELS), grid_n=4)
    ds[0]  # the parent has an open handle now; the forked worker must not reuse it
    loader = torch.utils.data.DataLoader(ds, batch_size=8, shuffle=True, num_workers=1, generator=torch.Generator().manual_seed(0))
    n = 0
    for batch in loader:
        assert batch[K.VOXELS].shape[1:] == (4, 4, 4) and batch[K.GOAL].shape[1:] == (3,)
        n += batch[K.GOAL].shape[0]
    assert n == len(ds)


# -- CLI -----------------------------------------------------------------------------------------
def test_cli_info_and_validate(dataset, tmp_path, capsys):
    from stereonav.cli.main import main

    assert main(["dataset", "info", str(dataset), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["episodes"] == 10
    assert main(["dataset", "validate", str(dataset), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ok"] is True
    root = _copy(dataset, tmp_path)
    victim = episode_files(root)[1]
    victim.write_bytes(victim.read_bytes()[:1000])
    assert main(["dataset", "validate", str(root)]) == 1
    out = capsys.readouterr().out
    assert victim.name in out and "INVALID" in out
    assert main(["dataset", "info", str(tmp_path / "nothing")]) == 2  # clean one-line error
    assert "not a stereonav dataset" in capsys.readouterr().err


def test_packed_pooling_equals_pool_grid():
    rng = np.random.default_rng(3)
    for p in (0.0, 0.003, 0.05, 0.5):
        occ = (rng.random((64, 64, 64)) < p).astype(np.uint8)
        bits = S.pack_voxels(occ)
        for m in (64, 32, 16, 8, 4, 2, 1):
            assert np.array_equal(S.pool_packed_voxels(bits, 64, m), pool_grid(occ, m)), (p, m)
    one = np.zeros((64, 64, 64), np.uint8)
    one[63, 0, 17] = 1  # lands in 16³ voxel [15, 0, 4] and 4³ voxel [3, 0, 1]
    assert np.argwhere(S.pool_packed_voxels(S.pack_voxels(one), 64, 16)).tolist() == [[15, 0, 4]]
    assert np.argwhere(S.pool_packed_voxels(S.pack_voxels(one), 64, 4)).tolist() == [[3, 0, 1]]
    with pytest.raises(ValueError):
        S.pool_packed_voxels(bits, 64, 48)
