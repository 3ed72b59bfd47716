"""The summary of an evaluation as a Markdown table (:func:`stereonav.envs.metrics.summarize` makes it).

Every split also reports its figures by difficulty bucket (``"by_difficulty"``: geodesic /
Euclidean start–goal ratio < 1.05, 1.05–1.3, ≥ 1.3; :func:`~stereonav.envs.metrics.difficulty_bucket`).
"""

from __future__ import annotations

from stereonav.constants import SPLITS
from stereonav.envs.metrics import DIFFICULTY_BUCKETS, summarize  # noqa: F401 — the one summary, re-exported


def _fmt(agg: dict, key: str) -> str:
    m = agg[key]
    return f"{m['mean']:.2f} ± {m['se']:.2f}"


def format_summary(summary: dict) -> str:
    lines = ["| scene | split | n | SR | SPL | NE (m) |", "|---|---|---|---|---|---|"]
    for scene, agg in summary["per_scene"].items():
        lines.append(f"| {scene} | {agg['split']} | {agg['SR']['n']} | {_fmt(agg, 'SR')} | {_fmt(agg, 'SPL')} | {_fmt(agg, 'NE')} |")
    for split in SPLITS:
        if split in summary:
            agg = summary[split]
            lines.append(f"| **{split} average** | | {agg['SR']['n']} | {_fmt(agg, 'SR')} | {_fmt(agg, 'SPL')} | {_fmt(agg, 'NE')} |")
    lines += ["", "SR by difficulty (geodesic / Euclidean start–goal ratio):", "",
              "| split | " + " | ".join(DIFFICULTY_BUCKETS) + " | collision episodes |",
              "|---|" + "---|" * (len(DIFFICULTY_BUCKETS) + 1)]
    for split in SPLITS:
        if split in summary and "by_difficulty" in summary[split]:
            by = summary[split]["by_difficulty"]
            cells = [f"{by[b]['SR']['mean']:.2f} (n={by[b]['SR']['n']})" if b in by else "–" for b in DIFFICULTY_BUCKETS]
            n_coll = summary[split].get("collision_episodes", "–")
            lines.append(f"| {split} | " + " | ".join(cells) + f" | {n_coll} / {summary[split]['SR']['n']} |")
    return "\n".join(lines)
