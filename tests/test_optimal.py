"""The exact continuous optimum ``optimal`` (agents/planners/tangent_graph.py) against closed
forms, brute force and every fast planner; the polyline contract (valid, within 0.1 %)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra as csgraph_dijkstra

from agents import NoPathError, make_planner
from disinfect_env.geometry import path_is_valid, points_distance, segments_free
from disinfect_env.maps import GridMap
from disinfect_env.maps.generators import maze, random_blocks, rooms, ward


def plan(grid, start, goal, r):
    res = make_planner("optimal", clearance=r).plan(grid, start, goal)
    exact = res.info["exact_length"]
    assert path_is_valid(res.waypoints, grid.boxes, start, goal, r)
    assert exact <= res.length <= exact * (1 + 1e-3)
    return res, exact


def tangent(p, c, r):
    """Length of the tangent from point p to the circle (c, r)."""
    return math.sqrt((p[0] - c[0]) ** 2 + (p[1] - c[1]) ** 2 - r * r)


def tangent_angle(p, c, r, ccw):
    """Angle (about c) of the tangent point from p for a path that then turns
    counter-clockwise (ccw) around the circle, in [0, 2 pi)."""
    psi = math.atan2(p[1] - c[1], p[0] - c[0])
    beta = math.acos(r / math.hypot(p[0] - c[0], p[1] - c[1]))
    return (psi + beta if ccw else psi - beta) % (2 * math.pi)


def box_map(h, w, rects):
    occ = np.zeros((h, w), dtype=np.int8)
    for x0, y0, x1, y1 in rects:
        occ[y0:y1, x0:x1] = 1
    return GridMap.from_array(occ)


# ------------------------------------------------------------------ closed forms
@pytest.mark.parametrize("r", [0.5, 0.4, 0.05])
def test_single_box_in_open_space(r):
    # box [4, 6]^2; start and goal on its mid-line: tangent, arc, the top side, arc, tangent
    g = box_map(10, 10, [(4, 4, 6, 6)])
    s, t = (1.0, 5.0), (9.0, 5.0)
    c1 = (4.0, 6.0)
    th = tangent_angle(s, c1, r, ccw=False)  # clockwise over the top
    arc = th - math.pi / 2
    want = 2 * (tangent(s, c1, r) + r * arc) + 2.0
    res, exact = plan(g, s, t, r)
    assert exact == pytest.approx(want, abs=1e-7)


def test_single_box_at_clearance_zero_is_the_corner_visibility_graph():
    g = box_map(10, 10, [(4, 4, 6, 6)])
    s, t = (1.0, 5.0), (9.0, 5.5)
    want = math.hypot(3, 1) + 2 + math.hypot(3, 0.5)  # via the corners (4, 6), (6, 6)
    res, exact = plan(g, s, t, 0.0)
    assert exact == pytest.approx(want, abs=1e-7)
    # the path touches no corner (touching is a collision at clearance 0)
    assert points_distance(res.waypoints, g.boxes).min() > 0


def test_l_corridor_wraps_the_inner_corner():
    # free: the bottom corridor y in [0, 3] and the right corridor x in [7, 10]
    g = box_map(10, 10, [(0, 3, 7, 10)])
    r = 0.4
    s, t = (1.0, 1.5), (8.5, 9.0)
    c = (7.0, 3.0)
    a = tangent_angle(s, c, r, ccw=True)
    b = tangent_angle(t, c, r, ccw=False)  # seen from the goal, the same turn is clockwise
    want = tangent(s, c, r) + tangent(t, c, r) + r * ((b - a) % (2 * math.pi))
    res, exact = plan(g, s, t, r)
    assert exact == pytest.approx(want, abs=1e-7)


def test_straight_corridor_is_the_straight_line():
    g = box_map(5, 12, [(0, 0, 12, 2), (0, 3, 12, 5)])  # a corridor 1 cell wide
    res, exact = plan(g, (0.5, 2.5), (11.5, 2.5), 0.45)
    assert exact == pytest.approx(11.0, abs=1e-9)
    assert len(res.waypoints) == 2


def door_map(wide_door: bool):
    # a wall across y in [3, 4] with a door 1 cell wide at x in [4, 5] (and a wide one at
    # x in [8, 10])
    rects = [(0, 3, 4, 4), (5, 3, 8 if wide_door else 10, 4)]
    return box_map(7, 10, rects)


def test_door_exactly_as_wide_as_the_robot():
    s, t = (4.5, 1.0), (4.5, 6.0)
    # 2r = door width: every point in the door is exactly r from a jamb, so no valid path
    # passes it (the strict rule); the infimum is reached from below
    with pytest.raises(NoPathError):
        make_planner("optimal", clearance=0.5).plan(door_map(False), s, t)
    res, exact = plan(door_map(False), s, t, 0.5 - 1e-7)
    assert exact == pytest.approx(5.0, abs=1e-6)
    # with a second, wide door the optimum at r = 0.5 goes round through it
    r = 0.5
    c = (8.0, 3.0)
    th = tangent_angle(s, c, r, ccw=True)
    want = 2 * (tangent(s, c, r) + r * (2 * math.pi - th)) + 1.0
    res, exact = plan(door_map(True), s, t, r)
    assert exact == pytest.approx(want, abs=1e-7)
    assert res.waypoints[:, 0].max() > 8.4


def test_unreachable_goal_is_a_nopath():
    g = box_map(6, 6, [(0, 3, 6, 4)])
    with pytest.raises(NoPathError):
        make_planner("optimal").plan(g, (1.5, 1.5), (1.5, 5.5))
    # reachable cell-wise, but the gap is too narrow at this clearance
    g = box_map(8, 6, [(0, 3, 2, 4), (3, 3, 6, 4)])
    make_planner("optimal", clearance=0.4).plan(g, (1.5, 1.5), (1.5, 6.5))
    with pytest.raises(NoPathError):
        make_planner("optimal", clearance=0.6).plan(g, (1.5, 1.5), (1.5, 6.5))


# ------------------------------------------------------------------ brute force
def lattice_length(grid, s, t, r, h):
    """Shortest path over the lattice of spacing h (+ start, goal), complete visibility graph
    under the geometry rule: a valid path, so never shorter than the optimum; a finer
    lattice contains the coarser one, so never longer than the coarser lattice's."""
    xs = np.arange(h, grid.width, h)  # multiples of h: halving h refines the lattice
    ys = np.arange(h, grid.height, h)
    pts = np.array([(x, y) for y in ys for x in xs])
    pts = pts[points_distance(pts, grid.boxes) > r]
    nodes = np.vstack([[s, t], pts])
    i, j = np.triu_indices(len(nodes), 1)
    free = segments_free(nodes[i], nodes[j], grid.boxes, r)
    w = np.zeros((len(nodes), len(nodes)))
    w[i[free], j[free]] = np.hypot(*(nodes[j[free]] - nodes[i[free]]).T)
    return float(csgraph_dijkstra(w, directed=False, indices=0)[1])


