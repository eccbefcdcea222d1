"""PRM and RRT* (agents.planners.sampling) against analytic optima and the geometry module."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents import NoPathError, make_planner
from agents.planners.sampling import (
    MARGIN,
    _points_clear,
    _segs_clear,
    shortcut_path,
)
from disinfect_env.geometry import (
    BoxIndex,
    path_is_valid,
    points_distance,
    seg_box_distance_nb,
    segment_distances,
)
from disinfect_env.maps import GridMap, builtin_maps
from disinfect_env.metrics import path_clearance

EMPTY = GridMap.from_array(np.zeros((10, 10), dtype=int))
WALL = np.zeros((10, 10), dtype=int)
WALL[2:8, 4:6] = 1  # x in [4, 6], y in [2, 8]
WALL_MAP = GridMap.from_array(WALL)
# shortest continuous path (1.5, 5) -> (8.5, 5) round the wall's top corners (4, 8), (6, 8)
WALL_START, WALL_GOAL = (1.5, 5.0), (8.5, 5.0)
WALL_OPT = 2 * math.hypot(2.5, 3.0) + 2.0


# ------------------------------------------------------------------ the numba kernel
def test_kernel_matches_geometry_distances():
    rng = np.random.default_rng(0)
    g = builtin_maps()["rooms30"]
    boxes = np.array(g.boxes, dtype=float)
    # random segments and grid-aligned ones (centres, corners: the exact-zero cases)
    p0 = np.vstack([rng.uniform(0, 30, (3000, 2)), rng.integers(0, 30, (2000, 2)) + 0.5,
                    rng.integers(0, 31, (1000, 2)).astype(float)])
    p1 = np.vstack([p0[:3000] + rng.normal(0, 3, (3000, 2)),
                    rng.integers(0, 30, (2000, 2)) + 0.5,
                    rng.integers(0, 31, (1000, 2)).astype(float)])
    want = segment_distances(p0, p1, boxes)
    got = np.array([min(seg_box_distance_nb(*a, *b, *bx) for bx in boxes) for a, b in zip(p0[::10],
                                                                               p1[::10])])
    assert np.allclose(got, want[::10], atol=1e-12)
    for clearance in (0.0, 0.25, 0.5):
        idx = BoxIndex(boxes, margin=clearance + MARGIN + 1e-6).arrays  # as the planners do
        ok = _segs_clear(p0, p1, idx, clearance + MARGIN)
        exact = want > clearance
        assert not np.any(ok & ~exact)  # conservative: never accepts a colliding segment
        assert np.array_equal(ok, want > clearance + MARGIN)
    pts = rng.uniform(-0.5, 30.5, (5000, 2))
    idx = BoxIndex(boxes, margin=0.3 + MARGIN + 1e-6).arrays
    assert np.array_equal(_points_clear(pts, idx, 0.3 + MARGIN),
                          points_distance(pts, boxes) > 0.3 + MARGIN)


def test_shortcut_on_empty_map_is_the_segment():
    zigzag = np.array([[0.5, 0.5], [3.0, 4.0], [5.0, 1.0], [9.5, 9.5]])
    out = shortcut_path(zigzag, EMPTY.boxes)
    assert np.array_equal(out, zigzag[[0, -1]])


# ------------------------------------------------------------------ PRM
@pytest.mark.parametrize("connection", ["knn", "radius"])
def test_prm_empty_map_returns_straight_segment(connection):
    for seed in range(3):
        r = make_planner("prm", seed=seed, connection=connection).plan(
            EMPTY, (0.7, 0.3), (9.2, 8.9)
        )
        assert np.array_equal(r.waypoints, [[0.7, 0.3], [9.2, 8.9]])
        assert r.length == pytest.approx(math.dist((0.7, 0.3), (9.2, 8.9)))


def test_prm_around_wall():
    lengths = []
    for seed in range(5):
        r = make_planner("prm", seed=seed, n_samples=400, shortcut=False).plan(
            WALL_MAP, WALL_START, WALL_GOAL)
        assert path_is_valid(r.waypoints, WALL_MAP.boxes, WALL_START, WALL_GOAL)
        assert r.length >= WALL_OPT - 1e-9  # cannot beat the continuous optimum
        assert r.length == pytest.approx(r.info["roadmap_length"])
        lengths.append(r.length)
        s = make_planner("prm", seed=seed, n_samples=400).plan(  # shortcut by default
            WALL_MAP, WALL_START, WALL_GOAL
        )
        assert WALL_OPT - 1e-9 <= s.length <= r.length + 1e-12
    assert np.mean(lengths) < WALL_OPT * 1.15


def test_prm_grows_and_falls_back_in_a_narrow_corridor():
    occ = np.ones((9, 9), dtype=int)
    occ[1, 1:8] = 0
    occ[1:8, 7] = 0
    occ[7, 1:8] = 0  # a one-cell-wide U corridor
    g = GridMap.from_array(occ, start=(1.5, 1.5), goal=(1.5, 7.5))
    r = make_planner("prm", seed=0, n_samples=1, max_rounds=0).plan(g)
    assert r.info["fallback"] is True
    assert path_is_valid(r.waypoints, g.boxes, g.start, g.goal)
    r = make_planner("prm", seed=0, n_samples=2, max_rounds=6).plan(g)
    assert r.info["rounds"] > 1 and r.info["n_samples"] == 2 * 2 ** (r.info["rounds"] - 1)


# ------------------------------------------------------------------ RRT*
def test_rrt_star_cost_decreases_with_iterations():
    means = []
    for it in (300, 1000, 4000):
        runs = [make_planner("rrt*", seed=s, max_iter=it, shortcut=False).plan(
                    WALL_MAP, WALL_START, WALL_GOAL) for s in range(8)]
        for r in runs:
            c = np.array(r.info["cost_curve"])
            assert np.all(np.diff(c) <= 1e-12)  # the best cost never goes up
            assert r.length == pytest.approx(c[-1]) == pytest.approx(r.info["tree_cost"])
            assert r.length >= WALL_OPT - 1e-9
        means.append(np.mean([r.length for r in runs]))
        first = np.mean([r.info["cost_curve"][0] for r in runs])
        assert means[-1] < first
    assert means[0] > means[1] > means[2]
    assert means[2] < WALL_OPT * 1.05


def test_rrt_star_empty_map_approaches_straight_line():
    s, t = (0.5, 0.5), (9.5, 9.5)
    ratios = [make_planner("rrt*", seed=k, max_iter=4000, shortcut=False).plan(EMPTY, s, t)
              .length
              / math.dist(s, t) for k in range(5)]
    assert 1.0 <= min(ratios) and np.mean(ratios) < 1.01
    r = make_planner("rrt*", seed=0, max_iter=300).plan(EMPTY, s, t)  # shortcut by default
    assert np.array_equal(r.waypoints, [s, t])


def test_rrt_star_extends_budget_until_found():
    occ = np.zeros((12, 12), dtype=int)
    occ[6, :] = 1
    occ[6, 10] = 0  # a single one-cell door
    g = GridMap.from_array(occ, start=(0.5, 0.5), goal=(0.5, 11.5))
    r = make_planner("rrt*", seed=0, max_iter=20).plan(g)
    assert r.info["extensions"] > 0
    assert r.info["iterations"] == 20 * 2 ** r.info["extensions"]
    assert path_is_valid(r.waypoints, g.boxes, g.start, g.goal)
    with pytest.raises(NoPathError, match="not reached"):
        make_planner("rrt*", seed=0, max_iter=5, max_extensions=0).plan(g)


# ------------------------------------------------------------------ shared behaviour
@pytest.mark.parametrize("method", ["prm", "rrt*"])
def test_unreachable_is_immediate_nopath(method):
    occ = np.zeros((8, 8), dtype=int)
    occ[4, :] = 1
    g = GridMap.from_array(occ, start=(0.5, 0.5), goal=(7.5, 7.5))
    with pytest.raises(NoPathError, match="not reachable"):
        make_planner(method, seed=0).plan(g)


@pytest.mark.parametrize("method", ["prm", "rrt*"])
@pytest.mark.parametrize("clearance", [0.2, 0.45, 0.7])
def test_clearance_respected(method, clearance):
    g = builtin_maps()["paper20"]
    start, goal = (1.0, 1.0), (19.0, 19.0)
    r = make_planner(method, seed=3, clearance=clearance).plan(g, start, goal)
    assert path_clearance(r.waypoints, g.boxes) > clearance
    assert path_is_valid(r.waypoints, g.boxes, start, goal, clearance)


@pytest.mark.parametrize("method", ["prm", "rrt*"])
def test_builtin_maps_and_determinism(method):
    for g in (builtin_maps()[k] for k in ("paper20", "rooms30")):
        a = make_planner(method, seed=4).plan(g)
        b = make_planner(method, seed=4).plan(g)
        c = make_planner(method, seed=5).plan(g)
        assert np.array_equal(a.waypoints, b.waypoints)
        assert not np.array_equal(a.waypoints, c.waypoints)
        opt = make_planner("optimal").plan(g).info["exact_length"]
        assert opt <= a.length < opt * 1.3  # never below the continuous optimum


@pytest.mark.parametrize(
    ("method", "kw"),
    [
        ("prm", {"n_samples": 0}),
        ("prm", {"k": 0}),
        ("prm", {"connection": "delaunay"}),
        ("prm", {"radius": -1.0}),
        ("rrt*", {"step": 0.0}),
        ("rrt*", {"goal_bias": 1.0}),
        ("rrt*", {"max_iter": 0}),
        ("rrt*", {"gamma": float("nan")}),
    ],
)
def test_bad_parameters(method, kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        make_planner(method, **kw)


def test_prm_roadmap_is_one_node_per_free_cell_down_to_0_1_m_then_per_floor_area():
    """The default roadmap: every free cell on maps of 0.1 m cells or coarser; on finer maps
    one node per 0.01 m^2 of free floor (the roadmap of the same floor at 0.1 m)."""
    from agents.planners.sampling import free_at_ref as default_samples
    from disinfect_env.maps import floor_plan

    coarse = floor_plan(16.0, 16.0, cell_size=0.1)
    fine = floor_plan(16.0, 16.0, cell_size=0.05)
    free_c = int((coarse.occupancy == 0).sum())
    free_f = int((fine.occupancy == 0).sum())
    assert default_samples(coarse) == free_c
    assert default_samples(fine) == round(free_f / 4)
    assert abs(default_samples(fine) - free_c) < 0.05 * free_c  # the same floor, metres
    res = make_planner("prm", seed=0, clearance=8.0).plan(fine)
    assert res.info["n_samples"] == default_samples(fine)
