"""The reproduction's stage bookkeeping (reproduce.json): shared by several ``--only`` processes."""

import json

import pytest

from stereonav.methods import reproduction_runs
from stereonav.pipeline.reproduce import _mark, _state

RUNS = reproduction_runs()


def test_mark_keeps_stages_another_process_finished(tmp_path):
    # process 1 loaded the state before process 2 finished "train:gt-grid"
    mine = _state(tmp_path)
    other = {"done": ["collect", "train:gt-grid"]}
    (tmp_path / "reproduce.json").write_text(json.dumps(other))
    _mark(tmp_path, mine, "train:snn")
    on_disk = json.loads((tmp_path / "reproduce.json").read_text())
    assert set(on_disk["done"]) == {"collect", "train:gt-grid", "train:snn"}
    assert not (tmp_path / "reproduce.json.tmp").exists()


def test_mark_never_rewrites_the_stored_preset(tmp_path):
    (tmp_path / "reproduce.json").write_text(json.dumps({"done": ["collect"], "preset": {"name": "cpu", "v": 2}}))
    stale = {"done": [], "preset": {"name": "cpu", "v": 1}}  # a process that read the state earlier
    _mark(tmp_path, stale, "train:snn")
    on_disk = json.loads((tmp_path / "reproduce.json").read_text())
    assert on_disk["preset"] == {"name": "cpu", "v": 2} and set(on_disk["done"]) == {"collect", "train:snn"}
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    _mark(fresh, {"done": [], "preset": {"name": "smoke"}}, "collect")  # the first mark stores it
    assert json.loads((fresh / "reproduce.json").read_text())["preset"] == {"name": "smoke"}


def test_mark_is_idempotent(tmp_path):
    state = _state(tmp_path)
    _mark(tmp_path, state, "collect")
    _mark(tmp_path, state, "collect")
    assert json.loads((tmp_path / "reproduce.json").read_text())["done"] == ["collect"]


def test_run_names_are_unique_and_main_table_methods_reported():
    names = [r.name for r in RUNS]
    assert len(names) == len(set(names))
    assert {r.report_as for r in RUNS if r.report_as} == {"snn", "gt-grid", "resnet", "mono-depth", "stereo-depth", "sgbm",
                                                         "planner-gt", "planner-sgbm", "planner-snn"}
    assert [r.name for r in RUNS if not r.trained] == ["planner-gt", "planner-sgbm", "planner-snn"]


def test_planner_runs_need_no_demonstrations_and_planner_snn_needs_the_snn_model(tmp_path):
    from stereonav.errors import StereoNavError
    from stereonav.pipeline.reproduce import reproduce

    run = next(r for r in RUNS if r.name == "planner-snn")
    with pytest.raises(StereoNavError, match="train the snn run first"):
        reproduce("smoke", tmp_path, runs=(run,), progress=False, skip_cost=True)
    assert not (tmp_path / "data").exists()  # no collection for a planner-only reproduction


def test_cost_table_from_bench_rows_feeds_the_report():
    from stereonav.evaluation.report import cost_table_markdown
    from stereonav.pipeline.reproduce import _cost_table

    bench = {"threads": 2, "load_average_start": [0.5], "load_average_end": [0.7], "rows": [
        {"method": "snn", "resolution": "336x188", "params_m": 1.15, "macs_g": 4.0,
         "latency": {"fp32": {"median_ms": 50.0}, "bf16": {"median_ms": 40.0}, "opt_bf16": {"median_ms": 25.0}}},
        {"method": "sgbm", "resolution": "336x188", "params_m": 0.2, "macs_g": None, "latency": {"fp32": {"median_ms": 20.0}}},
        {"method": "stereo-depth", "resolution": "336x188", "params_m": 13.0, "macs_g": 20.0,
         "options": {"stereo_scale": 0.5}, "latency": {"fp32": {"median_ms": 250.0}}},
    ]}
    table = _cost_table(bench)
    assert table["snn"] == {"params": 1_150_000, "macs": {"336x188": 4_000_000_000},
                            "hz": {"336x188": {"fp32": 20.0, "opt_bf16": 40.0}}}
    assert table["sgbm"]["macs"] == {} and table["sgbm"]["hz"] == {"336x188": {"fp32": 50.0}}
    md = cost_table_markdown(table)
    assert "1.15M" in md and "4.00G" in md and "40.0" in md and "torch threads" in md
    assert "`stereo-depth` with stereo_scale = 0.5" in md  # a row built as the preset trains it says so
    assert _cost_table({}) is None and _cost_table(None) is None


