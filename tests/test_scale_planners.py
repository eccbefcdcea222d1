"""Planners at scale against ground truth: the banded lazy A* optimum equals the all-pairs
reference optimum, the CSR grid search equals a plain heapq Dijkstra, the dense Dijkstra
kernel equals scipy, the box index equals the full scan, and the sampling planners' budgets
and early unreachability answers."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra as csgraph_dijkstra

from agents import NoPathError, make_planner
from agents.planners.grid_optimal import optimal_path, optimal_path_all_pairs
from agents.planners.grid_search import GridGraph, grid_search
from agents.planners.sampling import default_iterations, provably_unreachable
from agents.planners.visibility import dense_dijkstra
from disinfect_env.geometry import (
    BoxIndex,
    seg_boxes_distance_nb,
    seg_boxes_nearest_idx_nb,
    segments_free_idx_nb,
    segments_free_nb,
)
from disinfect_env.maps import GridMap, builtin_maps, random_blocks


def quality_maps() -> dict[str, GridMap]:
    """The 22 maps of bench/planner_quality.py (built-ins paper20, rooms30 + 20 blocks)."""
    maps = {k: builtin_maps()[k] for k in ("paper20", "rooms30")}
    for k in range(20):
        maps[f"blocks20-{k}"] = random_blocks(20, 20, density=0.25, rng=np.random.default_rng(k))
    return maps


@pytest.mark.parametrize("clearance", [0.0, 0.4])
def test_optimal_equals_all_pairs_reference_on_the_quality_maps(clearance):
    for name, g in quality_maps().items():
        try:
            ref = optimal_path_all_pairs(g, g.start, g.goal, clearance)[1]
        except NoPathError:
            with pytest.raises(NoPathError):
                optimal_path(g, g.start, g.goal, clearance)
            continue
        pts, length = optimal_path(g, g.start, g.goal, clearance)
        assert length == pytest.approx(ref, rel=1e-12, abs=1e-12), name
        assert np.hypot(*np.diff(pts, axis=0).T).sum() == pytest.approx(ref, rel=1e-9)


def test_optimal_equals_reference_on_50_random_40x40_maps():
    rng = np.random.default_rng(7)
    done = 0
    for k in range(50):
        g = random_blocks(40, 40, density=float(rng.uniform(0.15, 0.35)),
                          rng=np.random.default_rng(1000 + k), max_block=int(rng.integers(2, 7)))
        c = float(rng.choice([0.0, 0.3]))
        ref = optimal_path_all_pairs(g, g.start, g.goal, c)[1] if not provably_unreachable(
            g, g.start, g.goal, c) else None
        if ref is None:
            continue
        r = make_planner("grid-optimal", clearance=c).plan(g)
        assert r.length == pytest.approx(ref, rel=1e-9), k
        done += 1
    assert done >= 45


def _heapq_dijkstra(graph: GridGraph) -> float:
    dist = {graph.s: 0.0}
    heap = [(0.0, graph.s)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        if u == graph.t:
            return d
        for v, w in graph.neighbors(u):
            if d + w < dist.get(v, math.inf):
                dist[v] = d + w
                heapq.heappush(heap, (d + w, v))
    return math.inf


def test_csr_grid_search_equals_plain_dijkstra_and_astar():
    for k in range(10):
        g = random_blocks(30, 30, density=0.3, rng=np.random.default_rng(k))
        graph = GridGraph(g, g.start, g.goal, 0.0)
        ref = _heapq_dijkstra(graph)
        assert grid_search(graph)[0] == pytest.approx(ref, rel=1e-12)
        a = make_planner("astar").plan(g).info["graph_length"]
        assert a == pytest.approx(ref, rel=1e-12)


def test_dense_dijkstra_kernel_equals_scipy():
    rng = np.random.default_rng(0)
    for _ in range(20):
        n = int(rng.integers(2, 30))
        w = np.where(rng.random((n, n)) < 0.3, rng.random((n, n)) + 0.01, np.inf)
        np.fill_diagonal(w, np.inf)
        dist = np.empty(n)
        par = np.empty(n, dtype=np.int64)
        done = np.empty(n, dtype=np.bool_)
        dense_dijkstra(w, 0, -1, -1, dist, par, done)
        ref = csgraph_dijkstra(np.where(np.isfinite(w), w, 0.0), directed=True, indices=0)
        assert np.allclose(dist, ref, rtol=1e-12)
        for v in range(1, n):  # the parents realise the distances
            if np.isfinite(dist[v]):
                assert dist[v] == pytest.approx(dist[par[v]] + w[par[v], v])
        dense_dijkstra(w, 0, -1, 1, dist, par, done)  # node 1 removed
        assert math.isinf(dist[1])


@pytest.mark.parametrize("clearance", [0.0, 0.25, 1.3])
def test_box_index_equals_full_scan(clearance):
    g = random_blocks(64, 64, density=0.3, rng=np.random.default_rng(1))
    boxes = np.ascontiguousarray(g.boxes)
    idx = BoxIndex(boxes, margin=clearance + 1e-6, size=3.0)
    rng = np.random.default_rng(2)
    a = np.vstack([rng.random((3000, 2)) * 64, np.floor(rng.random((3000, 2)) * 64) + 0.5,
                   np.floor(rng.random((1000, 2)) * 65)])
    b = np.vstack([a[:3000] + rng.normal(0, 8, (3000, 2)),
                   np.floor(rng.random((3000, 2)) * 64) + 0.5,
                   np.floor(rng.random((1000, 2)) * 65)])
    full = segments_free_nb(a, b, boxes, clearance)
    assert np.array_equal(segments_free_idx_nb(a, b, *idx.arrays, clearance), full)
    assert full.sum() >= 20 and (~full).sum() >= 20  # both verdicts occur


@pytest.mark.parametrize("size", [1.0, 4.0, 16.0])
def test_nearest_box_through_the_index_equals_full_scan(size):
    """seg_boxes_nearest_idx_nb is the full scan's distance bit for bit, near the walls and
    far from every wall (an open map: several rounds), whatever the starting radius."""
    open_occ = np.zeros((64, 64), dtype=int)
    open_occ[40:43, 10:12] = 1
    dists = []
    for g in (random_blocks(64, 64, density=0.3, rng=np.random.default_rng(3)),
              GridMap.from_array(open_occ)):
        boxes = np.ascontiguousarray(g.boxes)
        arrays = BoxIndex(boxes, margin=0.0, size=size).arrays
        rng = np.random.default_rng(4)
        a = np.vstack([rng.random((800, 2)) * 64, np.floor(rng.random((200, 2)) * 65),
                       rng.uniform(-5, 70, (100, 2))])
        b = a + rng.normal(0, 2, a.shape)
        b[800:1000] = np.floor(b[800:1000])  # corners and edges of cells: exact ties
        for (ax, ay), (bx, by) in zip(a, b, strict=True):
            full = seg_boxes_distance_nb(ax, ay, bx, by, boxes)
            for r0 in (0.0, 0.5 * full, full, 4.0 * full + 1.0, 1e9, 1e300, math.inf):
                assert seg_boxes_nearest_idx_nb(ax, ay, bx, by, *arrays, r0) == full
            dists.append(full)
    assert max(dists) > 8.0 and min(dists) == 0.0  # far and touching both occur


# ------------------------------------------------------------------ sampling budgets
def narrow_door_map() -> GridMap:
    occ = np.zeros((100, 100), dtype=int)
    occ[50, :] = 1
    occ[50, 40:42] = 0  # the only door: 2 cells wide
    return GridMap.from_array(occ, start=(10.5, 10.5), goal=(90.5, 90.5))


@pytest.mark.parametrize("method", ["prm", "rrt*"])
def test_door_too_narrow_at_the_clearance_is_a_fast_nopath(method):
    g = narrow_door_map()
    # "not reachable" is the early proof, before any sampling (the issue measured hours)
    with pytest.raises(NoPathError, match="not reachable"):
        make_planner(method, seed=0, clearance=1.2, time_limit_s=None).plan(g)
    assert not provably_unreachable(g, g.start, g.goal, 0.9)  # 2 cells pass at 0.9 < 1
    r = make_planner("optimal", clearance=0.9).plan(g)  # and a path does exist there
    assert r.length > 0


def test_provably_unreachable_never_claims_a_reachable_query():
    for k in range(30):
        g = random_blocks(25, 25, density=0.2, rng=np.random.default_rng(k))
        for c in (0.5, 0.8, 1.2):
            if provably_unreachable(g, g.start, g.goal, c):
                with pytest.raises(NoPathError):
                    optimal_path(g, g.start, g.goal, c)


@pytest.mark.parametrize("method", ["prm", "rrt*"])
def test_wall_clock_budget_gives_a_clear_nopath(method):
    occ = np.zeros((60, 60), dtype=int)
    occ[30, :] = 1
    occ[30, 5] = 0  # a one-cell door: reachable, hard to sample through
    g = GridMap.from_array(occ, start=(0.5, 0.5), goal=(59.5, 59.5))
    kw = {"max_iter": 50, "max_extensions": 30} if method == "rrt*" else {"n_samples": 3,
                                                                           "max_rounds": 40}
    # a budget spent at the first check: the answer is a NoPathError that says so
    planner = make_planner(method, seed=0, clearance=0.45, time_limit_s=1e-9, **kw)
    with pytest.raises(NoPathError, match="time budget of 1e-09 s spent"):
        planner.plan(g)
    with pytest.raises(ValueError, match="time_limit_s"):
        make_planner(method, time_limit_s=-1.0)


def test_rrt_budget_grows_with_free_area():
    assert default_iterations(100) == 3000
    assert default_iterations(750) == 6000  # rooms30-sized: as before (8 per free cell)
    assert default_iterations(46000) == 16000 + 92000
    assert default_iterations(46000) > default_iterations(12000)


@pytest.mark.parametrize("clearance", [1.0, 1.5, 1.9])
def test_grid_optimal_at_a_clearance_of_cells_equals_the_all_pairs_reference(clearance):
    """Clearance >= 1 cell: the lower bounds run over the crossable cells only (not every
    free cell); the optimum is still the all-pairs reference's (12 m floor plans at 0.25 m
    cells, 0.8-1.0 m doors: 3-4 cells, some closed at the larger clearances)."""
    from disinfect_env.maps import floor_plan

    done = 0
    for k in range(6):
        g = floor_plan(12.0, 12.0, cell_size=0.25, rng=np.random.default_rng(300 + k),
                       clearance_m=0.2)
        try:
            ref = optimal_path_all_pairs(g, g.start, g.goal, clearance)[1]
        except NoPathError:
            with pytest.raises(NoPathError):  # every door closed at this clearance: both agree
                optimal_path(g, g.start, g.goal, clearance)
            continue
        assert optimal_path(g, g.start, g.goal, clearance)[1] == pytest.approx(ref, rel=1e-12)
        done += 1
    assert done >= 2


def _exact_distances_to(g, point, clearance, to_point=True):
    """Every free centre's exact shortest distance to ``point`` (from it, ``to_point=False``:
    the last, resp. first, segment tested in that direction, as the search does) over the
    all-pairs visibility graph of the centres (inf where none): the ground truth for the
    A*'s lower bounds."""
    from scipy.sparse.csgraph import dijkstra as dense_graph_dijkstra

    from agents.planners.visibility import get_visibility

    vis = get_visibility(g, clearance)
    k = vis.n
    los_t = vis.point_los(point, to_point=to_point)
    c = vis.centers
    d = np.hypot(c[:, None, 0] - c[None, :, 0], c[:, None, 1] - c[None, :, 1])
    w = np.zeros((k + 1, k + 1))
    w[:k, :k] = np.where(vis.los, d, 0.0)
    np.fill_diagonal(w, 0.0)
    dt = np.hypot(c[:, 0] - point[0], c[:, 1] - point[1])
    w[:k, k] = np.where(los_t, dt, 0.0)
    w[k, :k] = w[:k, k]
    return dense_graph_dijkstra(w, directed=False, indices=k)[:k]


