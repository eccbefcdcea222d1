"""Leaderboard math against hand-computed values, the results.csv schema, and the paper's
Table 1/2 conventions reproducing the paper's own percentages from its own numbers."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from experiments.leaderboard import (
    AGG_METRICS,
    LEADERBOARD_COLUMNS,
    RESULT_COLUMNS,
    aggregate,
    load_rows,
    paper_table,
    paper_tables,
    rebuild,
)

DESIGN_HEADER = (
    "method,executor,map,seed,success,plan_time_s,path_length,turns,optimal_length,"
    "optimality_gap,grid_gap,traj_length,traj_turns,travel_time_s,coverage,mean_dose,evaluations,"
    "dose_sufficiency,dose_per_s,min_clearance,collisions,max_curvature,key"
)


def row(method, map_name, seed, success, executor="raw", **metrics):
    from experiments.config import job_key

    r = {c: None for c in RESULT_COLUMNS}
    # the identity fields a runner row has, so that they recompute the key
    ident = dict(base_method=method, mission="nav", map_hash=f"hash-{map_name}",
                 map_spec=map_name, params={}, tracker={}, env={})
    r.update(method=method, executor=executor, map=map_name, seed=seed, success=success,
             key=job_key(method, method, ident["map_hash"], seed, {}, executor, {}),
             error=None, **ident)
    r.update(metrics)
    return r


def hand_rows():
    return [
        # A on m1: 2 of 3 succeed; the failure's path (50) must not count, its time must
        row("A", "m1", 0, True, path_length=10.0, plan_time_s=1.0, collisions=0, coverage=0.5),
        row("A", "m1", 1, True, path_length=12.0, plan_time_s=2.0, collisions=0, coverage=0.7),
        row("A", "m1", 2, False, path_length=50.0, plan_time_s=3.0, collisions=2, coverage=0.1),
        # B ties A on mean length (within 1e-9 relative), D is best, E is worse, C never succeeds
        row("B", "m1", 0, True, path_length=11.0 + 1e-12, plan_time_s=0.5),
        row("B", "m1", 1, True, path_length=11.0, plan_time_s=0.5),
        row("C", "m1", 0, False, path_length=5.0, plan_time_s=9.0),
        row("D", "m1", 0, True, path_length=9.0, plan_time_s=4.0),
        row("E", "m1", 0, True, path_length=12.5),
        # a second map ranks on its own
        row("A", "m2", 0, True, path_length=30.0),
        row("B", "m2", 0, True, path_length=20.0),
        # a crashed row: counted in n, no values
        {**row("E", "m1", 1, False), "error": {"type": "ValueError", "message": "bad\nmore",
                                              "traceback": "..."}},
    ]


def by(board, method, map_name):
    (rec,) = [r for r in board if r["method"] == method and r["map"] == map_name]
    return rec


def test_means_stds_and_success_rate_follow_the_stated_rule():
    board = aggregate(hand_rows())
    a = by(board, "A", "m1")
    assert a["n"] == 3
    assert a["success_rate"] == pytest.approx(2 / 3)
    # path metrics over the successful rows
    assert a["path_length_mean"] == pytest.approx(11.0)
    assert a["path_length_std"] == pytest.approx(math.sqrt(2.0))  # sample std of 10, 12
    assert a["coverage_mean"] == pytest.approx(0.6)
    assert a["coverage_std"] == pytest.approx(math.sqrt(0.02))
    # plan time and collisions over every row
    assert a["plan_time_s_mean"] == pytest.approx(2.0)
    assert a["plan_time_s_std"] == pytest.approx(1.0)
    assert a["collisions_mean"] == pytest.approx(2 / 3)
    assert a["collisions_std"] == pytest.approx(math.sqrt(4 / 3))
    # absent metrics stay empty, one value has no std
    assert a["max_curvature_mean"] is None and a["max_curvature_std"] is None
    d = by(board, "D", "m1")
    assert d["path_length_mean"] == 9.0 and d["path_length_std"] is None
    e = by(board, "E", "m1")
    assert e["n"] == 2 and e["success_rate"] == 0.5
    c = by(board, "C", "m1")
    assert c["success_rate"] == 0.0 and c["path_length_mean"] is None
    assert c["plan_time_s_mean"] == 9.0


def test_rank_by_mean_path_length_with_ties_and_unranked_failures():
    board = aggregate(hand_rows())
    ranks = {(r["method"], r["map"]): r["rank"] for r in board}
    assert ranks[("D", "m1")] == 1
    assert ranks[("A", "m1")] == ranks[("B", "m1")] == 2
    assert ranks[("E", "m1")] == 4
    assert ranks[("C", "m1")] is None
    assert ranks[("B", "m2")] == 1 and ranks[("A", "m2")] == 2
    # ordered by map, then rank, unranked last
    assert [(r["map"], r["method"]) for r in board] == [
        ("m1", "D"), ("m1", "A"), ("m1", "B"), ("m1", "E"), ("m1", "C"),
        ("m2", "B"), ("m2", "A"),
    ]


def _write_run(tmp_path: Path, rows) -> Path:
    (tmp_path / "rows").mkdir()
    for r in rows:
        (tmp_path / "rows" / f"{r['key']}.json").write_text(json.dumps(r))
    return tmp_path


def test_rebuild_writes_design_header_and_round_trips_numbers(tmp_path):
    rows = [*hand_rows(), row("F", "m3", 0, False, error="NoPathError: no path")]
    out = _write_run(tmp_path, rows)
    (out / "experiment.json").write_text(json.dumps(
        {"config": {"name": "hand"}, "jobs": [r["key"] for r in reversed(rows)]}))
    tables = rebuild(out)
    text = (out / "results.csv").read_text()
    assert text.splitlines()[0] == DESIGN_HEADER
    with open(out / "results.csv", newline="") as f:
        recs = list(csv.DictReader(f))
    assert [r["key"] for r in recs] == [r["key"] for r in reversed(rows)]  # experiment order
    a0 = next(r for r in recs if r["key"] == row("A", "m1", 0, True)["key"])
    assert a0["success"] == "True" and float(a0["path_length"]) == 10.0
    assert a0["max_curvature"] == ""
    with open(out / "leaderboard.csv", newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == LEADERBOARD_COLUMNS
        lb = list(reader)
    assert LEADERBOARD_COLUMNS[:5] == ("method", "executor", "map", "n", "success_rate")
    assert LEADERBOARD_COLUMNS[-1] == "rank"
    assert len(LEADERBOARD_COLUMNS) == 5 + 2 * len(AGG_METRICS) + 1
    assert {"dose_sufficiency_mean", "dose_per_s_mean", "evaluations_mean"} <= set(
        LEADERBOARD_COLUMNS)
    a = next(r for r in lb if r["method"] == "A" and r["map"] == "m1")
    assert float(a["path_length_std"]) == pytest.approx(math.sqrt(2.0))
    assert a["rank"] == "2" and next(r for r in lb if r["method"] == "C")["rank"] == ""
    md = tables.markdown
    assert md.startswith("# Leaderboard: hand")
    assert "## m1" in md and "## m2" in md
    assert "| 2 | A | raw | 3 | 67% | 11 ± 1.4 |" in md
    assert "dose suff." in md and "dose/s" in md
    assert "### Errors (the job raised): 1\n\n- E / raw / m1 / seed 1: ValueError: bad\n" in md
    assert ("### Failures reported by the job: 1\n\n- F / raw / m3 / seed 0: NoPathError: no "
            "path") in md
    assert (out / "factorial.md").exists()
    assert (out / "board.csv").exists() and (out / "board.md").exists()


def test_load_rows_without_experiment_file_sorts_by_map_method_seed(tmp_path):
    out = _write_run(tmp_path, hand_rows())
    keys = [(r["map"], r["method"], r["seed"]) for r in load_rows(out)]
    assert keys == sorted(keys)


# ----------------------------------------------------------------------------- paper tables
TABLE1 = [("csa", 27.6709, 5), ("pso", 32.0153, 13), ("nli-pso", 30.3623, 10),
          ("sa-pso", 28.7831, 9)]
TABLE2 = [("csa", 37.8997, 11), ("prm", 39.4963, 13), ("rrt*", 40.3049, 46),
          ("q-learning", 41.3848, 12)]


def cols(table, *names):
    return [tuple(r[n] for n in names) for r in table]


def test_paper_table_1_reproduces_the_papers_percentages():
    t = paper_table(TABLE1, "csa", rounding="paper")
    assert cols(t, "Methods", "Minimum length", "Increase of length (%)", "Number of turns",
                "Difference of turns (%)") == [
        ("csa", "27.6709", "", "5", ""),
        ("sa-pso", "28.7831", "3.86", "9", "44.44"),
        ("nli-pso", "30.3623", "8.86", "10", "50.00"),
        ("pso", "32.0153", "13.57", "13", "61.53"),
    ]


def test_paper_table_2_reproduces_the_papers_percentages():
    t = paper_table(TABLE2, "csa", rounding="paper")
    assert cols(t, "Methods", "Increase of length (%)", "Difference of turns (%)") == [
        ("csa", "", ""),
        ("prm", "4.04", "15.38"),
        ("rrt*", "5.97", "76.08"),
        ("q-learning", "8.42", "8.33"),
    ]


def test_paper_percentages_are_relative_to_the_compared_method():
    # the other convention, relative to CSA, would give (32.0153 - 27.6709) / 27.6709 =
    # 15.70% and (13 - 5) / 5 = 160%: not the paper's
    t = paper_table(TABLE1, "csa")
    pso = next(r for r in t if r["Methods"] == "pso")
    assert pso["Increase of length (%)"] == "13.57"
    # plain rounding differs from the paper's truncated turn percentages in two places
    t2 = paper_table(TABLE2, "csa")
    assert [r["Difference of turns (%)"] for r in t2] == ["", "15.38", "76.09", "8.33"]
    assert pso["Difference of turns (%)"] == "61.54"


def test_paper_table_edge_cases():
    t = paper_table([("csa", 10.0, 0), ("x", 8.0, 0)], "csa")
    assert t[1]["Increase of length (%)"] == "-25.00"  # the reference can lose
    assert t[1]["Difference of turns (%)"] == "–"  # 0 turns: undefined
    with pytest.raises(ValueError, match="reference method 'csa'"):
        paper_table([("x", 1.0, 1)], "csa")
    with pytest.raises(ValueError, match="rounding"):
        paper_table(TABLE1, "csa", rounding="banker")


def test_paper_tables_take_each_methods_shortest_run_and_its_turns():
    rows = []
    for name, length, turns in TABLE1:
        rows.append(row(name, "paper20", 0, True, path_length=length, turns=turns))
        rows.append(row(name, "paper20", 1, True, path_length=length + 1.0, turns=turns + 4))
        rows.append(row(name, "paper20", 2, False, path_length=1.0, turns=0))  # ignored
    rows.append(row("prm", "rooms30", 0, True, path_length=3.0, turns=1))  # no csa: no table
    md = paper_tables(rows, rounding="paper")
    assert "## paper20" in md and "## rooms30" not in md
    assert "| pso | 32.0153 | 13.57 | 13 | 61.53 |" in md
    assert "| csa | 27.6709 |  | 5 |  |" in md
    # the means table: csa mean 28.1709, 7 turns; pso mean 32.5153, 15 turns
    inc = (32.5153 - 28.1709) / 32.5153 * 100
    assert f"| pso | 32.5153 | {inc:.2f} | 15 | {(15 - 7) / 15 * 100:.2f} |" in md


def test_leaderboard_rows_key_on_method_executor_and_map():
    rows = [
        row("A", "m1", 0, True, "raw", path_length=10.0, coverage=0.0, dose_sufficiency=0.2),
        row("A", "m1", 1, True, "raw", path_length=10.0, coverage=0.1, dose_sufficiency=0.4),
        row("A", "m1", 0, True, "adaptive", path_length=10.0, coverage=0.5,
            dose_sufficiency=0.9),
        row("B", "m1", 0, True, "raw", path_length=12.0, coverage=0.0, dose_sufficiency=0.1),
        row("B", "m1", 0, True, "adaptive", path_length=12.0, coverage=0.4,
            dose_sufficiency=0.7),
        row("P", "m1", 0, True, "policy", path_length=20.0, coverage=0.0,
            dose_sufficiency=0.0),
    ]
    board = aggregate(rows)
    keys = [(r["method"], r["executor"]) for r in board]
    assert sorted(keys) == sorted({("A", "raw"), ("A", "adaptive"), ("B", "raw"),
                                   ("B", "adaptive"), ("P", "policy")})
    a_raw = next(r for r in board if (r["method"], r["executor"]) == ("A", "raw"))
    assert a_raw["n"] == 2 and a_raw["dose_sufficiency_mean"] == pytest.approx(0.3)
    # A's two executors tie on path length (one plan): the same rank
    ranks = {(r["method"], r["executor"]): r["rank"] for r in board}
    assert ranks[("A", "raw")] == ranks[("A", "adaptive")] == 1
    assert ranks[("B", "raw")] == ranks[("B", "adaptive")] == 3
    assert ranks[("P", "policy")] == 5


def test_factorial_shows_n_and_failures_in_every_cell_and_the_variance_shares():
    from experiments.factorial import factorial, factorial_markdown

    rows = []
    for p, base in (("A", 0.8), ("B", 0.4)):
        for e, bonus in (("raw", 0.0), ("adaptive", 0.1)):
            for m, task in (("m1", 0.0), ("m2", 0.05)):
                for seed in range(3):
                    ok = not (p == "B" and e == "raw" and m == "m1" and seed == 2)
                    rows.append(row(p, m, seed, ok, e, dose_sufficiency=base + bonus + task,
                                    coverage=0.5, travel_time_s=10.0, path_length=10.0,
                                    optimal_length=10.0, traj_turns=1))
    rows.append(row("P", "m1", 0, True, "policy", dose_sufficiency=1.0))
    f = factorial(rows, reps=200)["dose"]
    assert f["planners"] == ["A", "B"] and f["executors"] == ["raw", "adaptive"]  # no policy
    cell = f["cells"][("B", "raw")]
    assert cell["n"] == 6 and cell["failed"] == 1
    # B/raw: m1 runs 0.4, 0.4, 0 (failed) -> 0.2667; m2 0.45 x 3; mean of task means
    assert cell["estimate"].point == pytest.approx(((0.8 / 3) + 0.45) / 2)
    d = f["decomposition"]
    assert sum(d["share"].values()) == pytest.approx(1.0)
    assert d["share"]["planner"] > 0.5 > d["share"]["task"]
    md = factorial_markdown(rows, "hand", reps=200)
    assert "## Variance decomposition" in md and "| planner |" in md
    assert "n=6, 1 failed" in md and "n=6, 0 failed" in md
    assert "not distinguishable" in md or "intervals disjoint" in md
    assert "spread" not in md


def test_factorial_drops_what_makes_the_grid_incomplete_and_says_so():
    from experiments.factorial import complete_grid, factorial_markdown

    present = {(p, e, t) for p in "AB" for e in ("raw", "adaptive") for t in ("m1", "m2")}
    present.discard(("B", "adaptive", "m2"))
    ps, es, ts, dropped = complete_grid(present, ["A", "B"], ["raw", "adaptive"], ["m1", "m2"])
    # task m2 misses 1 of 4 cells, planner B 1 of 4, executor adaptive 1 of 4: a tie, the
    # task goes first
    assert dropped == [("task", "m2")] and (ps, es, ts) == (["A", "B"], ["raw", "adaptive"],
                                                            ["m1"])
    rows = [row(p, t, 0, True, e, dose_sufficiency=0.5, coverage=0.5, travel_time_s=1.0,
                path_length=1.0, optimal_length=1.0) for p, e, t in sorted(present)]
    md = factorial_markdown(rows, "hand", reps=50)
    assert "dropped to complete the grid: task `m2`" in md


def test_invalid_row_files_are_left_out_and_reported(tmp_path):
    rows = hand_rows()[:2]
    out = _write_run(tmp_path, rows)
    bad = {"empty": "", "garbage": "{not json", "list": "[]", "null": "null", "obj": "{}",
           "wrongtype": json.dumps({**rows[0], "key": "wrongtype", "success": "yes"}),
           "otherkey": json.dumps(rows[0])}
    for k, text in bad.items():
        (out / "rows" / f"{k}.json").write_text(text)
    problems: list[str] = []
    loaded = load_rows(out, problems)
    assert sorted(r["key"] for r in loaded) == sorted(r["key"] for r in rows)
    assert sorted(Path(p.split(": ", 1)[0]).stem for p in problems) == sorted(bad)
    text = " ".join(problems)
    assert "success must be true or false, got 'yes'" in text
    assert "is not the file's key 'otherkey'" in text
    tables = rebuild(out)
    assert len(tables.warnings) == len(bad)
    assert "Row files left out of these tables" in tables.markdown
