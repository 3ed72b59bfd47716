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

from stereonav.evaluation.report.plots import occupancy_maps_from_registry, plot_bars, plot_scene_trajectories
from stereonav.evaluation.report.results import (
    METRICS,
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
    cost_table_markdown,
    difficulty_table_markdown,
    paper_vs_ours_markdown,
    per_scene_table_latex,
    per_scene_table_markdown,
    rank_marks,
)
from stereonav.evaluation.report.writer import check_summary, write_report

__all__ = [
    "METRICS", "ablation_results", "ablations_markdown", "check_summary", "cost_table_markdown",
    "difficulty_table_markdown", "is_comparable", "load_results", "method_label", "occupancy_maps_from_registry",
    "order_methods", "order_scenes", "paper_vs_ours_markdown", "per_scene_table_latex", "per_scene_table_markdown",
    "plot_bars", "plot_scene_trajectories", "rank_marks", "scene_splits", "write_report",
]
