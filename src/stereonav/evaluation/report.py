"""The results report: the paper's tables and figures, filled with our evaluation records.

Input is what ``stereonav eval`` writes: one JSON line per episode (``evaluation/runner.py``),
with at least ``method``, ``scene``, ``split``, ``episode_id``, ``success``, ``spl``,
``navigation_error`` and, for the plots, ``trajectory`` / ``start`` / ``goal``.
:func:`write_report` turns them into, inside ``out_dir``::

    results_table.md / .tex     Table I's layout: scenes × (SR, SPL, NE) × methods
    bars.png                    SR / SPL / NE, seen / novel / all, one bar per method, ± s.e.
    trajectories/<scene>.png    top-down paths on the occupancy map, one panel per method
    difficulty_table.md         SR by episode difficulty (geodesic / Euclidean < 1.05, 1.05–1.3, ≥ 1.3)
    cost_table.md               params / MACs / Hz, beside the paper's Table II
    ablations.md                modular vs not (Table III) and 64³/16³/4³ grids (Table IV)
    paper_vs_ours.md            the paper's split averages beside ours
    summary.json                every number, for CI assertions (see :func:`check_summary`)
    report.md                   all of the above stitched together

Conventions (the same as the paper's Table I): SR and SPL are fractions in [0, 1], NE is in
metres. Per-scene cells are means over that scene's episodes; the Seen / Novel / All rows pool
the split's episodes (so each scene weighs by its number of episodes, equal in the fixed
evaluation sets) and print mean ± standard error. Best is **bold**, second best underlined,
ranked on the printed (rounded) value so that what looks tied is tied; every method tied for
best is bold, every method tied for second is underlined. The privileged methods (GT grid, the
planner on ground-truth voxels, the expert) are listed for reference and never ranked. The
classical planner is one row per perception source (``planner-gt``, ``planner-sgbm``, ...).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stereonav.envs.metrics import DIFFICULTY_BUCKETS, aggregate, aggregate_by_difficulty  # the one definition
from stereonav.evaluation import paper as P
from stereonav.geometry.grid import POLICY_GRID_SIZES
from stereonav.methods import report_rows

SPLITS: tuple[str, ...] = ("seen", "novel", "all")
METRICS: tuple[str, ...] = ("SR", "SPL", "NE")
LOWER_IS_BETTER = frozenset({"NE"})
METRIC_TITLES = {"SR": "Success rate", "SPL": "SPL", "NE": "Navigation error"}
METRIC_UNITS = {"SR": "fraction", "SPL": "fraction", "NE": "m"}

# Column order, labels and colours come from the method registry (stereonav.methods, each
# MethodSpec.rows): the paper's RN, DA, MS, then SGBM, SNN and the planners; the privileged
# references (GT Grid and Planner (GT) see ground-truth voxels) last, never bolded.


def _rows() -> dict:
    return {r.name: r for r in report_rows()}
_EXTRA_COLORS = ("#17becf", "#e377c2", "#aec7e8", "#ffbb78", "#c5b0d5")

REQUIRED_KEYS: tuple[str, ...] = ("scene", "split", "success", "spl", "navigation_error")
DECIMALS = 2
NA = "–"

Records = list[dict]
MethodRecords = dict[str, Records]
Agg = dict[str, dict[str, float]]  # {"SR": {"mean", "se", "n"}, "SPL": ..., "NE": ...}


# ----------------------------------------------------------------------------------------------
# Loading and aggregation
# ----------------------------------------------------------------------------------------------


def load_results(source: str | Path | Mapping[str, Iterable[Mapping]] | Iterable[Mapping]) -> MethodRecords:
    """Any accepted input → ``{method: [episode record, ...]}``, validated.

    ``source`` is one of: a directory (every ``*.jsonl`` below it is read, e.g. the
    ``<run>/episodes.jsonl`` files of several ``stereonav eval`` runs), one ``.jsonl`` file, a
    mapping ``method -> records``, or a flat iterable of records carrying ``"method"``.
    Duplicated (method, scene, episode_id) triples are an error: averaging a repeated run into
    a table would silently weigh some episodes twice.
    """
    from stereonav.evaluation.runner import read_records

    tagged: list[tuple[dict, str]] = []  # (record, where it came from) for error messages
    if isinstance(source, (str, Path)):
        path = Path(source)
        if path.is_dir():
            files = sorted(path.rglob("*.jsonl"))
        elif path.is_file():
            files = [path]
        else:
            raise FileNotFoundError(f"results not found: {path}")
        for file in files:
            tagged.extend((dict(r), str(file)) for r in read_records(file))
        if not tagged:
            raise ValueError(f"no episode records in {path} (looked for *.jsonl files)")
    elif isinstance(source, Mapping):
        for method, recs in source.items():
            for r in recs:
                r = dict(r)
                if r.setdefault("method", method) != method:
                    raise ValueError(f"a record under method {method!r} says method={r['method']!r}")
                tagged.append((r, f"method {method!r}"))
    else:
        tagged.extend((dict(r), "records") for r in source)

    out: MethodRecords = {}
    seen_ids: dict[tuple[str, str, str], str] = {}
    for r, where in tagged:
        if "method" not in r:
            raise ValueError(f"an episode record from {where} has no 'method' key")
        missing = [k for k in REQUIRED_KEYS if k not in r]
        if missing:
            raise ValueError(
                f"episode record {r.get('scene')}/{r.get('episode_id')} of method {r['method']!r} "
                f"(from {where}) lacks {missing}"
            )
        if r["split"] not in ("seen", "novel"):
            raise ValueError(f"episode record of {r['method']!r} in {r['scene']!r} has split {r['split']!r}, expected seen|novel")
        if "episode_id" in r:
            key = (str(r["method"]), str(r["scene"]), str(r["episode_id"]))
            if key in seen_ids:
                raise ValueError(
                    f"episode {key[1]}/{key[2]} of method {key[0]!r} appears twice "
                    f"({seen_ids[key]} and {where}); pass each evaluation run once"
                )
            seen_ids[key] = where
        out.setdefault(str(r["method"]), []).append(r)
    return out


def order_methods(methods: Iterable[str]) -> list[str]:
    """Table column order: RN, DA, MS, SGBM, SNN, any other method (sorted), then the references."""
    methods = list(dict.fromkeys(methods))
    rows = _rows()
    known = [m for m, r in rows.items() if not r.reference and m in methods]
    refs = [m for m, r in rows.items() if r.reference and m in methods]
    others = sorted(m for m in methods if m not in known and m not in refs)
    return known + others + refs


def method_label(method: str) -> str:
    row = _rows().get(method)
    return row.label if row else method


def is_comparable(method: str) -> bool:
    row = _rows().get(method)
    return not (row and row.reference)


def _natural_key(name: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def order_scenes(scene_split: Mapping[str, str], scene_order: Sequence[str] | None = None) -> list[str]:
    """Seen scenes first, then novel; inside a split the given order, else the scene registry's, else natural sort."""
    if scene_order is None:
        try:  # the registry's order (the order `stereonav scenes` lists them in)
            from stereonav.sim.scenes import scenes_for_split

            scene_order = list(scenes_for_split("seen")) + list(scenes_for_split("novel"))
        except Exception:  # registry absent or scene unknown to it: fall back to names
            scene_order = []
    rank = {s: i for i, s in enumerate(scene_order)}
    key = lambda s: (0 if scene_split[s] == "seen" else 1, rank.get(s, len(rank)), _natural_key(s))  # noqa: E731
    return sorted(scene_split, key=key)


