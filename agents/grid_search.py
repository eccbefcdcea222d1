"""Grid planners: 8-connected Dijkstra, A*, Theta* and the exact visibility-graph optimum.

References
----------
* Dijkstra, E. W. (1959). A note on two problems in connexion with graphs.
* Hart, Nilsson & Raphael (1968). A formal basis for the heuristic determination of minimum
  cost paths (A*); octile heuristic as in Sturtevant (2012), grid benchmarks.
* Nash, Daniel, Koenig & Felner (2007). Theta*: any-angle path planning on grids.
* Lozano-Perez & Wesley (1979). Visibility graphs for collision-free paths.
* Paper Sec. 2.1: waypoints at free cell centres, path length = Eq. 2.

Nodes and the geometry rule (DESIGN.md)
---------------------------------------
Every planner here works on the node set *free cell centres + the exact start and goal
points*, so a returned path begins exactly at the start and ends exactly at the goal. A
straight segment between two nodes is an edge iff it is collision-free under the geometry rule
(distance to every closed obstacle square, border included, greater than ``clearance``). The
segment/box distance is evaluated by a numba kernel that performs the same floating-point
operations, in the same order, as :func:`disinfect_env.geometry.segment_distances`, so every
edge used here is accepted by :func:`~disinfect_env.geometry.path_is_valid` (the tests check
that the kernel agrees with the geometry module on random segments, bit for bit).

Planners
--------
``dijkstra``  8-connected grid over free cells; a diagonal move needs both orthogonal
    neighbours free (no corner cutting) and every move must be collision-free with the
    clearance. The start and goal points are joined to the centres of the (up to 9) cells of
    the 3x3 block around their own cell that they see. The returned path is the cell-centre
    path with *collinear interior points dropped* (same length, same turn count, fewer points).
``astar``  the same graph with a consistent octile heuristic (see :func:`_octile_heuristic`),
    hence the same shortest length as ``dijkstra``.
``theta*``  basic Theta*: A* on the same graph where a successor may take its parent's parent
    when that parent sees it (Euclidean heuristic); waypoints at centres. Any-angle, not
    guaranteed optimal.
``optimal``  the exact shortest valid path through free cell centres (+ start and goal):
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
    larger clearance only removes free space. No other pruning is done: the dense Dijkstra
    costs O(K^2) for K nodes, well under the cost of the visibility matrix itself.

Line of sight between centres (:class:`VisibilityCache`)
--------------------------------------------------------
The all-pairs line-of-sight matrix between free cell centres is computed once per
(occupancy, clearance) by a numba kernel with bounding-box culling (a box whose gap to the
segment's bounding box exceeds ``clearance + 1e-9`` cannot be within ``clearance`` of the
segment) and kept in a small LRU cache. The key is the occupancy alone (shape + bytes) and the
clearance, not ``GridMap.content_hash()``, because the matrix does not depend on start, goal or
cell size; new queries on the same map reuse it. ``optimal`` and ``csa`` share it.
"""

from __future__ import annotations

import hashlib
import heapq
import math
import time
from collections import OrderedDict

import numpy as np
from numba import njit

from agents.base import BasePlanner, NoPathError, register
from disinfect_env.geometry import seg_free_nb as _seg_free
from disinfect_env.geometry import segment_distances_nb as _segment_distances
from disinfect_env.geometry import segments_free_nb as _segments_free
from disinfect_env.maps import GridMap, Point

SQRT2 = math.sqrt(2.0)
_CACHE_SIZE = 8
_MOVES = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


# =========================================================================== numba kernels
@njit(cache=True)
def _all_pairs_los(px, py, comp, boxes, clearance):  # pragma: no cover - numba
    """(K, K) symmetric line-of-sight matrix between points; pairs in different components
    are blocked without a test (see the module docstring)."""
    k = px.shape[0]
    los = np.zeros((k, k), dtype=np.bool_)
    for i in range(k):
        los[i, i] = _seg_free(px[i], py[i], px[i], py[i], boxes, clearance)
        for j in range(i + 1, k):
            if comp[i] != comp[j]:
                continue
            f = _seg_free(px[i], py[i], px[j], py[j], boxes, clearance)
            los[i, j] = f
            los[j, i] = f
    return los


