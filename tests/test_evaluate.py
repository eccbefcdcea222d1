"""experiments.evaluate.run_job on real jobs: every metric column, honest failures, the
executor factor (every executor drives every path planner) and plan reuse."""

import math

import numpy as np
import pytest

from agents.execution.executors import (
    DEFAULT_EXECUTORS,
    EXECUTORS,
    execute_path,
    executor_available,
)
from experiments.config import Job, expand_jobs, load_config
from experiments.evaluate import grid_optimal_length, make_env, optimal_length, run_job
from experiments.schema import METRIC_COLUMNS, validate_row

TIMING = ("plan_time_s",)


def jobs_for(tmp_path, methods, map_text=None, executors=None):
    maps = '["paper20"]'
    if map_text is not None:
        (tmp_path / "m.txt").write_text(map_text)
        maps = f'[{{ path = "{tmp_path / "m.txt"}" }}]'
    ex = "" if executors is None else f"executors = {executors!r}\n"
    (tmp_path / "c.toml").write_text(
        (f"seeds = [0]\nmaps = {maps}\nmethods = {methods!r}\n" + ex).replace("'", '"')
    )
    return expand_jobs(load_config(tmp_path / "c.toml"))


def test_csa_and_astar_rows_under_each_executor(tmp_path):
    rows = {(j.method, j.executor): run_job(j) for j in jobs_for(tmp_path, ["csa", "astar"])}
    from agents import make_planner
    from disinfect_env.maps import get_map

    exact = make_planner("optimal", clearance=0.4).plan(get_map("paper20")).info["exact_length"]
    assert 27.9 < exact < 28.3719
    assert {e for _, e in rows} == set(DEFAULT_EXECUTORS)
    for (method, _executor), row in rows.items():
        assert set(METRIC_COLUMNS) <= set(row), method
        assert row["success"] is True and row["collisions"] == 0
        assert row["optimality_gap"] >= -1e-12
        # clearance 0.4: the exact continuous optimum, below the centre optimum (28.3719)
        assert row["optimal_length"] == exact
        assert row["optimality_gap"] == pytest.approx(row["path_length"] / exact - 1, rel=1e-12)
        assert row["grid_gap"] == pytest.approx(row["path_length"] / 28.3719 - 1, abs=1e-5)
        assert row["grid_gap"] >= -1e-12  # csa and astar put their waypoints at centres
        assert 0.0 <= row["dose_sufficiency"] <= 1.0
        assert row["coverage"] <= row["dose_sufficiency"] + 1e-12  # covered faces count 1
        assert row["dose_per_s"] == pytest.approx(
            row["mean_dose"] / row["travel_time_s"], rel=1e-9)
    for method in ("csa", "astar"):
        raw, spline, adaptive = (rows[(method, e)] for e in ("raw", "spline", "adaptive"))
        # one plan, three executors: the plan columns agree, the execution columns do not
        for col in ("path_length", "turns", "plan_time_s", "optimal_length", "grid_gap"):
            assert raw[col] == spline[col] == adaptive[col], (method, col)
        assert raw["max_curvature"] == math.inf  # the polyline's corners
        assert math.isfinite(spline["max_curvature"])
        assert spline["max_curvature"] == adaptive["max_curvature"]
        # adaptive speed slows down (corners, obstacles): longer, more dose
        assert adaptive["travel_time_s"] > spline["travel_time_s"]
        assert adaptive["dose_sufficiency"] > spline["dose_sufficiency"]
        assert adaptive["coverage"] > raw["coverage"]
    assert len(rows[("csa", "adaptive")]["dose"]) > 0
    assert len(rows[("csa", "adaptive")]["trajectory"]) > 10


def test_unreachable_goal_is_an_unsuccessful_row(tmp_path):
    (job, *_) = jobs_for(tmp_path, ["astar"], map_text="S.#..\n..#.T\n")
    row = run_job(job)
    assert row["success"] is False and "NoPathError" in row["error"]
    assert math.isnan(row["path_length"]) and math.isnan(row["optimal_length"])