def scene_splits(results: MethodRecords) -> dict[str, str]:
    """Scene → split over every method; a scene listed under two splits is an error."""
    out: dict[str, str] = {}
    for method, recs in results.items():
        for r in recs:
            prev = out.setdefault(r["scene"], r["split"])
            if prev != r["split"]:
                raise ValueError(f"scene {r['scene']!r} is {prev!r} in one record and {r['split']!r} in another ({method})")
    return out


def summarize_method(records: Sequence[Mapping]) -> dict:
    """``{"per_scene": {scene: Agg}, "seen": Agg, "novel": Agg, "all": Agg}``; an empty split is left out."""
    per_scene: dict[str, Agg] = {}
    for scene in dict.fromkeys(r["scene"] for r in records):
        per_scene[scene] = aggregate([r for r in records if r["scene"] == scene])
    out: dict = {"per_scene": per_scene}
    for split in SPLITS:
        rs = list(records) if split == "all" else [r for r in records if r["split"] == split]
        if rs:
            out[split] = aggregate(rs)
    return out


def by_difficulty(records: Sequence[Mapping]) -> dict | None:
    """:func:`~stereonav.envs.metrics.aggregate_by_difficulty`, or None when a record lacks
    ``geodesic_distance`` / ``start`` / ``goal`` (hand-made records in a report of old results)."""
    if not records or any(k not in r for r in records for k in ("geodesic_distance", "start", "goal")):
        return None
    return aggregate_by_difficulty(records)


def _bucket_cells(by: Mapping | None) -> list[str]:
    """SR of each difficulty bucket as ``"0.50 (n=4)"`` (– for an empty bucket or no data)."""
    if by is None:
        return [NA] * len(DIFFICULTY_BUCKETS)
    return [f"{_num(by[b]['SR']['mean'])} (n={by[b]['SR']['n']})" if b in by else NA for b in DIFFICULTY_BUCKETS]


BUCKET_TITLES = tuple(f"SR {b.replace('>=', '≥').replace('-', '–')}" for b in DIFFICULTY_BUCKETS)


def difficulty_table_markdown(results: MethodRecords) -> str:
    """SR by split and by difficulty bucket (geodesic / Euclidean start–goal ratio), one row per method and split."""
    methods = order_methods(results)
    header = ["Method", "Split", "n", "SR", *BUCKET_TITLES, "collision episodes"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join([":--", ":--"] + ["--:"] * (len(header) - 2)) + "|"]
    for m in methods:
        name = method_label(m) + ("†" if not is_comparable(m) else "") + f" (`{m}`)"
        for split in SPLITS:
            rs = results[m] if split == "all" else [r for r in results[m] if r["split"] == split]
            if not rs:
                continue
            agg = aggregate(rs)
            n_coll = sum(1 for r in rs if r.get("collisions", 0) > 0) if all("collisions" in r for r in rs) else None
            lines.append("| " + " | ".join([name, split, str(len(rs)), _cell_text(agg["SR"], with_se=True),
                                              *_bucket_cells(by_difficulty(rs)),
                                              NA if n_coll is None else str(n_coll)]) + " |")
            name = ""  # the method's name on its first row only
    return "\n".join(lines) + (
        "\n\n- Difficulty = geodesic / Euclidean start–goal distance: < 1.05 near-straight, 1.05–1.3, ≥ 1.3 winding "
        "(`stereonav.envs.metrics.difficulty_bucket`); n = episodes in the bucket; "
        "collision episodes = episodes with at least one collision.\n"
        "- † privileged (ground-truth voxels or map): for reference.\n")


# ----------------------------------------------------------------------------------------------
# Ranking and formatting
# ----------------------------------------------------------------------------------------------


