"""The results report: table numbers against hand computation, bold / underline rules, files.

Synthetic evaluation: 2 seen + 2 novel scenes, 2 episodes each, three comparable methods (RN,
MS, SNN) and the privileged GT grid. The episode values are chosen so that every mean is exact
at two decimals (no x.xx5 rounding ambiguity). Hand-computed per-scene means (SR, SPL, NE):

               seen_a           seen_b           novel_a          novel_b
    SNN   0.50 0.40 1.00   1.00 0.80 0.00   0.00 0.00 2.50   0.50 0.20 0.50
    RN    0.50 0.40 2.00   0.00 0.00 2.00   0.50 0.40 1.00   0.00 0.00 2.00
    MS    0.50 0.20 1.00   0.50 0.40 1.00   0.50 0.40 0.50   0.50 0.20 0.50
    GT    1.00 1.00 0.00   (everywhere: better than all, never ranked)

and split averages (pooled episodes):

               seen             novel            all
    SNN   0.75 0.60 0.50   0.25 0.10 1.50   0.50 0.35 1.00
    RN    0.25 0.20 2.00   0.25 0.20 1.50   0.25 0.20 1.75
    MS    0.50 0.30 1.00   0.50 0.30 0.50   0.50 0.30 0.75
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from stereonav.evaluation import paper as P
from stereonav.evaluation.report import (
    check_summary,
    load_results,
    order_methods,
    rank_marks,
    write_report,
)
from stereonav.navigation.occupancy import OccupancyMap

SCENES = {"seen_a": "seen", "seen_b": "seen", "novel_a": "novel", "novel_b": "novel"}

# method -> scene -> [(success, spl, navigation_error), ...]
SPEC = {
    "snn": {
        "seen_a": [(1, 0.8, 0.0), (0, 0.0, 2.0)],
        "seen_b": [(1, 0.6, 0.0), (1, 1.0, 0.0)],
        "novel_a": [(0, 0.0, 3.0), (0, 0.0, 2.0)],
        "novel_b": [(1, 0.4, 0.0), (0, 0.0, 1.0)],
    },
    "resnet": {
        "seen_a": [(1, 0.8, 0.0), (0, 0.0, 4.0)],
        "seen_b": [(0, 0.0, 1.0), (0, 0.0, 3.0)],
        "novel_a": [(1, 0.8, 0.0), (0, 0.0, 2.0)],
        "novel_b": [(0, 0.0, 2.0), (0, 0.0, 2.0)],
    },
    "stereo-depth": {
        "seen_a": [(1, 0.4, 0.0), (0, 0.0, 2.0)],
        "seen_b": [(1, 0.8, 0.0), (0, 0.0, 2.0)],
        "novel_a": [(1, 0.8, 0.0), (0, 0.0, 1.0)],
        "novel_b": [(1, 0.4, 0.0), (0, 0.0, 1.0)],
    },
    "gt-grid": {scene: [(1, 1.0, 0.0), (1, 1.0, 0.0)] for scene in SCENES},
}

HAND_SPLITS = {  # method -> split -> (SR, SPL, NE)
    "snn": {"seen": (0.75, 0.60, 0.50), "novel": (0.25, 0.10, 1.50), "all": (0.50, 0.35, 1.00)},
    "resnet": {"seen": (0.25, 0.20, 2.00), "novel": (0.25, 0.20, 1.50), "all": (0.25, 0.20, 1.75)},
    "stereo-depth": {"seen": (0.50, 0.30, 1.00), "novel": (0.50, 0.30, 0.50), "all": (0.50, 0.30, 0.75)},
    "gt-grid": {"seen": (1.0, 1.0, 0.0), "novel": (1.0, 1.0, 0.0), "all": (1.0, 1.0, 0.0)},
}


def _records() -> dict[str, list[dict]]:
    out = {}
    for method, per_scene in SPEC.items():
        recs = []
        for scene, episodes in per_scene.items():
            for i, (s, spl, ne) in enumerate(episodes):
                start = [-1.0 + 0.2 * i, -0.5, 0.0]
                goal = [1.5, 0.5 * i]
                end = goal if s else [0.0, 0.0]
                traj = np.linspace(start[:2], end, 6)
                recs.append(
                    {
                        "method": method, "scene": scene, "split": SCENES[scene], "episode_id": f"{i:03d}",
                        "success": bool(s), "spl": spl, "navigation_error": ne, "collisions": int(not s),
                        "path_length": 3.0, "geodesic_distance": 2.6, "steps": 6, "wall_time": 0.1,
                        "start": start, "goal": goal,
                        "trajectory": [[float(x), float(y), 0.0] for x, y in traj],
                    }
                )
        out[method] = recs
    return out


def _occupancy() -> OccupancyMap:
    grid = np.zeros((40, 60), dtype=bool)  # 2 m × 3 m at 5 cm
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    grid[10:25, 28:32] = True
    return OccupancyMap(grid, origin=(-1.5, -1.0), resolution=0.05)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    cost = {
        "snn": {"params": 3_400_000, "macs": {"336x188": 2.9e9}, "hz": {"336x188": {"fp32": 4.0, "bf16": 9.0}}},
        "resnet": {"params": 11_200_000, "macs": 1.8e9, "hz": {"336x188": 20.0}},
        "_device": "test machine",
    }
    records = _records()
    ablations = {
        "modular": {"without": records["resnet"]},  # any records: the table must show their numbers
        "grid_size": {16: {"records": records["stereo-depth"], "macs": 6.0e9, "params": 1.0e6}},
    }
    paths = write_report(
        records, out, cost_table=cost, ablations=ablations,
        occupancy_maps={"seen_a": _occupancy()}, scene_order=["seen_b", "seen_a", "novel_a", "novel_b"],
    )
    return out, paths


# ---------------------------------------------------------------------------------------------
# helpers: read the Markdown table back


def _md_table(text: str) -> tuple[list[str], list[list[str]]]:
    rows = [ln for ln in text.splitlines() if ln.startswith("|")]
    split = lambda ln: [c.strip() for c in ln.strip().strip("|").split("|")]  # noqa: E731
    return split(rows[0]), [split(r) for r in rows[2:]]


def _cell(text: str, scene: str, column: str) -> str:
    header, rows = _md_table(text)
    j = header.index(column)
    for r in rows:
        if r[1].strip("*") == scene:
            return r[j]
    raise KeyError(scene)


def _mark(cell: str) -> str:
    return "best" if cell.startswith("**") else "second" if cell.startswith("<ins>") else ""


def _strip(cell: str) -> str:
    return re.sub(r"\*\*|</?ins>", "", cell)


# ---------------------------------------------------------------------------------------------
# ranking rule


def test_rank_marks_ties_share_best_and_second():
    assert rank_marks({"a": 0.5, "b": 0.5, "c": 0.2, "d": 0.2, "e": 0.1}, lower_is_better=False) == {
        "a": "best", "b": "best", "c": "second", "d": "second", "e": ""
    }
    assert rank_marks({"a": 1.0, "b": 2.0, "c": 3.0}, lower_is_better=True) == {"a": "best", "b": "second", "c": ""}
    # all tied: everyone best, nobody second; a missing value is never marked
    assert rank_marks({"a": 0.3, "b": 0.3, "c": None, "d": float("nan")}, lower_is_better=False) == {
        "a": "best", "b": "best", "c": "", "d": ""
    }
    # a lone value is not "best" of anything
    assert rank_marks({"a": 0.3, "b": None}, lower_is_better=False) == {"a": "", "b": ""}


def test_rank_marks_compares_at_printed_precision():
    # 0.401 and 0.399 both print as 0.40: a tie, not a win
    assert rank_marks({"a": 0.401, "b": 0.399, "c": 0.1}, lower_is_better=False) == {"a": "best", "b": "best", "c": "second"}


def test_method_order_puts_references_last():
    assert order_methods(["gt-grid", "snn", "resnet", "sgbm", "my-new", "stereo-depth", "mono-depth"]) == [
        "resnet", "mono-depth", "stereo-depth", "sgbm", "snn", "my-new", "gt-grid"
    ]


# ---------------------------------------------------------------------------------------------
# the per-scene table


def test_per_scene_cells_match_hand_computation(report):
    out, _ = report
    md = (out / "results_table.md").read_text()
    expect = {  # (scene, column) -> printed value
        ("seen_a", "SR SNN"): "0.50", ("seen_a", "SPL MS"): "0.20", ("seen_a", "NE RN"): "2.00",
        ("seen_b", "SR SNN"): "1.00", ("seen_b", "SPL SNN"): "0.80", ("seen_b", "NE MS"): "1.00",
        ("novel_a", "NE SNN"): "2.50", ("novel_a", "SPL RN"): "0.40", ("novel_b", "SPL SNN"): "0.20",
        ("novel_b", "SR GT†"): "1.00",
    }
    for (scene, col), value in expect.items():
        assert _strip(_cell(md, scene, col)) == value, (scene, col)


def test_split_averages_match_hand_computation_with_standard_error(report):
    out, _ = report
    md = (out / "results_table.md").read_text()
    labels = {"snn": "SNN", "resnet": "RN", "stereo-depth": "MS", "gt-grid": "GT†"}
    rows = {"seen": "Seen Average", "novel": "Novel Average", "all": "All Average"}
    for method, splits in HAND_SPLITS.items():
        for split, values in splits.items():
            for metric, v in zip(("SR", "SPL", "NE"), values):
                text = _strip(_cell(md, rows[split], f"{metric} {labels[method]}"))
                mean, se = text.split(" ± ")
                assert mean == f"{v:.2f}", (method, split, metric, text)
    # SNN seen SR over [1, 0, 1, 1]: sample sd 0.5, se = 0.5 / 2 = 0.25
    assert _strip(_cell(md, "Seen Average", "SR SNN")) == "0.75 ± 0.25"
    # SNN all NE over [0, 2, 0, 0, 3, 2, 0, 1]: mean 1, Σ(x - 1)² = 10, se = sqrt(10 / 7 / 8) = 0.42
    assert _strip(_cell(md, "All Average", "NE SNN")) == f"1.00 ± {math.sqrt(10 / 7 / 8):.2f}"
    # per-scene cells carry no ± (only the averages do)
    assert "±" not in _cell(md, "seen_a", "SR SNN")


def test_bold_and_underline_placement_with_ties(report):
    out, _ = report
    md = (out / "results_table.md").read_text()
    expect = {  # (row, metric): {label: mark}
        ("seen_a", "SR"): {"RN": "best", "MS": "best", "SNN": "best"},  # three-way tie: no second
        ("seen_a", "SPL"): {"RN": "best", "MS": "second", "SNN": "best"},
        ("seen_a", "NE"): {"RN": "second", "MS": "best", "SNN": "best"},  # lower is better
        ("seen_b", "SR"): {"RN": "", "MS": "second", "SNN": "best"},
        ("novel_a", "NE"): {"RN": "second", "MS": "best", "SNN": ""},
        ("novel_b", "SR"): {"RN": "second", "MS": "best", "SNN": "best"},
        ("Seen Average", "SPL"): {"RN": "", "MS": "second", "SNN": "best"},
        ("Novel Average", "SR"): {"RN": "second", "MS": "best", "SNN": "second"},  # tie for second
        ("Novel Average", "NE"): {"RN": "second", "MS": "best", "SNN": "second"},
        ("All Average", "SR"): {"RN": "second", "MS": "best", "SNN": "best"},
        ("All Average", "NE"): {"RN": "", "MS": "best", "SNN": "second"},
    }
    for (row, metric), marks in expect.items():
        for label, mark in marks.items():
            assert _mark(_cell(md, row, f"{metric} {label}")) == mark, (row, metric, label)


def test_gt_is_never_marked_although_best_everywhere(report):
    out, _ = report
    md = (out / "results_table.md").read_text()
    header, rows = _md_table(md)
    gt_cols = [j for j, h in enumerate(header) if h.endswith("GT†")]
    assert len(gt_cols) == 3
    for r in rows:
        for j in gt_cols:
            assert _mark(r[j]) == "", (r[1], header[j])
    tex = (out / "results_table.tex").read_text()
    for line in tex.splitlines():
        if line.count("&") > 10:  # a data row
            cells = [c.strip() for c in line.rstrip("\\ ").split("&")]
            k = 4  # methods per metric group
            for g in range(3):
                gt_cell = cells[2 + g * k + (k - 1)]
                assert "textbf" not in gt_cell and "underline" not in gt_cell, line


def test_rows_are_grouped_seen_then_novel_in_the_given_order(report):
    out, _ = report
    _, rows = _md_table((out / "results_table.md").read_text())
    names = [r[1].strip("*") for r in rows]
    assert names == ["seen_b", "seen_a", "Seen Average", "novel_a", "novel_b", "Novel Average", "All Average"]
    assert [r[0] for r in rows][:4] == ["Seen", "", "", "Novel"]


def test_absent_methods_are_omitted(report):
    out, _ = report
    header, _ = _md_table((out / "results_table.md").read_text())
    assert not any(h.endswith((" DA", " SGBM")) for h in header)
    assert [h for h in header if h.startswith("SR ")] == ["SR RN", "SR MS", "SR SNN", "SR GT†"]


def _strip_escaped_braces(tex: str) -> str:
    return tex.replace(r"\{", "").replace(r"\}", "")


def test_latex_table_is_well_formed(report):
    out, _ = report
    tex = (out / "results_table.tex").read_text()
    body = _strip_escaped_braces(tex)
    depth = 0
    for ch in body:
        depth += ch == "{"
        depth -= ch == "}"
        assert depth >= 0
    assert depth == 0
    assert tex.count(r"\begin{tabular}") == tex.count(r"\end{tabular}") == 1
    spec = re.search(r"\\begin\{tabular\}\{([^}]*)\}", tex).group(1)
    ncols = sum(spec.count(c) for c in "clr")
    assert ncols == 2 + 3 * 4
    rows = [ln for ln in tex.splitlines() if ln.rstrip().endswith(r"\\")]
    assert len(rows) == 2 + 7  # two header rows, seven body rows
    for ln in rows:
        cells = ln.rstrip()[:-2].split("&")
        width = sum(int(m.group(1)) if (m := re.search(r"\\multicolumn\{(\d+)\}", c)) else 1 for c in cells)
        assert width == ncols, ln
    assert r"seen\_a" in tex and "seen_a" not in tex.replace(r"seen\_a", "")
    assert r"\textbf{" in tex and r"\underline{" in tex and r"$\pm$" in tex


# ---------------------------------------------------------------------------------------------
# files, summary.json


def test_all_files_written(report):
    out, paths = report
    for name in ("report.md", "results_table.md", "results_table.tex", "bars.png", "cost_table.md",
                 "ablations.md", "paper_vs_ours.md", "summary.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert set(paths["trajectories"]) == set(SCENES)
    for p in paths["trajectories"].values():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "bars.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report_md = (out / "report.md").read_text()
    assert "bars.png" in report_md and "trajectories/seen_a.png" in report_md


def test_summary_json_has_the_hand_numbers_and_passes_checks(report):
    out, _ = report
    summary = json.loads((out / "summary.json").read_text())
    assert summary["checks"] == {"ok": True, "problems": []}
    assert check_summary(summary) == []
    for method, splits in HAND_SPLITS.items():
        m = summary["methods"][method]
        assert m["comparable"] is (method != "gt-grid")
        for split, values in splits.items():
            for metric, v in zip(("SR", "SPL", "NE"), values):
                assert m["splits"][split][metric]["mean"] == pytest.approx(v)
            assert m["splits"][split]["SR"]["n"] == (8 if split == "all" else 4)
        assert set(m["per_scene"]) == set(SCENES)
    assert summary["scenes"] == {"seen_b": "seen", "seen_a": "seen", "novel_a": "novel", "novel_b": "novel"}
    assert summary["ranking"]["all"]["SR"] == {"best": ["stereo-depth", "snn"], "second": ["resnet"]}
    assert summary["ablations"]["modular"]["without"]["SR"]["mean"] == pytest.approx(0.25)
    assert summary["ablations"]["grid_size"]["64"]["SR"]["mean"] == pytest.approx(1.0)  # defaults to gt-grid


def test_check_summary_flags_impossible_numbers():
    agg = lambda sr, spl, ne: {"SR": {"mean": sr, "se": 0.0, "n": 1}, "SPL": {"mean": spl, "se": 0.0, "n": 1},  # noqa: E731
                               "NE": {"mean": ne, "se": 0.0, "n": 1}}
    bad = {"methods": {"x": {"splits": {"seen": agg(0.2, 0.3, 1.0), "all": agg(1.2, 0.1, -1.0)}, "per_scene": {}}}}
    problems = check_summary(bad)
    assert any("SPL=0.3 > SR=0.2" in p for p in problems)
    assert any("SR=1.2 outside" in p for p in problems)
    assert any("NE=-1.0 < 0" in p for p in problems)
    assert check_summary({"methods": {"x": {"splits": {"seen": agg(0.5, 0.4, 1.0)}, "per_scene": {}}}}) == []


# ---------------------------------------------------------------------------------------------
# the side tables


def test_cost_table_lists_ours_beside_the_paper(report):
    out, _ = report
    md = (out / "cost_table.md").read_text()
    header, rows = _md_table(md)
    by_method = {r[0]: dict(zip(header, r)) for r in rows}
    snn = by_method["SNN (`snn`)"]
    assert snn["Params"] == "**3.40M**"  # fewer than ResNet's
    assert snn["MACs @ 336x188"] == "2.90G" and snn["MACs"] == "–" and snn["Hz @ 336x188 bf16"] == "9.0"
    assert snn["paper MACs"] == "9.53G" and snn["paper Params"] == "1.15M"
    assert by_method["RN (`resnet`)"]["Hz @ 336x188"] == "20.0"  # alone in its column: not ranked
    assert by_method["RN (`resnet`)"]["MACs"] == "1.80G"
    assert by_method["DA (`mono-depth`)"]["Params"] == "–"  # only the paper's numbers
    assert "device: test machine" in md


def test_ablations_show_ours_and_the_paper(report):
    out, _ = report
    md = (out / "ablations.md").read_text()
    modular, grid = md.split("### Grid size")
    header, rows = _md_table(modular)
    row = {r[0]: dict(zip(header, r)) for r in rows}
    # = the main SNN run over all scenes: SR over [1, 0, 1, 1, 0, 0, 1, 0], se = sqrt(2 / 7 / 8)
    assert _strip(row["With modular learning"]["SR ours"]) == f"0.50 ± {math.sqrt(2 / 7 / 8):.2f}"
    assert row["With modular learning"]["SR paper"] == "0.35"
    assert _strip(row["Without modular learning"]["SR ours"]).startswith("0.25")
    assert row["Without modular learning"]["NE paper"] == "3.66"
    header, rows = _md_table(grid)
    row = {r[0]: dict(zip(header, r)) for r in rows}
    assert _strip(row["64×64×64"]["SPL ours"]).startswith("1.00") and row["64×64×64"]["SPL paper"] == "0.51"
    assert _strip(row["16×16×16"]["NE ours"]).startswith("0.75") and row["16×16×16"]["MACs ours"] == "6.00G"
    assert row["4×4×4"]["SR ours"] == "–" and row["4×4×4"]["SR paper"] == "0.22"


def test_paper_vs_ours(report):
    out, _ = report
    header, rows = _md_table((out / "paper_vs_ours.md").read_text())
    snn_all = next(dict(zip(header, r)) for i, r in enumerate(rows) if r[1] == "all" and rows[i - 2][0] == "SNN (`snn`)")
    assert snn_all["SR paper"] == "0.35" and snn_all["SR ours"].startswith("0.50") and snn_all["ΔSR"] == "+0.15"
    assert snn_all["NE paper"] == "3.25" and snn_all["ΔNE"] == "-2.25"


# ---------------------------------------------------------------------------------------------
# input handling


def test_load_results_from_a_directory_of_runs(tmp_path):
    records = _records()
    for method in ("snn", "resnet"):
        d = tmp_path / f"eval_{method}"
        d.mkdir()
        (d / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records[method]))
    loaded = load_results(tmp_path)
    assert sorted(loaded) == ["resnet", "snn"] and len(loaded["snn"]) == 8


def test_load_results_rejects_duplicates_and_incomplete_records(tmp_path):
    recs = _records()["snn"]
    with pytest.raises(ValueError, match="appears twice"):
        load_results({"snn": recs + recs[:1]})
    broken = [dict(recs[0])]
    del broken[0]["spl"]
    with pytest.raises(ValueError, match="lacks"):
        load_results({"snn": broken})
    with pytest.raises(ValueError, match="no episode records"):
        load_results(tmp_path)
    with pytest.raises(ValueError, match="split"):
        load_results({"snn": [dict(recs[0], split="train")]})


# ---------------------------------------------------------------------------------------------
# the paper's numbers (a transcription check)


def test_paper_split_averages_agree_with_its_per_scene_rows():
    """Table I's averages are the means of its scene rows (to its printed precision)."""
    assert len(P.SEEN_SCENES) == 5 and len(P.NOVEL_SCENES) == 8
    for split in ("seen", "novel", "all"):
        scenes = [s for s, row in P.PER_SCENE.items() if split == "all" or row["split"] == split]
        for metric in P.METRICS:
            for method in P.PAPER_METHODS:
                mean = np.mean([P.PER_SCENE[s][metric][method] for s in scenes])
                assert abs(mean - P.AVERAGES[split][metric][method]) <= 0.0051, (split, metric, method)