def test_grid_optimal_lower_bounds_never_exceed_the_exact_distance():
    """endpoint_bound (the 16-neighbour bound, R16 = 1.0275) against every centre's exact
    distance to the goal and to the start, on floor plans (clearance 1.5 cells) and blocks
    maps (0 and 0.4): never above it, and tighter than the 8-neighbour bound it replaced
    (d8 / 1.0824 is at most 0.924 of a straight corridor's length)."""
    from agents.base import crossable_cells
    from agents.planners.grid_optimal import R16, _grid_distances, _single_source, endpoint_bound
    from agents.planners.grid_search import OCTILE_RATIO
    from agents.planners.visibility import box_index
    from disinfect_env.maps import floor_plan

    assert R16 == pytest.approx(1.0 / math.cos(math.atan2(1, 2) / 2))
    cases = [(floor_plan(12.0, 12.0, cell_size=0.25, rng=np.random.default_rng(300 + k),
                         clearance_m=0.2), 1.5) for k in range(3)]
    cases += [(random_blocks(24, 24, density=0.25, rng=np.random.default_rng(k)), c)
              for k in range(3) for c in (0.0, 0.4)]
    ratios, ratios8 = [], []
    for g, clr in cases:
        free = crossable_cells(g, clr)
        index = box_index(g, clr)
        rc = g.free_cells()
        cen = g.free_centers()
        for p, to_p in ((g.start, False), (g.goal, True)):
            exact = _exact_distances_to(g, p, clr, to_p)
            lb = endpoint_bound(g, free, p, index, clr, to_p)[rc[:, 0], rc[:, 1]]
            ok = np.isfinite(exact)
            assert np.all(lb[ok] <= exact[ok] * (1 + 1e-12) + 1e-12)
            # the 8-neighbour bound it replaced, both with the Euclidean floor
            pr, pc = g.cell_of(p)
            d8 = _grid_distances(free, _single_source(free.shape, pr, pc), False)[
                rc[:, 0], rc[:, 1]]
            lb8 = d8 / OCTILE_RATIO - math.hypot(p[0] - pc - 0.5, p[1] - pr - 0.5) - math.sqrt(2)
            euclid = np.hypot(cen[:, 0] - p[0], cen[:, 1] - p[1])
            far = ok & (exact > 5.0)
            ratios.extend((np.maximum(lb, euclid)[far] / exact[far]).tolist())
            ratios8.extend((np.maximum(lb8, euclid)[far] / exact[far]).tolist())
    assert np.median(ratios) > np.median(ratios8) + 0.02  # 0.947 against 0.907 here


