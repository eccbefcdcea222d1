"""Line of sight between free cell centres, shared by the grid planners, ``grid-optimal``, ``csa``.

Nodes and the geometry rule (docs/design.md)
--------------------------------------------
Every planner here works on the node set *free cell centres + the exact start and goal
points*, so a returned path begins exactly at the start and ends exactly at the goal. A
straight segment between two nodes is an edge iff it is collision-free under the geometry rule
(distance to every closed obstacle square, border included, greater than ``clearance``). The
segment/box distance is evaluated by a numba kernel that performs the same floating-point
operations, in the same order, as :func:`disinfect_env.geometry.segment_distances`, so every
edge used here is accepted by :func:`~disinfect_env.geometry.path_is_valid` (the tests check
that the kernel agrees with the geometry module on random segments, bit for bit).

Line of sight between centres (:class:`VisibilityCache`)
--------------------------------------------------------
The all-pairs line-of-sight matrix between free cell centres is computed once per
(occupancy, clearance) by a numba kernel with bounding-box culling (a box whose gap to the
segment's bounding box exceeds ``clearance + 1e-9`` cannot be within ``clearance`` of the
segment) and kept in a small LRU cache. The key is the occupancy alone (shape + bytes) and the
clearance, not ``GridMap.content_hash()``, because the matrix does not depend on start, goal or
cell size; new queries on the same map reuse it. ``csa`` and the reference optimum use it.

:func:`dense_dijkstra` is the dense-matrix kernel shared with other modules (the small-map
visibility-graph search of :mod:`agents.planners.grid_optimal`, and the memetic step of
:mod:`agents.planners.csa.memetic`).
"""

from __future__ import annotations

import hashlib
import time
from collections import OrderedDict

import numpy as np
from numba import njit

from disinfect_env.geometry import BoxIndex
from disinfect_env.geometry import seg_free_idx_nb as _seg_free_idx
from disinfect_env.geometry import seg_free_nb as _seg_free
from disinfect_env.geometry import segment_distances_nb as _segment_distances
from disinfect_env.geometry import segments_free_nb as _segments_free
from disinfect_env.maps import GridMap, Point

_CACHE_SIZE = 8


# =========================================================================== numba kernels
@njit(cache=True)
def _all_pairs_los(px, py, comp, boxes, clearance):  # pragma: no cover - numba
    """(K, K) symmetric line-of-sight matrix between points; pairs in different components
    are blocked without a test (the argument is in :mod:`agents.planners.grid_optimal`)."""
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


def segment_free_in(idx: BoxIndex, a, b, clearance: float) -> bool:
    """Whether segment a-b is collision-free with ``clearance``, tested through the box index."""
    return bool(_seg_free_idx(float(a[0]), float(a[1]), float(b[0]), float(b[1]), *idx.arrays,
                              float(clearance)))

