""":func:`write_report`: every table and figure of a results directory, and ``summary.json``."""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stereonav.atomic import write_text
from stereonav.constants import SPLITS
from stereonav.envs.metrics import summarize
from stereonav.evaluation import paper as P
from stereonav.evaluation.report.plots import (
    _safe_name,
    occupancy_maps_from_registry,
    plot_bars,
    plot_scene_trajectories,
)
from stereonav.evaluation.report.results import (
    LOWER_IS_BETTER,
    METRICS,
    MethodRecords,
    is_comparable,
    load_results,
    method_label,
    order_methods,
    order_scenes,
    scene_splits,
)
from stereonav.evaluation.report.tables import (
    ablation_results,
    ablations_markdown,
    by_difficulty,
    cost_table_markdown,
    difficulty_table_markdown,
    paper_vs_ours_markdown,
    per_scene_table_latex,
    per_scene_table_markdown,
    rank_marks,
)

# ----------------------------------------------------------------------------------------------
# summary.json and its checks
# ----------------------------------------------------------------------------------------------


def check_summary(summary: Mapping) -> list[str]:
    """Problems with the numbers of a summary.json (empty when sane): SR, SPL ∈ [0, 1], NE ≥ 0, SPL ≤ SR, finite."""
    problems = []
    eps = 1e-9

    def check(where: str, agg: Mapping | None):
        if agg is None:
            return
        for metric in METRICS:
            for field in ("mean", "se"):
                v = agg[metric][field]
                if not isinstance(v, (int, float)) or not math.isfinite(v):
                    problems.append(f"{where} {metric}.{field} is not a finite number: {v!r}")
                    return
            if agg[metric]["se"] < 0:
                problems.append(f"{where} {metric} standard error < 0")
        sr, spl, ne = agg["SR"]["mean"], agg["SPL"]["mean"], agg["NE"]["mean"]
        if not -eps <= sr <= 1 + eps:
            problems.append(f"{where} SR={sr} outside [0, 1]")
        if not -eps <= spl <= 1 + eps:
            problems.append(f"{where} SPL={spl} outside [0, 1]")
        if ne < -eps:
            problems.append(f"{where} NE={ne} < 0")
        if spl > sr + eps:
            problems.append(f"{where} SPL={spl} > SR={sr}")

    for m, s in summary.get("methods", {}).items():
        for split in SPLITS:
            check(f"{m}/{split}", s.get("splits", {}).get(split))
        for scene, agg in s.get("per_scene", {}).items():
            check(f"{m}/{scene}", agg)
    for name, group in summary.get("ablations", {}).items():
        for key, agg in group.items():
            check(f"ablation {name}/{key}", agg)
    return problems


def _jsonable(x):
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x


def _split_marks(summaries: Mapping[str, dict]) -> dict:
    out: dict = {}
    for split in SPLITS:
        out[split] = {}
        for metric in METRICS:
            means = {m: s[split][metric]["mean"] for m, s in summaries.items() if is_comparable(m) and split in s}
            marks = rank_marks(means, lower_is_better=metric in LOWER_IS_BETTER)
            out[split][metric] = {
                "best": [m for m, k in marks.items() if k == "best"],
                "second": [m for m, k in marks.items() if k == "second"],
            }
    return out


# ----------------------------------------------------------------------------------------------
# The whole report
# ----------------------------------------------------------------------------------------------


