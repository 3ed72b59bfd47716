"""An interrupted collection is not a complete dataset: meta.json records the requested episodes,
``validate`` reports the missing ones, ``info`` counts against them and survives a bad file."""

from __future__ import annotations

import json

from stereonav.cli.main import main
from stereonav.datasets import schema as S
from stereonav.datasets.reader import episode_files
from stereonav.datasets.validate import dataset_info, validate_dataset
from stereonav.geometry.camera import CameraSpec
from stereonav.pipeline.collect import CollectConfig, prepare_output, refresh_split, requested_episodes
from synthetic_dataset import write_synthetic_dataset

CAM = CameraSpec(32, 24)


def test_requested_episodes_are_merged_spans():
    cfg = CollectConfig(scenes=("a", "b"), episodes_per_scene=20)
    assert requested_episodes(cfg) == {"a": [[0, 20]], "b": [[0, 20]]}
    assert requested_episodes(cfg, {"a": [[0, 10]], "c": [[0, 5]]}) == {"a": [[0, 20]], "b": [[0, 20]], "c": [[0, 5]]}
    dagger = CollectConfig(scenes=("a",), episodes_per_scene=5, dagger_checkpoint="m.pt", dagger_round=2)
    assert requested_episodes(dagger, {"a": [[0, 20]]}) == {"a": [[0, 20], [2000, 2005]]}


def test_collect_records_the_request_in_meta_and_resume_extends_it(tmp_path):
    out = tmp_path / "d"
    prepare_output(out, CollectConfig(scenes=("apartment_0",), episodes_per_scene=4, resolution=(32, 24)), resume=False)
    assert json.loads((out / S.META_FILE).read_text())[S.REQUESTED_FIELD] == {"apartment_0": [[0, 4]]}
    prepare_output(out, CollectConfig(scenes=("apartment_0", "apartment_1"), episodes_per_scene=6,
                                      resolution=(32, 24)), resume=True)
    assert json.loads((out / S.META_FILE).read_text())[S.REQUESTED_FIELD] == {
        "apartment_0": [[0, 6]], "apartment_1": [[0, 6]]}


def _partial(tmp_path):
    root = write_synthetic_dataset(tmp_path / "ds", scenes=("synth_a", "synth_b"), episodes_per_scene=10, frames=2,
                                   camera=CAM)
    files = episode_files(root)
    for f in files[14:]:  # the collection was stopped after 14 of the 20 ...
        f.unlink()
    refresh_split(root)  # ... and, as collect does on the way out, listed what it wrote
    return root


def test_validate_reports_missing_episodes(tmp_path, capsys):
    root = _partial(tmp_path)
    report = validate_dataset(root, full=False)
    assert not report.ok and report.episodes == 14 and report.requested == 20 and len(report.missing) == 6
    assert any("6 of the 20 requested episodes are missing" in p.message for p in report.errors)
    partial = validate_dataset(root, full=False, allow_partial=True)
    assert partial.ok and any("missing" in p.message for p in partial.warnings)

    assert main(["dataset", "validate", str(root), "--quick"]) == 1
    out = capsys.readouterr().out
    assert "INVALID" in out and "14 valid episodes of 20 requested" in out
    assert main(["dataset", "validate", str(root), "--quick", "--allow-partial"]) == 0
    assert "OK: 14 valid episodes of 20 requested" in capsys.readouterr().out


def test_info_counts_against_the_request(tmp_path, capsys):
    root = _partial(tmp_path)
    info = dataset_info(root)
    assert info["episodes"] == 14 and info["requested"] == 20 and info["missing"] == 6
    assert main(["dataset", "info", str(root)]) == 0
    out = capsys.readouterr().out
    assert "14/20 episodes" in out and "6 requested episodes missing" in out
    assert "synth_b" in out and "/10 episodes" in out


def test_info_reports_a_bad_file_and_summarises_the_rest(tmp_path, capsys):
    root = write_synthetic_dataset(tmp_path / "ds", episodes_per_scene=3, frames=2, camera=CAM)
    victim = episode_files(root)[1]
    victim.write_bytes(victim.read_bytes()[:100])
    info = dataset_info(root)
    assert info["episodes"] == 5 and [b["file"] for b in info["bad_files"]] == [str(victim.relative_to(root))]
    assert info["missing"] == 0  # the damaged one is there, only unreadable
    assert main(["dataset", "info", str(root)]) == 1
    out = capsys.readouterr().out
    assert "BAD FILE" in out and victim.name in out and "5/6 episodes" in out
