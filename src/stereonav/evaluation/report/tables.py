"""The report's tables (Markdown and LaTeX): per scene, by difficulty, cost, ablations, paper vs ours."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from stereonav.constants import SPLITS
from stereonav.envs.metrics import DIFFICULTY_BUCKETS, aggregate, aggregate_by_difficulty
from stereonav.evaluation import paper as P
from stereonav.evaluation.report.results import (
    DECIMALS,
    LOWER_IS_BETTER,
    METRICS,
    NA,
    Agg,
    MethodRecords,
    is_comparable,
    method_label,
    order_methods,
)
from stereonav.geometry.grid import POLICY_GRID_SIZES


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
            means = {m: (agg[metric]["mean"] if (agg := aggs[m]) is not None else None)
                     for m in methods if is_comparable(m)}
            marks = rank_marks(means, lower_is_better=metric in LOWER_IS_BETTER)
            cells[metric] = {
                m: (_cell_text(agg[metric] if (agg := aggs[m]) is not None else None, with_se=is_average),
                    marks.get(m, ""))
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
