"""``grid-optimal``: the exact shortest valid path through free cell centres.

References
----------
* Lozano-Perez & Wesley (1979). Visibility graphs for collision-free paths.
* Paper Sec. 2.1: waypoints at free cell centres, path length = Eq. 2.

``grid-optimal``  the exact shortest valid path through free cell centres (+ start and goal):
    Dijkstra over the visibility graph of those nodes (complete graph, edge iff the segment
    is collision-free, weight = Euclidean length). Exactness: every valid path through the
    nodes is a walk in this graph with the same length (Eq. 2), and conversely every walk is a
    valid path, so the graph's shortest path is the shortest valid path. The only pruning is
    that segments between centres of different 4-connected free components are not tested
    (marked blocked). Argument: at clearance 0 the free set is the plane minus the closed
    obstacle squares; a continuous curve in it that leaves a free cell enters a neighbour
    either through the open interior of a shared edge (the two cells are 4-adjacent and free)
    or through a corner point, which lies in all four closed squares around it, so all four
    are free and 4-connected. Hence a collision-free segment never joins two components; a
    larger clearance only removes free space. The search itself (:func:`optimal_path`) is an
    A* over that graph restricted to a band of nodes that can lie on an optimal path, with
    edges tested lazily (no K x K matrix; the exactness argument is in its docstring). The
    first version's dense Dijkstra over the all-pairs matrix is kept as
    :func:`optimal_path_all_pairs`, the reference the tests compare with on small maps.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from agents.base import NoPathError, crossable_cells, register
from agents.planners.grid_search import (
    OCTILE_RATIO,
    SQRT2,
    GridGraph,
    _GridPlanner,
    _not_reachable,
    _pop,
    _push,
    csr_search,
)
from agents.planners.visibility import (
    dedupe,
    dense_dijkstra,
    drop_collinear,
    get_visibility,
    segment_free_in,
)
from disinfect_env.geometry import BoxIndex
from disinfect_env.geometry import seg_blocker_idx_nb as _seg_blocker_idx
from disinfect_env.geometry import seg_box_distance_nb as _seg_box_distance
from disinfect_env.maps import GridMap, Point
from disinfect_env.metrics import path_length


@njit(cache=True)
def _grid_distances(free, sr, sc):  # pragma: no cover - numba
    """(H, W) 8-connected distances (1, sqrt 2) from cell (sr, sc) over free cells, every
    diagonal allowed (corner cutting: a relaxation, used for lower bounds only)."""
    h, w = free.shape
    dist = np.full((h, w), np.inf)
    cap = 8 * h * w + 1
    hf = np.empty(cap)
    hg = np.empty(cap)
    hu = np.empty(cap, dtype=np.int64)
    dist[sr, sc] = 0.0
    size = _push(hf, hg, hu, 0, 0.0, 0.0, sr * w + sc)
    while size > 0:
        du = hf[0]
        u = hu[0]
        size = _pop(hf, hg, hu, size)
        r = u // w
        c = u - r * w
        if du > dist[r, c]:
            continue
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                if dr == 0 and dc == 0:
                    continue
                r2 = r + dr
                c2 = c + dc
                if r2 < 0 or r2 >= h or c2 < 0 or c2 >= w or not free[r2, c2]:
                    continue
                nv = du + (SQRT2 if dr != 0 and dc != 0 else 1.0)
                if nv < dist[r2, c2]:
                    dist[r2, c2] = nv
                    size = _push(hf, hg, hu, size, nv, nv, r2 * w + c2)
    return dist


@njit(cache=True)
def _vis_astar(px, py, h, ub, s, t, bound, boxes, ptr, items, params, clearance):
    # pragma: no cover - numba
    """A* over the visibility graph of the points (px, py) (node s = start, t = goal), edges
    tested lazily: the segment u -> v is tested only when it would lower v's label, is not
    longer than ub[v] (the length of some valid path to v) and g(u) + |uv| + h(v) <= bound.
    A blocked test remembers its blocking box per target node; the next test towards that
    node first tries that one box (the same box kernel, so the same verdict). Returns
    (g_t, parent, expanded, los_tests)."""
    n = px.shape[0]
    blocker = np.full(n, -1, dtype=np.int64)
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    cap = 1 << 16
    hf = np.empty(cap)
    hg = np.empty(cap)
    hu = np.empty(cap, dtype=np.int64)
    g[s] = 0.0
    size = _push(hf, hg, hu, 0, h[s], 0.0, s)
    expanded = 0
    tests = 0
    while size > 0:
        gu = hg[0]
        u = hu[0]
        size = _pop(hf, hg, hu, size)
        if closed[u] or gu > g[u]:
            continue
        if u == t:
            return gu, parent, expanded, tests
        closed[u] = True
        expanded += 1
        ux = px[u]
        uy = py[u]
        for v in range(n):
            if closed[v]:
                continue
            nv = gu + math.hypot(px[v] - ux, py[v] - uy)
            if not nv < g[v] or nv > ub[v] or nv + h[v] > bound:
                continue
            b = blocker[v]
            if b >= 0 and _seg_box_distance(ux, uy, px[v], py[v], boxes[b, 0], boxes[b, 1],
                                            boxes[b, 2], boxes[b, 3]) <= clearance:
                continue
            tests += 1
            b = _seg_blocker_idx(ux, uy, px[v], py[v], boxes, ptr, items, params, clearance)
            blocker[v] = b
            if b < 0:
                g[v] = nv
                parent[v] = u
                if size == hf.shape[0]:
                    hf = np.concatenate((hf, np.empty(size)))
                    hg = np.concatenate((hg, np.empty(size)))
                    hu = np.concatenate((hu, np.empty(size, dtype=np.int64)))
                size = _push(hf, hg, hu, size, nv + h[v], nv, v)
    return np.inf, parent, expanded, tests



def optimal_path(
    grid: GridMap, start: Point, goal: Point, clearance: float = 0.0
) -> tuple[np.ndarray, float]:
    """Exact shortest valid path through free cell centres + start + goal, and its length.

    Method (no K x K matrix; see the module docstring for the graph): A* over the visibility
    graph restricted to a band of candidate nodes, with lazily tested edges.

    1. Upper bound U: the 8-connected Dijkstra path shortcut greedily by line of sight (a
       valid path through centres, so U >= L*, the optimum).
    2. Lower bounds: d_t(v) = 8-connected distance from the goal's cell to v's cell over the
       crossable cells (:func:`agents.base.crossable_cells`: the free cells whose centre is
       farther than the clearance from every obstacle cell's centre) with *every* diagonal
       allowed (a relaxation). A collision-free segment touches only crossable closed
       squares, and the cells it crosses form a monotone chain of them that diagonal moves
       shorten to the segment's octile length, at most
       OCTILE_RATIO times its Euclidean length; the last segment ends at the goal, at most
       |goal - centre of its cell| + sqrt 2 (one move, if the goal lies on a cell boundary)
       from that chain's end. Hence every valid path from v to the goal has length
       >= lb_t(v) = max(|v goal|, d_t(v) / OCTILE_RATIO - |goal - c_goal| - sqrt 2), and
       lb_t is consistent (d_t changes by at most the octile length of an edge). lb_s
       likewise from the start.
    3. A node v can lie on an optimal path only if lb_s(v) + lb_t(v) <= L* <= U: the others
       are dropped, and so are nodes of other 4-connected components (module docstring).
    4. A* with the consistent heuristic lb_t from the start: an edge u -> v is tested (line of
       sight under the geometry rule) only if it would lower v's label, if
       g(u) + |uv| + lb_t(v) <= U (a route failing that bound is longer than U >= L*) and if
       g(u) + |uv| <= ub(v), the 8-connected grid distance of v from the start (the length of
       a valid path through centres, so >= the optimal distance d(s, v)). Every prefix of an
       optimal path is optimal, so its relaxations (g = d(s, v) <= ub(v)) are never skipped;
       with a consistent heuristic the goal's label is final when it is popped: that is L*.

    The bounds are loosened by a relative 1e-9 against rounding. Raises NoPathError if no
    path exists.
    """
    if _not_reachable(grid, start, goal):
        raise NoPathError("start and goal lie in different free regions")
    start = (float(start[0]), float(start[1]))
    goal = (float(goal[0]), float(goal[1]))
    graph = GridGraph(grid, start, goal, clearance)
    index = graph.index
    _, parent8, _, dist8 = csr_search(graph.ptr, graph.nbr, graph.wt, np.zeros(graph.n),
                                      graph.s, -1)
    g8 = float(dist8[graph.t])
    if np.isfinite(g8):
        nodes = [graph.t]
        while parent8[nodes[-1]] != -1:
            nodes.append(int(parent8[nodes[-1]]))
        upper = path_length(_shortcut(graph.points(nodes[::-1]), index, clearance))
    else:
        upper = math.inf  # the grid misses a path the visibility graph may still have
    # the relaxed distances run over the cells a valid path can cross only
    free = crossable_cells(grid, clearance)
    lab = grid.components()
    sr, sc = grid.cell_of(start)
    tr, tc = grid.cell_of(goal)
    d_s = _grid_distances(free, sr, sc)
    d_t = _grid_distances(free, tr, tc)
    cells = graph.cells
    cen = graph.centers
    slack_s = math.hypot(start[0] - sc - 0.5, start[1] - sr - 0.5) + SQRT2
    slack_t = math.hypot(goal[0] - tc - 0.5, goal[1] - tr - 0.5) + SQRT2
    lb_s = np.maximum(np.hypot(cen[:, 0] - start[0], cen[:, 1] - start[1]),
                      d_s[cells[:, 0], cells[:, 1]] / OCTILE_RATIO - slack_s)
    lb_t = np.maximum(np.hypot(cen[:, 0] - goal[0], cen[:, 1] - goal[1]),
                      d_t[cells[:, 0], cells[:, 1]] / OCTILE_RATIO - slack_t)
    bound = upper * (1.0 + 1e-9) + 1e-9
    keep = (lab[cells[:, 0], cells[:, 1]] == lab[sr, sc]) & (lb_s + lb_t <= bound)
    band = np.flatnonzero(keep)
    px = np.concatenate([[start[0]], cen[band, 0], [goal[0]]])
    py = np.concatenate([[start[1]], cen[band, 1], [goal[1]]])
    h = np.maximum(np.concatenate([[0.0], lb_t[band], [0.0]]) * (1.0 - 1e-12), 0.0)
    ub = np.concatenate([[0.0], dist8[band], [upper]]) * (1.0 + 1e-9) + 1e-9
    n = len(px)
    length, parent, expanded, tests = _vis_astar(
        np.ascontiguousarray(px), np.ascontiguousarray(py), h, ub, 0, n - 1, bound,
        *index.arrays, float(clearance))
    if not np.isfinite(length):
        raise NoPathError(f"no collision-free path at clearance {clearance:g}")
    seq = [n - 1]
    while seq[-1] != 0:
        seq.append(int(parent[seq[-1]]))
    seq.reverse()
    pts = np.column_stack([px[seq], py[seq]])
    pts[0] = start
    pts[-1] = goal
    info = {"band": int(len(band)), "expanded": int(expanded), "los_tests": int(tests),
            "upper_bound": float(upper), "grid_length": float(g8)}
    optimal_path.last_info = info
    return drop_collinear(dedupe(pts), index.boxes, clearance), float(length)


def _shortcut(points: np.ndarray, index: BoxIndex, clearance: float) -> np.ndarray:
    """Greedy line-of-sight shortcutting (farthest visible later point); valid if the input
    is, and its vertices are a subset of the input's."""
    pts = np.asarray(points, dtype=float)
    out = [pts[0]]
    i, last = 0, len(pts) - 1
    while i < last:
        j = last
        while j > i + 1 and not segment_free_in(index, pts[i], pts[j], clearance):
            j -= 1
        out.append(pts[j])
        i = j
    return np.array(out)


def optimal_path_all_pairs(
    grid: GridMap, start: Point, goal: Point, clearance: float = 0.0
) -> tuple[np.ndarray, float]:
    """Reference optimum (the first version's method; small maps only): dense Dijkstra over
    the all-pairs line-of-sight matrix of :class:`VisibilityCache` (O(K^2) memory and time).
    """
    if _not_reachable(grid, start, goal):
        raise NoPathError("start and goal lie in different free regions")
    vis = get_visibility(grid, clearance)
    los_s, los_t, st = vis.query(start, goal)
    c = vis.centers
    k = vis.n
    pts = np.vstack([c, [start], [goal]])
    w = np.full((k + 2, k + 2), np.inf)
    d = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    link = np.zeros((k + 2, k + 2), dtype=bool)
    link[:k, :k] = vis.los
    np.fill_diagonal(link, False)
    link[k, :k] = los_s
    link[:k, k + 1] = los_t
    link[k, k + 1] = st
    w[link] = d[link]
    dist = np.empty(k + 2)
    parent = np.empty(k + 2, dtype=np.int64)
    done = np.empty(k + 2, dtype=np.bool_)
    dense_dijkstra(w, k, k + 1, -1, dist, parent, done)
    length = dist[k + 1]
    if not np.isfinite(length):
        raise NoPathError(f"no collision-free path at clearance {clearance:g}")
    nodes = [k + 1]
    while nodes[-1] != k:
        nodes.append(int(parent[nodes[-1]]))
    nodes.reverse()
    out = np.array([start] + [tuple(c[u]) for u in nodes[1:-1]] + [goal], dtype=float)
    return drop_collinear(dedupe(out), vis.boxes, clearance), float(length)


@register("grid-optimal")
class GridOptimalPlanner(_GridPlanner):
    """Exact optimum over free cell centres + start, goal (:func:`optimal_path`)."""

    def _plan(self, grid, start, goal, rng):
        pts, length = optimal_path(grid, start, goal, self.clearance)
        return pts, {"graph_length": length, **optimal_path.last_info}

