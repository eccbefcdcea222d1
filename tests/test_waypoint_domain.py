"""Where the waypoints of ``csa``, ``random-search`` and ``pso-dls`` live on building maps (the
"medial" domain of agents.planners.csa.fitness.Problem), and the bounded fitness that lets a
greedy search stop a nest's local search early; against the geometry rule and brute force."""

from __future__ import annotations

import numpy as np
import pytest

from agents import make_planner
from agents.planners.csa import Problem
from agents.planners.csa.fitness import medial_cells
from disinfect_env.geometry import path_is_valid, segments_free
from disinfect_env.maps import GridMap, floor_plan, random_blocks


def test_medial_cells_of_a_corridor_are_its_centre_line():
    # a corridor of 7 free rows between two walls: the centre row, and only it
    occ = np.ones((9, 30), dtype=np.int8)
    occ[1:8, :] = 0
    med = medial_cells(GridMap(occ, (1.5, 4.5), (28.5, 4.5)), 2.0)
    rows = np.nonzero(med[:, 5:25].any(axis=1))[0]
    assert rows.tolist() == [4]
    assert med[4, 5:25].all()


def test_medial_cells_run_through_a_door():
    # two rooms split by a wall at row 10 with a 5-cell door at columns 8-12: the medial
    # axis crosses the wall row at the door's middle column
    occ = np.zeros((21, 21), dtype=np.int8)
    occ[10, :] = 1
    occ[10, 8:13] = 0
    med = medial_cells(GridMap(occ, (10.5, 4.5), (10.5, 16.5)), 2.0)
    assert med[10].nonzero()[0].tolist() == [10]
    assert med[7:14, 10].all()  # a straight line through it: both sides see each other


def test_medial_domain_centres_are_clear_of_the_walls():
    grid = floor_plan(12.0, 12.0, cell_size=0.1, rng=np.random.default_rng(2))
    clearance = 0.4 / grid.cell_size
    prob = Problem(grid, grid.start, grid.goal, clearance, "medial")
    assert prob.domain == "medial"
    pts = prob.coords(prob.sample_idx)
    assert 0 < len(pts) < prob.component_cells // 3
    assert segments_free(pts, pts, grid.boxes, clearance).all()
    # snapping lands in the domain, from anywhere
    rng = np.random.default_rng(0)
    snapped = prob.snap(rng.random((500, 2)) * [grid.width, grid.height])
    assert np.isin(snapped, prob.sample_idx).all()


def test_auto_domain_is_free_below_a_cell_of_clearance():
    grid = random_blocks(20, 20, density=0.2, rng=np.random.default_rng(1))
    prob = Problem(grid, grid.start, grid.goal, 0.4, "auto")
    assert prob.domain == "free"
    assert np.array_equal(prob.sample_idx, prob.comp_idx)
    fine = floor_plan(12.0, 12.0, cell_size=0.1, rng=np.random.default_rng(2))
    assert Problem(fine, fine.start, fine.goal, 4.0, "auto").domain == "medial"
    with pytest.raises(ValueError, match="waypoint_domain"):
        Problem(grid, grid.start, grid.goal, 0.4, "skeleton")


@pytest.mark.parametrize("radius", [np.inf, 4.5])
def test_bounded_fitness_is_exact_below_the_bound_and_inf_above(radius):
    rng = np.random.default_rng(3)
    grid = random_blocks(16, 16, density=0.3, rng=np.random.default_rng(6))
    prob = Problem(grid, grid.start, grid.goal, 0.0)
    prob.set_radius(radius)
    nests = prob.comp_idx[rng.integers(len(prob.comp_idx), size=(60, 20))]
    exact = prob.evaluate(nests)
    finite = exact[np.isfinite(exact)]
    assert len(finite) >= 10
    bounds = np.quantile(finite, 0.5) + np.zeros(len(nests))
    bounds[::7] = exact[::7]  # equal to the bound: not below it
    got = prob.evaluate(nests, bounds)
    below = exact < bounds
    assert below.sum() >= 5 and (~below & np.isfinite(exact)).sum() >= 5
    assert np.array_equal(got[below], exact[below])
    assert np.isinf(got[~below]).all()
    assert np.array_equal(prob.evaluate(nests, np.inf), exact)


@pytest.fixture(scope="module")
def office() -> GridMap:
    return floor_plan(16.0, 16.0, cell_size=0.1, rng=np.random.default_rng(4))


@pytest.mark.parametrize("name", ["csa", "random-search", "pso-dls"])
def test_random_waypoint_planners_cross_doors_on_a_building(office, name):
    # 0.4 m clearance through 0.8-1.0 m doors: 0-0.2 m of play for the centre, which random
    # free cells never line up with; the medial domain does (docs/benchmarks.md, Buildings)
    clearance = 0.4 / office.cell_size
    ref = make_planner("optimal", clearance=clearance).plan(office)
    res = make_planner(name, seed=0, clearance=clearance).plan(office)
    assert path_is_valid(res.waypoints, office.boxes, office.start, office.goal,
                         clearance=clearance)
    assert ref.info["exact_length"] - 1e-9 <= res.length <= 1.25 * ref.length


def test_auto_domain_per_planner_and_the_seeded_nest_stays_on_free_centres(office):
    clearance = 0.4 / office.cell_size
    got = {name: make_planner(name, seed=0, clearance=clearance, max_iter=3).plan(
        office).info["waypoint_domain"] for name in ("csa", "csa-seeded", "random-search")}
    assert got == {"csa": "medial", "csa-seeded": "free", "random-search": "medial"}
    small = random_blocks(20, 20, density=0.2, rng=np.random.default_rng(1))
    assert make_planner("csa", seed=0, clearance=0.4, max_iter=3).plan(
        small).info["waypoint_domain"] == "free"
    with pytest.raises(ValueError, match="seed_nest"):
        make_planner("csa-seeded", waypoint_domain="medial")


def test_pso_dls_keeps_one_kind_of_graph_per_plan():
    import math

    from agents.planners.csa import CSAConfig
    from agents.planners.pso import _dls_radius

    # a small map: restarts may grow D past complete_max, the graph stays complete
    assert _dls_radius(48, 1279, 194, 86) == math.inf
    # a building: csa's radius rule from the first run on, R following D
    r0 = _dls_radius(48, 144987, 914, 914)
    assert r0 == pytest.approx(CSAConfig().graph_radius(144987, 914))
    assert _dls_radius(48, 144987, 1371, 914) < r0


def test_radius_graph_path_of_a_long_corridor_is_found():
    # few nodes along a long corridor: the path is longer than the search's heap sizing
    # (a regression: that count once stood in for the fitness bound)
    occ = np.ones((5, 200), dtype=np.int8)
    occ[1:4, :] = 0
    grid = GridMap(occ, (0.5, 2.5), (199.5, 2.5))
    prob = Problem(grid, grid.start, grid.goal, 0.0)
    prob.set_radius(10.0)
    idx = prob.cell_index[2, np.arange(7, 196, 7)]
    fit = prob.evaluate(idx[None])[0]
    assert fit == pytest.approx(199.0, rel=1e-12)
    length, slots = prob.path_nodes(idx)
    assert length == fit and len(slots) >= 19
    assert prob.path_points(idx, fit)[0] == pytest.approx(199.0, rel=1e-12)