@njit(cache=True)
def _point_los(ax, ay, px, py, boxes, clearance, to_point):  # pragma: no cover - numba
    """(K,) line of sight between point a and each point p (segment a->p, or p->a)."""
    k = px.shape[0]
    out = np.empty(k, dtype=np.bool_)
    for j in range(k):
        if to_point:
            out[j] = _seg_free(px[j], py[j], ax, ay, boxes, clearance)
        else:
            out[j] = _seg_free(ax, ay, px[j], py[j], boxes, clearance)
    return out


@njit(cache=True)
def _vis_dijkstra(cx, cy, los, los_s, los_t, st_free, sx, sy, tx, ty):  # pragma: no cover
    """Dense Dijkstra from S (node K) to T (node K+1) over the visibility graph.

    Returns (length, parent array). Linear-scan selection: O(K^2), no heap needed.
    """
    k = cx.shape[0]
    n = k + 2
    s = k
    t = k + 1
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    px = np.empty(n)
    py = np.empty(n)
    px[:k] = cx
    py[:k] = cy
    px[s] = sx
    py[s] = sy
    px[t] = tx
    py[t] = ty
    g[s] = 0.0
    while True:
        u = -1
        best = np.inf
        for v in range(n):
            if not closed[v] and g[v] < best:
                best = g[v]
                u = v
        if u == -1:
            return np.inf, parent
        if u == t:
            return g[t], parent
        closed[u] = True
        ux = px[u]
        uy = py[u]
        gu = g[u]
        for v in range(k):
            if closed[v]:
                continue
            if u == s:
                ok = los_s[v]
            else:
                ok = los[u, v]
            if ok:
                w = gu + math.hypot(px[v] - ux, py[v] - uy)
                if w < g[v]:
                    g[v] = w
                    parent[v] = u
        ok = st_free if u == s else los_t[u]
        if ok:
            w = gu + math.hypot(tx - ux, ty - uy)
            if w < g[t]:
                g[t] = w
                parent[t] = u


