"""PSO, NLI-PSO, SA-PSO and PSO-DLS planners (agents.planners.pso) against analytic cases, the exact
rule and CSA's local search."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents import NoPathError, make_planner
from agents.planners.csa import Problem as CSAProblem
from agents.planners.pso import (
    AnnealedRoulette,
    ConstantInertia,
    GlobalBest,
    NLIPSOPlanner,
    SAPSOPlanner,
    SwarmPlanner,
    _penetration,
    _Problem,
)
from disinfect_env.geometry import path_is_valid, segment_distances
from disinfect_env.maps import GridMap, builtin_maps, maze, random_blocks
from disinfect_env.metrics import path_clearance

VARIANTS = ["pso", "nli-pso", "sa-pso"]
EMPTY = GridMap.from_array(np.zeros((10, 12), dtype=int))


# ------------------------------------------------------------------ ground truth: empty map
@pytest.mark.parametrize("method", VARIANTS)
@pytest.mark.parametrize(
    ("start", "goal"), [((0.5, 0.5), (9.5, 9.5)), ((0.5, 4.5), (11.5, 4.5))]
)
def test_empty_map_converges_to_straight_line(method, start, goal):
    straight = math.dist(start, goal)
    for seed in range(4):
        r = make_planner(method, seed=seed).plan(EMPTY, start, goal)
        assert r.length == pytest.approx(straight, abs=1e-9)
        assert r.turns == 0


@pytest.mark.parametrize("method", VARIANTS)
def test_empty_map_oblique_line_through_centres(method):
    # the segment (1.5, 0.5) -> (10.5, 6.5) passes through the centres every (3, 2)
    start, goal = (1.5, 0.5), (10.5, 6.5)
    straight = math.dist(start, goal)
    lengths = [make_planner(method, seed=s).plan(EMPTY, start, goal).length for s in range(6)]
    assert min(lengths) == pytest.approx(straight, abs=1e-9)
    assert max(lengths) <= straight * 1.005


def test_convergence_curve_and_eval_count():
    r = make_planner("pso", seed=3, n_particles=12, iterations=30).plan(builtin_maps()["paper20"])
    curve = np.array(r.info["convergence"])
    assert len(curve) == 31
    assert np.all(np.diff(curve) <= 0)  # elitist global best
    assert curve[-1] == pytest.approx(r.info["best_fitness"])
    assert r.info["collisions"] == 0
    assert r.length == pytest.approx(r.info["best_fitness"])  # no penalty left
    assert r.info["n_evals"] == 12 * 31 * r.info["runs"]
    assert r.info["evaluations"] == r.info["n_evals"] and isinstance(r.info["evaluations"], int)


@pytest.mark.parametrize("method", [*VARIANTS, "pso-dls"])
@pytest.mark.parametrize("budget", [50, 51, 99, 777, 3000])
def test_budget_is_respected(method, budget):
    # a run needs N + N per iteration; restarts only while N evaluations are left
    g = builtin_maps()["rooms30"]
    p = make_planner(method, seed=0, n_particles=10, iterations=10**6, max_evaluations=budget)
    try:
        info = p.plan(g).info
    except NoPathError:
        return  # a failure at a tiny budget is honest; the count is checked below
    assert info["evaluations"] <= budget
    assert info["evaluations"] > budget - 10
    assert info["evaluations"] % 10 == 0


def test_budget_below_the_swarm_is_an_error():
    with pytest.raises(ValueError, match="max_evaluations"):
        make_planner("pso-dls", n_particles=10, max_evaluations=9)


def test_variants_are_one_class_with_strategies():
    kinds = {m: make_planner(m) for m in (*VARIANTS, "pso-dls")}
    assert all(type(p).__mro__[1] is SwarmPlanner for p in kinds.values())
    assert kinds["pso"].inertia == ConstantInertia(0.729)
    assert kinds["pso"].attractor == GlobalBest()
    assert kinds["nli-pso"].inertia(0, 10) == pytest.approx(0.9)
    assert kinds["sa-pso"].attractor == AnnealedRoulette(None, 0.95)
    assert kinds["pso-dls"].encoding == "dls" and kinds["pso"].encoding == "penalty"
    # the strategy objects are usable directly with the one class
    p = SwarmPlanner(seed=1, inertia=ConstantInertia(0.5), attractor=GlobalBest(),
                     n_particles=8, iterations=20)
    r = p.plan(EMPTY, (0.5, 0.5), (9.5, 9.5))
    assert r.info["evaluations"] == 8 * 21


# ------------------------------------------------------------------ fitness ingredients
def test_snapping_and_fitness_by_hand():
    occ = np.zeros((5, 5), dtype=int)
    occ[2, 2] = 1
    g = GridMap.from_array(occ)
    s, t = (0.5, 2.5), (4.5, 2.5)
    prob = _Problem(g, s, t, 0.0)
    # a waypoint inside the blocked cell snaps to an adjacent free centre (distance 1)
    node = prob.snap(np.array([2.5, 2.5]))
    assert math.dist(prob.nodes[node], (2.5, 2.5)) == 1.0
    # D = 1 waypoint on the start cell: S, S, T -> one segment of length 4 through the block,
    # inside it for exactly 1 unit
    f, hits = prob.evaluate(np.array([[0.7, 2.2]]), penalty=10.0)
    assert hits[0] == 1
    assert f[0] == pytest.approx(4.0 + 10.0 * (1.0 + 1.0))
    # over the block: S -> (2.5, 3.5) -> T is free, length 2 * sqrt(5)
    f, hits = prob.evaluate(np.array([[2.9, 3.1]]), penalty=10.0)
    assert hits[0] == 0
    assert f[0] == pytest.approx(2 * math.sqrt(5))


def test_penetration_against_sampling():
    rng = np.random.default_rng(0)
    boxes = np.array([[1.0, 1.0, 3.0, 2.0], [4.0, 0.0, 5.0, 5.0], [0.0, 3.0, 2.0, 4.0]])
    p0 = rng.uniform(-1, 6, (200, 2))
    p1 = rng.uniform(-1, 6, (200, 2))
    got = _penetration(p0, p1, boxes)
    t = (np.arange(20000) + 0.5) / 20000
    for i in range(0, 200, 7):
        pts = p0[i] + t[:, None] * (p1[i] - p0[i])
        inside = np.zeros(len(t), dtype=bool)
        for b in boxes:
            inside |= (pts[:, 0] >= b[0]) & (pts[:, 0] <= b[2]) & (pts[:, 1] >= b[1]) & (
                pts[:, 1] <= b[3]
            )
        want = inside.mean() * math.dist(p0[i], p1[i])
        assert got[i] == pytest.approx(want, abs=2e-3)


def test_segment_cache_matches_geometry():
    g = builtin_maps()["rooms30"]
    prob = _Problem(g, g.start, g.goal, 0.0)
    rng = np.random.default_rng(1)
    a = rng.integers(0, prob.n_nodes, 3000)
    b = rng.integers(0, prob.n_nodes, 3000)
    cost = prob.cost(a, b)
    free = segment_distances(prob.nodes[a], prob.nodes[b], g.boxes) > 0.0
    assert np.array_equal(cost == 0, free | (a == b))
    assert np.all(cost[~free & (a != b)] >= 1.0)
    assert np.array_equal(prob.cost(a, b), cost)  # cached values are the same


# ------------------------------------------------------------------ variant schedules
def test_nli_inertia_schedule():
    p = NLIPSOPlanner(iterations=100, w_max=0.9, w_min=0.4, exponent=1.2)
    w = np.array([p.inertia(t, 100) for t in range(100)])
    assert w[0] == pytest.approx(0.9)
    assert np.all(np.diff(w) < 0)
    assert w[-1] > 0.4
    t = 37
    assert w[t] == pytest.approx(0.4 + 0.5 * (1 - t / 100) ** 1.2)


def test_sa_attractor_roulette():
    p = SAPSOPlanner(t0=1e-3, cooling=0.5)
    pbest = np.arange(5, dtype=float)[:, None] * np.ones((1, 4))
    pf = np.array([3.0, 1.0, 2.0, 5.0, 4.0])
    rng = np.random.default_rng(0)
    choose = p.attractor.start(1.0)
    assert choose.temp == 1e-3
    # cold: always the best personal best
    assert all(np.array_equal(choose(pbest, pf, pbest[1], 1.0, rng), pbest[1])
               for _ in range(20))
    assert choose.temp == pytest.approx(1e-3 * 0.5**20)
    # hot: close to uniform over the personal bests
    hot = SAPSOPlanner(t0=1e9)
    picks = []
    for _ in range(2000):
        picks.append(int(hot.attractor.start(1.0)(pbest, pf, pbest[1], 1.0, rng)[0]))
    counts = np.bincount(picks, minlength=5)
    assert counts.min() > 300
    # default T0 = f(g0) / ln 5
    d = SAPSOPlanner()
    assert d.attractor.start(30.0).temp == pytest.approx(30.0 / math.log(5.0))


# ------------------------------------------------------------------ failures and clearance
@pytest.mark.parametrize("method", VARIANTS)
def test_unreachable_is_nopath(method):
    occ = np.zeros((6, 6), dtype=int)
    occ[:, 3] = 1
    g = GridMap.from_array(occ, start=(0.5, 0.5), goal=(5.5, 5.5))
    with pytest.raises(NoPathError, match="not reachable"):
        make_planner(method, seed=0).plan(g)


@pytest.mark.parametrize("method", VARIANTS)
def test_tiny_budget_fails_honestly(method):
    # a reachable maze that two particles with one iteration and 1 waypoint cannot solve
    g = maze(15, 15, rng=np.random.default_rng(0))
    assert g.is_reachable()
    planner = make_planner(method, seed=0, n_particles=2, iterations=1, n_waypoints=1,
                           restarts=0)
    with pytest.raises(NoPathError, match="colliding"):
        planner.plan(g)


@pytest.mark.parametrize("method", VARIANTS)
def test_clearance_respected(method):
    occ = np.zeros((12, 12), dtype=int)
    occ[5:7, 4:7] = 1
    occ[2, 8:10] = 1
    g = GridMap.from_array(occ)
    start, goal = (1.5, 1.5), (10.5, 10.5)
    for clearance in (0.3, 0.6):
        r = make_planner(method, seed=1, clearance=clearance).plan(g, start, goal)
        assert path_is_valid(r.waypoints, g.boxes, start, goal, clearance)
        assert path_clearance(r.waypoints, g.boxes) > clearance
        # interior waypoints are usable cell centres
        inner = r.waypoints[1:-1]
        assert np.all(np.mod(inner, 1.0) == 0.5)


def test_same_seed_same_path_and_parameters():
    g = builtin_maps()["rooms30"]
    for method in (*VARIANTS, "pso-dls"):
        a = make_planner(method, seed=5, iterations=40).plan(g)
        b = make_planner(method, seed=5, iterations=40).plan(g)
        c = make_planner(method, seed=6, iterations=40).plan(g)
        assert np.array_equal(a.waypoints, b.waypoints)
        assert a.info["convergence"] == b.info["convergence"]
        assert a.info["convergence"] != c.info["convergence"]


@pytest.mark.parametrize(
    ("method", "kw"),
    [
        ("pso", {"n_particles": 1}),
        ("pso", {"w": 1.2}),
        ("pso", {"iterations": 0}),
        ("pso", {"v_max_frac": 0.0}),
        ("pso", {"penalty": -1.0}),
        ("pso", {"growth": 0.5}),
        ("pso", {"init_line_frac": 1.5}),
        ("nli-pso", {"w_min": 0.95}),
        ("nli-pso", {"exponent": 0.0}),
        ("sa-pso", {"cooling": 1.0}),
        ("sa-pso", {"t0": 0.0}),
    ],
)
def test_bad_parameters(method, kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        make_planner(method, **kw)


def test_params_roundtrip():
    p = make_planner("sa-pso", seed=2, n_particles=7, cooling=0.9)
    params = p.params()
    assert params["n_particles"] == 7 and params["cooling"] == 0.9 and params["seed"] == 2
    assert params["n_waypoints"] == 4


# ------------------------------------------------------------------ pso-dls
def test_pso_dls_fitness_is_csa_local_search():
    g = random_blocks(14, 14, density=0.3, rng=np.random.default_rng(3))
    p = make_planner("pso-dls", seed=0, n_particles=10, iterations=30)
    r = p.plan(g)
    prob = CSAProblem(g, g.start, g.goal, 0.0)
    assert r.length >= make_planner("grid-optimal").plan(g).length - 1e-9
    assert r.length == pytest.approx(r.info["best_fitness"], abs=1e-9)
    # csa's fitness of the returned interior points (a subset of the best particle's
    # snapped waypoints, holding its shortest path) is the returned length
    inner = r.waypoints[1:-1]
    idx = prob.cell_index[np.floor(inner[:, 1]).astype(int), np.floor(inner[:, 0]).astype(int)]
    assert len(idx) >= 1 and np.all(idx >= 0)
    assert prob.evaluate(idx[None])[0] == pytest.approx(r.length, rel=1e-12)


def test_pso_dls_valid_on_reachable_and_nopath_exactly_on_unreachable():
    reach = 0
    for k in range(40):
        rng = np.random.default_rng(500 + k)
        h, w = (int(v) for v in rng.integers(8, 16, size=2))
        start = (int(rng.integers(w)) + 0.5, int(rng.integers(h)) + 0.5)
        goal = (int(rng.integers(w)) + 0.5, int(rng.integers(h)) + 0.5)
        g = random_blocks(h, w, float(rng.uniform(0.1, 0.45)), rng=rng, start=start, goal=goal)
        p = make_planner("pso-dls", seed=k, n_particles=10, iterations=40)
        if g.is_reachable():
            reach += 1
            r = p.plan(g)
            assert path_is_valid(r.waypoints, g.boxes, g.start, g.goal), k
            assert r.length >= make_planner("grid-optimal").plan(g).length - 1e-9, k
        else:
            with pytest.raises(NoPathError):
                p.plan(g)
    assert 10 < reach < 40