def test_paper_tables_are_consistent_with_each_other():
    # Table III's modular row is SNN's All Average; Table IV's 64³ row is GT's, with SNN's cost
    for metric in P.METRICS:
        assert P.MODULAR_ABLATION["with"][metric] == P.AVERAGES["all"][metric]["snn"]
        assert P.GRID_SIZE_ABLATION[64][metric] == P.AVERAGES["all"][metric]["gt-grid"]
    assert P.GRID_SIZE_ABLATION[64]["macs"] == P.COMPUTATION_COST["snn"]["macs"]
    for row in P.PER_SCENE.values():
        for method in P.PAPER_METHODS:
            assert row["SPL"][method] <= row["SR"][method] + 1e-9


def test_command_line_without_paper_and_a_single_method(tmp_path):
    """``stereonav report RESULTS --out OUT --no-paper``: one method, nothing to rank."""
    from stereonav.cli.main import main

    recs = [r for r in _records()["snn"] if r["scene"] in ("seen_a", "novel_a")]
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    assert main(["report", str(tmp_path / "run"), "--out", str(tmp_path / "out"), "--no-paper"]) == 0
    out = tmp_path / "out"
    assert not (out / "paper_vs_ours.md").exists()
    assert "paper" not in (out / "cost_table.md").read_text().splitlines()[0]
    assert "paper" not in (out / "ablations.md").read_text().split("\n\n")[1]
    md = (out / "results_table.md").read_text()
    assert _strip(_cell(md, "All Average", "SR SNN")) == f"0.25 ± {0.5 / 2:.2f}"  # [1, 0, 0, 0]
    _, rows = _md_table(md)
    assert all(_mark(c) == "" for r in rows for c in r[2:])  # a lone method is not "best"
    summary = json.loads((out / "summary.json").read_text())
    assert "paper" not in summary and summary["checks"]["ok"]