# =========================================================================== public helpers
def segment_distances_fast(p0: np.ndarray, p1: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """The numba twin of :func:`disinfect_env.geometry.segment_distances` (no culling)."""
    a = np.ascontiguousarray(np.asarray(p0, dtype=float).reshape(-1, 2))
    b = np.ascontiguousarray(np.asarray(p1, dtype=float).reshape(-1, 2))
    bx = np.ascontiguousarray(np.asarray(boxes, dtype=float).reshape(-1, 4))
    return _segment_distances(a, b, bx)


def segments_free_fast(
    p0: np.ndarray, p1: np.ndarray, boxes: np.ndarray, clearance: float = 0.0
) -> np.ndarray:
    """The numba twin of :func:`disinfect_env.geometry.segments_free` (with culling)."""
    a = np.ascontiguousarray(np.asarray(p0, dtype=float).reshape(-1, 2))
    b = np.ascontiguousarray(np.asarray(p1, dtype=float).reshape(-1, 2))
    bx = np.ascontiguousarray(np.asarray(boxes, dtype=float).reshape(-1, 4))
    return _segments_free(a, b, bx, float(clearance))


def segment_free(a: Point, b: Point, boxes: np.ndarray, clearance: float = 0.0) -> bool:
    """One segment a->b under the geometry rule (numba, culled)."""
    return bool(_seg_free(float(a[0]), float(a[1]), float(b[0]), float(b[1]), boxes,
                          float(clearance)))


class VisibilityCache:
    """All-pairs line of sight between the free cell centres of a map at one clearance.

    Attributes: ``centers`` (K, 2) in ``grid.free_centers()`` order, ``cell_index`` (H, W)
    int64 index of each free cell in ``centers`` (-1 for obstacles), ``labels`` (K,)
    4-connected component of each centre, ``los`` (K, K) bool (symmetric; the diagonal says
    whether the centre itself is farther than ``clearance`` from every obstacle),
    ``boxes`` and ``clearance``, ``build_time_s``.
    """

    def __init__(self, grid: GridMap, clearance: float = 0.0) -> None:
        t0 = time.perf_counter()
        self.clearance = float(clearance)
        self.shape = grid.shape
        self.boxes = np.ascontiguousarray(grid.boxes, dtype=float)
        rc = grid.free_cells()
        self.cells = rc
        self.centers = np.ascontiguousarray(grid.free_centers())
        idx = np.full(grid.shape, -1, dtype=np.int64)
        idx[rc[:, 0], rc[:, 1]] = np.arange(len(rc))
        self.cell_index = idx
        lab = grid.components()
        self.label_grid = np.asarray(lab)
        self.labels = np.ascontiguousarray(lab[rc[:, 0], rc[:, 1]].astype(np.int64))
        self.los = _all_pairs_los(self.centers[:, 0].copy(), self.centers[:, 1].copy(),
                                  self.labels, self.boxes, self.clearance)
        for a in (self.boxes, self.cells, self.centers, self.cell_index, self.labels, self.los):
            a.setflags(write=False)  # shared between planners through the cache
        self.build_time_s = time.perf_counter() - t0

    @property
    def n(self) -> int:
        return len(self.centers)

    def point_los(self, p: Point, to_point: bool = False) -> np.ndarray:
        """(K,) line of sight from point p to each centre (segment p->c; c->p if to_point)."""
        return _point_los(float(p[0]), float(p[1]), self.centers[:, 0].copy(),
                          self.centers[:, 1].copy(), self.boxes, self.clearance, to_point)

    def query(self, start: Point, goal: Point) -> tuple[np.ndarray, np.ndarray, bool]:
        """(los_s, los_t, st): segments start->centre, centre->goal, start->goal free."""
        los_s = self.point_los(start)
        los_t = self.point_los(goal, to_point=True)
        st = segment_free(start, goal, self.boxes, self.clearance)
        return los_s, los_t, st


_VIS_CACHE: OrderedDict[tuple, VisibilityCache] = OrderedDict()


def _occupancy_key(grid: GridMap) -> str:
    m = hashlib.sha1()
    m.update(np.asarray(grid.shape, dtype=np.int64).tobytes())
    m.update(grid.occupancy.tobytes())
    return m.hexdigest()


def get_visibility(grid: GridMap, clearance: float = 0.0) -> VisibilityCache:
    """The (LRU-cached, 8 entries) :class:`VisibilityCache` of ``grid`` at ``clearance``."""
    key = (_occupancy_key(grid), float(clearance))
    vis = _VIS_CACHE.get(key)
    if vis is not None:
        _VIS_CACHE.move_to_end(key)
        return vis
    vis = VisibilityCache(grid, clearance)
    _VIS_CACHE[key] = vis
    while len(_VIS_CACHE) > _CACHE_SIZE:
        _VIS_CACHE.popitem(last=False)
    return vis


def clear_visibility_cache() -> None:
    """Drop every cached visibility matrix (benchmarks use it to time cold builds)."""
    _VIS_CACHE.clear()


def dedupe(points: np.ndarray) -> np.ndarray:
    """Drop repeated consecutive points (a start or goal that coincides with a cell centre);
    the first and last points are always kept."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) <= 2:
        return p
    keep = np.ones(len(p), dtype=bool)
    keep[1:-1] = np.any(p[1:-1] != p[:-2], axis=1)
    if np.array_equal(p[-1], p[-2]):
        keep[-2] = False
    q = p[keep]
    return q if len(q) >= 2 else p[[0, -1]]


def drop_collinear(points: np.ndarray, boxes: np.ndarray, clearance: float) -> np.ndarray:
    """Remove interior points lying exactly on the straight line through their neighbours
    (cross product exactly 0, pointing forward), keeping a point if the merged segment would
    not pass the geometry rule (never happens for cell centres, checked anyway)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) <= 2:
        return p
    out = [p[0]]
    for i in range(1, len(p) - 1):
        a, b, c = out[-1], p[i], p[i + 1]
        d1 = b - a
        d2 = c - b
        cross = d1[0] * d2[1] - d1[1] * d2[0]
        dot = d1[0] * d2[0] + d1[1] * d2[1]
        if cross == 0.0 and dot > 0.0 and segment_free(a, c, boxes, clearance):
            continue
        out.append(b)
    out.append(p[-1])
    return np.array(out)


