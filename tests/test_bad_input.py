"""Bad input ends in one clear line and exit status 2, never a traceback, and writes nothing."""

from __future__ import annotations

import os

import pytest
import torch

from stereonav.cli.main import main
from stereonav.errors import CheckpointError
from stereonav.policy.checkpoint import read_checkpoint


def test_empty_checkpoint(tmp_path):
    path = tmp_path / "model.pt"
    path.write_bytes(b"")
    with pytest.raises(CheckpointError, match=r"empty \(0 bytes"):
        read_checkpoint(path)


def test_garbage_checkpoint_gets_no_weights_only_false_advice(tmp_path):
    path = tmp_path / "model.pt"
    path.write_bytes(os.urandom(4096))
    with pytest.raises(CheckpointError, match="not a readable checkpoint") as info:
        read_checkpoint(path)
    assert "weights_only" not in str(info.value)


def test_truncated_checkpoint(tmp_path):
    good = tmp_path / "good.pt"
    torch.save({"format": "stereonav-checkpoint"}, good)
    cut = tmp_path / "cut.pt"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(CheckpointError, match="not a readable checkpoint") as info:
        read_checkpoint(cut)
    assert "weights_only" not in str(info.value)


def test_checkpoint_holding_code_is_refused_without_torchs_advice(tmp_path):
    path = tmp_path / "model.pt"
    torch.save({"format": "stereonav-checkpoint", "obj": CheckpointError("x")}, path)
    with pytest.raises(CheckpointError, match="could run code") as info:
        read_checkpoint(path)
    assert "weights_only" not in str(info.value)


def test_directory_as_checkpoint_says_it_is_a_directory(tmp_path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "model.pt").write_bytes(b"x")
    with pytest.raises(CheckpointError, match="is a directory, not a checkpoint file .*model.pt"):
        read_checkpoint(tmp_path / "run")


def test_eval_with_an_empty_checkpoint_is_rc_2(tmp_path, capsys):
    path = tmp_path / "model.pt"
    path.write_bytes(b"")
    rc = main(["eval", "--method", "snn", "--checkpoint", str(path), "--scenes", "apartment_5",
               "--episodes-per-scene", "1", "--out", str(tmp_path / "ev"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "empty" in err and "Traceback" not in err


@pytest.mark.parametrize("flags, message", [
    (["--episodes-per-scene", "0"], "--episodes-per-scene must be at least 1, got 0"),
    (["--episodes-per-scene", "-1"], "--episodes-per-scene must be at least 1, got -1"),
    (["--episodes-per-scene", "2", "--workers", "0"], "--workers must be at least 1, got 0"),
    (["--episodes-per-scene", "1", "--dart-noise", "-1", "0.1"], "dart_noise must be two finite σ ≥ 0"),
])
def test_collect_counts_below_one_are_rc_2_and_write_nothing(tmp_path, capsys, flags, message):
    out = tmp_path / "demos"
    rc = main(["collect", "--scenes", "apartment_0", "--out", str(out), "--no-progress", *flags])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert message in err
    assert not out.exists()


def test_eval_refuses_a_validation_scene_set_on_the_test_episodes(tmp_path, capsys):
    rc = main(["eval", "--method", "expert", "--scenes", "val-novel-look", "--episodes-per-scene", "1",
               "--out", str(tmp_path / "ev"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "--scenes val-novel-look is a validation set: use it with --episode-set val" in err
    assert not (tmp_path / "ev").exists()
