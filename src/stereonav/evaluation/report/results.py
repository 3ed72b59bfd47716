"""Loading evaluation records, ordering and labelling methods and scenes (the report's vocabulary)."""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from stereonav.methods import report_rows

METRICS: tuple[str, ...] = ("SR", "SPL", "NE")
LOWER_IS_BETTER = frozenset({"NE"})
METRIC_TITLES = {"SR": "Success rate", "SPL": "SPL", "NE": "Navigation error"}
METRIC_UNITS = {"SR": "fraction", "SPL": "fraction", "NE": "m"}

# Column order, labels and colours come from the method registry (stereonav.methods, each
# MethodSpec.rows): the paper's RN, DA, MS, then SGBM, SNN and the planners; the privileged
# references (GT Grid and Planner (GT) see ground-truth voxels) last, never bolded.


def _rows() -> dict:
    return {r.name: r for r in report_rows()}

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
