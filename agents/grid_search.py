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
    larger clearance only removes free space. The search itself (:func:`optimal_path`) is an
    A* over that graph restricted to a band of nodes that can lie on an optimal path, with
    edges tested lazily (no K x K matrix; the exactness argument is in its docstring). The
    first version's dense Dijkstra over the all-pairs matrix is kept as
    :func:`optimal_path_all_pairs`, the reference the tests compare with on small maps.

Speed
-----
Dijkstra and A* run in one numba kernel over CSR arrays (:func:`csr_search`, a binary heap
with the (f, g, node) order of the first version's heapq, so the same paths); segment tests
go through a bucket index over the boxes (:func:`box_index`, same verdicts as the full scan).
:func:`dense_dijkstra` is the dense-matrix kernel shared with other modules (the small-map
visibility-graph search here, and the memetic step of agents/csa.py).

Line of sight between centres (:class:`VisibilityCache`)
--------------------------------------------------------
The all-pairs line-of-sight matrix between free cell centres is computed once per
(occupancy, clearance) by a numba kernel with bounding-box culling (a box whose gap to the
segment's bounding box exceeds ``clearance + 1e-9`` cannot be within ``clearance`` of the
segment) and kept in a small LRU cache. The key is the occupancy alone (shape + bytes) and the
clearance, not ``GridMap.content_hash()``, because the matrix does not depend on start, goal or
cell size; new queries on the same map reuse it. ``csa`` and the reference optimum use it.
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
from disinfect_env.geometry import BoxIndex
from disinfect_env.geometry import seg_blocker_idx_nb as _seg_blocker_idx
from disinfect_env.geometry import seg_box_distance_nb as _seg_box_distance
from disinfect_env.geometry import seg_free_idx_nb as _seg_free_idx
from disinfect_env.geometry import seg_free_nb as _seg_free
from disinfect_env.geometry import segment_distances_nb as _segment_distances
from disinfect_env.geometry import segments_free_idx_nb as _segments_free_idx
from disinfect_env.geometry import segments_free_nb as _segments_free
from disinfect_env.maps import GridMap, Point
from disinfect_env.metrics import path_length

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
def dense_dijkstra(w, src, sink, excl, dist, parent, done):  # pragma: no cover - numba
    """Dijkstra over a dense (n, n) weight matrix ``w`` (``inf`` = no edge) from node ``src``.

    ``excl`` (-1: none) is removed from the graph; ``sink`` (-1: none) is entered but never
    left, so the distances are those of paths with the sink at most at their end. Fills
    ``dist`` (inf where unreachable), ``parent`` (-1 for the source and unreached nodes) and
    uses ``done`` as scratch. Linear-scan selection: O(n^2), no heap (dense graphs).
    Ties: the lowest-numbered node of least distance is settled first; a distance is only
    replaced by a strictly smaller one.
    """
    n = w.shape[0]
    for i in range(n):
        dist[i] = np.inf
        parent[i] = -1
        done[i] = False
    if excl >= 0:
        done[excl] = True
    dist[src] = 0.0
    while True:
        u = -1
        best = np.inf
        for v in range(n):
            if not done[v] and dist[v] < best:
                best = dist[v]
                u = v
        if u == -1:
            return
        done[u] = True
        if u == sink:
            continue
        du = dist[u]
        for v in range(n):
            if not done[v]:
                x = du + w[u, v]
                if x < dist[v]:
                    dist[v] = x
                    parent[v] = u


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


# =========================================================================== spatial index
_INDEX_CACHE: OrderedDict[tuple, BoxIndex] = OrderedDict()


def box_index(grid: GridMap, clearance: float = 0.0) -> BoxIndex:
    """The (LRU-cached) :class:`~disinfect_env.geometry.BoxIndex` of ``grid.boxes`` whose
    margin covers ``clearance``: its segment tests equal ``seg_free_nb``'s bit for bit."""
    key = (_occupancy_key(grid), float(clearance))
    idx = _INDEX_CACHE.get(key)
    if idx is None:
        idx = BoxIndex(grid.boxes, margin=float(clearance) + 1e-6)
        _INDEX_CACHE[key] = idx
        while len(_INDEX_CACHE) > 4 * _CACHE_SIZE:
            _INDEX_CACHE.popitem(last=False)
    else:
        _INDEX_CACHE.move_to_end(key)
    return idx


def _free(idx: BoxIndex, a, b, clearance: float) -> bool:
    return bool(_seg_free_idx(float(a[0]), float(a[1]), float(b[0]), float(b[1]), *idx.arrays,
                              float(clearance)))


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
                    if _free(self.index, self.start, cj, self.clearance):
                        eu.append(k)
                        ev.append(j)
                        ew.append(math.hypot(cj[0] - start[0], cj[1] - start[1]))
        for r in range(tr - 1, tr + 2):
            for c in range(tc - 1, tc + 2):
                if 0 <= r < h and 0 <= c < w and idx[r, c] >= 0:
                    j = int(idx[r, c])
                    cj = self.centers[j]
                    if _free(self.index, cj, self.goal, self.clearance):
                        eu.append(j)
                        ev.append(k + 1)
                        ew.append(math.hypot(goal[0] - cj[0], goal[1] - cj[1]))
        if abs(tr - sr) <= 1 and abs(tc - sc) <= 1 and _free(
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
                if pu != u and _free(index, ppt, vpt, clr):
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


def optimal_path(
    grid: GridMap, start: Point, goal: Point, clearance: float = 0.0
) -> tuple[np.ndarray, float]:
    """Exact shortest valid path through free cell centres + start + goal, and its length.

    Method (no K x K matrix; see the module docstring for the graph): A* over the visibility
    graph restricted to a band of candidate nodes, with lazily tested edges.

    1. Upper bound U: the 8-connected Dijkstra path shortcut greedily by line of sight (a
       valid path through centres, so U >= L*, the optimum).
    2. Lower bounds: d_t(v) = 8-connected distance from the goal's cell to v's cell over the
       free cells with *every* diagonal allowed (a relaxation). A collision-free segment
       touches only free closed squares, and the cells it crosses form a monotone chain of
       free cells that diagonal moves shorten to the segment's octile length, at most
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
    free = grid.occupancy == 0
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
        while j > i + 1 and not _free(index, pts[i], pts[j], clearance):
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


@register("optimal")
class OptimalPlanner(_GridPlanner):
    """Exact optimum over free cell centres + start, goal (:func:`optimal_path`)."""

    def _plan(self, grid, start, goal, rng):
        pts, length = optimal_path(grid, start, goal, self.clearance)
        return pts, {"graph_length": length, **optimal_path.last_info}