def test_occupancy_maps_from_registry_skips_unknown_scenes():
    from stereonav.evaluation.report import occupancy_maps_from_registry

    maps = occupancy_maps_from_registry(["apartment_0", "no_such_scene"])
    assert list(maps) == ["apartment_0"]
    occ = maps["apartment_0"]
    assert occ.grid.dtype == bool and occ.grid.any() and not occ.grid.all()


def test_bar_chart_with_no_method_yet_is_written(tmp_path):
    # a reproduction's report is rewritten after every run, before any main-table method is evaluated
    from stereonav.evaluation.report import plot_bars

    path = plot_bars({}, tmp_path / "bars.png")
    assert path.is_file() and path.stat().st_size > 0


def test_planner_rows_and_sr_by_difficulty(tmp_path):
    def rec(method, scene, split, i, geo, goal_x, success):
        return {"method": method, "scene": scene, "split": split, "episode_id": f"{i:03d}", "success": success,
                "spl": float(success), "navigation_error": 0.0 if success else 1.0, "collisions": 0,
                "geodesic_distance": geo, "start": [0.0, 0.0, 0.0], "goal": [goal_x, 0.0]}

    # planner-gt: near-straight (ratio 1.0) succeed, winding (ratio 1.5) fail; planner-sgbm the reverse
    recs = [rec("planner-gt", "seen_a", "seen", 0, 4.0, 4.0, True), rec("planner-gt", "seen_a", "seen", 1, 6.0, 4.0, False),
            rec("planner-gt", "novel_a", "novel", 0, 3.0, 3.0, True),
            rec("planner-sgbm", "seen_a", "seen", 0, 4.0, 4.0, False), rec("planner-sgbm", "seen_a", "seen", 1, 6.0, 4.0, True),
            rec("planner-sgbm", "novel_a", "novel", 0, 3.0, 3.0, False)]
    paths = write_report(recs, tmp_path, occupancy_maps={}, paper_compare=False)
    summary = json.loads(paths["summary"].read_text())
    assert summary["methods"]["planner-gt"]["comparable"] is False  # reads ground-truth voxels
    assert summary["methods"]["planner-sgbm"]["comparable"] is True
    assert summary["method_order"].index("planner-sgbm") < summary["method_order"].index("planner-gt")
    by = summary["methods"]["planner-gt"]["by_difficulty"]["all"]
    assert by["<1.05"]["SR"]["mean"] == 1.0 and by["<1.05"]["SR"]["n"] == 2
    assert by[">=1.3"]["SR"]["mean"] == 0.0 and "1.05-1.3" not in by
    header, rows = _md_table(paths["difficulty_table"].read_text())
    table, method = {}, None
    for r in rows:
        method = r[0] or method  # the method's name is on its first row only
        table[(method, r[1])] = dict(zip(header, r))
    gt_all = table[("Planner (GT)† (`planner-gt`)", "all")]
    assert gt_all["SR <1.05"] == "1.00 (n=2)" and gt_all["SR ≥1.3"] == "0.00 (n=1)" and gt_all["SR 1.05–1.3"] == "–"
    assert any(r[0] == "Planner (SGBM) (`planner-sgbm`)" for r in rows)
    assert "## SR by episode difficulty" in paths["report"].read_text()
