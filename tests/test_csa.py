"""Cuckoo search planners (agents/planners/csa/: ``csa`` as published, ``csa-memetic``): Levy
flight, Eq. 8, Algorithm 1's invariants, the Dijkstra local search, the on-demand line of
sight, the evaluation budget and the memetic step, checked against ground truth."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.stats import levy_stable

import agents.planners.csa.fitness as csa_fitness
import agents.planners.csa.kernels as csa_kernels
from agents import NoPathError, make_planner
from agents.planners.csa import CSAConfig, Problem, discovery, levy_steps, mantegna_sigma
from agents.planners.csa.kernels import _seg_free
from agents.planners.csa.memetic import _candidate_lengths, _memetic
from disinfect_env.geometry import path_is_valid, segments_free
from disinfect_env.maps import GridMap, builtin_maps, random_blocks

SMALL = {"n_nests": 8, "max_iter": 15, "n_waypoints": 16}


# ---------------------------------------------------------------- Levy flight (Eq. 5-6)
def test_mantegna_sigma_closed_form():
    # Eq. 6 at mu = 1.5: (Gamma(2.5) sin(0.75 pi) / (Gamma(1.25) 1.5 2^0.25))^(2/3)
    assert mantegna_sigma(1.5) == pytest.approx(0.6965745, abs=1e-7)
    # mu = 1 reduces to (Gamma(2) sin(pi/2) / (Gamma(1) * 1 * 1)) = 1
    assert mantegna_sigma(1.0) == pytest.approx(1.0, abs=1e-12)


def test_levy_steps_have_the_stable_law_tail():
    rng = np.random.default_rng(0)
    steps = np.abs(levy_steps(rng, 1_000_000, 1.5))
    tails = {}
    for x in (20.0, 50.0):
        emp = (steps > x).mean()
        stable = 2 * levy_stable.sf(x, 1.5, 0.0)  # symmetric 1.5-stable, unit scale
        assert emp == pytest.approx(stable, rel=0.12)
        tails[x] = emp
    # power law with exponent mu: P(>20) / P(>50) = 2.5^1.5
    assert tails[20.0] / tails[50.0] == pytest.approx(2.5**1.5, rel=0.15)
    # a Gaussian of the same sigma would essentially never exceed 20
    assert tails[20.0] > 1e-3
    # symmetric around 0
    signed = levy_steps(np.random.default_rng(1), 200_000)
    assert abs(np.mean(signed > 0) - 0.5) < 0.01


# ---------------------------------------------------------------- Eq. 8
def test_discovery_changes_about_pa_of_the_nests():
    rng = np.random.default_rng(3)
    n, d = 400, 6
    pos = rng.uniform(0, 20, size=(n, d, 2))
    fractions = []
    for keep in (0, 17, 399):
        new, mask = discovery(pos, rng, 0.25, keep)
        changed = np.any(new != pos, axis=(1, 2))
        assert not mask[keep]
        assert np.array_equal(new[~mask], pos[~mask])  # the others untouched
        assert np.all(mask[changed])
        assert changed.sum() >= mask.sum() - 4  # unchanged only if j == k (prob. 1/n)
        fractions.append(mask.mean())
    assert np.mean(fractions) == pytest.approx(0.25, abs=0.03)
    _, none = discovery(pos, rng, 0.0, -1)
    _, all_ = discovery(pos, rng, 1.0, 5)
    assert not none.any() and all_.sum() == n - 1


def test_planner_discovers_about_pa_per_iteration():
    grid = builtin_maps()["paper20"]
    r = make_planner("csa", seed=2, n_nests=20, max_iter=60, pa=0.25).plan(grid)
    trials = r.info["iterations"] * (r.info["n_nests"] - 1)  # the best nest is never chosen
    mean, sd = 0.25 * trials, math.sqrt(trials * 0.25 * 0.75)
    assert abs(r.info["discovered"] - mean) < 4 * sd
    assert r.info["abandoned"] == r.info["discovered"]  # abandon="replace"


# ---------------------------------------------------------------- Algorithm 1 invariants
MAPS = {
    "paper20": builtin_maps()["paper20"],
    "rooms30": builtin_maps()["rooms30"],
    "blocks": random_blocks(20, 20, density=0.3, rng=np.random.default_rng(7)),
}


@pytest.mark.parametrize("name", list(MAPS))
@pytest.mark.parametrize(("method", "params"), [
    # the memetic variants at a third of their iterations: the invariants do not need more
    ("csa", {}), ("csa-memetic", {"max_iter": 20}),
    ("csa-memetic", {"seed_nest": False, "max_iter": 20}),
    ("csa", {"feedback": "none", "abandon": "greedy"})])
def test_best_fitness_monotone_and_path_valid(name, method, params):
    grid = MAPS[name]
    r = make_planner(method, seed=1, **params).plan(grid)
    hist = np.array(r.info["best_fitness"])
    assert len(hist) == r.info["iterations"] + 1
    assert np.all(np.diff(hist) <= 0)
    assert hist[-1] == pytest.approx(r.info["fitness"], abs=0)
    assert path_is_valid(r.waypoints, grid.boxes, grid.start, grid.goal)
    assert r.info["n_evals"] >= r.info["n_nests"] * (r.info["iterations"] + 1)
    if r.info["refine"]:  # csa-memetic: the best nest's path, refined off the centres
        assert r.length <= r.info["fitness"] + 1e-9
        assert r.length >= make_planner("optimal").plan(grid).info["exact_length"]
    else:
        assert r.length == pytest.approx(r.info["fitness"], abs=1e-9)  # the returned path
        assert r.length >= make_planner("grid-optimal").plan(grid).length - 1e-9


def test_dijkstra_nest_is_at_least_as_good_as_dijkstra():
    for grid in MAPS.values():
        r = make_planner("csa-memetic", seed=0, **SMALL).plan(grid)
        dij = make_planner("dijkstra").plan(grid).length
        assert r.info["init_fitness"] <= dij + 1e-9
        assert r.info["best_fitness"][0] <= r.info["init_fitness"]


def test_same_seed_same_path_different_seeds_differ():
    grid = MAPS["blocks"]
    params = {"max_iter": 30}
    a = make_planner("csa", seed=5, **params).plan(grid)
    b = make_planner("csa", seed=5, **params).plan(grid)
    assert np.array_equal(a.waypoints, b.waypoints)
    assert a.info["best_fitness"] == b.info["best_fitness"]
    runs = {tuple(make_planner("csa", seed=s, **params).plan(grid).info["best_fitness"])
            for s in range(4)}
    assert len(runs) > 1  # the seed is used


# the three Dijkstra-fitness searches, planned in two fresh processes at once (one start-up
# each, not one per planner) and here: bit for bit the same paths and evaluation counts
CROSS_PROCESS = [("csa", {"max_iter": 60}), ("csa-memetic", {"max_iter": 10}),
                 ("pso-dls", {"iterations": 40})]


def test_same_seed_bit_identical_across_processes():
    code = (
        "from agents import make_planner;from disinfect_env.maps import builtin_maps;"
        f"g=builtin_maps()['rooms30']\nfor m,p in {CROSS_PROCESS!r}:\n"
        " r=make_planner(m,seed=3,**p).plan(g);print(r.waypoints.tobytes().hex(),"
        "r.info['evaluations'])"
    )
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    out = []
    for p in procs:
        stdout, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        out.append(stdout)
    here, grid = "", builtin_maps()["rooms30"]
    for method, params in CROSS_PROCESS:
        r = make_planner(method, seed=3, **params).plan(grid)
        here += f"{r.waypoints.tobytes().hex()} {r.info['evaluations']}\n"
    assert out[0] == out[1] == here


# ---------------------------------------------------------------- local search and memetic
def brute_force_fitness(prob: Problem, idx: np.ndarray, grid: GridMap,
                        radius: float = math.inf) -> float:
    """Sec. 2.3 by the geometry module: shortest S -> T path over {S, wp.., T} (edges at
    most ``radius`` long: the radius graph)."""
    from scipy.sparse.csgraph import dijkstra

    pts = np.vstack([prob.start, prob.coords(idx), prob.goal])
    n = len(pts)
    i, j = np.triu_indices(n, 1)  # every pair once, all segments in one geometry call
    d = np.hypot(*(pts[j] - pts[i]).T)
    ok = (d <= radius) & segments_free(pts[i], pts[j], grid.boxes)
    w = np.zeros((n, n))
    w[i[ok], j[ok]] = w[j[ok], i[ok]] = d[ok]
    return float(dijkstra(w, directed=False, indices=0)[n - 1])


def test_fitness_equals_brute_force_local_search():
    rng = np.random.default_rng(4)
    grid = random_blocks(12, 12, density=0.3, rng=np.random.default_rng(4))
    prob = Problem(grid, grid.start, grid.goal, 0.0)
    nests = prob.comp_idx[rng.integers(len(prob.comp_idx), size=(40, 10))]
    fit = prob.evaluate(nests)
    truth = [brute_force_fitness(prob, nest, grid) for nest in nests]
    assert np.isfinite(fit).sum() >= 10 and np.isinf(fit).sum() >= 10
    assert len(np.unique(fit[np.isfinite(fit)])) >= 10
    assert np.allclose(fit, truth, rtol=1e-12, atol=0)  # inf == inf included
    assert np.array_equal(prob.evaluate(nests), fit)  # from the warm caches: the same


def test_fitness_with_the_hash_cache_equals_brute_force(monkeypatch):
    # the large-map cache (open addressing instead of bit planes), forced on a small map
    monkeypatch.setattr(csa_fitness, "_DENSE_MAX", 0)
    rng = np.random.default_rng(5)
    grid = random_blocks(14, 14, density=0.3, rng=np.random.default_rng(5))
    prob = Problem(grid, grid.start, grid.goal, 0.0)
    assert prob.sc.known.shape == (1, 1)
    nests = prob.comp_idx[rng.integers(len(prob.comp_idx), size=(40, 12))]
    truth = [brute_force_fitness(prob, nest, grid) for nest in nests]
    for _ in range(2):  # cold, then from the table
        assert np.allclose(prob.evaluate(nests), truth, rtol=1e-12, atol=0)


@pytest.mark.parametrize("cache", ["bits", "window", "hash"])
def test_radius_graph_fitness_equals_brute_force(monkeypatch, cache):
    # the large-map search (edges at most the graph radius long, lazy A*) under each
    # line-of-sight cache, forced on a small map, against scipy on the explicit graph
    if cache != "bits":
        monkeypatch.setattr(csa_fitness, "_DENSE_MAX", 0)
    if cache == "hash":
        monkeypatch.setattr(csa_fitness, "_WIN_MAX_BYTES", 0)
    rng = np.random.default_rng(6)
    grid = random_blocks(16, 16, density=0.3, rng=np.random.default_rng(6))
    prob = Problem(grid, grid.start, grid.goal, 0.0)
    prob.set_radius(4.5)
    assert (prob.sc.win > 0) == (cache == "window")
    nests = prob.comp_idx[rng.integers(len(prob.comp_idx), size=(40, 24))]
    truth = [brute_force_fitness(prob, nest, grid, radius=4.5) for nest in nests]
    full = [brute_force_fitness(prob, nest, grid) for nest in nests]
    assert np.isfinite(truth).sum() >= 10 and np.isinf(truth).sum() >= 5
    assert sum(t > f for t, f in zip(truth, full)) >= 5  # the radius matters on these nests
    for _ in range(2):  # cold, then from the caches
        assert np.allclose(prob.evaluate(nests), truth, rtol=1e-12, atol=0)
    length, slots = prob.path_nodes(nests[0])
    assert length == pytest.approx(truth[0], rel=1e-12) or (np.isinf(length)
                                                            and np.isinf(truth[0]))


@pytest.mark.parametrize("clearance", [0.0, 0.25, 0.5])
def test_quick_free_never_frees_a_blocked_segment(clearance):
    # the large-map shortcut of the segment test may only say "free" where the geometry
    # rule does; it must decide most free segments (else it would not be a shortcut)
    grid = random_blocks(40, 40, density=0.3, rng=np.random.default_rng(3))
    rng = np.random.default_rng(4)
    centres = grid.free_centers()
    a = np.vstack([centres[rng.integers(len(centres), size=3000)],
                   rng.uniform(0, 40, size=(1000, 2))])
    b = np.clip(a + rng.normal(0, 4, size=a.shape), 0.0, 40.0)
    b[::2] = centres[rng.integers(len(centres), size=len(b[::2]))]
    occ = np.ascontiguousarray(grid.occupancy, dtype=np.int8)
    safe = csa_kernels.safe_field(grid.occupancy)
    band = np.array([csa_kernels._quick_free(p[0], p[1], q[0], q[1], occ, clearance)
                     for p, q in zip(a, b)])
    field = np.array([csa_kernels._quick_free_safe(p[0], p[1], q[0], q[1], safe, clearance)
                      for p, q in zip(a, b)])
    both = np.array([csa_kernels._quick_free2(p[0], p[1], q[0], q[1], safe, occ, clearance)
                     for p, q in zip(a, b)])
    truth = segments_free(a, b, grid.boxes, clearance)
    assert 0.05 < truth.mean() < 0.9
    for quick in (band, field, both):
        assert not np.any(quick & ~truth)
    assert field.sum() > 0.05 * truth.sum()  # decides some (far from walls) on 1 m cells
    assert band.sum() > 0.5 * truth.sum() and both.sum() >= band.sum()


def test_graph_radius_rule():
    cfg = CSAConfig()
    assert cfg.graph_radius(400, 48) == math.inf  # D <= complete_max: the complete graph
    assert cfg.graph_radius(49000, 532) == pytest.approx(math.sqrt(24 * 49000 / (math.pi * 532)))
    assert CSAConfig(graph="complete").graph_radius(49000, 532) == math.inf
    assert CSAConfig(graph="radius").graph_radius(400, 48) == pytest.approx(
        math.sqrt(24 * 400 / (math.pi * 48)))
    assert CSAConfig(graph="radius", graph_neighbours=0.01).graph_radius(400, 48) == 1.5


def test_radius_graph_plan_is_valid_and_not_below_optimal():
    grid = random_blocks(30, 30, density=0.25, rng=np.random.default_rng(3))
    opt = make_planner("grid-optimal").plan(grid).length
    exact = make_planner("optimal").plan(grid).info["exact_length"]
    for method in ("csa", "csa-memetic"):
        r = make_planner(method, seed=0, complete_max=8, max_iter=20).plan(grid)
        info = r.info
        assert info["graph"] == "radius" and info["graph_radius"] > 1.5
        assert r.length >= (exact if info["refine"] else opt - 1e-9)
        # the best nest is returned re-scored on the complete graph: never longer
        assert r.length <= info["search_fitness"] + 1e-9
        assert path_is_valid(r.waypoints, grid.boxes, grid.start, grid.goal)
    small = make_planner("csa", seed=0, max_iter=5).plan(grid)
    assert small.info["graph"] == "complete" and small.info["graph_radius"] is None


def test_time_limit_stops_the_search_and_says_so():
    grid = GridMap.from_array(np.zeros((10, 10), dtype=int), start=(0.5, 0.5), goal=(9.5, 9.5))
    r = make_planner("csa", seed=0, max_iter=50, time_limit_s=1e-9).plan(grid)
    assert r.info["stop"] == "time_limit_s" and r.info["iterations"] == 0
    assert make_planner("csa", seed=0, max_iter=3).plan(grid).info["stop"] == "max_iter"
    r = make_planner("csa", seed=0, max_iter=10**6, max_evaluations=40).plan(grid)
    assert r.info["stop"] == "max_evaluations"


@pytest.mark.parametrize("clearance", [0.0, 0.3])
def test_on_demand_line_of_sight_equals_the_geometry_rule(clearance):
    # > _BRUTE_MAX boxes, so the tiled box index is used; random segments between points
    # anywhere (centres, cell corners, arbitrary) against disinfect_env.geometry
    grid = random_blocks(60, 60, density=0.3, rng=np.random.default_rng(1))
    assert len(grid.boxes) > csa_kernels._BRUTE_MAX
    prob = Problem(grid, grid.start, grid.goal, clearance)
    rng = np.random.default_rng(2)
    centres = grid.free_centers()
    a = np.vstack([centres[rng.integers(len(centres), size=1500)],
                   rng.integers(0, 61, size=(500, 2)).astype(float),
                   rng.uniform(0, 60, size=(1000, 2))])
    d = rng.uniform(0, 12, size=(len(a), 1)) * rng.normal(size=(len(a), 2))
    b = np.clip(a + d, 0.0, 60.0)
    b[::3] = centres[rng.integers(len(centres), size=len(b[::3]))]  # some long ones
    got = np.array([_seg_free(p[0], p[1], q[0], q[1], prob.sc) for p, q in zip(a, b)])
    truth = segments_free(a, b, grid.boxes, clearance)
    assert 0.1 < truth.mean() < 0.9
    assert np.array_equal(got, truth)


@pytest.mark.parametrize("radius", [math.inf, 4.0])
def test_memetic_candidate_scores_equal_full_evaluation(radius):
    # on the complete graph and on the radius graph (the memetic step ranks by the same graph
    # as the fitness)
    rng = np.random.default_rng(0)
    for k in range(10):
        grid = random_blocks(15, 15, 0.25, np.random.default_rng(k))
        prob = Problem(grid, grid.start, grid.goal, 0.0)
        prob.set_radius(radius)
        for _ in range(10):
            d = int(rng.integers(2, 30))
            idx = prob.comp_idx[rng.integers(len(prob.comp_idx), size=d)]
            slot = int(rng.integers(d))
            cands = prob.comp_idx[rng.integers(len(prob.comp_idx), size=30)]
            fast = _candidate_lengths(idx, slot, cands, prob.sc, radius)
            nests = np.repeat(idx[None], len(cands), 0)
            nests[:, slot] = cands
            full = prob.evaluate(nests)
            assert np.array_equal(np.isinf(fast), np.isinf(full))
            fin = np.isfinite(full)
            assert np.allclose(fast[fin], full[fin], rtol=1e-13)


def test_memetic_never_worsens_and_reaches_optimum_on_open_map():
    # on an obstacle-free map any nest containing a usable waypoint collapses to the
    # straight line, and on a single-block map the memetic step finds the exact optimum
    occ = np.zeros((7, 7), dtype=int)
    occ[2:5, 2:5] = 1
    grid = GridMap.from_array(occ, start=(0.5, 3.5), goal=(6.5, 3.5))
    prob = Problem(grid, grid.start, grid.goal, 0.0)
    idx = np.array([prob.cell_index[6, 0], prob.cell_index[6, 6]])  # (0.5,6.5) (6.5,6.5)
    before = prob.evaluate(idx[None])[0]
    length, evals, moves = _memetic(idx, prob.sc, 3, 100, True, 10**9, math.inf)
    assert length < before and moves >= 1 and evals > moves
    assert length == pytest.approx(4 + 2 * math.sqrt(5), abs=1e-12)
    assert prob.evaluate(idx[None])[0] == length  # the nest was changed in place


@pytest.mark.parametrize("method", ["csa", "csa-memetic"])
def test_csa_with_clearance_is_valid(method):
    grid = builtin_maps()["paper20"]
    r = make_planner(method, seed=0, clearance=0.3, **SMALL).plan(grid)
    assert path_is_valid(r.waypoints, grid.boxes, grid.start, grid.goal, 0.3)
    opt = make_planner("grid-optimal", clearance=0.3).plan(grid).length
    exact = make_planner("optimal", clearance=0.3).plan(grid).info["exact_length"]
    assert r.length >= (exact if r.info["refine"] else opt - 1e-9)


def test_refinement_reaches_the_continuous_optimum_on_generated_maps():
    # the target (within 0.5 % of the exact length on the median task), on maps the
    # refinement was not tuned on (bench/continuous_gap.py measures it on 20 more)
    from disinfect_env.maps.generators import rooms

    gaps, raw = [], []
    for k in range(5):
        grid = (rooms if k % 2 else random_blocks)(24, 24, rng=np.random.default_rng(400 + k))
        exact = make_planner("optimal", clearance=0.4).plan(grid).info["exact_length"]
        on = make_planner("csa-memetic", seed=0, clearance=0.4).plan(grid)
        off = make_planner("csa-memetic", seed=0, clearance=0.4, refine=False).plan(grid)
        assert path_is_valid(on.waypoints, grid.boxes, grid.start, grid.goal, 0.4)
        assert exact <= on.length <= off.length + 1e-9
        gaps.append(on.length / exact - 1)
        raw.append(off.length / exact - 1)
    assert np.median(gaps) < 0.005 < np.median(raw)


def test_csa_memetic_reaches_optimum_on_builtins():
    # the quality target of the benchmark, on the two built-in maps, default parameters
    for grid in (builtin_maps()[k] for k in ("paper20", "rooms30")):
        opt = make_planner("grid-optimal").plan(grid).length
        gaps = [make_planner("csa-memetic", seed=s).plan(grid).length / opt - 1
                for s in range(3)]
        assert np.median(gaps) <= 0.005


# ---------------------------------------------------------------- the two registered planners
def test_registered_csa_has_no_memetic_step_and_no_seeded_nest():
    grid = MAPS["blocks"]
    p = make_planner("csa", seed=0)
    assert p.params()["memetic"] is False and p.params()["seed_nest"] is False
    r = p.plan(grid)
    assert r.info["memetic"] is False and r.info["seed_nest"] is False
    assert r.info["memetic_evals"] == 0 and r.info["memetic_moves"] == 0
    assert r.info["init_fitness"] is None
    m = make_planner("csa-memetic", seed=0)
    assert m.params()["memetic"] is True and m.params()["seed_nest"] is True
    rm = m.plan(grid)
    assert rm.info["memetic_evals"] > 0 and rm.info["init_fitness"] is not None


def test_random_nests_differ_from_the_seeded_run():
    # same seed, same parameters, only the Dijkstra-seeded nest differs: the runs differ, and
    # the seeded one starts at the seeded nest's fitness (at most dijkstra's length)
    for name in ("paper20", "rooms30"):
        grid = MAPS[name]
        plain = make_planner("csa", seed=4).plan(grid)
        seeded = make_planner("csa", seed=4, seed_nest=True).plan(grid)
        assert plain.info["best_fitness"] != seeded.info["best_fitness"]
        assert seeded.info["best_fitness"][0] <= seeded.info["init_fitness"]
        dij = make_planner("dijkstra").plan(grid).length
        assert seeded.info["best_fitness"][0] <= dij + 1e-9
        assert plain.info["best_fitness"][0] > seeded.info["best_fitness"][0]


@pytest.mark.parametrize("name", ["paper20", "blocks"])
def test_evaluations_are_counted_exactly(name):
    # no memetic step: N initial nests, N Levy eggs per iteration, plus the discovered nests
    r = make_planner("csa", seed=2, n_nests=12, max_iter=25).plan(MAPS[name])
    i = r.info
    assert isinstance(i["evaluations"], int)
    assert i["evaluations"] == 12 * (i["iterations"] + 1) + i["discovered"]
    # the memetic variant adds its candidate scorings, counted apart too
    m = make_planner("csa-memetic", seed=2, n_nests=12, max_iter=10,
                     max_evaluations=None).plan(MAPS[name]).info
    assert m["evaluations"] == 12 * (m["iterations"] + 1) + m["discovered"] + m["memetic_evals"]


@pytest.mark.parametrize("budget", [12, 13, 100, 777, 2000])
def test_budget_is_respected(budget):
    grid = MAPS["rooms30"]
    r = make_planner("csa", seed=0, n_nests=12, max_iter=10**6, max_evaluations=budget)
    info = r.plan(grid).info
    assert info["evaluations"] == budget  # csa cuts its last batch to fit: exactly the budget
    m = make_planner("csa-memetic", seed=0, n_nests=12, max_iter=10**6,
                     max_evaluations=max(budget, 12)).plan(grid).info
    assert m["evaluations"] <= budget
    assert m["evaluations"] >= budget - (7 * 7 - 1) - 1  # at most one slot's candidates short


def test_budget_below_the_population_is_an_error():
    with pytest.raises(ValueError, match="max_evaluations"):
        make_planner("csa", n_nests=10, max_evaluations=9)


def test_waypoints_grow_with_the_map():
    cfg = CSAConfig(n_waypoints=32)
    assert cfg.waypoints_for(400) == 32 and cfg.waypoints_for(100) == 32
    assert cfg.waypoints_for(1600) == 64 and cfg.waypoints_for(6400) == 128
    assert CSAConfig(n_waypoints=32, waypoint_growth=0.0).waypoints_for(10**5) == 32
    big = random_blocks(60, 60, density=0.1, rng=np.random.default_rng(0))
    r = make_planner("csa", seed=0, max_iter=3).plan(big)
    free = int((big.components() == big.components()[big.cell_of(big.start)]).sum())
    assert r.info["n_waypoints"] == CSAConfig().waypoints_for(free) > CSAConfig().n_waypoints


def test_start_equal_goal():
    grid = builtin_maps()["paper20"]
    r = make_planner("csa", seed=0, **SMALL).plan(grid, (0.5, 0.5), (0.5, 0.5))
    assert r.length == 0.0


@pytest.mark.parametrize("method", ["csa", "csa-memetic"])
def test_unreachable_raises(method):
    occ = np.zeros((5, 5), dtype=int)
    occ[2, :] = 1
    grid = GridMap.from_array(occ)
    with pytest.raises(NoPathError):
        make_planner(method, seed=0).plan(grid, (0.5, 0.5), (4.5, 4.5))


# ---------------------------------------------------------------- config validation
@pytest.mark.parametrize("bad", [
    {"n_nests": 1}, {"n_waypoints": 0}, {"max_iter": 0}, {"pa": 1.5}, {"pa": -0.1},
    {"alpha0": -1.0}, {"alpha0": float("nan")}, {"mu": 2.0}, {"mu": 0.0}, {"memetic": 1},
    {"feedback": "x"}, {"abandon": "x"}, {"memetic_scope": "x"}, {"memetic_radius": 0},
    {"memetic_insert": 1}, {"patience": 0}, {"n_nests": 2.5}, {"seed_nest": "yes"},
    {"max_evaluations": 2.0}, {"waypoint_growth": 1.5}, {"graph": "sparse"},
    {"complete_max": 0}, {"graph_neighbours": 0}, {"graph_neighbours": float("inf")},
    {"time_limit_s": 0}, {"time_limit_s": True},
])
def test_config_rejects_bad_values(bad):
    with pytest.raises(ValueError):
        CSAConfig(**bad)
    for method in ("csa", "csa-memetic"):
        with pytest.raises(ValueError):
            make_planner(method, **bad)


def test_unknown_parameter_is_type_error_and_params_round_trip():
    with pytest.raises(TypeError, match="n_birds"):
        make_planner("csa", n_birds=3)
    p = make_planner("csa", seed=4, n_nests=7, clearance=0.1)
    params = p.params()
    assert params["n_nests"] == 7 and params["seed"] == 4 and params["clearance"] == 0.1
    assert set(params) >= set(vars(CSAConfig()))