def write_report(
    results_dir_or_records: str | Path | Mapping[str, Iterable[Mapping]] | Iterable[Mapping],
    out_dir: str | Path,
    cost_table: Mapping[str, Any] | None = None,
    ablations: Mapping[str, Any] | None = None,
    paper_compare: bool = True,
    *,
    occupancy_maps: Mapping[str, Any] | None = None,
    scene_order: Sequence[str] | None = None,
    title: str = "StereoNav results",
) -> dict:
    """Write every table, figure and summary.json of the report into ``out_dir``; return their paths.

    Args:
        results_dir_or_records: see :func:`load_results` (a results directory, a ``.jsonl``,
            ``{method: [record, ...]}`` or a flat list of records with ``"method"``).
        out_dir: created if missing; existing files of the same names are overwritten.
        cost_table: ``{method: {"params": int, "macs": int | {"336x188": int, ...},
            "hz": {"336x188": {"fp32": float, "bf16": float} | float}}}``; top-level keys
            starting with ``_`` (e.g. ``"_device": "2-core CPU"``) are printed as notes.
        ablations: ``{"modular": {"with": E, "without": E}, "grid_size": {64: E, 16: E, 4: E}}``
            where ``E`` is a list of episode records or ``{"records": [...], "macs": int,
            "params": int}``; missing rows default as in :func:`ablation_results`.
        paper_compare: print the paper's numbers beside ours (and write paper_vs_ours.md).
        occupancy_maps: ``{scene: OccupancyMap}`` drawn under the trajectories; None (default)
            takes them from the scene registry (:func:`occupancy_maps_from_registry`), ``{}``
            draws none.
        scene_order: scene order inside each split (default: the scene registry's).

    Returns:
        ``{"report", "results_table_md", "results_table_tex", "bars", "difficulty_table", "cost_table",
        "ablations", "paper_vs_ours" (if paper_compare), "summary": Path,
        "trajectories": {scene: Path}}``.
    """
    results = load_results(results_dir_or_records)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    methods = order_methods(results)
    split_of = scene_splits(results)
    scenes = order_scenes(split_of, scene_order)
    occupancy_maps = occupancy_maps_from_registry(scenes) if occupancy_maps is None else dict(occupancy_maps)
    summaries = {m: summarize(results[m]) for m in methods}
    abl = ablation_results(ablations, results)

    texts = _tables(results, summaries, scenes, split_of, cost_table, abl, paper_compare)
    paths: dict[str, Any] = {}
    for key, (name, text) in texts.items():
        paths[key] = write_text(out_dir / name, text)
    paths["bars"] = plot_bars(summaries, out_dir / "bars.png", paper_compare=paper_compare)
    paths["trajectories"] = _trajectory_figures(out_dir, results, methods, scenes, split_of, occupancy_maps)

    summary = _summary(results, methods, summaries, scenes, split_of, cost_table, abl, paper_compare)
    summary["files"] = {k: ({s: _relative(p, out_dir) for s, p in v.items()} if isinstance(v, dict)
                            else _relative(v, out_dir)) for k, v in paths.items()}
    summary["files"].update(summary="summary.json", report="report.md")
    problems = check_summary(summary)
    summary["checks"] = {"ok": not problems, "problems": problems}
    paths["summary"] = write_text(out_dir / "summary.json", json.dumps(_jsonable(summary), indent=2, allow_nan=False) + "\n")
    paths["report"] = write_text(out_dir / "report.md", _report_markdown(
        title, results, methods, scenes, split_of, {k: t for k, (_, t) in texts.items()}, paths, out_dir, problems))
    return paths


def _relative(path, out_dir: Path) -> str:
    return str(Path(path).relative_to(out_dir))


def _tables(results: MethodRecords, summaries: Mapping[str, dict], scenes: Sequence[str],
            split_of: Mapping[str, str], cost_table, abl: Mapping, paper_compare: bool) -> dict[str, tuple[str, str]]:
    """``{paths key: (file name, text)}`` of every table."""
    tables = {
        "results_table_md": ("results_table.md", per_scene_table_markdown(results, summaries, scenes, split_of)),
        "results_table_tex": ("results_table.tex", per_scene_table_latex(results, summaries, scenes, split_of)),
        "difficulty_table": ("difficulty_table.md", difficulty_table_markdown(results)),
        "cost_table": ("cost_table.md", cost_table_markdown(cost_table, paper_compare=paper_compare)),
        "ablations": ("ablations.md", ablations_markdown(abl, paper_compare=paper_compare)),
    }
    if paper_compare:
        tables["paper_vs_ours"] = ("paper_vs_ours.md", paper_vs_ours_markdown(summaries))
    return tables