def test_grid_optimal_buckets_relax_the_same_edges_as_the_plain_search():
    """The bucket skips of the A* (cap, bound, wall shadow) change no label: on two 20 m
    floor plans at 0.1 m with the paper robot's 0.4 m clearance the pruned and the plain
    search return the same path and length, bit for bit, the pruned one looking at far
    fewer nodes."""
    from disinfect_env.maps import floor_plan

    for k in range(2):
        g = floor_plan(20.0, 20.0, cell_size=0.1, rng=np.random.default_rng(40 + k))
        scanned, plain_scanned, _ = _pruned_equals_plain(g, 4.0)
        assert scanned < plain_scanned / 3


def _pruned_equals_plain(g, clearance):
    """Asserts grid-optimal's pruned search gives the plain search's path and length bit
    for bit; returns (nodes the pruned one scanned, nodes the plain one scanned, length)."""
    pts, length = optimal_path(g, g.start, g.goal, clearance)
    scanned = optimal_path.last_info["scanned"]
    ref_pts, ref = optimal_path(g, g.start, g.goal, clearance, prune=False)
    assert length == ref
    np.testing.assert_array_equal(pts, ref_pts)
    return scanned, optimal_path.last_info["scanned"], ref


def test_grid_optimal_wall_shadow_acts_at_clearance_zero():
    """At clearance 0 a wall hides a bucket when the segments to its corners cross the
    wall's interior (SHADOW_DEPTH deep): the same path and length as the plain search, bit
    for bit, and fewer nodes looked at than with the shadow skip off (a regression: at
    clearance 0 it never acted, and a 40 m floor plan at 0.1 m took 450 s)."""
    from agents.planners import grid_optimal
    from disinfect_env.maps import floor_plan

    for k in range(2):
        g = floor_plan(16.0, 16.0, cell_size=0.2, rng=np.random.default_rng(50 + k))
        scanned, _, ref = _pruned_equals_plain(g, 0.0)
        assert grid_optimal.SHADOW_DEPTH == 1e-6
        _, no_shadow = optimal_path(g, g.start, g.goal, 0.0, shadow_depth=math.inf)
        assert no_shadow == ref
        assert scanned < 0.9 * optimal_path.last_info["scanned"]  # 0.67 and 0.80 here
    for bad in (0.0, 1e-12, -1.0, math.nan):  # a shallower depth would not be sound
        with pytest.raises(ValueError, match="shadow_depth"):
            optimal_path(g, g.start, g.goal, 0.0, shadow_depth=bad)


