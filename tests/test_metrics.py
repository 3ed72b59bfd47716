"""SR / SPL / NE and their aggregation on hand-made episodes with known answers."""

import math

import pytest

from stereonav.envs.metrics import (
    SUCCESS_DISTANCE,
    aggregate,
    episode_metrics,
    is_success,
    mean_and_standard_error,
    navigation_error,
    path_length,
    spl,
    summarize,
)


def test_success_radius_is_twice_the_robot_radius_inclusive():
    assert SUCCESS_DISTANCE == pytest.approx(0.36)
    assert is_success(0.36) and is_success(0.0)
    assert not is_success(0.3601)


def test_spl_hand_cases():
    assert spl(True, 4.0, 4.0) == 1.0  # the shortest path exactly
    assert spl(True, 4.0, 8.0) == pytest.approx(0.5)  # a detour: p = 2ℓ
    assert spl(True, 4.0, 3.7) == 1.0  # stopped inside the radius before ℓ: capped at 1
    assert spl(False, 4.0, 4.0) == 0.0  # a failure scores 0 however efficient
    assert spl(True, 0.0, 0.0) == 1.0  # zero-length path: SPL = S
    assert spl(False, 0.0, 1.2) == 0.0


def test_spl_rejects_unreachable_and_invalid_geodesics():
    with pytest.raises(ValueError, match="unreachable"):
        spl(False, math.inf, 3.0)
    with pytest.raises(ValueError, match="geodesic_distance"):
        spl(True, math.nan, 3.0)
    with pytest.raises(ValueError, match="path_length"):
        spl(True, 2.0, -1.0)


def test_navigation_error_is_zero_for_success_and_the_distance_otherwise():
    assert navigation_error(True, 0.3) == 0.0
    assert navigation_error(False, 2.5) == 2.5
    # a collision ending the episode inside the radius is still a failure with its distance
    assert navigation_error(False, 0.2) == 0.2


def test_episode_metrics_decides_success_from_distance_unless_told():
    m = episode_metrics(distance_to_goal=0.2, geodesic_distance=3.0, path_length=6.0)
    assert m == {"success": True, "spl": pytest.approx(0.5), "navigation_error": 0.0}
    failed = episode_metrics(distance_to_goal=1.5, geodesic_distance=3.0, path_length=2.0)
    assert failed == {"success": False, "spl": 0.0, "navigation_error": 1.5}
    collided = episode_metrics(0.2, 3.0, 3.0, success=False)
    assert collided["success"] is False and collided["navigation_error"] == 0.2


def test_path_length_of_a_trajectory():
    assert path_length([[0, 0, 0.0], [3, 4, 1.0], [3, 5, 2.0]]) == pytest.approx(6.0)
    assert path_length([[1.0, 2.0]]) == 0.0
    with pytest.raises(ValueError, match="shape"):
        path_length([1.0, 2.0])


def test_standard_error_by_hand():
    # values 1, 0, 1, 1: mean 0.75, sample variance ((.25²·3 + .75²)/3) = 0.25, s.e. = 0.5/2 = 0.25
    mean, se = mean_and_standard_error([1, 0, 1, 1])
    assert mean == pytest.approx(0.75) and se == pytest.approx(0.25)
    assert mean_and_standard_error([0.4]) == (0.4, 0.0)
    with pytest.raises(ValueError, match="zero episodes"):
        mean_and_standard_error([])


def records():
    return [
        {"scene": "a", "success": True, "spl": 1.0, "navigation_error": 0.0},
        {"scene": "a", "success": True, "spl": 0.5, "navigation_error": 0.0},
        {"scene": "b", "success": False, "spl": 0.0, "navigation_error": 2.0},
        {"scene": "c", "success": True, "spl": 0.8, "navigation_error": 0.0},
    ]


