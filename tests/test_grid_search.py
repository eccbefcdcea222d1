"""Grid planners and the visibility cache (agents/planners/grid_search.py, grid_optimal.py,
visibility.py) against ground truth:
the geometry module's own segment test, hand-computed optima and a brute-force
visibility graph built with disinfect_env.geometry and scipy's Dijkstra."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra as csgraph_dijkstra

from agents import NoPathError, make_planner
from agents.planners.visibility import (
    VisibilityCache,
    clear_visibility_cache,
    get_visibility,
    segment_distances_fast,
    segments_free_fast,
)
from disinfect_env.geometry import (
    path_is_valid,
    points_distance,
    segment_distances,
    segments_free,
)
from disinfect_env.maps import GridMap, builtin_maps, random_blocks

GRID_PLANNERS = ("dijkstra", "astar", "theta*", "grid-optimal")


def brute_force_optimum(grid: GridMap, start, goal, clearance: float = 0.0) -> float:
    """Shortest path over free centres + start + goal, edges tested by the geometry module."""
    if tuple(start) == tuple(goal):  # a dense csgraph reads a zero weight as "no edge"
        return 0.0
    nodes = np.vstack([np.array([start, goal], dtype=float), grid.free_centers()])
    n = len(nodes)
    i, j = np.triu_indices(n, 1)
    free = segments_free(nodes[i], nodes[j], grid.boxes, clearance)
    w = np.zeros((n, n))
    d = np.hypot(*(nodes[j[free]] - nodes[i[free]]).T)
    w[i[free], j[free]] = d
    w[j[free], i[free]] = d
    dist = csgraph_dijkstra(w, directed=False, indices=0)
    return float(dist[1])


def cell_segments(rng: np.random.Generator, grid: GridMap, n: int) -> tuple[np.ndarray, ...]:
    """Random segments between cell centres, cell corners and arbitrary points."""
    h, w = grid.shape
    kinds = rng.integers(0, 3, size=(n, 2))
    pts = []
    for k in range(2):
        base = rng.integers(0, [w, h], size=(n, 2)).astype(float)
        p = np.where(kinds[:, k:k + 1] == 0, base + 0.5,
                     np.where(kinds[:, k:k + 1] == 1, base, rng.uniform(0, [w, h], size=(n, 2))))
        pts.append(p)
    return pts[0], pts[1]


# ---------------------------------------------------------------- the kernel = geometry
@pytest.mark.parametrize("name", ["paper20", "rooms30"])
def test_kernel_distances_bitwise_equal_to_geometry(name):
    grid = builtin_maps()[name]
    rng = np.random.default_rng(1)
    p0, p1 = cell_segments(rng, grid, 4000)
    a = segment_distances(p0, p1, grid.boxes)
    b = segment_distances_fast(p0, p1, grid.boxes)
    assert np.array_equal(a, b)
    assert (a == 0).sum() > 100 and (a > 0).sum() > 100  # both kinds occur


@pytest.mark.parametrize("clearance", [0.0, 0.25, 0.5, math.sqrt(0.5), 1.0])
def test_kernel_free_with_culling_equals_geometry(clearance):
    grid = builtin_maps()["paper20"]
    rng = np.random.default_rng(2)
    p0, p1 = cell_segments(rng, grid, 4000)
    expect = segments_free(p0, p1, grid.boxes, clearance)
    got = segments_free_fast(p0, p1, grid.boxes, clearance)
    assert np.array_equal(expect, got)
    assert expect.any() and not expect.all()


def test_kernel_exact_boundary_cases():
    # touching an obstacle edge or corner is a collision at clearance 0; 0.5 from a wall is
    # free below clearance 0.5 and blocked at 0.5
    grid = GridMap.from_array([[0, 0, 0], [0, 1, 0], [0, 0, 0]])
    cases = [
        ((0.5, 0.5), (2.5, 2.5), 0.0, False),   # through the obstacle
        ((0.0 + 0.5, 1.0), (2.5, 1.0), 0.0, False),  # along its bottom edge
        ((0.5, 1.5), (1.5, 2.5), 0.0, False),   # through its corner (1, 2)
        ((0.5, 0.5), (2.5, 0.5), 0.49, True),   # 0.5 from the obstacle and the border
        ((0.5, 0.5), (2.5, 0.5), 0.5, False),
    ]
    for a, b, clr, free in cases:
        assert segments_free(np.array([a]), np.array([b]), grid.boxes, clr)[0] == free
        assert segments_free_fast(np.array([a]), np.array([b]), grid.boxes, clr)[0] == free


@pytest.mark.parametrize("clearance", [0.0, 0.4])
def test_visibility_matrix_equals_geometry_all_pairs(clearance):
    grid = random_blocks(9, 11, density=0.3, rng=np.random.default_rng(5))
    vis = VisibilityCache(grid, clearance)
    c = vis.centers
    i, j = np.triu_indices(len(c), 1)
    expect = segments_free(c[i], c[j], grid.boxes, clearance)
    assert np.array_equal(vis.los[i, j], expect)
    assert np.array_equal(vis.los[j, i], expect)
    assert np.array_equal(np.diag(vis.los),
                          segments_free(c, c, grid.boxes, clearance))
    s, g = (0.3, 0.2), (10.7, 8.6)
    grid = grid.replace(occupancy=_free_at(grid.occupancy, [s, g]))
    vis = VisibilityCache(grid, clearance)
    los_s, los_t, st = vis.query(s, g)
    cs = vis.centers
    assert np.array_equal(los_s, segments_free(np.repeat([s], len(cs), 0), cs, grid.boxes,
                                               clearance))
    assert np.array_equal(los_t, segments_free(cs, np.repeat([g], len(cs), 0), grid.boxes,
                                               clearance))
    assert st == segments_free(np.array([s]), np.array([g]), grid.boxes, clearance)[0]


def _free_at(occ: np.ndarray, points) -> np.ndarray:
    occ = occ.copy()
    for x, y in points:
        occ[int(y), int(x)] = 0
    return occ


def test_visibility_cache_keyed_by_occupancy_and_clearance():
    clear_visibility_cache()
    grid = builtin_maps()["paper20"]
    a = get_visibility(grid, 0.0)
    moved = grid.replace(start=(2.5, 0.5), goal=(18.5, 18.5))
    assert get_visibility(moved, 0.0) is a  # start/goal do not matter
    b = get_visibility(grid, 0.3)
    assert b is not a and b.los.sum() < a.los.sum()
    for k in range(10):
        get_visibility(random_blocks(6, 6, 0.2, np.random.default_rng(k)), 0.0)
    assert get_visibility(grid, 0.0) is not a  # evicted (LRU of 8), rebuilt equal
    assert np.array_equal(get_visibility(grid, 0.0).los, a.los)


# ---------------------------------------------------------------- grid-optimal: hand-computed
def test_optimal_empty_map_is_the_straight_line():
    grid = GridMap.from_array(np.zeros((10, 10), dtype=int))
    for s, g in [((0.5, 0.5), (9.5, 6.5)), ((0.3, 0.7), (8.2, 9.1))]:
        r = make_planner("grid-optimal").plan(grid, s, g)
        assert r.length == pytest.approx(math.dist(s, g), abs=1e-12)
        assert np.array_equal(r.waypoints, np.array([s, g]))
        assert r.turns == 0


def test_optimal_wall_with_gap():
    # 7 x 5 map, wall at column 3 except the gap cell (row 2, col 3). From (0.5, 0.5) to
    # (6.5, 0.5) the path must cross the gap cell; the segment (0.5, 0.5) -> (3.5, 2.5) clears
    # the wall corner (3, 2) by |2.5*2 - 1.5*3| / sqrt(13) = 0.139, so the optimum bends once
    # at the gap centre: 2 * sqrt(3^2 + 2^2).
    occ = np.zeros((5, 7), dtype=int)
    occ[:, 3] = 1
    occ[2, 3] = 0
    grid = GridMap.from_array(occ)
    r = make_planner("grid-optimal").plan(grid, (0.5, 0.5), (6.5, 0.5))
    assert r.length == pytest.approx(2 * math.sqrt(13), abs=1e-12)
    assert np.allclose(r.waypoints, [(0.5, 0.5), (3.5, 2.5), (6.5, 0.5)])
    assert r.length == pytest.approx(brute_force_optimum(grid, (0.5, 0.5), (6.5, 0.5)))


def test_optimal_bends_at_centres_next_to_obstacle_corners():
    # 7 x 7 map, a 3 x 3 block x in [2, 5], y in [2, 5]; from (0.5, 3.5) to (6.5, 3.5). Going
    # round it, the first centre that sees past the corner (2, 5) without touching it is
    # (1.5, 5.5) ((2.5, 5.5) would graze the corner); likewise (5.5, 5.5) on the far side:
    # 2 * sqrt(1 + 4) + 4 (the route below is as long).
    occ = np.zeros((7, 7), dtype=int)
    occ[2:5, 2:5] = 1
    grid = GridMap.from_array(occ)
    r = make_planner("grid-optimal").plan(grid, (0.5, 3.5), (6.5, 3.5))
    assert r.length == pytest.approx(4 + 2 * math.sqrt(5), abs=1e-12)
    assert len(r.waypoints) == 4 and r.turns == 2
    mid = r.waypoints[1:3]
    assert np.allclose(np.sort(mid[:, 0]), [1.5, 5.5])
    assert np.allclose(mid[:, 1], mid[0, 1]) and mid[0, 1] in (1.5, 5.5)


def test_disconnected_map_raises_no_path_for_every_planner():
    occ = np.zeros((6, 6), dtype=int)
    occ[:, 3] = 1
    grid = GridMap.from_array(occ)
    for m in (*GRID_PLANNERS, "csa"):
        with pytest.raises(NoPathError):
            make_planner(m, seed=0).plan(grid, (0.5, 0.5), (5.5, 5.5))


def test_diagonal_touching_obstacles_disconnect():
    # two obstacle cells meeting at a corner: the corner point is not free space
    grid = GridMap.from_array([[0, 1], [1, 0]])
    for m in GRID_PLANNERS:
        with pytest.raises(NoPathError):
            make_planner(m).plan(grid, (0.5, 0.5), (1.5, 1.5))


def corridor_map() -> GridMap:
    """Two 4 x 5 rooms joined by a 1-cell corridor (row 2, columns 4..6)."""
    occ = np.zeros((5, 11), dtype=int)
    occ[:, 4:7] = 1
    occ[2, 4:7] = 0
    return GridMap.from_array(occ)


@pytest.mark.parametrize("method", [*GRID_PLANNERS, "csa"])
def test_clearance_closes_one_cell_corridor(method):
    grid = corridor_map()
    s, g = (1.5, 2.5), (9.5, 2.5)
    r = make_planner(method, seed=0, clearance=0.49).plan(grid, s, g)
    assert r.length == pytest.approx(8.0, abs=1e-12)
    assert path_is_valid(r.waypoints, grid.boxes, s, g, 0.49)
    with pytest.raises(NoPathError):
        make_planner(method, seed=0, clearance=0.5).plan(grid, s, g)


@pytest.mark.parametrize("clearance", [0.0, 0.3, 0.6])
def test_optimal_matches_brute_force(clearance):
    rng = np.random.default_rng(11)
    found = unreachable = 0
    for k in range(16):
        h, w = rng.integers(6, 12, size=2)
        grid = random_blocks(int(h), int(w), density=0.25, rng=np.random.default_rng(100 + k))
        c = grid.free_centers()
        ok = c[points_distance(c, grid.boxes) > clearance]
        if len(ok) < 2:
            continue
        a, b = rng.choice(len(ok), size=2, replace=False)
        s = (float(ok[a, 0]), float(ok[a, 1]))
        g = (float(ok[b, 0]) + rng.uniform(-0.05, 0.05), float(ok[b, 1]))
        if points_distance(np.array([g]), grid.boxes)[0] <= clearance:
            g = (float(ok[b, 0]), float(ok[b, 1]))
        truth = brute_force_optimum(grid, s, g, clearance)
        if np.isinf(truth):
            with pytest.raises(NoPathError):
                make_planner("grid-optimal", clearance=clearance).plan(grid, s, g)
            unreachable += 1
            continue
        r = make_planner("grid-optimal", clearance=clearance).plan(grid, s, g)
        assert r.length == pytest.approx(truth, rel=1e-12)
        assert path_is_valid(r.waypoints, grid.boxes, s, g, clearance)
        found += 1
    assert found >= 5
    if clearance == 0.6:
        assert unreachable >= 1  # a clearance above 0.5 closes many gaps


# ---------------------------------------------------------------- dijkstra, astar, theta*
def test_dijkstra_empty_map_octile_length_and_turning_points_only():
    grid = GridMap.from_array(np.zeros((6, 8), dtype=int))
    s, g = (0.5, 0.5), (6.5, 2.5)
    for m in ("dijkstra", "astar"):
        r = make_planner(m).plan(grid, s, g)
        assert r.length == pytest.approx(4 + 2 * math.sqrt(2), abs=1e-12)
        assert len(r.waypoints) == 3 and r.turns == 1  # collinear centres dropped
    r = make_planner("dijkstra").plan(grid, s, (6.5, 0.5))
    assert np.array_equal(r.waypoints, [s, (6.5, 0.5)])


def test_dijkstra_no_corner_cutting():
    # cell (row 1, col 0) blocked: the diagonal (0.5, 0.5) -> (1.5, 1.5) would touch its corner
    grid = GridMap.from_array([[0, 0], [1, 0]])
    for m in ("dijkstra", "astar", "theta*", "grid-optimal"):
        r = make_planner(m).plan(grid, (0.5, 0.5), (1.5, 1.5))
        assert r.length == pytest.approx(2.0, abs=1e-12)


def test_arbitrary_start_goal_points_are_kept_exactly():
    grid = builtin_maps()["paper20"]
    s, g = (0.21, 0.77), (19.93, 19.08)
    for m in (*GRID_PLANNERS, "csa"):
        r = make_planner(m, seed=0).plan(grid, s, g)
        assert tuple(r.waypoints[0]) == s and tuple(r.waypoints[-1]) == g
        assert path_is_valid(r.waypoints, grid.boxes, s, g)


def test_grid_planners_on_builtins_ordering():
    for grid in (builtin_maps()[k] for k in ("paper20", "rooms30")):
        lengths = {m: make_planner(m).plan(grid).length for m in GRID_PLANNERS}
        assert lengths["astar"] == pytest.approx(lengths["dijkstra"], abs=1e-9)
        assert lengths["grid-optimal"] <= lengths["theta*"] + 1e-9
        assert lengths["theta*"] <= lengths["dijkstra"] + 1e-9  # any-angle helps here
        assert lengths["grid-optimal"] < lengths["dijkstra"]


def test_paper20_optimum_value():
    # regression anchor (checked against the brute-force graph): paper20's optimum
    grid = builtin_maps()["paper20"]
    r = make_planner("grid-optimal").plan(grid)
    assert r.length == pytest.approx(brute_force_optimum(grid, grid.start, grid.goal), rel=1e-12)


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("method", [*GRID_PLANNERS, "csa"])
def test_bad_queries(method):
    grid = builtin_maps()["paper20"]
    p = make_planner(method, seed=0)
    with pytest.raises(ValueError, match="start"):
        p.plan(grid, (3.5, 2.5), grid.goal)  # obstacle cell (row 2, col 3)
    with pytest.raises(ValueError, match="goal"):
        p.plan(grid, grid.start, (25.0, 3.0))
    with pytest.raises(ValueError, match="start"):
        p.plan(grid, (-1.0, 3.0), grid.goal)
    with pytest.raises(TypeError, match="bogus"):
        make_planner(method, bogus=1)
