"""``stereonav dataset merge``: the union of datasets, split kept, disagreeing sources refused."""

from __future__ import annotations

import json

import pytest

from stereonav import constants as K
from stereonav.cli.main import main
from stereonav.datasets import schema as S
from stereonav.datasets.merge import merge_datasets
from stereonav.datasets.reader import DatasetError, DatasetReader, read_meta, scan_episodes
from stereonav.datasets.validate import validate_dataset
from stereonav.datasets.writer import write_meta
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec
from synthetic_dataset import write_synthetic_dataset, write_synthetic_episode

CAM = CameraSpec(64, 48)


@pytest.fixture()
def two(tmp_path):
    a = write_synthetic_dataset(tmp_path / "a", scenes=("synth_a", "synth_b"), episodes_per_scene=5, camera=CAM)
    b = write_synthetic_dataset(tmp_path / "b", scenes=("synth_c",), episodes_per_scene=5, camera=CAM)
    return a, b


def test_merge_is_the_union_with_each_episode_in_its_own_split(two, tmp_path):
    a, b = two
    counts = merge_datasets([a, b], tmp_path / "ab")
    merged = scan_episodes(tmp_path / "ab")
    sources = scan_episodes(a) + scan_episodes(b)
    assert counts["episodes"] == 15 == len(merged)
    assert counts["frames"] == sum(e.num_frames for e in sources)
    assert {(e.key, e.split) for e in merged} == {(e.key, e.split) for e in sources}
    meta = read_meta(tmp_path / "ab")
    assert meta["scenes"] == ["synth_a", "synth_b", "synth_c"]
    assert meta[S.REQUESTED_FIELD] == {"synth_a": [[0, 5]], "synth_b": [[0, 5]], "synth_c": [[0, 5]]}
    assert len(meta["config"]["merged_from"]) == 2
    split = json.loads((tmp_path / "ab" / S.SPLIT_FILE).read_text())
    assert len(split[K.VAL]) == counts["val_episodes"] == 3  # one in five per scene
    assert validate_dataset(tmp_path / "ab", full=True).ok
    # the frames read back equal the source's
    with DatasetReader(a) as ra, DatasetReader(tmp_path / "ab") as rm:
        ea = next(e for e in ra.episodes() if e.key == "synth_a/00001")
        em = next(e for e in rm.episodes() if e.key == "synth_a/00001")
        fa, fm = ra.frame(ea, 1, keys=(K.LEFT, K.VOXELS)), rm.frame(em, 1, keys=(K.LEFT, K.VOXELS))
    assert (fa[K.LEFT] == fm[K.LEFT]).all() and (fa[K.VOXELS] == fm[K.VOXELS]).all()


def test_merge_of_one_scene_in_two_datasets_joins_its_requested_ranges(tmp_path):
    a = write_synthetic_dataset(tmp_path / "a", scenes=("synth_a",), episodes_per_scene=3, camera=CAM)
    b = write_synthetic_dataset(tmp_path / "b", scenes=("synth_a",), episodes_per_scene=0, camera=CAM)
    for i in (3, 4, 7):  # collect --resume --episodes-per-scene 8 would have asked for 3..7
        write_synthetic_episode(b, "synth_a", i, 4, CAM, GridSpec())
    meta = read_meta(b)
    meta[S.REQUESTED_FIELD] = {"synth_a": [[3, 5], [7, 8]]}
    write_meta(b, meta)
    merge_datasets([b, a], tmp_path / "ab")
    assert read_meta(tmp_path / "ab")[S.REQUESTED_FIELD] == {"synth_a": [[0, 5], [7, 8]]}
    assert [e.index for e in scan_episodes(tmp_path / "ab")] == [0, 1, 2, 3, 4, 7]


def test_merge_refuses_an_episode_held_twice(tmp_path):
    a = write_synthetic_dataset(tmp_path / "a", scenes=("synth_a",), episodes_per_scene=3, camera=CAM)
    b = write_synthetic_dataset(tmp_path / "b", scenes=("synth_a",), episodes_per_scene=3, camera=CAM)
    with pytest.raises(DatasetError, match="synth_a__00000.h5 is in both"):
        merge_datasets([a, b], tmp_path / "ab")
    assert not (tmp_path / "ab").exists()


def test_merge_refuses_sources_collected_differently(tmp_path):
    a = write_synthetic_dataset(tmp_path / "a", scenes=("synth_a",), episodes_per_scene=2, camera=CAM)
    b = write_synthetic_dataset(tmp_path / "b", scenes=("synth_b",), episodes_per_scene=2, camera=CameraSpec(80, 48))
    with pytest.raises(DatasetError, match="field 'camera'"):
        merge_datasets([a, b], tmp_path / "ab")
    assert not (tmp_path / "ab").exists() and not list(tmp_path.glob(".ab*"))


def test_merge_cli_never_overwrites(two, tmp_path, capsys):
    a, b = two
    out = tmp_path / "ab"
    assert main(["dataset", "merge", str(a), str(b), "--out", str(out)]) == 0
    assert "15 episodes" in capsys.readouterr().out
    before = sorted(p.name for p in (out / S.EPISODES_DIR).iterdir())
    assert main(["dataset", "merge", str(a), str(b), "--out", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert sorted(p.name for p in (out / S.EPISODES_DIR).iterdir()) == before
    assert main(["dataset", "merge", str(a), "--out", str(tmp_path / "x")]) == 2  # one source
    assert main(["dataset", "info", str(a), str(b)]) == 2
