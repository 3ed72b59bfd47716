"""PointNav measures (Habitat-style): success, SPL, navigation error, and their aggregation.

Pure functions of an episode's end state; the environment calls :func:`spl` and
:func:`navigation_error` when an episode ends, the evaluation tables call :func:`aggregate`.

Definitions (Anderson et al. 2018, "On Evaluation of Embodied Navigation Agents"):

* success ``S`` = 1 when the robot's centre ends within ``SUCCESS_DISTANCE`` (0.36 m, twice the
  robot radius, as in the Habitat challenge) of the goal — the environment may also end an
  episode as a failure for other reasons (a collision), so functions below take ``S`` as given;
* ``SPL = S · ℓ / max(p, ℓ)`` with ℓ the geodesic shortest-path length from start to goal
  (``stereonav.navigation.geodesic.geodesic_distance``) and p the distance the robot travelled;
* ``NE`` = Euclidean distance from the robot's centre to the goal at the end of a failed
  episode, 0 for a success.

An episode record (a dict) carries at least ``"success"``, ``"spl"`` and ``"navigation_error"``
(and ``"scene"`` for per-scene tables); :func:`episode_metrics` makes one.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from stereonav.constants import ALL, SPLITS
from stereonav.envs.rules import SUCCESS_DISTANCE  # noqa: F401 — the task's, re-exported with its metrics

RECORD_KEYS = {"SR": "success", "SPL": "spl", "NE": "navigation_error"}
"""Aggregated metric name → the episode-record key it averages."""


def _finite_nonnegative(value: float, name: str) -> float:
    v = float(value)
    if math.isnan(v) or v < 0:
        raise ValueError(f"{name} must be a number >= 0, got {value!r}")
    return v


def is_success(distance_to_goal: float, success_distance: float = SUCCESS_DISTANCE) -> bool:
    """``distance_to_goal ≤ success_distance`` (metres, robot centre to goal)."""
    return _finite_nonnegative(distance_to_goal, "distance_to_goal") <= success_distance


def spl(success: bool | float, geodesic_distance: float, path_length: float) -> float:
    """Success weighted by Path Length: ``S · ℓ / max(p, ℓ)``, in [0, 1].

    ``ℓ == 0`` (start on the goal) gives ``S``. An unreachable goal (``ℓ = inf``) or a NaN / negative
    ℓ or p raises ``ValueError``: evaluation episodes are sampled reachable, so such an episode is a
    bug in the episode file, and averaging it in as 0 (or dropping it) would silently change a table.
    """
    s = float(bool(success))
    ell = _finite_nonnegative(geodesic_distance, "geodesic_distance")
    if math.isinf(ell):
        raise ValueError(
            "SPL is undefined for an unreachable goal (geodesic_distance = inf): "
            "every evaluation episode must have a finite shortest path"
        )
    p = _finite_nonnegative(path_length, "path_length")
    if math.isinf(p):
        raise ValueError(f"path_length must be finite, got {path_length!r}")
    if ell == 0.0:
        return s
    return s * ell / max(p, ell)


def navigation_error(success: bool | float, distance_to_goal: float) -> float:
    """NE: the final Euclidean distance to the goal for a failed episode, 0 for a success."""
    d = _finite_nonnegative(distance_to_goal, "distance_to_goal")
    return 0.0 if bool(success) else d


def path_length(positions) -> float:
    """Distance travelled along a (T, 2) or (T, 3) trajectory (x, y[, yaw]): the p of SPL."""
    xy = np.asarray(positions, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] < 2:
        raise ValueError(f"positions must be (T, 2) or (T, 3), got shape {xy.shape}")
    if len(xy) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(xy[:, :2], axis=0), axis=1).sum())


def episode_metrics(
    distance_to_goal: float,
    geodesic_distance: float,
    path_length: float,
    success: bool | None = None,
    success_distance: float = SUCCESS_DISTANCE,
) -> dict[str, float | bool]:
    """The three measures of one finished episode as a record fragment.

    ``success`` is the environment's verdict (a collision can end an episode as a failure inside
    the success radius); when None it is decided from ``distance_to_goal`` alone.
    """
    s = is_success(distance_to_goal, success_distance) if success is None else bool(success)
    return {
        "success": s,
        "spl": spl(s, geodesic_distance, path_length),
        "navigation_error": navigation_error(s, distance_to_goal),
    }


def mean_and_standard_error(values: Iterable[float]) -> tuple[float, float]:
    """``(mean, s / √n)`` with ``s`` the sample standard deviation (ddof = 1); s.e. is 0 for n = 1."""
    x = np.asarray(list(values), dtype=np.float64)
    if x.size == 0:
        raise ValueError("cannot average zero episodes")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"values to average must be finite, got {x[~np.isfinite(x)][:3].tolist()}")
    se = float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else 0.0
    return float(x.mean()), se


def aggregate(records: Sequence[Mapping]) -> dict[str, dict[str, float]]:
    """``{"SR": {"mean", "se", "n"}, "SPL": {...}, "NE": {...}}`` over episode records.

    Each record needs ``"success"``, ``"spl"`` and ``"navigation_error"``; SR is the mean of the
    success flags. Standard error = sample std / √n (0 for a single episode). Raises
    ``ValueError`` on no records or a record missing a key (naming the record).
    """
    records = list(records)
    if not records:
        raise ValueError("aggregate() needs at least one episode record")
    out: dict[str, dict[str, float]] = {}
    for metric, key in RECORD_KEYS.items():
        values = []
        for i, r in enumerate(records):
            if key not in r:
                raise ValueError(f"episode record {i} ({r.get('scene', '?')}/{r.get('episode_id', '?')}) has no {key!r}")
            values.append(float(r[key]))
        mean, se = mean_and_standard_error(values)
        out[metric] = {"mean": mean, "se": se, "n": len(values)}
    return out


def summarize(records: Sequence[Mapping], scene_splits: Mapping[str, str] | None = None) -> dict:
    """Per-scene and per-split tables: ``{"per_scene": {scene: agg}, "seen": agg, "novel": agg, "all": agg}``.

    Each scene's split comes from ``scene_splits`` (scene name → ``"seen"`` / ``"novel"``; an
    unmapped scene raises ``ValueError``), else from the records' own ``"split"``. Split averages
    pool the split's episodes (with equal episodes per scene this equals the mean of the per-scene
    means); a split without episodes is left out. Each split's ``agg`` also holds
    ``"collision_episodes"`` (episodes with at least one collision) and, when every record carries
    its start, goal and geodesic distance, ``"by_difficulty": {bucket: agg}`` (empty buckets left out).
    """
    by_scene: dict[str, list[Mapping]] = {}
    for i, r in enumerate(records):
        if "scene" not in r:
            raise ValueError(f"episode record {i} has no 'scene'")
        if scene_splits is not None and r["scene"] not in scene_splits:
            raise ValueError(f"scene {r['scene']!r} is not in the scene → split mapping ({sorted(scene_splits)})")
        by_scene.setdefault(r["scene"], []).append(r)

    def split_of(scene: str) -> str | None:
        return scene_splits[scene] if scene_splits is not None else by_scene[scene][0].get("split")

    out: dict = {"per_scene": {s: {"split": split_of(s), **aggregate(rs)} for s, rs in by_scene.items()}}
    for split in SPLITS:
        rs = list(records) if split == ALL else [r for s, group in by_scene.items() if split_of(s) == split
                                                 for r in group]
        if not rs:
            continue
        out[split] = aggregate(rs)
        out[split]["collision_episodes"] = sum(1 for r in rs if r.get("collisions", 0) > 0)
        if all(k in r for r in rs for k in ("geodesic_distance", "start", "goal")):
            out[split]["by_difficulty"] = aggregate_by_difficulty(rs)
    return out


# ----------------------------------------------------------------------------------------------
# Episode difficulty
# ----------------------------------------------------------------------------------------------

DIFFICULTY_EDGES: tuple[float, float] = (1.05, 1.3)
"""Bucket edges of the geodesic / Euclidean start–goal ratio (docs/results.md, "by difficulty")."""
DIFFICULTY_BUCKETS: tuple[str, ...] = ("<1.05", "1.05-1.3", ">=1.3")
"""Bucket names, easiest first: near-straight, one bend, winding."""


def difficulty_bucket(geodesic_distance: float, euclidean_distance: float) -> str:
    """The episode's difficulty bucket from ``r = ℓ / e``, geodesic over Euclidean start–goal distance.

    ``"<1.05"`` when r < 1.05 (near-straight), ``"1.05-1.3"`` when 1.05 ≤ r < 1.3, ``">=1.3"`` when
    r ≥ 1.3 (winding). ``e`` must be > 0 and ``ℓ`` finite (evaluation episodes are 2–10 m, reachable).
    """
    ell = _finite_nonnegative(geodesic_distance, "geodesic_distance")
    e = _finite_nonnegative(euclidean_distance, "euclidean_distance")
    if math.isinf(ell) or math.isinf(e) or e == 0.0:
        raise ValueError(f"difficulty needs a finite geodesic and a Euclidean distance > 0, got {ell} and {e}")
    r = ell / e
    lo, hi = DIFFICULTY_EDGES
    return DIFFICULTY_BUCKETS[0] if r < lo else DIFFICULTY_BUCKETS[1] if r < hi else DIFFICULTY_BUCKETS[2]


def record_difficulty(record: Mapping) -> str:
    """:func:`difficulty_bucket` of an episode record (``geodesic_distance``, ``start``, ``goal``)."""
    for key in ("geodesic_distance", "start", "goal"):
        if key not in record:
            raise ValueError(f"episode record {record.get('scene', '?')}/{record.get('episode_id', '?')} has no {key!r}")
    (sx, sy), (gx, gy) = record["start"][:2], record["goal"][:2]
    return difficulty_bucket(record["geodesic_distance"], math.hypot(gx - sx, gy - sy))


def aggregate_by_difficulty(records: Sequence[Mapping]) -> dict[str, dict[str, dict[str, float]]]:
    """``{bucket: aggregate(records in it)}`` in :data:`DIFFICULTY_BUCKETS` order; empty buckets left out."""
    groups: dict[str, list[Mapping]] = {b: [] for b in DIFFICULTY_BUCKETS}
    for r in records:
        groups[record_difficulty(r)].append(r)
    return {b: aggregate(rs) for b, rs in groups.items() if rs}