# =========================================================================== grid graph
class GridGraph:
    """8-connected graph over free cells (no corner cutting, every move checked under the
    geometry rule at ``clearance``) plus start node ``S = K`` and goal node ``T = K + 1``.

    ``adj[u]`` lists (v, weight) pairs. The start (goal) is joined to the centres of the cells
    in the 3x3 block around its own cell that it sees (segment start->c, resp. c->goal), and
    the two are joined directly if the goal's cell is in that block and the segment is free.
    """

    def __init__(self, grid: GridMap, start: Point, goal: Point, clearance: float) -> None:
        self.grid = grid
        self.clearance = float(clearance)
        boxes = np.ascontiguousarray(grid.boxes, dtype=float)
        self.boxes = boxes
        rc = grid.free_cells()
        k = len(rc)
        self.k = k
        self.cells = rc
        self.centers = np.ascontiguousarray(grid.free_centers())
        idx = np.full(grid.shape, -1, dtype=np.int64)
        idx[rc[:, 0], rc[:, 1]] = np.arange(k)
        self.cell_index = idx
        free = grid.occupancy == 0
        h, w = grid.shape
        # candidate moves (u, v) with no corner cutting
        us, vs, ws = [], [], []
        for dr, dc in _MOVES:
            r2 = rc[:, 0] + dr
            c2 = rc[:, 1] + dc
            ok = (r2 >= 0) & (r2 < h) & (c2 >= 0) & (c2 < w)
            ok[ok] &= free[r2[ok], c2[ok]]
            if dr != 0 and dc != 0:
                ra = rc[:, 0] + dr
                cb = rc[:, 1] + dc
                ok2 = ok.copy()
                ok2[ok] = free[ra[ok], rc[ok, 1]] & free[rc[ok, 0], cb[ok]]
                ok = ok2
            u = np.nonzero(ok)[0]
            us.append(u)
            vs.append(idx[r2[u], c2[u]])
            ws.append(np.full(len(u), SQRT2 if dr and dc else 1.0))
        u = np.concatenate(us)
        v = np.concatenate(vs)
        wt = np.concatenate(ws)
        if len(u):
            fr = _segments_free(self.centers[u], self.centers[v], boxes, self.clearance)
            u, v, wt = u[fr], v[fr], wt[fr]
        self.s = k
        self.t = k + 1
        self.start = (float(start[0]), float(start[1]))
        self.goal = (float(goal[0]), float(goal[1]))
        adj: list[list[tuple[int, float]]] = [[] for _ in range(k + 2)]
        for a, b, c in zip(u.tolist(), v.tolist(), wt.tolist(), strict=True):
            adj[a].append((b, c))
        sr, sc = grid.cell_of(start)
        tr, tc = grid.cell_of(goal)
        for r in range(sr - 1, sr + 2):
            for c in range(sc - 1, sc + 2):
                if 0 <= r < h and 0 <= c < w and idx[r, c] >= 0:
                    j = int(idx[r, c])
                    cj = self.centers[j]
                    if segment_free(self.start, cj, boxes, self.clearance):
                        adj[k].append((j, math.hypot(cj[0] - start[0], cj[1] - start[1])))
        for r in range(tr - 1, tr + 2):
            for c in range(tc - 1, tc + 2):
                if 0 <= r < h and 0 <= c < w and idx[r, c] >= 0:
                    j = int(idx[r, c])
                    cj = self.centers[j]
                    if segment_free(cj, self.goal, boxes, self.clearance):
                        adj[j].append((k + 1, math.hypot(goal[0] - cj[0], goal[1] - cj[1])))
        if abs(tr - sr) <= 1 and abs(tc - sc) <= 1 and segment_free(
            self.start, self.goal, boxes, self.clearance
        ):
            adj[k].append((k + 1, math.hypot(goal[0] - start[0], goal[1] - start[1])))
        self.adj = adj
        # the centres the goal is attached to (for the consistent octile heuristic)
        self.goal_links = [(j, wgt) for j in range(k) for (b, wgt) in adj[j] if b == k + 1]

    def point(self, u: int) -> tuple[float, float]:
        if u == self.s:
            return self.start
        if u == self.t:
            return self.goal
        c = self.centers[u]
        return (float(c[0]), float(c[1]))

    def points(self, nodes: list[int]) -> np.ndarray:
        return np.array([self.point(u) for u in nodes], dtype=float)