def _trajectory_figures(out_dir: Path, results: MethodRecords, methods: Sequence[str], scenes: Sequence[str],
                        split_of: Mapping[str, str], occupancy_maps: Mapping[str, Any]) -> dict[str, Path]:
    """One top-down figure per scene, every method's paths on it."""
    out = {}
    for scene in scenes:
        per_method = {m: [r for r in results[m] if r["scene"] == scene] for m in methods}
        per_method = {m: rs for m, rs in per_method.items() if rs}
        out[scene] = plot_scene_trajectories(
            scene, split_of[scene], per_method, out_dir / "trajectories" / f"{_safe_name(scene)}.png",
            occupancy_map=occupancy_maps.get(scene),
        )
    return out


def _summary(results: MethodRecords, methods: Sequence[str], summaries: Mapping[str, dict], scenes: Sequence[str],
             split_of: Mapping[str, str], cost_table, abl: Mapping, paper_compare: bool) -> dict:
    """``summary.json``'s numbers (its ``files`` and ``checks`` are added by the caller)."""
    summary = {
        "schema": "stereonav.report/1",
        "conventions": {"SR": "fraction", "SPL": "fraction", "NE": "metres", "se": "standard error of the mean over episodes"},
        "method_order": list(methods),
        "methods": {
            m: {
                "label": method_label(m),
                "comparable": is_comparable(m),
                "n_episodes": len(results[m]),
                "splits": {s: summaries[m][s] for s in SPLITS if s in summaries[m]},
                "per_scene": summaries[m]["per_scene"],
                "by_difficulty": {
                    s: by_difficulty(results[m] if s == "all" else [r for r in results[m] if r["split"] == s])
                    for s in SPLITS if s in summaries[m]
                },
            }
            for m in methods
        },
        "scenes": {s: split_of[s] for s in scenes},
        "ranking": _split_marks(summaries),
        "cost": {k: v for k, v in (cost_table or {}).items() if not k.startswith("_")},  # as given
        "cost_notes": {k: v for k, v in (cost_table or {}).items() if k.startswith("_")},
        "ablations": {
            "modular": {k: e["agg"] for k, e in abl["modular"].items() if e["agg"] is not None},
            "grid_size": {str(n): e["agg"] for n, e in abl["grid_size"].items() if e["agg"] is not None},
        },
        "ablation_costs": {str(n): {"macs": e["macs"], "params": e["params"]} for n, e in abl["grid_size"].items()},
    }
    if paper_compare:
        summary["paper"] = {
            "averages": P.AVERAGES,
            "per_scene": P.PER_SCENE,
            "computation_cost": P.COMPUTATION_COST,
            "modular": P.MODULAR_ABLATION,
            "grid_size": {str(k): v for k, v in P.GRID_SIZE_ABLATION.items()},
        }
    return summary


def _report_markdown(title: str, results: MethodRecords, methods: Sequence[str], scenes: Sequence[str],
                     split_of: Mapping[str, str], texts: Mapping[str, str], paths: Mapping[str, Any],
                     out_dir: Path, problems: Sequence[str]) -> str:
    """``report.md``: every table stitched together, with the figures."""
    n_seen = sum(1 for s in scenes if split_of[s] == "seen")
    parts = [
        f"# {title}",
        "",
        f"Methods: {', '.join(f'{method_label(m)} (`{m}`, {len(results[m])} episodes)' for m in methods)}. "
        f"Scenes: {n_seen} seen, {len(scenes) - n_seen} novel.",
        "",
        "## Per-scene results",
        "",
        texts["results_table_md"],
        "![SR, SPL and NE per split](bars.png)",
        "",
        "## SR by episode difficulty",
        "",
        texts["difficulty_table"],
    ]
    if "paper_vs_ours" in texts:
        parts += ["## The paper's numbers beside ours", "", texts["paper_vs_ours"]]
    parts += ["## Computation cost (paper Table II)", "", texts["cost_table"], "## Ablations", "", texts["ablations"],
              "## Trajectories", ""]
    for scene in scenes:
        parts += [f"### {scene} ({split_of[scene]})", "", f"![{scene}]({_relative(paths['trajectories'][scene], out_dir)})", ""]
    if problems:
        parts += ["## Sanity check problems", ""] + [f"- {p}" for p in problems] + [""]
    return "\n".join(parts)
