"""The controls of issue 23: the ``constant-time`` executor, the ``random-search`` and
``csa-seeded`` planners, shortcutting ``prm``/``rrt*`` by default, and trajectory turns
without the departure from the reset heading."""

from __future__ import annotations

import math

import numpy as np
import pytest

import agents.planners.csa.algorithm as csa_algorithm
from agents import make_planner
from agents.execution.executors import EXECUTORS, check_executor, execute_path, make_executor
from agents.execution.rollout import rollout
from agents.planners.csa import CSAConfig, Problem, csa_budget, dijkstra_waypoints
from disinfect_env.geometry import path_is_valid
from disinfect_env.maps import GridMap, builtin_maps
from disinfect_env.maps.generators import random_blocks, rooms
from disinfect_env.metrics import count_turns, trajectory_turns
from experiments.evaluate import make_env

GEN = {
    "blocks24": random_blocks(24, 24, rng=np.random.default_rng(3)),
    "rooms30": rooms(30, 30, rng=np.random.default_rng(11)),
}


# ---------------------------------------------------------------- constant-time
@pytest.mark.parametrize("name", ["paper20", "blocks24", "rooms30"])
def test_constant_time_takes_the_adaptive_run_time_in_physics(name):
    grid = builtin_maps()["paper20"] if name == "paper20" else GEN[name]
    runs = {}
    for ex in ("adaptive", "constant-time"):
        env = make_env(grid)  # a fresh env per run, as the runner's jobs have (no goal yet)
        try:
            wp = make_planner("theta*", clearance=env.unwrapped.clearance).plan(grid).waypoints
            runs[ex] = execute_path(env, wp, seed=0, executor=ex)
            v_max = env.unwrapped.robot_config.v_max
        finally:
            env.close()
    (ep_a, pol_a), (ep_c, pol_c) = runs["adaptive"], runs["constant-time"]
    assert ep_a.success and ep_c.success
    t_a, t_c = ep_a.info["time_s"], ep_c.info["time_s"]
    assert abs(t_c / t_a - 1) < 0.01, (t_a, t_c)
    # the same smoothed path as adaptive, a slower cruise than v_max
    assert np.array_equal(pol_c.path.points, pol_a.path.points)
    v_c = pol_c.cruise_speed_mps
    assert 0 < v_c < v_max
    # the profile is v_c everywhere but the start and end ramps, each at most
    # (v_c^2 - (0.2 v_c)^2) / (2 a_max) long (world units = m on these 1 m grids)
    ramp = (v_c**2 - (0.2 * v_c) ** 2) / (2 * pol_c.config.a_max) + 0.06
    s = pol_c.path.s
    mid = (s > ramp) & (s < s[-1] - ramp)
    assert np.allclose(pol_c.speeds[mid], v_c, rtol=1e-12, atol=0)
    # in physics: once the robot has covered the start ramp it drives at v_c (the end ramp
    # lies inside the goal radius, where the episode has already ended)
    v = ep_c.speeds
    moved = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ep_c.trajectory, axis=0).T))])
    after = moved > ramp + 0.3
    assert after.sum() > 0.8 * len(v)
    assert np.allclose(v[after], v_c, rtol=1e-3)
    # the adaptive run's speed varies (else the control would compare nothing)
    assert np.ptp(ep_a.speeds[len(ep_a.speeds) // 10:]) > 0.2 * v_c


def test_constant_time_is_an_executor_with_the_tracker_table_checked():
    assert "constant-time" in EXECUTORS and check_executor("constant-time") == "constant-time"
    grid = GEN["blocks24"]
    env = make_env(grid)
    wp = make_planner("theta*", clearance=env.unwrapped.clearance).plan(grid).waypoints
    env.reset(options={"start": tuple(wp[0]), "goal": tuple(wp[-1])})
    with pytest.raises(ValueError, match="adaptive_speed.*set by the executor"):
        make_executor(env, wp, "constant-time", tracker={"adaptive_speed": True})
    slow = make_executor(env, wp, "constant-time", tracker={"a_max": 0.2})
    assert slow.config.a_max == 0.2 and slow.config.adaptive_speed is False
    env.close()


# ---------------------------------------------------------------- csa-seeded
def test_csa_seeded_starts_from_the_dijkstra_solution(monkeypatch):
    seen = []
    orig = csa_algorithm._Population.__init__

    def spy(self, prob, idx, feedback):
        seen.append(idx.copy())
        orig(self, prob, idx, feedback)

    monkeypatch.setattr(csa_algorithm._Population, "__init__", spy)
    for grid in (builtin_maps()["paper20"], GEN["blocks24"]):
        seen.clear()
        r = make_planner("csa-seeded", seed=3, max_iter=40).plan(grid)
        prob = Problem(grid, grid.start, grid.goal, 0.0)
        d = CSAConfig().waypoints_for(len(prob.comp_idx))
        nest = dijkstra_waypoints(prob, grid, 0.0, d)
        (init,) = seen
        assert np.array_equal(init[0, :len(nest)], nest)  # the seeded nest is nest 0
        seeded = float(prob.evaluate(nest[None])[0])
        assert r.info["init_fitness"] <= seeded + 1e-12  # nest 0 may use its extra slots
        assert r.info["best_fitness"][0] <= r.info["init_fitness"]
        assert r.length <= seeded + 1e-9  # never worse than the Dijkstra solution
        assert r.info["seed_nest"] is True and r.info["memetic"] is False


def test_csa_seeded_is_csa_with_the_seeded_nest_and_csa_is_unseeded():
    grid = GEN["blocks24"]
    a = make_planner("csa-seeded", seed=5, max_iter=30).plan(grid)
    b = make_planner("csa", seed=5, max_iter=30, seed_nest=True).plan(grid)
    assert np.array_equal(a.waypoints, b.waypoints)
    assert a.info["best_fitness"] == b.info["best_fitness"]
    c = make_planner("csa", seed=5, max_iter=30).plan(grid)
    assert c.info["init_fitness"] is None and c.info["seed_nest"] is False
    assert c.info["best_fitness"] != a.info["best_fitness"]


# ---------------------------------------------------------------- random-search
def test_random_search_spends_csa_budget():
    grid = random_blocks(16, 16, density=0.2, rng=np.random.default_rng(21))
    n, it, pa = 8, 200, 0.25
    budget = csa_budget(n, it, pa)
    assert budget == n + it * n + round(it * pa * (n - 1))
    disc = []
    for seed in range(10):
        c = make_planner("csa", seed=seed, n_nests=n, max_iter=it, pa=pa).plan(grid).info
        assert c["evaluations"] == n * (it + 1) + c["discovered"]
        disc.append(c["discovered"])
        r = make_planner("random-search", seed=seed, n_nests=n, max_iter=it, pa=pa).plan(grid)
        assert r.info["evaluations"] == r.info["n_evals"] == budget
    # csa discovers each of the N - 1 nests other than the best with probability pa: the
    # mean count is I pa (N - 1) = 350 (sd of the mean over 10 runs: 5.1), not I pa N = 400
    assert abs(np.mean(disc) - it * pa * (n - 1)) < 20
    # with a budget below both natural counts, both spend exactly the budget
    for b in (8, 9, 333):
        c = make_planner("csa", seed=0, n_nests=n, max_iter=10**5, max_evaluations=b)
        r = make_planner("random-search", seed=0, n_nests=n, max_evaluations=b)
        assert c.plan(grid).info["evaluations"] == r.plan(grid).info["evaluations"] == b


def test_random_search_draws_csa_initial_nests_and_keeps_the_best():
    for grid in (builtin_maps()["paper20"], GEN["rooms30"]):
        r = make_planner("random-search", seed=7, max_iter=20).plan(grid)
        c = make_planner("csa", seed=7, max_iter=1).plan(grid)
        # same seed: the first batch of random-search is csa's initial population
        assert r.info["best_fitness"][0] == c.info["best_fitness"][0]
        assert r.info["n_waypoints"] == c.info["n_waypoints"]
        hist = np.array(r.info["best_fitness"])
        assert np.all(np.diff(hist) <= 0) and hist[-1] == r.info["search_fitness"]
        assert r.length == pytest.approx(r.info["fitness"], abs=1e-9)
        assert path_is_valid(r.waypoints, grid.boxes, grid.start, grid.goal)
        again = make_planner("random-search", seed=7, max_iter=20).plan(grid)
        assert np.array_equal(again.waypoints, r.waypoints)


# ---------------------------------------------------------------- shortcut by default
@pytest.mark.parametrize("method", ["prm", "rrt*"])
def test_prm_and_rrt_star_shortcut_by_default(method):
    raw_key = "roadmap_length" if method == "prm" else "tree_cost"
    budget = {"n_samples": 300} if method == "prm" else {"max_iter": 1500}
    shorter = 0
    for grid in GEN.values():
        for clearance in (0.0, 0.4):
            for seed in range(2):
                assert make_planner(method, seed=seed).params()["shortcut"] is True
                s = make_planner(method, seed=seed, clearance=clearance, **budget).plan(grid)
                r = make_planner(method, seed=seed, clearance=clearance, shortcut=False,
                                 **budget).plan(grid)
                assert r.length == pytest.approx(r.info[raw_key], rel=1e-12)
                assert s.info[raw_key] == r.info[raw_key]  # same raw path, then shortcut
                assert path_is_valid(s.waypoints, grid.boxes, grid.start, grid.goal, clearance)
                assert s.length <= r.length + 1e-12
                shorter += s.length < r.length - 1e-6
    assert shorter >= 6  # of 8: shortcutting does shorten sampled paths
    with pytest.raises(ValueError, match="shortcut"):
        make_planner(method, shortcut="no")


# ---------------------------------------------------------------- turns without departure
L_OCC = np.zeros((12, 12), dtype=int)
L_OCC[2:12, 2:12] = 1  # free: the bottom row and the left column (an L corridor)
L_MAP = GridMap.from_array(L_OCC, start=(1.0, 10.5), goal=(10.5, 1.0))
STRAIGHT = GridMap.from_array(np.zeros((6, 14), dtype=int), start=(1.5, 3.5),
                              goal=(12.5, 3.5))


@pytest.mark.parametrize("executor", EXECUTORS)
@pytest.mark.parametrize(("grid", "turns", "heading"), [
    (L_MAP, 1, None),  # the reset heading points at the goal, 45 deg off the first leg
    (STRAIGHT, 0, None), (STRAIGHT, 0, 1.2), (STRAIGHT, 0, -2.5),  # start heading off the path
])
def test_trajectory_turns_equal_plan_turns_without_the_departure(grid, turns, heading,
                                                                 executor):
    env = make_env(grid)
    try:
        plan = make_planner("theta*", clearance=env.unwrapped.clearance).plan(grid)
        assert plan.turns == count_turns(plan.waypoints) == turns
        pol = make_executor(env, plan.waypoints, executor)
        opts = {"start": grid.start, "goal": grid.goal, "heading": heading}
        ep = rollout(env, pol, seed=0, options=opts)
    finally:
        env.close()
    assert ep.success
    assert trajectory_turns(ep.trajectory) == ep.info["turns"] == turns
    if heading is not None:  # the robot did turn, in place, before driving off
        h0 = math.atan2(grid.goal[1] - grid.start[1], grid.goal[0] - grid.start[0])
        assert abs(heading - h0) > math.radians(60)