def test_bad_thread_and_step_counts_are_refused_before_anything_is_written(tmp_path):
    from stereonav.cli.main import main

    assert main(["reproduce", "--preset", "smoke", "--out", str(tmp_path / "r"), "--threads", "0"]) == 2
    assert main(["eval", "--method", "expert", "--scenes", "apartment_0", "--out", str(tmp_path / "e"),
                 "--max-steps", "0"]) == 2
    assert not (tmp_path / "r").exists() and not (tmp_path / "e").exists()


def test_a_bad_set_value_is_a_one_line_error_before_anything_is_written(tmp_path, capsys):
    from stereonav.cli.main import main

    out = tmp_path / "r"
    assert main(["reproduce", "--preset", "smoke", "--out", str(out),
                 "--set", 'train.stage_overrides={"policy": {"policy_epochs": 1}}']) == 2
    assert "policy_epochs cannot differ per stage" in capsys.readouterr().err
    assert not out.exists()


def test_seeds_add_copies_of_the_cheap_runs_and_a_seed_table(tmp_path):
    import json

    from stereonav.pipeline.reproduce import seed_table, with_seeds, write_seed_table

    runs = with_seeds(RUNS, [0, 1, 2, 1], preset_seed=0)
    names = [r.name for r in runs]
    assert len(names) == len(set(names))
    assert "gt-grid-seed1" in names and "gt-grid-4-seed2" in names and "sgbm-seed2" in names
    assert "gt-grid-seed0" not in names  # the run itself is the preset's seed
    assert not any(n.startswith(("snn-seed", "resnet-seed", "planner-gt-seed")) for n in names)
    copy = next(r for r in runs if r.name == "sgbm-seed1")
    assert copy.seed == 1 and copy.seed_of == "sgbm" and copy.report_as is None and copy.method == "sgbm"

    def write(name, outcomes):  # (split, success, collisions)
        d = tmp_path / "eval" / name
        d.mkdir(parents=True)
        recs = [{"scene": "s", "episode_id": str(i), "split": sp, "success": ok, "collisions": c, "spl": float(ok),
                 "navigation_error": 0.0, "path_length": 1.0, "geodesic_distance": 1.0, "steps": 1}
                for i, (sp, ok, c) in enumerate(outcomes)]
        (d / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))

    write("sgbm", [("seen", True, 0), ("novel", False, 1)])  # seed 0: 0.5 (seen 1, novel 0)
    write("sgbm-seed1", [("seen", True, 0), ("novel", True, 0)])  # seed 1: 1.0
    finished = {"eval:sgbm", "eval:sgbm-seed1"}
    [row] = seed_table(tmp_path, runs, 0, finished)
    assert row["run"] == "sgbm" and [e["seed"] for e in row["seeds"]] == [0, 1]
    assert row["all"]["mean"] == 0.75 and abs(row["all"]["sd"] - 0.3536) < 1e-3
    assert row["seen"] == {"mean": 1.0, "sd": 0.0} and row["novel"]["mean"] == 0.5
    assert [e["collision_ended"] for e in row["seeds"]] == [1, 0]
    path = write_seed_table([row], tmp_path / "report")
    assert "| sgbm | 0.75 ± 0.35 | 1.00 ± 0.00 | 0.50 ± 0.71 |" in path.read_text()