def _octile(ax: float, ay: float, bx: float, by: float) -> float:
    dx = abs(ax - bx)
    dy = abs(ay - by)
    return max(dx, dy) + (SQRT2 - 1.0) * min(dx, dy)


def _octile_heuristic(graph: GridGraph):
    """h(v) = min over goal-attached centres w of octile(v, w) + |w goal| (0 at the goal).

    Consistent: octile distance is a norm whose value on every 8-move equals the move's cost,
    so octile(., w) + const is consistent on grid moves and a minimum of consistent functions
    is consistent; on a link w -> goal h(w) <= |w goal| = cost + h(goal). h(start) = 0 (the
    start is expanded first, so its out-links need no bound). Hence A* returns Dijkstra's
    length.
    """
    links = [(graph.point(j), wgt) for j, wgt in graph.goal_links]
    t = graph.t

    def h(u: int) -> float:
        if u == t or u == graph.s:
            return 0.0
        x, y = graph.point(u)
        best = math.inf
        for (wx, wy), wgt in links:
            v = _octile(x, y, wx, wy) + wgt
            if v < best:
                best = v
        return best

    return h


def grid_search(graph: GridGraph, heuristic=None) -> tuple[float, list[int], int]:
    """A* (Dijkstra when ``heuristic`` is None) from S to T. Returns (g, nodes, expanded)."""
    s, t = graph.s, graph.t
    g = {s: 0.0}
    parent = {s: -1}
    closed = set()
    h = heuristic or (lambda u: 0.0)
    heap = [(h(s), 0.0, s)]
    expanded = 0
    while heap:
        f, gu, u = heapq.heappop(heap)
        if u in closed:
            continue
        if u == t:
            path = [t]
            while parent[path[-1]] != -1:
                path.append(parent[path[-1]])
            return gu, path[::-1], expanded
        closed.add(u)
        expanded += 1
        for v, w in graph.adj[u]:
            if v in closed:
                continue
            nv = gu + w
            if nv < g.get(v, math.inf):
                g[v] = nv
                parent[v] = u
                heapq.heappush(heap, (nv + h(v), nv, v))
    raise NoPathError("goal not reachable on the 8-connected grid")


def grid_cell_path(
    grid: GridMap, start: Point, goal: Point, clearance: float = 0.0
) -> np.ndarray:
    """The full (not simplified) 8-connected Dijkstra path as points: start, centres, goal."""
    graph = GridGraph(grid, start, goal, clearance)
    _, nodes, _ = grid_search(graph)
    return graph.points(nodes)


def _not_reachable(grid: GridMap, start: Point, goal: Point) -> bool:
    return not grid.is_reachable(start, goal)


# =========================================================================== planners
class _GridPlanner(BasePlanner):
    """Grid planners take only the base parameters (seed, clearance)."""


@register("dijkstra")
class DijkstraPlanner(_GridPlanner):
    """8-connected grid Dijkstra without corner cutting (collinear points dropped)."""

    def _plan(self, grid, start, goal, rng):
        if _not_reachable(grid, start, goal):
            raise NoPathError("start and goal lie in different free regions")
        graph = GridGraph(grid, start, goal, self.clearance)
        length, nodes, expanded = grid_search(graph)
        pts = drop_collinear(dedupe(graph.points(nodes)), graph.boxes, self.clearance)
        return pts, {"graph_length": length, "expanded": expanded, "cells": len(nodes) - 2}