def rank_marks(values: Mapping[str, float | None], lower_is_better: bool, decimals: int = DECIMALS) -> dict[str, str]:
    """``{key: "best" | "second" | ""}``: the best printed value, and the next distinct one.

    Compared at the printed precision (``decimals``), so visually tied cells get the same mark;
    every key tied for best is "best", every key tied for the second distinct value is "second".
    ``None`` / NaN values get "". With a single distinct value there is no second; with fewer
    than two values there is nothing to rank, and nothing is marked.
    """
    rounded = {k: round(float(v), decimals) for k, v in values.items() if v is not None and math.isfinite(float(v))}
    if len(rounded) < 2:
        return {k: "" for k in values}
    distinct = sorted(set(rounded.values()), reverse=not lower_is_better)
    best = distinct[0] if distinct else None
    second = distinct[1] if len(distinct) > 1 else None
    marks = {}
    for k in values:
        v = rounded.get(k)
        marks[k] = "best" if v is not None and v == best else "second" if v is not None and v == second else ""
    return marks


def _num(x: float, decimals: int = DECIMALS) -> str:
    return f"{x:.{decimals}f}"


def _signed(x: float, decimals: int = DECIMALS) -> str:
    """``+0.12`` / ``-0.12`` / ``0.00`` (no ``-0.00``)."""
    r = round(x, decimals)
    return _num(0.0, decimals) if r == 0 else f"{r:+.{decimals}f}"


def _cell_text(agg_metric: Mapping | None, with_se: bool) -> str:
    if agg_metric is None:
        return NA
    text = _num(agg_metric["mean"])
    if with_se:
        text += f" ± {_num(agg_metric['se'])}"
    return text


def _md_mark(text: str, mark: str) -> str:
    # <ins> is the underline GitHub's Markdown keeps.
    return f"**{text}**" if mark == "best" else f"<ins>{text}</ins>" if mark == "second" else text


def _tex_escape(text: str) -> str:
    repl = {"\\": r"\textbackslash{}", "_": r"\_", "&": r"\&", "%": r"\%", "#": r"\#", "$": r"\$", "{": r"\{", "}": r"\}"}
    return "".join(repl.get(ch, ch) for ch in text)


def _tex_mark(text: str, mark: str) -> str:
    text = text.replace("±", r"$\pm$")
    return rf"\textbf{{{text}}}" if mark == "best" else rf"\underline{{{text}}}" if mark == "second" else text


# ----------------------------------------------------------------------------------------------
# Table I: per scene
# ----------------------------------------------------------------------------------------------


def _table_rows(summaries: Mapping[str, dict], methods: Sequence[str], scenes: Sequence[str], scene_split: Mapping[str, str]):
    """Rows of Table I as ``(group, name, is_average, {metric: {method: (text, mark)}})``."""
    rows = []

    def row(group: str, name: str, aggs: Mapping[str, Agg | None], is_average: bool):
        cells: dict[str, dict[str, tuple[str, str]]] = {}
        for metric in METRICS:
            means = {m: (aggs[m][metric]["mean"] if aggs[m] is not None else None) for m in methods if is_comparable(m)}
            marks = rank_marks(means, lower_is_better=metric in LOWER_IS_BETTER)
            cells[metric] = {
                m: (_cell_text(aggs[m][metric] if aggs[m] is not None else None, with_se=is_average), marks.get(m, ""))
                for m in methods
            }
        rows.append((group, name, is_average, cells))

    for split, group, avg_name in (("seen", "Seen", "Seen Average"), ("novel", "Novel", "Novel Average")):
        split_scenes = [s for s in scenes if scene_split[s] == split]
        if not split_scenes:
            continue
        for s in split_scenes:
            row(group, s, {m: summaries[m]["per_scene"].get(s) for m in methods}, False)
        row(group, avg_name, {m: summaries[m].get(split) for m in methods}, True)
    row("", "All Average", {m: summaries[m].get("all") for m in methods}, True)
    return rows


def _n_note(results: MethodRecords, methods: Sequence[str], scenes: Sequence[str]) -> str:
    counts = {m: sorted({sum(1 for r in results[m] if r["scene"] == s) for s in scenes} - {0}) for m in methods}
    uniform = {tuple(c) for c in counts.values()}
    if len(uniform) == 1 and len(next(iter(uniform))) == 1:
        return f"{next(iter(uniform))[0]} episodes per scene for every method"
    return "episodes per scene: " + "; ".join(
        f"{method_label(m)} {'/'.join(map(str, c)) if c else 0}" for m, c in counts.items()
    )


def per_scene_table_markdown(results: MethodRecords, summaries: Mapping[str, dict], scenes: Sequence[str], scene_split: Mapping[str, str]) -> str:
    methods = order_methods(results)
    labels = [method_label(m) + ("†" if not is_comparable(m) else "") for m in methods]
    header = ["Split", "Scene"] + [f"{metric} {lab}" for metric in METRICS for lab in labels]
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "|".join([":--", ":--"] + ["--:"] * (len(METRICS) * len(methods))) + "|",
    ]
    last_group = None
    for group, name, is_average, cells in _table_rows(summaries, methods, scenes, scene_split):
        shown_group = group if group != last_group else ""
        last_group = group
        name_cell = f"**{name}**" if is_average else name
        values = [_md_mark(*cells[metric][m]) for metric in METRICS for m in methods]
        lines.append("| " + " | ".join([shown_group, name_cell] + values) + " |")
    refs = [method_label(m) for m in methods if not is_comparable(m)]
    notes = [
        "SR and SPL are fractions (↑ better), NE is in metres (↓ better). "
        f"Per-scene cells are means ({_n_note(results, methods, scenes)}); "
        "the Average rows pool the split's episodes: mean ± standard error.",
        "**Bold**: best, <ins>underlined</ins>: second best, ranked at the printed precision among the comparable methods"
        + (f"; † {', '.join(refs)}: privileged, listed for reference only, never ranked." if refs else "."),
        "Methods: " + ", ".join(f"{method_label(m)} = `{m}`" for m in methods) + ".",
    ]
    return "\n".join(lines) + "\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"