def test_a_preset_saved_before_a_field_was_added_or_retired_is_the_same_preset():
    from stereonav.configs import get_preset, to_dict
    from stereonav.train.run import config_differences

    now = json.loads(json.dumps(to_dict(get_preset("smoke"))))
    older = json.loads(json.dumps(now))
    del older["data"]["camera"]  # saved before the camera field existed
    older["model"]["grid_n"] = 64  # saved while the retired field was written
    assert config_differences({"preset": older}, {"preset": now}) == []
    other = json.loads(json.dumps(now))
    other["train"]["batch_size"] = 99
    assert config_differences({"preset": other}, {"preset": now}) == ["preset.train.batch_size"]


def test_the_reproduction_turns_emulated_bf16_off_like_stereonav_train(monkeypatch):
    import torch

    import stereonav.cpu
    from stereonav.configs import get_preset
    from stereonav.pipeline.reproduce import _without_emulated_bf16

    preset = get_preset("cpu").replace(train={"stage_overrides": {"policy": {"amp": True, "batch_size": 128}}})
    assert preset.train.amp
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(stereonav.cpu, "has_native_bf16", lambda: True)
    assert _without_emulated_bf16(preset) is preset
    monkeypatch.setattr(stereonav.cpu, "has_native_bf16", lambda: False)
    off = _without_emulated_bf16(preset).train
    assert not off.amp and off.stage_overrides["policy"] == {"amp": False, "batch_size": 128}


def test_status_reads_each_runs_epochs_episodes_and_claim_from_its_files(tmp_path, capsys):
    from stereonav.cli.main import main
    from stereonav.pipeline.reproduce import reproduction_status

    runs = {r.name: r for r in RUNS}
    snn = tmp_path / "train" / "snn"
    snn.mkdir(parents=True)
    (snn / "config.json").write_text(json.dumps({"stages": [{"name": "perception", "epochs": 20},
                                                            {"name": "policy", "epochs": 8},
                                                            {"name": "joint", "epochs": 4}]}))
    # 21 epochs done (all of perception, one of policy), then a line torn by a kill
    lines = [json.dumps({"stage": "perception" if e <= 20 else "policy", "global_epoch": e}) for e in range(1, 22)]
    (snn / "metrics.jsonl").write_text("\n".join(lines) + '\n{"stage": "pol')
    (tmp_path / "train" / "gt-grid").mkdir()
    (tmp_path / "train" / "gt-grid" / "model.pt").write_bytes(b"")
    ev = tmp_path / "eval" / "gt-grid"
    ev.mkdir(parents=True)
    (ev / "episodes.jsonl").write_text("".join(json.dumps({"success": ok}) + "\n" for ok in (True, True, False, True)))
    (tmp_path / "claims" / "snn").mkdir(parents=True)
    _mark(tmp_path, {"done": []}, "train:gt-grid")

    rows = {r["run"]: r for r in reproduction_status(tmp_path, (runs["snn"], runs["gt-grid"], runs["sgbm"],
                                                                runs["planner-gt"]), episodes=130)}
    assert rows["snn"] == {"run": "snn", "train": "21/32 (policy 1/8)", "eval": None, "sr": None, "claimed": True}
    assert rows["gt-grid"] == {"run": "gt-grid", "train": "done", "eval": "4/130", "sr": 0.75, "claimed": False}
    assert rows["sgbm"]["train"] is None and rows["sgbm"]["eval"] is None
    assert rows["planner-gt"]["train"] == "–"  # evaluated only

    _mark(tmp_path, {"done": []}, "eval:gt-grid")
    assert main(["reproduce", "--preset", "smoke", "--out", str(tmp_path), "--status", "--only", "gt-grid", "snn"]) == 0
    table = capsys.readouterr().out
    assert "| gt-grid | done | done | 0.75 |  |" in table
    assert "| snn | 21/32 (policy 1/8) | not started | – | yes |" in table
    assert not (tmp_path / "report").exists()  # --status runs nothing


def test_status_of_a_folder_without_a_reproduction_is_a_clear_error(tmp_path, capsys):
    from stereonav.cli.main import main

    assert main(["reproduce", "--out", str(tmp_path), "--status"]) == 2
    assert "holds no reproduction" in capsys.readouterr().err
