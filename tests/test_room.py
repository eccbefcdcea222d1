"""Whole-room mission: env registration and episode end, room planners, execution."""

import itertools
import math

import gymnasium as gym
import numpy as np
import pytest

import disinfect_env  # noqa: F401  (registers the envs)
from agents import make_room_planner, room_planner_names
from agents.room import grid_graph, open_tsp
from disinfect_env.envs import DisinfectRoomEnv, candidate_stops
from disinfect_env.geometry import polyline_free
from disinfect_env.maps import GridMap
from experiments.room import ROOM_COLUMNS, execute_room, make_room_env, plan_room


def _small_room() -> GridMap:
    occ = np.zeros((8, 10), dtype=int)
    occ[3:5, 3:5] = 1
    occ[1, 7] = 1
    occ[6, 7:9] = 1
    return GridMap.from_array(occ, start=(0.5, 0.5), name="small")


def _walled_off() -> GridMap:
    occ = np.zeros((6, 9), dtype=int)
    occ[:, 4] = 1  # a wall splits the map: the right half is not reachable
    occ[2, 7] = 1  # a block on the right: its faces are not reachable
    return GridMap.from_array(occ, start=(1.5, 2.5))


def test_room_env_is_registered_and_reports_room_info():
    env = gym.make("DisinfectRoom-v0", grid=_small_room())
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for k in ("room_coverage", "faces_short", "dose_sufficiency", "n_reachable"):
        assert k in info
    assert info["room_coverage"] == 0.0
    assert len(info["faces_short"]) == info["n_reachable"] > 0
    env.close()


def test_reachable_faces_exclude_a_walled_off_region():
    grid = _walled_off()
    env = DisinfectRoomEnv(grid=grid)
    _, info = env.reset(seed=0)
    dm = env.dose_model
    right = dm.targets[:, 0] > 5.0  # the block at column 7 and the wall's right face
    assert not env.reachable[right].any()
    assert env.reachable[dm.targets[:, 0] == 4.0].all()  # the wall's left face
    stops = candidate_stops(grid, (1.5, 2.5))
    assert (stops[:, 0] < 4).all() and len(stops) == 4 * 6


def test_room_env_terminates_at_target_share_and_truncates_at_time_limit():
    grid = _small_room()
    env = DisinfectRoomEnv(grid=grid, coverage_target=0.05, time_limit_s=500.0)
    obs, info = env.reset(seed=0, options={"start": (2.5, 3.5)})  # beside the 2x2 block
    steps, total = 0, 0.0
    term = trunc = False
    while not (term or trunc):
        obs, r, term, trunc, info = env.step(np.array([0.0, 0.0]))  # stand still
        total += r
        steps += 1
    assert term and not trunc and info["success"]
    assert info["room_coverage"] >= 0.05
    covered = int(round(info["room_coverage"] * info["n_reachable"]))
    assert len(info["faces_short"]) == info["n_reachable"] - covered
    # reward: the sufficiency gain (w_c = 10) minus the time penalty (per second)
    w = env.reward_config
    dt = env.world_config.control_dt
    expected = w.coverage * info["room_dose_sufficiency"] - w.time * dt * steps
    assert total == pytest.approx(expected)
    with pytest.raises(RuntimeError):
        env.step(np.array([0.0, 0.0]))
    short = DisinfectRoomEnv(grid=grid, time_limit_s=3.0)
    short.reset(seed=0)
    for i in range(30):
        _, _, term, trunc, info = short.step(np.array([0.0, 0.0]))
        assert not term
        assert trunc == (i == 29)
    assert not info["success"]


def test_room_env_rejects_bad_arguments():
    with pytest.raises(ValueError, match="coverage_target"):
        DisinfectRoomEnv(grid=_small_room(), coverage_target=0.0)
    with pytest.raises(ValueError, match="time_limit_s"):
        DisinfectRoomEnv(grid=_small_room(), time_limit_s=-1.0)
    with pytest.raises(TypeError, match="max_episode_steps"):
        DisinfectRoomEnv(grid=_small_room(), max_episode_steps=5)
    env = DisinfectRoomEnv(grid=_small_room())
    with pytest.raises(ValueError, match="goal"):
        env.reset(options={"goal": (5.5, 5.5)})


