"""The reproduction's stage bookkeeping (reproduce.json): shared by several ``--only`` processes."""

import json

from stereonav.evaluation.reproduce import RUNS, _mark, _state


def test_mark_keeps_stages_another_process_finished(tmp_path):
    # process 1 loaded the state before process 2 finished "train:gt-grid"
    mine = _state(tmp_path)
    other = {"done": ["collect", "train:gt-grid"]}
    (tmp_path / "reproduce.json").write_text(json.dumps(other))
    _mark(tmp_path, mine, "train:snn")
    on_disk = json.loads((tmp_path / "reproduce.json").read_text())
    assert set(on_disk["done"]) == {"collect", "train:gt-grid", "train:snn"}
    assert not (tmp_path / "reproduce.json.tmp").exists()


def test_mark_is_idempotent(tmp_path):
    state = _state(tmp_path)
    _mark(tmp_path, state, "collect")
    _mark(tmp_path, state, "collect")
    assert json.loads((tmp_path / "reproduce.json").read_text())["done"] == ["collect"]


def test_run_names_are_unique_and_main_table_methods_reported():
    names = [r.name for r in RUNS]
    assert len(names) == len(set(names))
    assert {r.report_as for r in RUNS if r.report_as} == {"snn", "gt-grid", "resnet", "mono-depth", "stereo-depth", "sgbm"}
