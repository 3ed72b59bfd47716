"""The report's figures: bars per split and metric, top-down trajectories per scene."""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from stereonav.constants import SPLITS
from stereonav.evaluation import paper as P
from stereonav.evaluation.report.results import (
    LOWER_IS_BETTER,
    METRIC_TITLES,
    METRIC_UNITS,
    METRICS,
    _rows,
    is_comparable,
    method_label,
    order_methods,
)

_EXTRA_COLORS = ("#17becf", "#e377c2", "#aec7e8", "#ffbb78", "#c5b0d5")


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
            xy = np.stack(pts)
            lo, hi = xy.min(0) - 0.5, xy.max(0) + 0.5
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
                # matplotlib's stub asks for a Sequence; it takes an (N, 2, 2) array as well
                ax.add_collection(LineCollection(segs, colors=cmaps[ok](t), linewidths=1.6, zorder=3))  # type: ignore[arg-type]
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