def test_open_tsp_is_a_permutation_and_optimal_on_small_cases():
    rng = np.random.default_rng(3)
    for n in (1, 2, 5, 7):
        pts = rng.uniform(0, 10, (n, 2))
        d = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
        order = open_tsp(d, 0)
        assert sorted(order) == list(range(n)) and order[0] == 0
        if n >= 5:
            best = min(
                sum(d[a, b] for a, b in itertools.pairwise((0,) + p))
                for p in itertools.permutations(range(1, n))
            )
            got = sum(d[a, b] for a, b in itertools.pairwise(order))
            assert got <= best * 1.05
    with pytest.raises(ValueError, match="square"):
        open_tsp(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        open_tsp(np.array([[0.0, np.inf], [np.inf, 0.0]]))


def test_grid_graph_has_no_corner_cutting():
    grid = GridMap.from_array(np.array([[0, 0], [1, 0]]))  # cell (row 1, col 0) blocked
    nodes = np.array([[0.5, 0.5], [1.5, 1.5], [1.5, 0.5]])
    g, _ = grid_graph(grid, nodes)
    assert g[0, 1] == 0  # the diagonal would touch the obstacle's corner
    assert g[0, 2] == 1 and g[1, 2] == 1


@pytest.fixture(scope="module")
def small_plans():
    grid = _small_room()
    return grid, {m: make_room_planner(m, seed=0).plan(grid) for m in room_planner_names()}


def test_room_planners_plan_collision_free_tours(small_plans):
    grid, plans = small_plans
    assert set(plans) == {"conroy", "sweep", "csa-room", "lower-bound", "dwell-bound"}
    lb = plans["lower-bound"].total_time_s
    parts = plans["lower-bound"].info["bound_parts"]
    assert set(parts) == {"dwell", "radial", "must_visit", "weighted_travel"}
    assert lb == max(parts.values())
    assert plans["dwell-bound"].total_time_s == parts["dwell"] <= lb
    for name, p in plans.items():
        assert p.lower_bound_s == pytest.approx(lb)
        assert p.coverage == 1.0, name
        if name.endswith("bound"):
            assert len(p.tour) == 1
            continue
        assert np.allclose(p.tour[0], grid.start)
        assert polyline_free(p.tour, grid.boxes, 0.4), name
        assert len(p.segment_times_s) == len(p.tour) - 1
        assert p.total_time_s == pytest.approx(np.sum(p.segment_times_s) + p.dwell.total_s)
        assert p.total_time_s > lb
    # every executable plan's stops lie on its tour at their arc length (the tracker stops
    # by arc length along the tour polyline)
    for name, p in plans.items():
        if len(p.tour) < 2 or not len(p.dwell):
            continue
        seg = np.hypot(*np.diff(p.tour, axis=0).T)
        tour_s = np.concatenate([[0.0], np.cumsum(seg)])
        for pt, s in zip(p.dwell.points, p.dwell.s):
            k = min(int(np.searchsorted(tour_s, s, side="right")) - 1, len(seg) - 1)
            f = (s - tour_s[k]) / max(seg[k], 1e-12)
            on = p.tour[k] + f * (p.tour[k + 1] - p.tour[k])
            assert np.hypot(*(on - pt)) < 1e-6, (name, pt, on)
        # and the tracker that drives the plan stops there
        from experiments.room import make_room_env, room_tracker

        env = make_room_env(grid, {})
        pol = room_tracker(env, p)
        env.close()
        for (s_stop, _), pt in zip(pol.stops, p.dwell.points[np.argsort(p.dwell.s)]):
            assert np.hypot(*(pol.path.point_at(s_stop) - pt)) < 1e-6, (name, s_stop, pt)
    # conroy dwells exactly the LP time (with its margin) at its stops
    c = plans["conroy"]
    assert c.dwell.total_s == pytest.approx(1.02 * c.info["centre_lp_s"], rel=1e-6)
    tour_s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(c.tour, axis=0).T))])
    for pt, s in zip(c.dwell.points, c.dwell.s):
        k = int(np.argmin(np.abs(tour_s - s)))
        assert np.allclose(c.tour[k], pt)