@register("astar")
class AStarPlanner(_GridPlanner):
    """A* on the same 8-connected graph as ``dijkstra`` with a consistent octile heuristic."""

    def _plan(self, grid, start, goal, rng):
        if _not_reachable(grid, start, goal):
            raise NoPathError("start and goal lie in different free regions")
        graph = GridGraph(grid, start, goal, self.clearance)
        length, nodes, expanded = grid_search(graph, _octile_heuristic(graph))
        pts = drop_collinear(dedupe(graph.points(nodes)), graph.boxes, self.clearance)
        return pts, {"graph_length": length, "expanded": expanded, "cells": len(nodes) - 2}


@register("theta*")
class ThetaStarPlanner(_GridPlanner):
    """Basic Theta* (Nash et al. 2007) on the 8-connected graph, waypoints at centres."""

    def _plan(self, grid, start, goal, rng):
        if _not_reachable(grid, start, goal):
            raise NoPathError("start and goal lie in different free regions")
        graph = GridGraph(grid, start, goal, self.clearance)
        boxes, clr = graph.boxes, self.clearance
        s, t = graph.s, graph.t
        tx, ty = graph.goal

        def h(u: int) -> float:
            x, y = graph.point(u)
            return math.hypot(tx - x, ty - y)

        g = {s: 0.0}
        parent = {s: s}
        closed = set()
        heap = [(h(s), 0.0, s)]
        expanded = 0
        found = False
        while heap:
            _, gu, u = heapq.heappop(heap)
            if u in closed or gu > g[u]:
                continue
            if u == t:
                found = True
                break
            closed.add(u)
            expanded += 1
            pu = parent[u]
            ppt = graph.point(pu)
            for v, w in graph.adj[u]:
                if v in closed:
                    continue
                vpt = graph.point(v)
                if pu != u and segment_free(ppt, vpt, boxes, clr):
                    cand = g[pu] + math.hypot(vpt[0] - ppt[0], vpt[1] - ppt[1])
                    par = pu
                else:
                    cand = gu + w
                    par = u
                if cand < g.get(v, math.inf):
                    g[v] = cand
                    parent[v] = par
                    heapq.heappush(heap, (cand + h(v), cand, v))
        if not found:
            raise NoPathError("goal not reachable on the 8-connected grid")
        nodes = [t]
        while nodes[-1] != s:
            nodes.append(parent[nodes[-1]])
        pts = drop_collinear(dedupe(graph.points(nodes[::-1])), boxes, clr)
        return pts, {"graph_length": g[t], "expanded": expanded}


def optimal_path(
    grid: GridMap, start: Point, goal: Point, clearance: float = 0.0
) -> tuple[np.ndarray, float]:
    """Exact shortest valid path through free cell centres + start + goal, and its length.

    Raises NoPathError if none exists.
    """
    if _not_reachable(grid, start, goal):
        raise NoPathError("start and goal lie in different free regions")
    vis = get_visibility(grid, clearance)
    los_s, los_t, st = vis.query(start, goal)
    c = vis.centers
    length, parent = _vis_dijkstra(c[:, 0].copy(), c[:, 1].copy(), vis.los, los_s, los_t, st,
                                   float(start[0]), float(start[1]),
                                   float(goal[0]), float(goal[1]))
    if not np.isfinite(length):
        raise NoPathError(f"no collision-free path at clearance {clearance:g}")
    k = vis.n
    nodes = [k + 1]
    while nodes[-1] != k:
        nodes.append(int(parent[nodes[-1]]))
    nodes.reverse()
    pts = np.array([start] + [tuple(c[u]) for u in nodes[1:-1]] + [goal], dtype=float)
    return drop_collinear(dedupe(pts), vis.boxes, clearance), float(length)


@register("optimal")
class OptimalPlanner(_GridPlanner):
    """Exact optimum: Dijkstra over the visibility graph of free cell centres + start, goal."""

    def _plan(self, grid, start, goal, rng):
        pts, length = optimal_path(grid, start, goal, self.clearance)
        return pts, {"graph_length": length}
