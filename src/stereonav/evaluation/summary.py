"""Aggregate episode records into per-scene and per-split SR / SPL / NE (mean ± standard error).

Every split also reports its figures by difficulty bucket (``"by_difficulty"``: geodesic /
Euclidean start–goal ratio < 1.05, 1.05–1.3, ≥ 1.3; :func:`~stereonav.envs.metrics.difficulty_bucket`).
"""

from __future__ import annotations

from stereonav.envs.metrics import DIFFICULTY_BUCKETS, aggregate, aggregate_by_difficulty

SPLITS = ("seen", "novel", "all")


def summarize(records: list[dict]) -> dict:
    """``{"per_scene": {scene: agg}, "seen": agg, "novel": agg, "all": agg}`` (a split with no episode is omitted).

    Each split's ``agg`` also holds ``"by_difficulty": {bucket: agg}`` (empty buckets left out) and
    ``"collision_episodes"``, the number of its episodes with at least one collision.
    """
    per_scene: dict[str, dict] = {}
    for scene in dict.fromkeys(r["scene"] for r in records):
        rs = [r for r in records if r["scene"] == scene]
        per_scene[scene] = {"split": rs[0].get("split"), **aggregate(rs)}
    out: dict = {"per_scene": per_scene}
    for split in SPLITS:
        rs = records if split == "all" else [r for r in records if r.get("split") == split]
        if rs:
            out[split] = aggregate(rs)
            out[split]["by_difficulty"] = aggregate_by_difficulty(rs)
            out[split]["collision_episodes"] = sum(1 for r in rs if r.get("collisions", 0) > 0)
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