def test_room_planner_errors_and_determinism():
    with pytest.raises(ValueError, match="unknown room planner"):
        make_room_planner("nope")
    with pytest.raises(TypeError, match="unknown parameter"):
        make_room_planner("conroy", speed=3)
    empty = GridMap.from_array(np.zeros((4, 4), dtype=int), start=(0.5, 0.5))
    with pytest.raises(ValueError, match="nothing to disinfect"):
        make_room_planner("conroy").plan(empty)
    with pytest.raises(ValueError, match="start"):
        make_room_planner("conroy").plan(_small_room(), start=(3.5, 3.5))  # in the block
    a = make_room_planner("csa-room", seed=1).plan(_small_room())
    b = make_room_planner("csa-room", seed=1).plan(_small_room())
    assert np.array_equal(a.tour, b.tour) and np.array_equal(a.segment_times_s,
                                                             b.segment_times_s)


@pytest.mark.parametrize("method", ["conroy", "csa-room"])
def test_execute_room_reaches_full_coverage_without_collision(small_plans, method):
    grid, plans = small_plans
    env = make_room_env(grid)
    m = execute_room(env, plans[method], seed=0)
    assert m["collisions"] == 0
    assert m["success"] and m["room_coverage"] == 1.0
    assert m["time_to_full_coverage_s"] <= 1.3 * plans[method].total_time_s
    assert m["curve"][-1][1] == 1.0


def test_plan_room_summary_and_columns(tmp_path):
    out = plan_room(_small_room(), "conroy", seed=0, plot=str(tmp_path / "tour.png"))
    assert (tmp_path / "tour.png").exists()
    assert out["total_time_s"] > out["lower_bound_s"] > 0
    assert ROOM_COLUMNS[:3] == ["method", "map", "seed"] and ROOM_COLUMNS[-1] == "key"
    assert math.isfinite(out["path_length"])


def test_run_room_job_row_has_the_room_columns():
    from types import SimpleNamespace

    from experiments.room import run_room_job

    job = SimpleNamespace(method="conroy", map_spec=_small_room(), seed=0, params={},
                          env={"time_limit_s": 600.0})
    row = run_room_job(job)
    need = [c for c in ROOM_COLUMNS if c not in ("method", "map", "seed", "key")]
    assert all(c in row for c in need), [c for c in need if c not in row]
    assert row["success"] and row["time_to_full_coverage_s"] == row["total_time_s"]
    assert row["lower_bound_s"] < row["total_time_s"]
    assert row["time_over_bound"] == pytest.approx(row["time_to_full_coverage_s"]
                                                   / row["lower_bound_s"])
    assert row["time_over_bound"] > 1.0
    assert set(row["bound_parts"]) == {"dwell", "radial", "must_visit", "weighted_travel"}
    lb = run_room_job(SimpleNamespace(method="lower-bound", map_spec=_small_room(), seed=0,
                                      params={}, env={}))
    assert lb["executed"] is False and lb["total_time_s"] == pytest.approx(row["lower_bound_s"])
    assert lb["total_time_s"] < lb["centre_lp_s"]


def _full_coverage_maps():
    from disinfect_env.maps import builtin_maps, rooms

    return {"paper20": builtin_maps()["paper20"],
            "rooms18": rooms(18, 18, rng=np.random.default_rng(7), room=8)}


@pytest.mark.parametrize("map_name", ["paper20", "rooms18"])
@pytest.mark.parametrize("method", ["conroy", "csa-room"])
def test_executed_plans_reach_every_reachable_face(map_name, method):
    """In physics (tracking error and all), the tour plus the closed-loop top-up brings every
    reachable face to the target dose; the env's own dose is the ground truth. (csa-room's
    legs by theta* here, only to keep the test fast: the top-up does not depend on them.)"""
    grid = _full_coverage_maps()[map_name]
    env = make_room_env(grid)
    u = env.unwrapped
    kw = {"leg_planner": "theta*"} if method == "csa-room" else {}
    from experiments.room import _planner_kwargs

    plan = make_room_planner(method, seed=0, **_planner_kwargs(env, kw)).plan(grid)
    m = execute_room(env, plan, seed=0)
    assert m["success"] and m["room_coverage"] == 1.0, (m["coverage_after_tour"], m["top_ups"])
    assert (m["dose"][u.reachable] >= u.dose_model.uv.target_dose).all()
    assert m["collisions"] == 0
    assert m["time_to_full_coverage_s"] <= 1.5 * plan.total_time_s
    env.close()