def per_scene_table_latex(results: MethodRecords, summaries: Mapping[str, dict], scenes: Sequence[str], scene_split: Mapping[str, str]) -> str:
    """Table I as a plain ``tabular`` (only ``\\hline``, ``\\multicolumn``, ``\\textbf``, ``\\underline``)."""
    methods = order_methods(results)
    k = len(methods)
    colspec = "c|l||" + "||".join("|".join(["r"] * k) for _ in METRICS)
    group_titles = {"SR": r"SR $\uparrow$", "SPL": r"SPL $\uparrow$", "NE": r"NE (m) $\downarrow$"}
    head1 = " & ".join(
        ["", ""]
        + [rf"\multicolumn{{{k}}}{{c{'||' if i < len(METRICS) - 1 else ''}}}{{{group_titles[metric]}}}" for i, metric in enumerate(METRICS)]
    )
    labels = [_tex_escape(method_label(m)) + ("$^\\dagger$" if not is_comparable(m) else "") for m in methods]
    head2 = " & ".join(["", "Scene"] + labels * len(METRICS))
    refs = [_tex_escape(method_label(m)) for m in methods if not is_comparable(m)]
    caption = (
        r"\textbf{Per scene numerical results (ours).} SR and SPL as fractions, NE in metres; "
        r"averages pool the split's episodes (mean $\pm$ standard error). The best results are \textbf{bolded}, "
        r"the second best \underline{underlined}"
        + (rf"; {', '.join(refs)}$^\dagger$ is listed only for reference and is not comparable." if refs else ".")
    )
    lines = [
        r"\begin{table*}[ht!]",
        r"\centering",
        rf"\caption{{{caption}}}",
        r"\label{tab:per-scene-ours}",
        rf"\begin{{tabular}}{{{colspec}}}",
        r"\hline",
        head1 + r" \\",
        head2 + r" \\",
        r"\hline",
    ]
    last_group = None
    for group, name, is_average, cells in _table_rows(summaries, methods, scenes, scene_split):
        if is_average or (group != last_group and last_group is not None):
            if not (lines[-1] == r"\hline"):
                lines.append(r"\hline")
        shown_group = group if group != last_group else ""
        last_group = group
        values = [_tex_mark(*cells[metric][m]) for metric in METRICS for m in methods]
        lines.append(" & ".join([shown_group, _tex_escape(name)] + values) + r" \\")
        if is_average:
            lines.append(r"\hline")
    lines += [r"\end{tabular}", r"\end{table*}"]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------------
# Figures
# ----------------------------------------------------------------------------------------------


def _new_figure(figsize):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=110, layout="constrained")
    FigureCanvasAgg(fig)  # Agg, no pyplot global state: safe in tests and headless runs
    return fig


def _method_colors(methods: Sequence[str]) -> dict[str, str]:
    extra = iter(_EXTRA_COLORS * 4)
    rows = _rows()
    return {m: rows[m].color if m in rows else next(extra) for m in methods}


