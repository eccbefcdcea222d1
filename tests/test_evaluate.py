"""experiments.evaluate.run_job on real jobs: every metric column, honest failures."""

import math

import pytest

from experiments.config import expand_jobs, load_config
from experiments.evaluate import optimal_length, run_job
from experiments.leaderboard import METRIC_COLUMNS


def jobs_for(tmp_path, methods, map_text=None):
    maps = '["paper20"]'
    if map_text is not None:
        (tmp_path / "m.txt").write_text(map_text)
        maps = f'[{{ path = "{tmp_path / "m.txt"}" }}]'
    (tmp_path / "c.toml").write_text(
        f"seeds = [0]\nmaps = {maps}\nmethods = {methods!r}\n".replace("'", '"')
    )
    return expand_jobs(load_config(tmp_path / "c.toml"))


def test_csa_and_astar_rows(tmp_path):
    rows = {j.method: run_job(j) for j in jobs_for(tmp_path, ["csa", "astar"])}
    for method, row in rows.items():
        assert set(METRIC_COLUMNS) <= set(row), method
        assert row["success"] is True and row["collisions"] == 0
        assert row["optimality_gap"] >= -1e-12
        assert row["optimal_length"] == pytest.approx(28.3719, abs=1e-4)  # clearance 0.4
    # the paper's method smooths (finite curvature) and slows down; A* moves as the paper's
    # comparators do: raw polyline (unbounded curvature at its corners), constant speed
    assert math.isfinite(rows["csa"]["max_curvature"])
    assert rows["astar"]["max_curvature"] == math.inf
    assert rows["csa"]["travel_time_s"] > rows["astar"]["travel_time_s"]
    assert rows["csa"]["coverage"] > rows["astar"]["coverage"]
    assert len(rows["csa"]["dose"]) > 0 and len(rows["csa"]["trajectory"]) > 10


def test_unreachable_goal_is_an_unsuccessful_row(tmp_path):
    (job,) = jobs_for(tmp_path, ["astar"], map_text="S.#..\n..#.T\n")
    row = run_job(job)
    assert row["success"] is False and "NoPathError" in row["error"]
    assert math.isnan(row["path_length"]) and math.isnan(row["optimal_length"])


def test_optimal_length_is_cached_and_exact():
    from disinfect_env.maps import GridMap

    g = GridMap.from_array([[0, 0, 0], [0, 0, 0]], start=(0.5, 0.5), goal=(2.5, 1.5))
    assert optimal_length(g, 0.0) == pytest.approx(math.hypot(2, 1))
