"""The per-task scores (experiments.scores), the suite board (board.csv / board.md) and the
performance-profile figure, on hand-made rows with known answers."""

from __future__ import annotations

import csv
import io

import pytest

from experiments.leaderboard import RESULT_COLUMNS
from experiments.scores import SCORES, grouped_scores, row_scores
from experiments.suite_board import BOARD_COLUMNS, board, board_csv, board_markdown


def row(method, map_name, seed, success, executor="adaptive", **metrics):
    r = dict.fromkeys(RESULT_COLUMNS)
    r.update(method=method, executor=executor, map=map_name, seed=seed, success=success,
             key=f"{method}-{executor}-{map_name}-{seed}", error=None)
    r.update(metrics)
    return r


def full(method, map_name, seed, success=True, executor="adaptive", length=10.0, time=20.0,
         dose=0.5, coverage=0.25, turns=3, optimum=8.0):
    return row(method, map_name, seed, success, executor, path_length=length,
               optimal_length=optimum, travel_time_s=time, dose_sufficiency=dose,
               coverage=coverage, traj_turns=turns)


def test_scores_follow_their_definitions_and_a_failure_scores_zero():
    rows = [full("A", "m1", 0, length=10.0, time=20.0, turns=3),
            full("B", "m1", 0, length=16.0, time=10.0, turns=0, dose=0.9),
            full("C", "m1", 0, success=False, length=8.0, time=5.0, dose=1.0, coverage=1.0),
            full("A", "m2", 0, time=7.0)]
    a, b, c, a2 = row_scores(rows)
    assert a == {"length": 0.8, "time": 0.5, "dose": 0.5, "coverage": 0.25,
                 "turns": 0.25, "success": 1.0}
    assert b["length"] == 0.5 and b["time"] == 1.0 and b["turns"] == 1.0
    # the failed run's fast time is not the task's best, and it scores 0 everywhere
    assert c == dict.fromkeys(SCORES, 0.0)
    assert a2["time"] == 1.0  # best of its own task


def test_missing_values_are_left_out_not_scored():
    rows = [full("A", "m1", 0), row("A", "m1", 1, True, path_length=5.0)]
    s = row_scores(rows)[1]
    assert s["length"] is None and s["dose"] is None and s["success"] == 1.0
    g = grouped_scores(rows)[("A", "adaptive")]
    assert g["scores"]["length"] == {"m1": [0.8]}
    assert g["scores"]["success"] == {"m1": [1.0, 1.0]}


def three_runs():
    """A fails 1 of 3 runs on m1; B (the reference) never fails; D is deterministic."""
    rows = []
    for m in ("m1", "m2"):
        for seed in range(3):
            rows.append(full("A", m, seed, success=not (m == "m1" and seed == 1),
                             length=8.0 + seed * 0.1))
            rows.append(full("csa", m, seed, length=10.0 + seed))
        rows.append(full("D", m, 0, length=9.0))
    return rows


def by(records, method):
    (r,) = [r for r in records if r["method"] == method]
    return r


def test_board_counts_runs_tasks_and_failures_with_wilson_intervals():
    recs = board(three_runs(), reps=300)
    a = by(recs, "A")
    assert (a["n_runs"], a["n_tasks"], a["n_failed"]) == (6, 2, 1)
    assert a["success_rate"] == pytest.approx(5 / 6)
    assert a["success_lo"] < 5 / 6 < a["success_hi"]
    # the failed run scores 0: mean of length = mean of task means
    m1 = (8.0 / 8.0 + 0.0 + 8.0 / 8.2) / 3
    m2 = (1.0 + 8.0 / 8.1 + 8.0 / 8.2) / 3
    assert a["length_mean"] == pytest.approx((m1 + m2) / 2)
    assert a["length_mean_lo"] <= a["length_mean"] <= a["length_mean_hi"]
    d = by(recs, "D")
    assert d["n_runs"] == 2 and d["length_iqm"] == d["length_iqm_lo"] == d["length_iqm_hi"]
    # sorted by success rate first: A (5/6) after the two that never fail
    assert [r["method"] for r in recs][-1] == "A"
    md = board_markdown(recs, reps=300)
    assert "| A | adaptive | 6 | 2 | 5/6 [" in md


def test_probability_of_improvement_over_the_reference():
    recs = board(three_runs(), reference=("csa", "adaptive"), reps=300)
    # D's length 9 beats csa's 10, 11, 12 on every task: P = 1
    d = by(recs, "D")
    assert d["length_poi"] == d["length_poi_lo"] == d["length_poi_hi"] == 1.0
    assert d["reference"] == "csa/adaptive"
    assert by(recs, "csa")["length_poi"] == 0.5
    md = board_markdown(recs, reference=("csa", "adaptive"), reps=300)
    assert "## Probability of improvement over csa/adaptive" in md


def test_an_absent_reference_skips_the_column_with_a_note():
    recs = board(three_runs(), reference=("rrt*", "raw"), reps=100)
    assert all(r["length_poi"] is None and r["reference"] == "" for r in recs)
    md = board_markdown(recs, reference=("rrt*", "raw"), reps=100)
    assert "The reference rrt*/raw is not in these results" in md
    with pytest.raises(ValueError, match="reference"):
        board(three_runs(), reference=("csa",), reps=10)


def test_board_csv_has_the_documented_columns_and_round_trips():
    recs = board(three_runs(), reps=100)
    text = board_csv(recs)
    got = list(csv.DictReader(io.StringIO(text)))
    assert tuple(got[0]) == BOARD_COLUMNS
    assert BOARD_COLUMNS[:8] == ("method", "executor", "n_runs", "n_tasks", "n_failed",
                                 "success_rate", "success_lo", "success_hi")
    a = next(r for r in got if r["method"] == "A")
    assert float(a["length_mean"]) == by(recs, "A")["length_mean"]
    assert a["n_failed"] == "1"


def test_board_is_deterministic_and_independent_of_row_order():
    rows = three_runs()
    assert board(rows, reps=200) == board(list(reversed(rows)), reps=200)


def test_profile_figure_is_written(tmp_path):
    from experiments.profile_plots import plot_profiles

    p = plot_profiles(three_runs(), tmp_path / "figures" / "profiles.png", reps=50)
    assert p is not None and p.stat().st_size > 1000
    assert plot_profiles([], tmp_path / "none.png") is None