@pytest.mark.parametrize("k", range(4))
def test_lattice_brute_force_is_never_shorter_and_converges(k):
    g = random_blocks(6, 6, 0.25, rng=np.random.default_rng(50 + k), max_block=2)
    r = 0.2
    s, t = g.start, g.goal
    _, exact = plan(g, s, t, r)
    lengths = [lattice_length(g, s, t, r, h) for h in ((0.5, 0.25, 0.125) if k == 0 else
                                                       (0.5, 0.25))]
    assert exact <= lengths[-1] + 1e-12
    assert all(b <= a + 1e-12 for a, b in zip(lengths, lengths[1:]))
    assert lengths[-1] / exact - 1 < 0.1  # a coarse lattice misses narrow passages
    if k == 0:  # and it converges to the exact length
        assert lengths[2] - exact < 0.7 * (lengths[0] - exact)


# ------------------------------------------------------------------ against every planner
FAST = {
    "dijkstra": {}, "astar": {}, "theta*": {}, "grid-optimal": {},
    "prm": {"n_samples": 300}, "rrt*": {"max_iter": 1500},
    "csa-memetic": {"max_iter": 10, "max_evaluations": 600},
}


def suite_maps():
    out = []
    for k in range(3):
        out.append(random_blocks(20, 20, 0.25, rng=np.random.default_rng(300 + k)))
        out.append(rooms(24, 24, rng=np.random.default_rng(300 + k)))
        out.append(maze(17, 17, rng=np.random.default_rng(300 + k)))
    out.append(ward(40, 40, rng=np.random.default_rng(300), cell_size=0.25))
    return out


@pytest.mark.parametrize("r", [0.0, 0.4])
def test_no_planner_is_shorter_than_the_exact_length(r):
    for n, g in enumerate(suite_maps()):
        c = r / g.cell_size
        res, exact = plan(g, g.start, g.goal, c)
        for m, kw in FAST.items():
            try:
                other = make_planner(m, seed=0, clearance=c, **kw).plan(g).length
            except NoPathError:
                continue
            assert other >= exact * (1 - 1e-12), (n, m, other, exact)
        grid_opt = make_planner("grid-optimal", clearance=c).plan(g).length
        assert exact <= grid_opt


def test_deterministic_and_repeatable():
    g = rooms(24, 24, rng=np.random.default_rng(7))
    a = make_planner("optimal", clearance=0.4).plan(g)
    b = make_planner("optimal", clearance=0.4).plan(g)
    assert np.array_equal(a.waypoints, b.waypoints)
    assert a.info["exact_length"] == b.info["exact_length"]


def test_ward200_is_fast():
    from disinfect_env.maps import builtin_maps

    g = builtin_maps()["ward200"]
    make_planner("optimal", clearance=4.0).plan(g)  # compiled and warm
    res = make_planner("optimal", clearance=4.0).plan(g)
    assert res.plan_time_s < 2.0
    assert res.info["exact_length"] < make_planner("grid-optimal", clearance=4.0).plan(g).length