def test_optimal_length_is_cached_and_exact():
    from disinfect_env.maps import GridMap

    g = GridMap.from_array([[0, 0, 0], [0, 0, 0]], start=(0.5, 0.5), goal=(2.5, 1.5))
    assert optimal_length(g, 0.0) == pytest.approx(math.hypot(2, 1))
    assert grid_optimal_length(g, 0.0) == pytest.approx(math.hypot(2, 1))
    # around one obstacle cell the continuous optimum is shorter than the centre one
    h = GridMap.from_array([[0, 0, 0], [0, 1, 0], [0, 0, 0]], start=(0.5, 1.5), goal=(2.5, 1.5))
    # (start -> corner (1, 1) -> corner (2, 1) -> goal; touching a corner is a collision, so
    # the centre path cannot take the diagonal past it)
    assert optimal_length(h, 0.0) == pytest.approx(1 + math.sqrt(2), abs=1e-8)
    assert grid_optimal_length(h, 0.0) == pytest.approx(4.0)


SMALL = "S....#....\n.....#....\n.....#....\n..........\n.....#...T\n"


def test_every_executor_drives_every_registered_path_planner(tmp_path):
    from agents import planner_names

    runnable = [e for e in EXECUTORS if executor_available(e)]
    jobs = jobs_for(tmp_path, planner_names(), map_text=SMALL, executors=runnable)
    seen = set()
    for job in jobs:
        row = run_job(job)
        assert not validate_row({**row, "method": job.label, "executor": job.executor,
                                 "map": job.map_name, "seed": job.seed, "key": job.key},
                                job.key), job
        assert row["success"] is True, (job.method, job.executor, row.get("error"))
        assert row["collisions"] == 0 and row["traj_length"] > 0
        seen.add((job.method, job.executor))
    assert seen == {(m, e) for m in planner_names() for e in runnable}


def test_identical_plans_give_identical_rows_under_the_same_executor(tmp_path, monkeypatch):
    import agents.base

    # a second name for A*: another planner whose plans are A*'s, bit for bit
    monkeypatch.setitem(agents.base._MODULES, "astar-twin", agents.base._MODULES["astar"])
    monkeypatch.setitem(agents.base._REGISTRY, "astar-twin", agents.base.planner_class("astar"))
    jobs = jobs_for(tmp_path, ["astar", "astar-twin"])
    rows = {(j.method, j.executor): run_job(j) for j in jobs}
    for e in DEFAULT_EXECUTORS:
        a, b = rows[("astar", e)], rows[("astar-twin", e)]
        assert {k: v for k, v in a.items() if k not in TIMING} == {
            k: v for k, v in b.items() if k not in TIMING}, e
    assert rows[("astar", "raw")]["traj_length"] != rows[("astar", "adaptive")]["traj_length"]


def test_jobs_sharing_a_plan_plan_once_per_process(tmp_path, monkeypatch):
    from collections import OrderedDict

    import agents.base
    from experiments import evaluate

    monkeypatch.setattr(evaluate, "_PLANS", OrderedDict())  # this process's plans so far

    calls = []
    cls = agents.base.planner_class("astar")
    original = cls.plan

    def counting(self, *a, **kw):
        calls.append(1)
        return original(self, *a, **kw)

    monkeypatch.setattr(cls, "plan", counting)
    jobs = jobs_for(tmp_path, ["astar"], map_text=SMALL)
    rows = [run_job(j) for j in jobs]
    assert len(jobs) == 3 and len(calls) == 1
    assert len({r["plan_time_s"] for r in rows}) == 1  # the one plan's measured time
    # a job with other params plans anew
    run_job(Job(**{**jobs[0].to_dict(), "params": {"clearance": 0.0}, "key": ""}))
    assert len(calls) == 2


def test_execute_path_re_export_accepts_the_first_versions_switches():
    from disinfect_env.maps import builtin_maps
    from experiments import evaluate

    grid = builtin_maps()["paper20"]
    env = make_env(grid)
    wp = np.array([grid.start, (grid.start[0], 19.5), grid.goal])
    a, _ = evaluate.execute_path(env, wp, seed=0, smooth=False, adaptive_speed=False)
    b, _ = execute_path(env, wp, seed=0, executor="raw")
    assert np.array_equal(a.trajectory, b.trajectory)
    with pytest.raises(TypeError, match="executor"):
        evaluate.execute_path(env, wp, seed=0)
    with pytest.raises(ValueError, match="unknown executor"):
        execute_path(env, wp, seed=0, executor="warp")
    env.close()


class _Recorded(Exception):
    pass