def plot_bars(summaries: Mapping[str, dict], path: Path, paper_compare: bool = True) -> Path:
    """Three panels (SR, SPL, NE); groups seen / novel / all; one bar per method with ± s.e."""
    methods = order_methods(summaries)
    colors = _method_colors(methods)
    splits = [s for s in SPLITS if any(s in summaries[m] for m in methods)]
    fig = _new_figure((4.6 * len(METRICS), 4.4))
    axes = fig.subplots(1, len(METRICS))
    width = 0.8 / max(len(methods), 1)
    x = np.arange(len(splits))
    paper_plotted = False
    for ax, metric in zip(axes, METRICS):
        for i, m in enumerate(methods):
            means = [summaries[m][s][metric]["mean"] if s in summaries[m] else np.nan for s in splits]
            ses = [summaries[m][s][metric]["se"] if s in summaries[m] else np.nan for s in splits]
            xs = x - 0.4 + width * (i + 0.5)
            ax.bar(
                xs, means, width * 0.92, yerr=ses, capsize=3, color=colors[m],
                hatch="//" if not is_comparable(m) else None, edgecolor="white" if is_comparable(m) else "black",
                linewidth=0.5, error_kw={"elinewidth": 1.0, "ecolor": "black"},
                label=method_label(m) + (" (reference)" if not is_comparable(m) else ""),
            )
            if paper_compare and m in P.PAPER_METHODS:
                pv = [P.AVERAGES[s][metric][m] for s in splits]
                ax.scatter(xs, pv, marker="D", s=22, facecolor="white", edgecolor="black", zorder=5,
                           label="paper (Table I)" if not paper_plotted else None)
                paper_plotted = True
        ax.set_xticks(x, [s.capitalize() for s in splits])
        ax.set_title(f"{METRIC_TITLES[metric]} ({'↓' if metric in LOWER_IS_BETTER else '↑'} better)")
        ax.set_ylabel(f"{metric} ({METRIC_UNITS[metric]})")
        if metric not in LOWER_IS_BETTER:
            ax.set_ylim(0, 1.05)
        else:
            ax.set_ylim(bottom=0)
        ax.grid(axis="y", alpha=0.3)
        ax.set_axisbelow(True)
    handles, labels = axes[0].get_legend_handles_labels()
    if labels:  # no method evaluated yet: empty axes, no legend (matplotlib refuses ncol=0)
        fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), frameon=False)
    fig.suptitle("Navigation performance: mean ± standard error over episodes")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def occupancy_maps_from_registry(scenes: Iterable[str]) -> dict:
    """``{scene: OccupancyMap}`` of the obstacle maps (not inflated) of the scenes the registry knows.

    Cheap (the analytic rasterisation of the scene spec, no MuJoCo: ~30 ms a scene); a scene the
    registry does not know (or a registry that fails) is left out and plotted without a map.
    """
    from stereonav.navigation.occupancy import OccupancyMap

    maps = {}
    for scene in scenes:
        try:
            from stereonav.sim.scenes import MAP_RESOLUTION, get_scene

            grid, origin = get_scene(scene).occupancy()
            maps[scene] = OccupancyMap(grid, origin, MAP_RESOLUTION)
        except Exception:  # unknown scene name, or no registry: no background map for it
            continue
    return maps


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def plot_scene_trajectories(
    scene: str,
    split: str,
    per_method: Mapping[str, Sequence[Mapping]],
    path: Path,
    occupancy_map=None,
) -> Path:
    """One panel per method: the map in grey, each path light → dark over time, green success / red failure."""
    import matplotlib
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    methods = order_methods(per_method)
    ncols = 2 if len(methods) == 4 else min(len(methods), 3)
    nrows = math.ceil(len(methods) / ncols)
    extent = None
    if occupancy_map is not None:
        extent = occupancy_map.extent  # (x_min, x_max, y_min, y_max)
    else:  # frame the episodes themselves
        pts = [np.asarray(p, float)[:2] for recs in per_method.values() for r in recs
               for p in list(r.get("trajectory") or []) + [r.get("start"), r.get("goal")] if p is not None]
        if pts:
            pts = np.stack(pts)
            lo, hi = pts.min(0) - 0.5, pts.max(0) + 0.5
            extent = (lo[0], hi[0], lo[1], hi[1])
    aspect = 1.0 if extent is None else max(0.3, min(3.0, (extent[3] - extent[2]) / max(extent[1] - extent[0], 1e-6)))
    panel_w = 4.6
    # one legend row of six entries is wider than a panel: two entries per panel width, wrapped
    legend_per_row = min(6 if occupancy_map is not None else 5, 2 * ncols)
    legend_rows = -(-(6 if occupancy_map is not None else 5) // legend_per_row)
    fig = _new_figure((panel_w * ncols, panel_w * aspect * nrows + 1.1 + 0.3 * (legend_rows - 1)))
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    cmaps = {True: matplotlib.colormaps["Greens"], False: matplotlib.colormaps["Reds"]}
    for ax, m in zip(axes, methods):
        recs = per_method[m]
        if occupancy_map is not None:
            # free cells white, obstacles mid grey; row 0 is the lowest y (origin="lower")
            ax.imshow(occupancy_map.grid.astype(float), cmap="Greys", vmin=0.0, vmax=2.0,
                      origin="lower", extent=occupancy_map.extent, interpolation="nearest")
        for r in recs:
            ok = bool(r["success"])
            traj = np.asarray(r.get("trajectory") or [], dtype=float).reshape(-1, 3)[:, :2] if r.get("trajectory") else np.zeros((0, 2))
            if len(traj) >= 2:
                segs = np.stack([traj[:-1], traj[1:]], axis=1)  # (T-1, 2, 2)
                t = np.linspace(0.3, 1.0, len(segs))
                ax.add_collection(LineCollection(segs, colors=cmaps[ok](t), linewidths=1.6, zorder=3))
            start = r.get("start") if r.get("start") is not None else (traj[0] if len(traj) else None)
            if start is not None:
                ax.scatter([start[0]], [start[1]], marker="o", s=28, color=cmaps[ok](0.35), edgecolor="black", linewidth=0.6, zorder=4)
            if r.get("goal") is not None:
                ax.scatter([r["goal"][0]], [r["goal"][1]], marker="*", s=110, color="gold", edgecolor="black", linewidth=0.6, zorder=5)
            if not ok and len(traj):
                ax.scatter([traj[-1, 0]], [traj[-1, 1]], marker="x", s=30, color=cmaps[False](1.0), linewidth=1.4, zorder=4)
            if r.get("outcome") and len(traj):  # why it ended, where the caller knows (the demo)
                ax.annotate(str(r["outcome"]), (traj[-1, 0], traj[-1, 1]), xytext=(5, 5), textcoords="offset points",
                            fontsize=7, color=cmaps[ok](1.0), zorder=6)
        n_ok = sum(bool(r["success"]) for r in recs)
        ax.set_title(f"{method_label(m)} ({m}): {n_ok}/{len(recs)} succeeded", fontsize=10)
        if extent is not None:  # a little margin: markers on the map's edge stay whole
            ax.set_xlim(extent[0] - 0.15, extent[1] + 0.15)
            ax.set_ylim(extent[2] - 0.15, extent[3] + 0.15)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.tick_params(labelsize=8)
    for ax in axes[len(methods):]:
        ax.set_visible(False)
    handles = [
        Line2D([], [], color=cmaps[True](0.8), lw=2, label="success (light → dark over time)"),
        Line2D([], [], color=cmaps[False](0.8), lw=2, label="failure"),
        Line2D([], [], ls="", marker="x", color=cmaps[False](1.0), label="failure end"),
        Line2D([], [], ls="", marker="o", color="white", markeredgecolor="black", label="start"),
        Line2D([], [], ls="", marker="*", ms=11, color="gold", markeredgecolor="black", label="goal"),
    ]
    if occupancy_map is not None:
        handles.append(Line2D([], [], ls="", marker="s", ms=9, color="#808080", label="obstacle"))
    fig.legend(handles=handles, loc="outside lower center", ncol=legend_per_row, frameon=False, fontsize=9)
    fig.suptitle(f"{scene} ({split})" + ("" if occupancy_map is not None else " — no occupancy map given"))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


# ----------------------------------------------------------------------------------------------
# Table II: computation cost
# ----------------------------------------------------------------------------------------------


def _fmt_count(x: float | None, unit: float, suffix: str) -> str:
    return NA if x is None else f"{x / unit:.2f}{suffix}"


def _cost_rows(cost_table: Mapping[str, Any] | None):
    """Normalise the flexible cost input: ``{method: {"params", "macs": int | {res: int}, "hz": {res: {dtype: hz} | hz}}}``."""
    rows: dict[str, dict] = {}
    for method, entry in (cost_table or {}).items():
        if method.startswith("_"):
            continue
        if not isinstance(entry, Mapping):
            raise ValueError(f"cost_table[{method!r}] must be a mapping with params / macs / hz, got {type(entry).__name__}")
        macs = entry.get("macs")
        macs = dict(macs) if isinstance(macs, Mapping) else ({"": macs} if macs is not None else {})
        hz: dict[str, dict[str, float]] = {}
        for res, v in dict(entry.get("hz") or {}).items():
            hz[str(res)] = dict(v) if isinstance(v, Mapping) else {"": v}
        rows[method] = {"params": entry.get("params"), "macs": macs, "hz": hz}
    return rows


def cost_table_markdown(cost_table: Mapping[str, Any] | None, paper_compare: bool = True) -> str:
    rows = _cost_rows(cost_table)
    methods = order_methods(list(rows) + (list(P.COMPUTATION_COST) if paper_compare else []))
    mac_res = list(dict.fromkeys(r for row in rows.values() for r in row["macs"]))
    hz_cols = list(dict.fromkeys((res, dt) for row in rows.values() for res, d in row["hz"].items() for dt in d))
    header = ["Method", "Params"] + [f"MACs{' @ ' + r if r else ''}" for r in mac_res] + [
        f"Hz @ {res}{' ' + dt if dt else ''}" for res, dt in hz_cols
    ]
    if paper_compare:
        header += ["paper Params", "paper MACs", f"paper real-time (> {P.REAL_TIME_THRESHOLD_HZ:.0f} Hz, {P.REAL_TIME_DEVICE})"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join([":--"] + ["--:"] * (len(header) - 1)) + "|"]
    # Bold our cheapest params / MACs and fastest Hz (ties shared).
    col_marks: dict[str, dict[str, str]] = {}
    col_marks["params"] = rank_marks({m: rows[m]["params"] for m in rows}, lower_is_better=True, decimals=-3)
    for r in mac_res:
        col_marks[f"macs{r}"] = rank_marks({m: rows[m]["macs"].get(r) for m in rows}, lower_is_better=True, decimals=-6)
    for res, dt in hz_cols:
        col_marks[f"hz{res}{dt}"] = rank_marks({m: rows[m]["hz"].get(res, {}).get(dt) for m in rows}, lower_is_better=False, decimals=1)
    bold = lambda text, mark: f"**{text}**" if mark == "best" and text != NA else text  # noqa: E731
    for m in methods:
        row = rows.get(m)
        name = f"{method_label(m)} (`{m}`)"
        cells = [name]
        if row is None:
            cells += [NA] * (1 + len(mac_res) + len(hz_cols))
        else:
            cells.append(bold(_fmt_count(row["params"], 1e6, "M"), col_marks["params"].get(m, "")))
            cells += [bold(_fmt_count(row["macs"].get(r), 1e9, "G"), col_marks[f"macs{r}"].get(m, "")) for r in mac_res]
            for res, dt in hz_cols:
                v = row["hz"].get(res, {}).get(dt)
                cells.append(NA if v is None else bold(f"{v:.1f}", col_marks[f"hz{res}{dt}"].get(m, "")))
        if paper_compare:
            pc = P.COMPUTATION_COST.get(m)
            cells += [NA] * 3 if pc is None else [
                _fmt_count(pc["params"], 1e6, "M"), _fmt_count(pc["macs"], 1e9, "G"), "yes" if pc["real_time"] else "no"
            ]
        lines.append("| " + " | ".join(cells) + " |")
    notes = [f"- {k.lstrip('_')}: {v}" for k, v in (cost_table or {}).items() if k.startswith("_")]
    if not rows:
        notes.append("- no measurements of ours were given (pass `cost_table`); the paper's Table II only.")
    notes.append("- Params in millions (M), MACs in 10⁹ multiply-accumulates (G); Hz = forward passes per second of the whole agent at batch 1; **bold** = best of ours.")
    if paper_compare:
        notes.append(f"- The paper's real-time criterion is > {P.REAL_TIME_THRESHOLD_HZ:.0f} Hz on an {P.REAL_TIME_DEVICE}; the paper does not state the MACs' input resolution (its images are 672×376).")
    return "\n".join(lines) + "\n\n" + "\n".join(notes) + "\n"


# ----------------------------------------------------------------------------------------------
# Tables III and IV: ablations
# ----------------------------------------------------------------------------------------------


def _ablation_entry(entry) -> dict:
    """A list of episode records, or ``{"records": [...], "macs": ..., "params": ...}`` → ``{"agg", "macs", "params"}``."""
    if entry is None:
        return {"agg": None, "macs": None, "params": None}
    if isinstance(entry, Mapping):
        recs = entry.get("records")
        macs, params = entry.get("macs"), entry.get("params")
    else:
        recs, macs, params = entry, None, None
    recs = list(recs or [])
    for r in recs:
        missing = [k for k in ("success", "spl", "navigation_error") if k not in r]
        if missing:
            raise ValueError(f"an ablation episode record ({r.get('scene')}/{r.get('episode_id')}) lacks {missing}")
    return {"agg": aggregate(recs) if recs else None, "by_difficulty": by_difficulty(recs), "macs": macs, "params": params}


def ablation_results(ablations: Mapping | None, results: MethodRecords) -> dict:
    """``{"modular": {"with", "without"}, "grid_size": {64, 16, 4}}`` of :func:`_ablation_entry` outputs.

    ``modular.with`` defaults to the main ``snn`` records and ``grid_size[64]`` to the main
    ``gt-grid`` records: they are the same agents, as in the paper (Table III's first row is
    SNN's All Average, Table IV's 64³ row is GT's).
    """
    ablations = dict(ablations or {})
    unknown = set(ablations) - {"modular", "grid_size"}
    if unknown:
        raise ValueError(f"unknown ablation(s) {sorted(unknown)}; expected 'modular' and/or 'grid_size'")
    modular = dict(ablations.get("modular") or {})
    bad = set(modular) - {"with", "without"}
    if bad:
        raise ValueError(f"ablations['modular'] keys must be 'with' / 'without', got {sorted(bad)}")
    modular.setdefault("with", results.get("snn"))
    grid = {int(k): v for k, v in dict(ablations.get("grid_size") or {}).items()}
    grid.setdefault(64, results.get("gt-grid"))
    return {
        "modular": {k: _ablation_entry(modular.get(k)) for k in ("with", "without")},
        "grid_size": {n: _ablation_entry(grid.get(n)) for n in sorted(set(grid) | set(POLICY_GRID_SIZES), reverse=True)},
    }


def _ablation_table(rows: Mapping[str, dict], paper_rows: Mapping[str, Mapping] | None, with_cost: bool) -> list[str]:
    header = ["", "n"]
    for metric in METRICS:
        header += [f"{metric} ours"] + ([f"{metric} paper"] if paper_rows is not None else [])
    header += list(BUCKET_TITLES)
    if with_cost:
        for what in ("MACs", "Params"):
            header += [f"{what} ours"] + ([f"{what} paper"] if paper_rows is not None else [])
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join([":--"] + ["--:"] * (len(header) - 1)) + "|"]
    marks = {
        metric: rank_marks({k: (e["agg"][metric]["mean"] if e["agg"] else None) for k, e in rows.items()},
                           lower_is_better=metric in LOWER_IS_BETTER)
        for metric in METRICS
    }
    for key, e in rows.items():
        agg = e["agg"]
        cells = [key, str(agg["SR"]["n"]) if agg else "0"]
        for metric in METRICS:
            text = _cell_text(agg[metric] if agg else None, with_se=True)
            cells.append(f"**{text}**" if marks[metric][key] == "best" and text != NA else text)
            if paper_rows is not None:
                pr = paper_rows.get(key)
                cells.append(_num(pr[metric]) if pr else NA)
        cells += _bucket_cells(e.get("by_difficulty"))
        if with_cost:
            for what, unit, suffix in (("macs", 1e9, "G"), ("params", 1e6, "M")):
                cells.append(_fmt_count(e[what], unit, suffix))
                if paper_rows is not None:
                    pr = paper_rows.get(key)
                    cells.append(_fmt_count(pr.get(what) if pr else None, unit, suffix))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def ablations_markdown(abl: Mapping, paper_compare: bool = True) -> str:
    mod_rows = {"With modular learning": abl["modular"]["with"], "Without modular learning": abl["modular"]["without"]}
    mod_paper = {"With modular learning": P.MODULAR_ABLATION["with"], "Without modular learning": P.MODULAR_ABLATION["without"]}
    grid_rows = {f"{n}×{n}×{n}": e for n, e in abl["grid_size"].items()}
    grid_paper = {f"{n}×{n}×{n}": v for n, v in P.GRID_SIZE_ABLATION.items()}
    with_cost = any(e["macs"] is not None or e["params"] is not None for e in abl["grid_size"].values()) or paper_compare
    out = ["### Impact of modular learning (SNN, all scenes; paper Table III)", ""]
    out += _ablation_table(mod_rows, mod_paper if paper_compare else None, with_cost=False)
    out += ["", "### Grid size of the ground-truth-grid policy (all scenes; paper Table IV)", ""]
    out += _ablation_table(grid_rows, grid_paper if paper_compare else None, with_cost=with_cost)
    out += [
        "",
        "- Ours: mean ± standard error over every episode given (seen and novel); n = episodes; **bold** = best of ours.",
        "- SR by difficulty: geodesic / Euclidean start–goal distance < 1.05, 1.05–1.3, ≥ 1.3 (n = episodes in the bucket).",
        "- 'With modular learning' is the main `snn` run and 64×64×64 the main `gt-grid` run unless given explicitly; "
        "a row without records shows –.",
    ]
    if paper_compare:
        out.append("- The paper's MACs / Params in Table IV are those of the whole SNN built on that grid size.")
    if any(e["macs"] is not None for e in abl["grid_size"].values()):
        out.append("- Our MACs / Params likewise: the whole SNN that decodes and reads that grid, at the data's "
                   "resolution, batch 1 (fvcore); the ablation's policies themselves read ground-truth grids.")
    return "\n".join(out) + "\n"