def test_grid_optimal_bounds_test_the_start_edges_in_the_search_direction():
    """Found in review: the segment kernel's distance may differ in the last bit between
    a -> b and b -> a; with the start's bound built from centre -> start tests, a clearance
    between the two dropped the optimum's first edge (NoPathError, or a longer path). Two
    10 x 10 maps at such knife-edge clearances, against the all-pairs reference."""
    from disinfect_env.maps import GridMap

    occ1 = ["0111000000", "0111100011", "0111100011", "0111100011", "0111100011",
            "0000000000", "0000000000", "0000000110", "0001100110", "0001100110"]
    occ3 = ["0000000100", "0000000000", "0000000000", "0000000000", "0011111111",
            "0001111111", "0001111000", "0001111000", "0000111100", "0000011100"]
    cases = [(occ1, 0.2420573065075299, (4.686343536251547, 6.246350213284082),
              (5.651885345163499, 3.7376137431881746)),
             (occ3, 0.08076286046616252, (8.359917414472367, 0.7766053413521117),
              (3.489404309763535, 2.7962701628626654))]
    for rows, clr, s, t in cases:
        g = GridMap.from_array(np.array([[int(ch) for ch in r] for r in rows]))
        ref = optimal_path_all_pairs(g, s, t, clr)[1]
        for prune in (True, False):
            assert optimal_path(g, s, t, clr, prune)[1] == pytest.approx(ref, rel=1e-12)