def test_top_up_completes_an_under_dosing_plan(small_plans):
    """A conroy plan with its dwell times cut by 60 % leaves faces short; the closed-loop
    top-up finds them (measured dose) and brings them to the target; without it they stay
    short."""
    from dataclasses import replace

    from agents.room import Dwell

    grid, plans = small_plans
    c = plans["conroy"]
    cut = replace(c, dwell=Dwell(c.dwell.points, 0.4 * c.dwell.seconds, c.dwell.s))
    env = make_room_env(grid)
    off = execute_room(env, cut, seed=0, top_up=0)
    assert not off["success"] and off["top_ups"] == 0 and off["faces_short"]
    on = execute_room(env, cut, seed=0)
    assert on["coverage_after_tour"] == off["room_coverage"] < 1.0
    assert on["success"] and on["room_coverage"] == 1.0 and 1 <= on["top_ups"] <= 3
    assert on["top_up_time_s"] > 0 and on["collisions"] == 0
    with pytest.raises(ValueError, match="top_up"):
        execute_room(env, cut, seed=0, top_up=-1)
    env.close()


def test_lower_bound_holds_against_exact_irradiance_and_a_dense_dwell_lp():
    """The region bound U is above the dose model's exact irradiance at every sampled
    collision-free point of its square, and the bound is below the dwell LP over a dense set
    of such points (an achievable dwell plan: the best any tour of them could do)."""
    from agents.execution.dose_speed import min_time_lp, point_irradiance_matrix
    from agents.room.bound import bound_regions, region_irradiance_bound
    from disinfect_env.disinfection import DoseModel, SprayConfig, UVConfig

    grid = _small_room()
    r = 0.3
    sq = bound_regions(grid, grid.start, r, 2)
    dm = DoseModel(grid, UVConfig(), SprayConfig())
    U = region_irradiance_bound(dm, sq, r).toarray()
    f = (np.arange(5) + 0.5) / 5
    pts, owner = [], []
    for q, (x0, y0, x1, y1) in enumerate(sq):
        for a in f:
            for b in f:
                pt = (x0 + a * (x1 - x0), y0 + b * (y1 - y0))
                pts.append(pt)
                owner.append(q)
    pts = np.array(pts)
    from disinfect_env.geometry import points_distance

    free = points_distance(pts, grid.boxes) >= r
    pts, owner = pts[free], np.array(owner)[free]
    E = point_irradiance_matrix(dm, pts).toarray()
    assert (E <= U[:, owner] * (1 + 1e-12)).all()
    plan = make_room_planner("dwell-bound", bound_split=2).plan(grid)
    reach = plan.reachable
    t, _ = min_time_lp(E, np.zeros(len(pts)), np.where(reach, dm.uv.target_dose, 0.0))
    assert plan.total_time_s <= t.sum()
    # and the first version's bound (the same LP over cell centres only) is not a bound: the
    # dense dwell plan, every point of it collision-free, beats it
    assert t.sum() < plan.info["centre_lp_s"]


def test_make_room_figures_writes_the_three_figures(tmp_path):
    from experiments.room import make_room_figures

    res = make_room_figures(_small_room(), tmp_path, methods=("conroy", "lower-bound"))
    names = sorted(p.split("/")[-1] for p in res["files"])
    assert names == ["small_coverage.png", "small_dose_conroy.png", "small_tour_conroy.png"]
    assert all((tmp_path / n).stat().st_size > 0 for n in names)
    assert res["rows"]["conroy"]["success"] and not res["rows"]["lower-bound"]["executed"]