# ----------------------------------------------------------------------------------------------
# Paper vs ours
# ----------------------------------------------------------------------------------------------


def paper_vs_ours_markdown(summaries: Mapping[str, dict]) -> str:
    methods = order_methods(list(summaries) + list(P.PAPER_METHODS))
    header = ["Method", "Split"]
    for metric in METRICS:
        header += [f"{metric} paper", f"{metric} ours", f"Δ{metric}"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join([":--", ":--"] + ["--:"] * (len(header) - 2)) + "|"]
    for m in methods:
        for split in SPLITS:
            cells = [f"{method_label(m)} (`{m}`)" if split == "seen" else "", split]
            ours = summaries.get(m, {}).get(split)
            for metric in METRICS:
                pv = P.AVERAGES[split][metric].get(m) if m in P.PAPER_METHODS else None
                ov = ours[metric] if ours else None
                cells += [
                    NA if pv is None else _num(pv),
                    _cell_text(ov, with_se=True),
                    NA if pv is None or ov is None else _signed(ov["mean"] - pv),
                ]
            lines.append("| " + " | ".join(cells) + " |")
    notes = [
        "- Paper: Table I of StereoNavNet (OmniGibson scenes, 10 episodes each, 5 seen + 8 novel); "
        "ours: our MuJoCo apartments, so only the split averages correspond, not the scenes.",
        "- Δ = ours − paper (positive is better for SR / SPL, worse for NE).",
        "- The paper's perception baselines use pretrained weights (ImageNet, Depth Anything, MobileStereoNet); "
        "ours are trained on our own demonstrations only.",
    ]
    return "\n".join(lines) + "\n\n" + "\n".join(notes) + "\n"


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
    summaries = {m: summarize_method(results[m]) for m in methods}
    paths: dict[str, Any] = {}

    md_table = per_scene_table_markdown(results, summaries, scenes, split_of)
    paths["results_table_md"] = out_dir / "results_table.md"
    paths["results_table_md"].write_text(md_table)
    paths["results_table_tex"] = out_dir / "results_table.tex"
    paths["results_table_tex"].write_text(per_scene_table_latex(results, summaries, scenes, split_of))

    paths["bars"] = plot_bars(summaries, out_dir / "bars.png", paper_compare=paper_compare)

    difficulty_md = difficulty_table_markdown(results)
    paths["difficulty_table"] = out_dir / "difficulty_table.md"
    paths["difficulty_table"].write_text(difficulty_md)

    paths["trajectories"] = {}
    for scene in scenes:
        per_method = {m: [r for r in results[m] if r["scene"] == scene] for m in methods}
        per_method = {m: rs for m, rs in per_method.items() if rs}
        paths["trajectories"][scene] = plot_scene_trajectories(
            scene, split_of[scene], per_method, out_dir / "trajectories" / f"{_safe_name(scene)}.png",
            occupancy_map=occupancy_maps.get(scene),
        )

    cost_md = cost_table_markdown(cost_table, paper_compare=paper_compare)
    paths["cost_table"] = out_dir / "cost_table.md"
    paths["cost_table"].write_text(cost_md)

    abl = ablation_results(ablations, results)
    abl_md = ablations_markdown(abl, paper_compare=paper_compare)
    paths["ablations"] = out_dir / "ablations.md"
    paths["ablations"].write_text(abl_md)

    pvo_md = None
    if paper_compare:
        pvo_md = paper_vs_ours_markdown(summaries)
        paths["paper_vs_ours"] = out_dir / "paper_vs_ours.md"
        paths["paper_vs_ours"].write_text(pvo_md)

    rel = lambda p: str(Path(p).relative_to(out_dir))  # noqa: E731
    summary = {
        "schema": "stereonav.report/1",
        "conventions": {"SR": "fraction", "SPL": "fraction", "NE": "metres", "se": "standard error of the mean over episodes"},
        "method_order": methods,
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
        "files": {
            k: ({s: rel(p) for s, p in v.items()} if isinstance(v, dict) else rel(v)) for k, v in paths.items()
        },
    }
    if paper_compare:
        summary["paper"] = {
            "averages": P.AVERAGES,
            "per_scene": P.PER_SCENE,
            "computation_cost": P.COMPUTATION_COST,
            "modular": P.MODULAR_ABLATION,
            "grid_size": {str(k): v for k, v in P.GRID_SIZE_ABLATION.items()},
        }
    problems = check_summary(summary)
    summary["checks"] = {"ok": not problems, "problems": problems}
    paths["summary"] = out_dir / "summary.json"
    summary["files"]["summary"] = "summary.json"
    summary["files"]["report"] = "report.md"
    paths["summary"].write_text(json.dumps(_jsonable(summary), indent=2, allow_nan=False) + "\n")

    parts = [
        f"# {title}",
        "",
        f"Methods: {', '.join(f'{method_label(m)} (`{m}`, {len(results[m])} episodes)' for m in methods)}. "
        f"Scenes: {sum(1 for s in scenes if split_of[s] == 'seen')} seen, {sum(1 for s in scenes if split_of[s] == 'novel')} novel.",
        "",
        "## Per-scene results",
        "",
        md_table,
        "![SR, SPL and NE per split](bars.png)",
        "",
        "## SR by episode difficulty",
        "",
        difficulty_md,
    ]
    if pvo_md:
        parts += ["## The paper's numbers beside ours", "", pvo_md]
    parts += ["## Computation cost (paper Table II)", "", cost_md, "## Ablations", "", abl_md, "## Trajectories", ""]
    for scene in scenes:
        parts += [f"### {scene} ({split_of[scene]})", "", f"![{scene}]({rel(paths['trajectories'][scene])})", ""]
    if problems:
        parts += ["## Sanity check problems", ""] + [f"- {p}" for p in problems] + [""]
    paths["report"] = out_dir / "report.md"
    paths["report"].write_text("\n".join(parts))
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m stereonav.evaluation.report RESULTS_DIR OUT_DIR [--cost cost.json]``."""
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", help="directory of episodes.jsonl files (or one .jsonl)")
    ap.add_argument("out", help="output directory")
    ap.add_argument("--cost", help="JSON file with the cost table")
    ap.add_argument("--no-paper", action="store_true", help="leave the paper's numbers out")
    args = ap.parse_args(argv)
    cost = json.loads(Path(args.cost).read_text()) if args.cost else None
    paths = write_report(args.results, args.out, cost_table=cost, paper_compare=not args.no_paper)
    print(paths["report"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
