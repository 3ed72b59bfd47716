"""Aggregate episode records into per-scene and per-split SR / SPL / NE (mean ± standard error)."""

from __future__ import annotations

from stereonav.evaluation.metrics import aggregate

SPLITS = ("seen", "novel", "all")


def summarize(records: list[dict]) -> dict:
    """``{"per_scene": {scene: agg}, "seen": agg, "novel": agg, "all": agg}`` (a split with no episode is omitted)."""
    per_scene: dict[str, dict] = {}
    for scene in dict.fromkeys(r["scene"] for r in records):
        rs = [r for r in records if r["scene"] == scene]
        per_scene[scene] = {"split": rs[0].get("split"), **aggregate(rs)}
    out: dict = {"per_scene": per_scene}
    for split in SPLITS:
        rs = records if split == "all" else [r for r in records if r.get("split") == split]
        if rs:
            out[split] = aggregate(rs)
    return out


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
    return "\n".join(lines)
