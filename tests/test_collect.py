"""Demonstration collection: episode sampling rules, output checks, and kill -9 → --resume → validate."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from stereonav.datasets import schema as S
from stereonav.datasets.reader import episode_files, scan_episodes, temporary_files
from stereonav.datasets.validate import validate_dataset
from stereonav.errors import DatasetError, StereoNavError
from stereonav.navigation.geodesic import geodesic_distance
from stereonav.pipeline.collect import (
    CollectConfig,
    episode_rng,
    overlaps_evaluation,
    prepare_output,
    resolve_scenes,
    sample_demo_episode,
)
from synthetic_maps import rooms_map

REPO = Path(__file__).resolve().parents[1]


# -- sampling ----------------------------------------------------------------------------------------
def test_episode_streams_are_independent_and_reproducible():
    a = episode_rng(0, "apartment_0", 3, 0).random(4)
    assert np.array_equal(a, episode_rng(0, "apartment_0", 3, 0).random(4))
    for other in (episode_rng(1, "apartment_0", 3, 0), episode_rng(0, "apartment_1", 3, 0),
                  episode_rng(0, "apartment_0", 4, 0), episode_rng(0, "apartment_0", 3, 1)):
        assert not np.array_equal(a, other.random(4))


def test_overlaps_evaluation_needs_both_start_and_goal_close():
    ev = np.array([[1.0, 1.0, 5.0, 5.0]])  # start (1, 1), goal (5, 5)
    assert overlaps_evaluation((1.3, 1.0), (5.5, 5.0), ev)  # 0.3 m and 0.5 m away
    assert not overlaps_evaluation((1.6, 1.0), (5.0, 5.0), ev)  # start 0.6 m away
    assert not overlaps_evaluation((1.0, 1.0), (6.2, 5.0), ev)  # goal 1.2 m away
    assert not overlaps_evaluation((1.0, 1.0), (5.0, 5.0), np.zeros((0, 4)))


def test_sample_demo_episode_is_a_function_of_its_id_and_avoids_eval():
    occ = rooms_map(seed=5, width=9.0, height=9.0)
    none = np.zeros((0, 4))
    ep = sample_demo_episode("synth", occ, seed=0, index=2, attempt=0, eval_sg=none)
    again = sample_demo_episode("synth", occ, seed=0, index=2, attempt=0, eval_sg=none)
    assert ep == again and ep.episode_id == "00002"
    assert 2.0 <= ep.geodesic_distance <= 10.0
    assert ep.geodesic_distance == pytest.approx(geodesic_distance(occ, ep.start[:2], ep.goal), abs=1e-3)
    assert sample_demo_episode("synth", occ, 0, 3, 0, none).start != ep.start
    assert sample_demo_episode("synth", occ, 0, 2, 1, none).start != ep.start
    # an evaluation episode right on top of the first draw pushes the sampler to another pair
    ev = np.array([[ep.start[0], ep.start[1], ep.goal[0], ep.goal[1]]])
    moved = sample_demo_episode("synth", occ, 0, 2, 0, ev)
    assert not overlaps_evaluation(moved.start[:2], moved.goal, ev)


def test_resolve_scenes_refuses_novel_scenes():
    assert resolve_scenes(["seen"]) == ["apartment_0", "apartment_1", "apartment_2", "apartment_3", "apartment_4"]
    assert resolve_scenes(["apartment_1", "apartment_1"]) == ["apartment_1"]
    with pytest.raises(StereoNavError, match="novel"):
        resolve_scenes(["office_0"])
    assert resolve_scenes(["office_0"], allow_novel=True) == ["office_0"]


# -- output directory checks ---------------------------------------------------------------------------
def test_prepare_output_refuses_overwrite_and_mismatched_resume(tmp_path):
    cfg = CollectConfig(scenes=("apartment_0",), episodes_per_scene=2, resolution=(64, 48))
    out = tmp_path / "d"
    assert prepare_output(out, cfg, resume=False) == (set(), 0)
    with pytest.raises(DatasetError, match="--resume"):
        prepare_output(out, cfg, resume=False)
    other = CollectConfig(scenes=("apartment_0",), episodes_per_scene=2, resolution=(96, 48))
    with pytest.raises(DatasetError, match="resolution"):
        prepare_output(out, other, resume=True)
    (out / S.EPISODES_DIR / ".apartment_0__00001.h5.tmp").write_bytes(b"partial")
    more = CollectConfig(scenes=("apartment_0", "apartment_1"), episodes_per_scene=5, resolution=(64, 48))
    existing, removed = prepare_output(out, more, resume=True)
    assert existing == set() and removed == 1 and temporary_files(out) == []
    import json

    meta = json.loads((out / S.META_FILE).read_text())
    assert meta["scenes"] == ["apartment_0", "apartment_1"] and meta["config"]["episodes_per_scene"] == 5
    assert meta["config"]["expert_controller"] == "pursuit"
    with pytest.raises(DatasetError, match="expert_controller"):
        prepare_output(out, CollectConfig(scenes=("apartment_0",), episodes_per_scene=2, resolution=(64, 48),
                                          expert_controller="proportional"), resume=True)
    # a dataset from before the field existed was made by the pursuit expert
    del meta["config"]["expert_controller"]
    (out / S.META_FILE).write_text(json.dumps(meta))
    prepare_output(out, cfg, resume=True)


# -- the real thing: kill -9 mid-collection, resume, validate ------------------------------------------------
def _collect_cmd(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "stereonav.cli.main", "collect", "--scenes", "apartment_0", "apartment_1",
            "--episodes-per-scene", "3", "--out", str(out), "--workers", "1", "--resolution", "64", "48",
            "--no-progress", *extra]


def test_sigkill_then_resume_leaves_whole_unique_episodes(tmp_path):
    out = tmp_path / "demos"
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    # own session: SIGKILL reaches the parent and its spawned worker at once, like an OOM kill of the job
    proc = subprocess.Popen(_collect_cmd(out), cwd=REPO, env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 120
        while not episode_files(out):  # wait for the first finished episode ...
            assert proc.poll() is None, proc.stdout.read().decode()
            assert time.monotonic() < deadline, "no episode written in 120 s"
            time.sleep(0.02)
        while not temporary_files(out) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)  # ... and, if we can catch it, for the next one to be half-written
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    killed_with = {p.name for p in episode_files(out)}
    tmp_left = temporary_files(out)
    assert 1 <= len(killed_with) < 6, "the kill came too late to interrupt the collection"
    # what survived the kill is whole: every visible episode validates
    partial = validate_dataset(out, allow_partial=True)
    assert partial.ok, [str(p) for p in partial.errors]
    assert partial.episodes == len(killed_with)
    assert len(partial.missing) == 6 - len(killed_with)
    assert not validate_dataset(out).ok  # without --allow-partial, an interrupted collection is not valid

    done = subprocess.run(_collect_cmd(out, "--resume"), cwd=REPO, env=env, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    assert "already there" in done.stdout
    assert temporary_files(out) == []
    if tmp_left:  # the kill caught an episode half-written: resume removed it (and wrote it whole)
        assert f"{len(tmp_left)} unfinished removed" in done.stdout
    report = validate_dataset(out)
    assert report.ok, [str(p) for p in report.errors]
    keys = [e.key for e in scan_episodes(out)]
    expected = {f"{s}/{S.episode_id(i)}" for s in ("apartment_0", "apartment_1") for i in range(3)}
    assert len(keys) == len(set(keys)) == 6 and set(keys) == expected
    assert killed_with <= {p.name for p in episode_files(out)}
    assert not any(w.message for w in report.warnings if "split.json" in w.file and "not listed" in w.message)

    # each episode is the function of its id that an uninterrupted run would have written
    from stereonav.datasets.reader import EpisodeReader
    from stereonav.geometry.camera import CameraSpec
    from stereonav.pipeline.collect import eval_starts_goals
    from stereonav.sim.world import World

    world = World(CameraSpec(64, 48))
    for e in scan_episodes(out):
        world.load(e.scene)
        r = EpisodeReader(e.path)
        ref = sample_demo_episode(e.scene, world.occupancy_map(), 0, e.index, int(r.attrs["attempt"]), eval_starts_goals(e.scene))
        assert np.allclose(r.attrs["start"], ref.start) and np.allclose(r.attrs["goal_xy"], ref.goal)
        assert r.attrs["light_seed"] == ref.light_seed
        assert np.allclose(r.small("pose")[0], ref.start)
        r.close()
    world.close()


class StandStill:
    """A privileged agent that never moves: every attempt times out."""

    privileged = True

    def reset(self, info):
        assert "occupancy_map" in info and "pose" in info and "goal_xy" in info

    def act(self, observation, info):
        return np.zeros(2, np.float32)


class _ListQueue(list):
    put = list.append


def test_worker_discards_failed_attempts_and_names_the_episode(tmp_path):
    from stereonav.pipeline import collect as C

    out = tmp_path / "d"
    cfg = CollectConfig(scenes=("apartment_0",), episodes_per_scene=1, resolution=(64, 48), max_steps=3,
                        agent=f"{__name__}:StandStill")
    prepare_output(out, cfg, resume=False)
    q = _ListQueue()
    C._init_worker(str(out), cfg.to_dict(), q)  # the worker's code, in this process
    try:
        with pytest.raises(StereoNavError, match=r"failed 8 times on episode apartment_0/00000 .*after 3 steps"):
            C.collect_episode("apartment_0", 0)
    finally:
        if C._WORKER.get("world") is not None:
            C._WORKER["world"].close()
        C._WORKER.clear()
    assert sum(q) == 8 * 3  # every attempt recorded its 3 frames ...
    assert list((out / S.EPISODES_DIR).iterdir()) == []  # ... and none of them was kept, not even as a tmp file


# -- DAgger ------------------------------------------------------------------------------------------
def _label_mismatch(path) -> float:
    """Mean |distance moved − label v·dt| + |turn − label ω·dt| per step: ~0 when the labeller drove."""
    from stereonav.constants import ACTION, POSE
    from stereonav.datasets.reader import EpisodeReader

    r = EpisodeReader(path)
    try:
        poses, actions = r.small(POSE), r.small(ACTION)
    finally:
        r.close()
    moved = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1)  # (T-1,)
    turned = np.angle(np.exp(1j * np.diff(poses[:, 2])))  # (T-1,), wrapped to (-π, π]
    return float(np.mean(np.abs(moved - actions[:-1, 0] * 0.2) + np.abs(turned - actions[:-1, 1] * 0.2)))


def test_dagger_round_lets_the_model_drive_and_the_expert_label(tmp_path):
    import torch

    from stereonav.datasets.reader import read_meta
    from stereonav.geometry import CameraSpec
    from stereonav.pipeline import collect as C
    from stereonav.policy import build_model
    from stereonav.policy.checkpoint import save_checkpoint

    out = tmp_path / "d"
    demo = CollectConfig(scenes=("apartment_0",), episodes_per_scene=1, resolution=(64, 48), max_steps=150)
    torch.manual_seed(0)
    model = build_model("gt-grid", camera=CameraSpec(64, 48))
    ckpt = save_checkpoint(tmp_path / "gt.pt", model, model.config, "gt-grid")
    dagger = CollectConfig(scenes=("apartment_0",), episodes_per_scene=1, resolution=(64, 48), max_steps=25,
                           dagger_checkpoint=str(ckpt), dagger_round=2)
    assert dagger.identity() == CollectConfig(**{**demo.to_dict(), "scenes": demo.scenes, "resolution": (64, 48),
                                                 "max_steps": 25}).identity()
    with pytest.raises(DatasetError, match="extends a demonstration dataset"):
        C.collect(out, dagger, workers=1, progress=False)
    C.collect(out, demo, workers=1, progress=False)
    other = build_model("gt-grid", camera=CameraSpec(96, 54))
    wrong = save_checkpoint(tmp_path / "gt96.pt", other, other.config, "gt-grid")
    with pytest.raises(StereoNavError, match=r"sees \(96, 54\) images, the dataset is \(64, 48\)"):
        C.collect(out, CollectConfig(**{**dagger.to_dict(), "scenes": dagger.scenes, "resolution": (64, 48),
                                        "dagger_checkpoint": str(wrong)}), workers=1, progress=False)
    assert len(episode_files(out)) == 1  # refused before anything was written
    q = _ListQueue()
    C._init_worker(str(out), dataclass_dict(dagger), q)  # the worker's code, in this process
    try:
        done = C.collect_episode("apartment_0", dagger.episode_index(0))
    finally:
        if C._WORKER.get("world") is not None:
            C._WORKER["world"].close()
        C._WORKER.clear()
    assert done["key"] == "apartment_0/02000" and done["frames"] == sum(q) > 1
    [demo_file] = [p for p in episode_files(out) if "00000" in p.name]
    [dagger_file] = [p for p in episode_files(out) if "02000" in p.name]
    info = {e.key: e for e in scan_episodes(out)}
    assert info["apartment_0/00000"].success  # a demonstration is kept only when the expert succeeds
    assert isinstance(info["apartment_0/02000"].success, bool)  # a rollout is kept either way
    # in the demonstration the labeller drove; in the DAgger rollout the (untrained) model did
    assert _label_mismatch(demo_file) < 0.01 < _label_mismatch(dagger_file)
    assert read_meta(out)["config"]["resolution"] == [64, 48]
    with pytest.raises(ValueError, match="dagger_round"):
        CollectConfig(scenes=("apartment_0",), episodes_per_scene=1, dagger_checkpoint=str(ckpt), dagger_round=0)
    with pytest.raises(ValueError, match="at most 1000 demonstrations"):
        CollectConfig(scenes=("apartment_0",), episodes_per_scene=1001)


def dataclass_dict(cfg: CollectConfig) -> dict:
    return cfg.to_dict()