def test_aggregate_means_standard_errors_and_counts():
    agg = aggregate(records())
    assert agg["SR"]["n"] == agg["SPL"]["n"] == agg["NE"]["n"] == 4
    assert agg["SR"]["mean"] == pytest.approx(0.75) and agg["SR"]["se"] == pytest.approx(0.25)
    assert agg["SPL"]["mean"] == pytest.approx(2.3 / 4)
    # NE values 0, 0, 2, 0: mean 0.5, sample std 1, s.e. 0.5
    assert agg["NE"]["mean"] == pytest.approx(0.5) and agg["NE"]["se"] == pytest.approx(0.5)
    one = aggregate(records()[:1])
    assert one["SPL"] == {"mean": 1.0, "se": 0.0, "n": 1}


def test_aggregate_names_the_bad_record():
    bad = records() + [{"scene": "d", "episode_id": "007", "success": True, "spl": 1.0}]
    with pytest.raises(ValueError, match=r"record 4 \(d/007\) has no 'navigation_error'"):
        aggregate(bad)
    with pytest.raises(ValueError, match="at least one"):
        aggregate([])


def test_summarize_pools_seen_and_novel():
    table = summarize(records(), {"a": "seen", "b": "seen", "c": "novel"})
    assert set(table["per_scene"]) == {"a", "b", "c"}
    assert table["per_scene"]["a"]["split"] == "seen"
    assert table["per_scene"]["a"]["SPL"]["mean"] == pytest.approx(0.75)
    assert table["seen"]["SR"]["mean"] == pytest.approx(2 / 3) and table["seen"]["SR"]["n"] == 3
    assert table["novel"]["SPL"] == {"mean": 0.8, "se": 0.0, "n": 1}
    assert table["all"]["SR"]["n"] == 4
    only_seen = summarize(records()[:2], {"a": "seen"})
    assert "novel" not in only_seen
    with pytest.raises(ValueError, match="'c' is not in the scene"):
        summarize(records(), {"a": "seen", "b": "seen"})


def test_difficulty_buckets_at_and_around_the_edges():
    from stereonav.envs.metrics import DIFFICULTY_BUCKETS, difficulty_bucket

    straight, bend, winding = DIFFICULTY_BUCKETS
    assert difficulty_bucket(5.0, 5.0) == straight
    assert difficulty_bucket(5.0 * 1.0499, 5.0) == straight
    assert difficulty_bucket(4.2, 4.0) == bend  # ratio exactly 1.05: the lower edge belongs to the middle
    assert difficulty_bucket(5.0 * 1.2999, 5.0) == bend
    assert difficulty_bucket(1.3, 1.0) == winding
    assert difficulty_bucket(9.0, 3.0) == winding
    for bad in ((5.0, 0.0), (math.inf, 3.0), (float("nan"), 3.0), (-1.0, 3.0)):
        with pytest.raises(ValueError):
            difficulty_bucket(*bad)


def test_aggregate_by_difficulty_groups_records_by_their_start_goal_ratio():
    from stereonav.envs.metrics import aggregate_by_difficulty

    def rec(geo, goal_x, success):
        return {"scene": "s", "episode_id": "e", "geodesic_distance": geo, "start": [0.0, 0.0, 0.0],
                "goal": [goal_x, 0.0], "success": success, "spl": float(success), "navigation_error": 0.0}

    recs = [rec(4.0, 4.0, True), rec(4.1, 4.0, False), rec(6.0, 4.0, False), rec(8.0, 4.0, True)]
    by = aggregate_by_difficulty(recs)
    assert list(by) == ["<1.05", ">=1.3"]  # the empty middle bucket is left out
    assert by["<1.05"]["SR"] == {"mean": 0.5, "se": pytest.approx(0.5), "n": 2}
    assert by[">=1.3"]["SR"]["mean"] == 0.5 and by[">=1.3"]["SR"]["n"] == 2
    with pytest.raises(ValueError, match="geodesic_distance"):
        aggregate_by_difficulty([{"scene": "s", "episode_id": "x", "start": [0, 0], "goal": [1, 0]}])