def test_ppo_job_calls_policy_for_job_with_the_job_description(tmp_path, monkeypatch):
    import agents.learners.ppo

    seen = {}

    def fake_policy_for_job(**kw):
        seen.update(kw)
        raise _Recorded

    monkeypatch.setattr(agents.learners.ppo, "policy_for_job", fake_policy_for_job, raising=False)
    (job,) = [j for j in jobs_for(tmp_path, ["ppo"]) if j.method == "ppo"]
    assert job.kind == "learner" and job.executor == "policy"
    job = Job(**{**job.to_dict(), "artifacts_dir": str(tmp_path / "artifacts")})
    with pytest.raises(_Recorded):
        run_job(job)
    assert set(seen) == {"grid", "env_config", "seed", "params", "artifacts_dir"}
    assert seen["grid"].content_hash() == job.map_hash and seen["seed"] == 0
    assert seen["artifacts_dir"] == str(tmp_path / "artifacts")
    assert seen["env_config"] == job.env and seen["params"] == job.params


def test_slow_executors_get_a_time_limit_that_lets_them_finish():
    """pso's seed-0 path on paper20 under the adaptive executor takes longer than the env's
    default horizon (sized for v_max); the executor's own limit lets it reach the goal."""
    from agents import make_planner
    from agents.execution.executors import execute_path, executor_time_limit_s
    from disinfect_env.maps import builtin_maps
    from experiments.evaluate import make_env

    grid = builtin_maps()["paper20"]
    env = make_env(grid)
    default_s = env.unwrapped.max_episode_steps * env.unwrapped.world_config.control_dt
    plan = make_planner("pso", seed=0, clearance=env.unwrapped.clearance).plan(grid)
    ep, pol = execute_path(env, plan.waypoints, seed=0, executor="adaptive")
    assert ep.info["time_s"] > default_s  # the env's default alone would have cut it off
    assert ep.success and not ep.truncated
    assert ep.info["time_s"] < executor_time_limit_s(env, plan.waypoints, pol)


def test_rows_and_info_are_in_metres_on_every_cell_size(monkeypatch):
    """The same room at 1 m cells and at 0.05 m cells (each cell split 20 x 20): the env's
    info and the row report the same metres (within 3 %; the same physical goal
    tolerance), and the gaps, being ratios, agree too."""
    from agents import make_planner
    from disinfect_env.maps import GridMap

    coarse = np.zeros((8, 14), dtype=np.int8)
    coarse[0, :] = coarse[-1, :] = coarse[:, 0] = coarse[:, -1] = 1
    coarse[3:5, 6:8] = 1
    rows, infos = {}, {}
    for f, cs in ((1, 1.0), (20, 0.05)):
        occ = np.kron(coarse, np.ones((f, f), dtype=np.int8))
        grid = GridMap.from_array(occ, start=(1.5 * f, 4.0 * f), goal=(12.5 * f, 4.0 * f),
                                  cell_size=cs)
        env_cfg = {}  # goal_tolerance_m: 0.5 m on both maps
        # the job's map: this grid (a text or MovingAI file would be read at 1 m cells)
        import experiments.evaluate as ev

        monkeypatch.setattr(ev, "resolve_map", lambda spec, g=grid: g)
        job = Job(method="optimal", executor="adaptive", map_name=f"room{f}",
                  map_spec={"path": f"room{f}"}, map_hash=grid.content_hash(), seed=0,
                  env=env_cfg)
        rows[f] = run_job(job)
        env = make_env(grid, env_cfg)
        c = float(env.unwrapped.clearance)
        res = make_planner("optimal", clearance=c).plan(grid)
        ep, _ = execute_path(env, res.waypoints, seed=0, executor="adaptive")
        infos[f] = ep.info
        env.close()
    for k in ("path_length", "min_clearance", "goal_distance"):
        assert infos[20][k] == pytest.approx(infos[1][k], rel=0.03, abs=0.02), k
    assert infos[1]["path_length"] > 10.0  # metres, not cells, on the fine map too
    for k in ("path_length", "traj_length", "optimal_length", "min_clearance"):
        assert rows[20][k] == pytest.approx(rows[1][k], rel=0.03), k
    # per metre on both (per cell it would differ 20x); within 10 %: the optimum's arcs are
    # polylines whose vertex spacing follows the cells, and the spline sees the vertices
    assert rows[20]["max_curvature"] == pytest.approx(rows[1]["max_curvature"], rel=0.1)
    assert rows[20]["optimality_gap"] == pytest.approx(rows[1]["optimality_gap"], abs=0.03)
    # the turn rule and the goal tolerance are metres: the same drive, the same counts
    assert infos[20]["turns"] == infos[1]["turns"]
    assert rows[20]["traj_turns"] == rows[1]["traj_turns"]
