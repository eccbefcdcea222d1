"""Grid planners: 8-connected Dijkstra, A* and Theta*.

References
----------
* Dijkstra, E. W. (1959). A note on two problems in connexion with graphs.
* Hart, Nilsson & Raphael (1968). A formal basis for the heuristic determination of minimum
  cost paths (A*); octile heuristic as in Sturtevant (2012), grid benchmarks.
* Nash, Daniel, Koenig & Felner (2007). Theta*: any-angle path planning on grids.
* Lozano-Perez & Wesley (1979). Visibility graphs for collision-free paths.
* Paper Sec. 2.1: waypoints at free cell centres, path length = Eq. 2.

The node set and the geometry rule are those of :mod:`agents.planners.visibility`.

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

Speed
-----
Dijkstra and A* run in one numba kernel over CSR arrays (:func:`csr_search`, a binary heap
with the (f, g, node) order of the first version's heapq, so the same paths); segment tests
go through a bucket index over the boxes (:func:`~agents.planners.visibility.box_index`, same
verdicts as the full scan).
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit

from agents.base import BasePlanner, NoPathError, register
from agents.planners.visibility import box_index, dedupe, drop_collinear, segment_free_in
from disinfect_env.geometry import segments_free_idx_nb as _segments_free_idx
from disinfect_env.maps import GridMap, Point

SQRT2 = math.sqrt(2.0)
_MOVES = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


# =========================================================================== heap kernels
@njit(cache=True, inline="always")
def _less(f1, g1, u1, f2, g2, u2):  # pragma: no cover - numba
    if f1 != f2:
        return f1 < f2
    if g1 != g2:
        return g1 < g2
    return u1 < u2


@njit(cache=True)
def _push(hf, hg, hu, size, f, g, u):  # pragma: no cover - numba
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if _less(f, g, u, hf[p], hg[p], hu[p]):
            hf[i] = hf[p]
            hg[i] = hg[p]
            hu[i] = hu[p]
            i = p
        else:
            break
    hf[i] = f
    hg[i] = g
    hu[i] = u
    return size + 1


@njit(cache=True)
def _pop(hf, hg, hu, size):  # pragma: no cover - numba
    """Remove the root; returns the new size (the caller read the root before)."""
    size -= 1
    f = hf[size]
    g = hg[size]
    u = hu[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and _less(hf[c + 1], hg[c + 1], hu[c + 1], hf[c], hg[c], hu[c]):
            c += 1
        if _less(hf[c], hg[c], hu[c], f, g, u):
            hf[i] = hf[c]
            hg[i] = hg[c]
            hu[i] = hu[c]
            i = c
        else:
            break
    if size > 0:
        hf[i] = f
        hg[i] = g
        hu[i] = u
    return size


@njit(cache=True)
def csr_search(ptr, nbr, wt, h, s, t):  # pragma: no cover - numba
    """A* (Dijkstra when ``h`` is all zeros) over a CSR graph from node s to node t.

    ``ptr`` (n + 1,), ``nbr``/``wt`` (E,): the out-edges of u are nbr[ptr[u]:ptr[u + 1]] with
    weights wt[...]; ``h`` (n,) a consistent heuristic. The open list is a binary heap ordered
    by (f, g, node) (a total order: the same pops as Python's heapq on those tuples); a
    label is replaced only by a strictly smaller one, edges relaxed in CSR order. Returns
    (g_t, parent (n,), expanded, g); g_t = inf if t is unreachable; with t = -1 the search
    runs to exhaustion and g holds every node's distance.
    """
    n = ptr.shape[0] - 1
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    cap = nbr.shape[0] + 1
    hf = np.empty(cap)
    hg = np.empty(cap)
    hu = np.empty(cap, dtype=np.int64)
    g[s] = 0.0
    size = _push(hf, hg, hu, 0, h[s], 0.0, s)
    expanded = 0
    while size > 0:
        gu = hg[0]
        u = hu[0]
        size = _pop(hf, hg, hu, size)
        if closed[u]:
            continue
        if u == t:
            return gu, parent, expanded, g
        closed[u] = True
        expanded += 1
        for e in range(ptr[u], ptr[u + 1]):
            v = nbr[e]
            if closed[v]:
                continue
            nv = gu + wt[e]
            if nv < g[v]:
                g[v] = nv
                parent[v] = u
                size = _push(hf, hg, hu, size, nv + h[v], nv, v)
    return np.inf, parent, expanded, g



# =========================================================================== grid graph
class GridGraph:
    """8-connected graph over free cells (no corner cutting, every move checked under the
    geometry rule at ``clearance``) plus start node ``S = K`` and goal node ``T = K + 1``.

    Stored as CSR arrays ``ptr`` (K + 3,), ``nbr``, ``wt``: the out-edges of u in the order
    of the moves (-1,-1), (-1,0), ..., (1,1), then the start/goal links. The start (goal) is
    joined to the centres of the cells in the 3x3 block around its own cell that it sees
    (segment start->c, resp. c->goal), and the two are joined directly if the goal's cell is
    in that block and the segment is free.
    """

    def __init__(self, grid: GridMap, start: Point, goal: Point, clearance: float) -> None:
        self.grid = grid
        self.clearance = float(clearance)
        self.index = box_index(grid, self.clearance)
        self.boxes = self.index.boxes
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
        us, vs, ws = [], [], []
        for dr, dc in _MOVES:
            r2 = rc[:, 0] + dr
            c2 = rc[:, 1] + dc
            ok = (r2 >= 0) & (r2 < h) & (c2 >= 0) & (c2 < w)
            ok[ok] &= free[r2[ok], c2[ok]]
            if dr != 0 and dc != 0:
                ok2 = ok.copy()
                ok2[ok] = free[r2[ok], rc[ok, 1]] & free[rc[ok, 0], c2[ok]]
                ok = ok2
            u = np.nonzero(ok)[0]
            us.append(u)
            vs.append(idx[r2[u], c2[u]])
            ws.append(np.full(len(u), SQRT2 if dr and dc else 1.0))
        u = np.concatenate(us)
        v = np.concatenate(vs)
        wt = np.concatenate(ws)
        if len(u):
            fr = _segments_free_idx(self.centers[u], self.centers[v], *self.index.arrays,
                                    self.clearance)
            u, v, wt = u[fr], v[fr], wt[fr]
        self.s = k
        self.t = k + 1
        self.start = (float(start[0]), float(start[1]))
        self.goal = (float(goal[0]), float(goal[1]))
        eu, ev, ew = [], [], []
        sr, sc = grid.cell_of(start)
        tr, tc = grid.cell_of(goal)
        for r in range(sr - 1, sr + 2):
            for c in range(sc - 1, sc + 2):
                if 0 <= r < h and 0 <= c < w and idx[r, c] >= 0:
                    j = int(idx[r, c])
                    cj = self.centers[j]
                    if segment_free_in(self.index, self.start, cj, self.clearance):
                        eu.append(k)
                        ev.append(j)
                        ew.append(math.hypot(cj[0] - start[0], cj[1] - start[1]))
        for r in range(tr - 1, tr + 2):
            for c in range(tc - 1, tc + 2):
                if 0 <= r < h and 0 <= c < w and idx[r, c] >= 0:
                    j = int(idx[r, c])
                    cj = self.centers[j]
                    if segment_free_in(self.index, cj, self.goal, self.clearance):
                        eu.append(j)
                        ev.append(k + 1)
                        ew.append(math.hypot(goal[0] - cj[0], goal[1] - cj[1]))
        if abs(tr - sr) <= 1 and abs(tc - sc) <= 1 and segment_free_in(
            self.index, self.start, self.goal, self.clearance
        ):
            eu.append(k)
            ev.append(k + 1)
            ew.append(math.hypot(goal[0] - start[0], goal[1] - start[1]))
        self.goal_links = [(j, wgt) for j, b, wgt in zip(eu, ev, ew, strict=True) if b == k + 1
                           and j < k]
        u = np.concatenate([u, np.asarray(eu, dtype=np.int64)])
        v = np.concatenate([v, np.asarray(ev, dtype=np.int64)])
        wt = np.concatenate([wt, np.asarray(ew, dtype=float)])
        order = np.argsort(u, kind="stable")  # per node: move order, then the links
        self.nbr = np.ascontiguousarray(v[order], dtype=np.int64)
        self.wt = np.ascontiguousarray(wt[order], dtype=float)
        self.ptr = np.zeros(k + 3, dtype=np.int64)
        np.cumsum(np.bincount(u, minlength=k + 2), out=self.ptr[1:])

    @property
    def n(self) -> int:
        return self.k + 2

    def neighbors(self, u: int) -> list[tuple[int, float]]:
        a, b = self.ptr[u], self.ptr[u + 1]
        return list(zip(self.nbr[a:b].tolist(), self.wt[a:b].tolist(), strict=True))

    @property
    def adj(self) -> list[list[tuple[int, float]]]:
        """Adjacency lists (v, weight) per node (built on demand from the CSR arrays)."""
        return [self.neighbors(u) for u in range(self.n)]

    def point(self, u: int) -> tuple[float, float]:
        if u == self.s:
            return self.start
        if u == self.t:
            return self.goal
        c = self.centers[u]
        return (float(c[0]), float(c[1]))

    def points(self, nodes: list[int]) -> np.ndarray:
        return np.array([self.point(u) for u in nodes], dtype=float)


def _octile_heuristic(graph: GridGraph) -> np.ndarray:
    """h(v) = min over goal-attached centres w of octile(v, w) + |w goal| (0 at S and T).

    Consistent: octile distance is a norm whose value on every 8-move equals the move's cost,
    so octile(., w) + const is consistent on grid moves and a minimum of consistent functions
    is consistent; on a link w -> goal h(w) <= |w goal| = cost + h(goal). h(start) = 0 (the
    start is expanded first, so its out-links need no bound). Hence A* returns Dijkstra's
    length.
    """
    h = np.full(graph.n, np.inf)
    c = graph.centers
    for j, wgt in graph.goal_links:
        wx, wy = graph.point(j)
        dx = np.abs(c[:, 0] - wx)
        dy = np.abs(c[:, 1] - wy)
        v = np.maximum(dx, dy) + (SQRT2 - 1.0) * np.minimum(dx, dy) + wgt
        np.minimum(h[: graph.k], v, out=h[: graph.k])
    h[graph.s] = 0.0
    h[graph.t] = 0.0
    return h


def grid_search(graph: GridGraph, heuristic: np.ndarray | None = None
                ) -> tuple[float, list[int], int]:
    """A* (Dijkstra when ``heuristic`` is None) from S to T. Returns (g, nodes, expanded)."""
    h = np.zeros(graph.n) if heuristic is None else np.ascontiguousarray(heuristic, dtype=float)
    g, parent, expanded, _ = csr_search(graph.ptr, graph.nbr, graph.wt, h, graph.s, graph.t)
    if not np.isfinite(g):
        raise NoPathError("goal not reachable on the 8-connected grid")
    path = [graph.t]
    while parent[path[-1]] != -1:
        path.append(int(parent[path[-1]]))
    return float(g), path[::-1], int(expanded)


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
        index, clr = graph.index, self.clearance
        s, t = graph.s, graph.t
        tx, ty = graph.goal
        ptr, nbr, wt = graph.ptr.tolist(), graph.nbr.tolist(), graph.wt.tolist()
        pts = graph.centers.tolist() + [list(graph.start), list(graph.goal)]

        def h(u: int) -> float:
            x, y = pts[u]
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
            ppt = pts[pu]
            for e in range(ptr[u], ptr[u + 1]):
                v = nbr[e]
                if v in closed:
                    continue
                vpt = pts[v]
                if pu != u and segment_free_in(index, ppt, vpt, clr):
                    cand = g[pu] + math.hypot(vpt[0] - ppt[0], vpt[1] - ppt[1])
                    par = pu
                else:
                    cand = gu + wt[e]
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
        out = drop_collinear(dedupe(graph.points(nodes[::-1])), graph.boxes, clr)
        return out, {"graph_length": g[t], "expanded": expanded}


#: max over directions of octile length / Euclidean length (at 22.5 degrees)
OCTILE_RATIO = math.sqrt(4.0 - 2.0 * SQRT2)

