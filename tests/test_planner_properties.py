"""Property test of the grid planners, csa and csa-memetic over 240 random block maps.

Ground truth: ``GridMap.is_reachable`` (4-connected free components) says whether any valid
path exists at clearance 0, and the exact optimum is checked against a brute-force
visibility graph (disinfect_env.geometry + scipy) on every fourth map. Start and goal are
drawn independently of the obstacles (kept free by ``random_blocks``), as cell centres or
arbitrary points inside cells, so some queries are unreachable.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra as csgraph_dijkstra

from agents import NoPathError, make_planner
from disinfect_env.geometry import path_is_valid, points_distance, segments_free
from disinfect_env.maps import GridMap, random_blocks

N_MAPS = 240
# refine=False: its centre path (the refined one may beat grid-optimal; tests/test_optimal.py)
CSA_SMALL = {"n_nests": 6, "max_iter": 6, "n_waypoints": 12, "memetic_radius": 1,
             "refine": False}
PLAIN_SMALL = {"n_nests": 6, "max_iter": 10, "n_waypoints": 16}
METHODS = ("grid-optimal", "dijkstra", "astar", "theta*", "csa", "csa-memetic")
# must find a path exactly on the reachable queries (csa from random nests need not: it may
# fail honestly, but never returns a path on an unreachable query nor beats the optimum)
COMPLETE = ("grid-optimal", "csa-memetic", "dijkstra", "astar", "theta*")


def random_point(rng: np.random.Generator, h: int, w: int) -> tuple[float, float]:
    r, c = int(rng.integers(h)), int(rng.integers(w))
    if rng.random() < 0.5:
        return (c + 0.5, r + 0.5)
    return (c + float(rng.uniform(0.05, 0.95)), r + float(rng.uniform(0.05, 0.95)))


def make_case(k: int) -> GridMap:
    rng = np.random.default_rng(10_000 + k)
    h, w = (int(v) for v in rng.integers(8, 16, size=2))
    density = float(rng.uniform(0.1, 0.45))
    start = random_point(rng, h, w)
    goal = random_point(rng, h, w)
    return random_blocks(h, w, density=density, rng=rng, start=start, goal=goal)


def brute_force(grid: GridMap, clearance: float = 0.0) -> float:
    if grid.start == grid.goal:  # a dense csgraph reads a zero weight as "no edge"
        return 0.0
    nodes = np.vstack([np.array([grid.start, grid.goal], dtype=float), grid.free_centers()])
    i, j = np.triu_indices(len(nodes), 1)
    free = segments_free(nodes[i], nodes[j], grid.boxes, clearance)
    w = np.zeros((len(nodes), len(nodes)))
    w[i[free], j[free]] = np.hypot(*(nodes[j[free]] - nodes[i[free]]).T)
    return float(csgraph_dijkstra(w, directed=False, indices=0)[1])


def plan_all(grid: GridMap, clearance: float = 0.0) -> dict[str, float | None]:
    out: dict[str, float | None] = {}
    for m in METHODS:
        params = {"csa": PLAIN_SMALL, "csa-memetic": CSA_SMALL}.get(m, {})
        try:
            r = make_planner(m, seed=0, clearance=clearance, **params).plan(grid)
        except NoPathError:
            out[m] = None
            continue
        assert path_is_valid(r.waypoints, grid.boxes, grid.start, grid.goal, clearance), m
        assert tuple(r.waypoints[0]) == grid.start and tuple(r.waypoints[-1]) == grid.goal
        out[m] = r.length
    return out


def test_random_maps_clearance_zero():
    reachable_count = 0
    csa_found = 0
    for k in range(N_MAPS):
        grid = make_case(k)
        reachable = grid.is_reachable()
        reachable_count += reachable
        got = plan_all(grid)
        for m in COMPLETE:
            assert (got[m] is not None) == reachable, (k, m)
        if not reachable:
            assert got["csa"] is None, k
            continue
        csa_found += got["csa"] is not None
        opt = got["grid-optimal"]
        for m in ("csa", "csa-memetic", "dijkstra", "astar", "theta*"):
            if m == "csa" and got[m] is None:
                continue
            assert got[m] >= opt - 1e-9, (k, m)
        assert got["astar"] == pytest.approx(got["dijkstra"], abs=1e-9), k
        if k % 4 == 0:
            assert opt == pytest.approx(brute_force(grid), rel=1e-12), k
    # the generator gives both kinds of queries
    assert 0.2 * N_MAPS < reachable_count < 0.95 * N_MAPS
    assert csa_found >= 0.8 * reachable_count  # plain csa fails rarely even at this budget


def test_random_maps_with_clearance():
    # no ground truth from components here: the brute-force graph decides existence
    clearance = 0.35
    done = 0
    for k in range(60):
        grid = make_case(k)
        pts = np.array([grid.start, grid.goal])
        if (points_distance(pts, grid.boxes) <= clearance).any():
            continue
        truth = brute_force(grid, clearance)
        got = plan_all(grid, clearance)
        assert (got["grid-optimal"] is not None) == np.isfinite(truth), k
        if got["grid-optimal"] is None:
            assert all(v is None for v in got.values()), k  # nobody beats "impossible"
            continue
        assert got["grid-optimal"] == pytest.approx(truth, rel=1e-12), k
        for m in ("csa", "csa-memetic", "dijkstra", "astar", "theta*"):
            assert got[m] is None or got[m] >= got["grid-optimal"] - 1e-9, (k, m)
        if got["dijkstra"] is not None:
            assert got["csa-memetic"] is not None, k  # the Dijkstra nest is feasible
            assert got["astar"] == pytest.approx(got["dijkstra"], abs=1e-9), k
        done += 1
    assert done >= 10


def test_a_goal_the_clearance_cuts_off_is_a_nopatherror_at_once_for_every_planner(monkeypatch):
    """A door 1 cell wide and a clearance of 1.2 cells: no planner runs its search (the
    proof is BasePlanner's clearance-component check), each raises NoPathError naming it."""
    from agents import NoPathError, make_planner, planner_names
    from agents.base import BasePlanner, provably_unreachable

    occ = np.zeros((12, 25), dtype=np.int8)
    occ[:, 12] = 1
    occ[6, 12] = 0
    grid = GridMap.from_array(occ, start=(2.5, 6.5), goal=(22.5, 6.5))
    assert grid.is_reachable(grid.start, grid.goal)  # at clearance 0 there is a path
    assert provably_unreachable(grid, grid.start, grid.goal, 1.2)

    def searched(*a, **k):
        raise AssertionError("the search ran")

    monkeypatch.setattr(BasePlanner, "_plan_checked", searched)
    for name in planner_names():
        planner = make_planner(name, seed=0, clearance=1.2)
        with pytest.raises(NoPathError, match=rf"^{re.escape(name)}: the goal is not reachable"):
            planner.plan(grid)
