"""The fitness of a nest (the paper's Sec. 2.3 Dijkstra local search) and the per-query problem.

Fitness (Sec. 2.3): the complete graph on {S, wp_1 .. wp_D, T}, edge weight the Euclidean
length if the straight segment is collision-free under the geometry rule (with the
planner's clearance) and infinity otherwise; the fitness is the shortest S -> T path length
through any subset of the waypoints, in any order, infinite if there is none. It is computed
by A* with the Euclidean distance to T as heuristic (consistent, so the length is the
shortest one) on the dense graph, O((D+2)^2), and a segment's line of sight is tested only
when the segment would improve a tentative distance (an exact shortcut: a segment that
cannot improve the distance cannot change the result). All N nests are scored by one numba
kernel. One *fitness evaluation* is one nest scored this way (``info["evaluations"]``).
On large maps (D > ``complete_max``) the nests are ranked on a radius graph instead (see
"At scale" in :mod:`agents.planners.csa.graph`).

"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy import ndimage

from agents.planners.csa.graph import _bucket_nodes, _radius_work, _shortest_radius
from agents.planners.csa.kernels import (
    Scene,
    _bits_state,
    _coords,
    _dist,
    _gnode_los,
    _node_los,
    _seg_free,
    obstacle_edt,
    safe_field,
)
from agents.planners.grid_search import grid_cell_path
from agents.planners.visibility import dedupe, drop_collinear
from disinfect_env.geometry import CULL_EPS
from disinfect_env.maps import GridMap, Point

_TILE = 4.0  # tile side of the box index, in cells
_CACHE_MAX = 1 << 23  # slots of the line-of-sight hash table (per query)
_DENSE_MAX = 8192  # up to this many free centres the line-of-sight cache is two K x K bit planes
_WIN_MAX_BYTES = 1 << 29  # cap of the window planes of the radius graph (Problem.set_radius)
DOMAINS = ("auto", "free", "medial")  # where nests' waypoints live (Problem, "domain")
RIM_CELLS = 1.5  # rim width of the medial domain (Problem._medial_domain; algorithm.py tuning)


@njit(cache=True)
def _shortest(idx, sc, dist, prev, done, px, py, hx, bound):  # pragma: no cover - numba
    """Sec. 2.3 local search: shortest S -> T length over {S, wp_1..wp_D, T} (A*, Euclidean
    heuristic, lazy line of sight); inf if T is unreachable or its length is not below
    ``bound`` (the search stops once no open node has g + h < bound: with the consistent
    heuristic no path through it is shorter). ``prev`` holds the tree."""
    n = idx.shape[0] + 2
    t = n - 1
    _coords(idx, sc, px, py, hx)
    for i in range(n):
        dist[i] = np.inf
        prev[i] = -1
        done[i] = False
    dist[0] = 0.0
    st, los_s, los_t = sc.st, sc.los_s, sc.los_t
    comp, known, free = sc.comp, sc.known, sc.free
    nk = comp.shape[0]
    bits = known.shape[0] == nk
    while True:
        u = -1
        best = np.inf
        for v in range(n):
            if not done[v] and dist[v] + hx[v] < best:
                best = dist[v] + hx[v]
                u = v
        if u == -1 or best >= bound:
            return np.inf
        if u == t:
            return dist[t]
        done[u] = True
        du = dist[u]
        for v in range(1, n):
            if done[v]:
                continue
            w = du + _dist(px[u], py[u], px[v], py[v])
            if w < dist[v] and w + hx[v] < bound:
                # the cached state (in hash mode -1: _los_pair rejects cheaply before the
                # table)
                if u == 0:
                    ok = (1 if st else 0) if v == t else los_s[idx[v - 1]]
                elif v == t:
                    ok = los_t[idx[u - 1]]
                else:
                    ok = _bits_state(idx[u - 1], idx[v - 1], comp, bits, known, free)
                if ok == 1 or (ok < 0 and _node_los(u, v, idx, sc)):
                    dist[v] = w
                    prev[v] = u



@njit(cache=True)
def _search(idx, sc, radius, dist, prev, done, px, py, hx, bound):  # pragma: no cover - numba
    """The local search on the complete graph (radius = inf) or on the radius graph (inf if
    not below ``bound``)."""
    if radius == np.inf:
        return _shortest(idx, sc, dist, prev, done, px, py, hx, bound)
    head, cnt, nxt, hk, hu, hv, gv = _radius_work(sc, radius, idx.shape[0] + 2)
    entries = _bucket_nodes(idx, sc, radius, px, py, hx, head, nxt, cnt)
    if entries > hk.shape[0]:
        hk = np.empty(entries)
        hu = np.empty(entries, dtype=np.int64)
        hv = np.empty(entries, dtype=np.int64)
    return _shortest_radius(idx, sc, radius, dist, prev, done, px, py, hx, head, nxt, hk, hu,
                            hv, gv, bound)


@njit(cache=True)
def _evaluate(nests, sc, radius, bounds):  # pragma: no cover - numba
    """Fitness of every nest (rows of global centre indices), (N,), on the complete graph
    (radius = inf) or the radius graph; inf for a nest whose fitness is not below its entry
    of ``bounds`` (exact otherwise)."""
    n_nests, d = nests.shape
    out = np.empty(n_nests)
    dist = np.empty(d + 2)
    prev = np.empty(d + 2, dtype=np.int64)
    done = np.empty(d + 2, dtype=np.bool_)
    px = np.empty(d + 2)
    py = np.empty(d + 2)
    hx = np.empty(d + 2)
    if radius == np.inf:
        for i in range(n_nests):
            out[i] = _shortest(nests[i], sc, dist, prev, done, px, py, hx, bounds[i])
        return out
    head, cnt, nxt, hk, hu, hv, gv = _radius_work(sc, radius, d + 2)
    for i in range(n_nests):
        entries = _bucket_nodes(nests[i], sc, radius, px, py, hx, head, nxt, cnt)
        if entries > hk.shape[0]:
            hk = np.empty(entries)
            hu = np.empty(entries, dtype=np.int64)
            hv = np.empty(entries, dtype=np.int64)
        out[i] = _shortest_radius(nests[i], sc, radius, dist, prev, done, px, py, hx, head,
                                  nxt, hk, hu, hv, gv, bounds[i])
    return out


@njit(cache=True)
def _path_nodes(idx, sc, radius, bound):  # pragma: no cover - numba
    """(length, used waypoint slots in path order) of one nest (graph and bound as in
    _search)."""
    d = idx.shape[0]
    dist = np.empty(d + 2)
    prev = np.empty(d + 2, dtype=np.int64)
    done = np.empty(d + 2, dtype=np.bool_)
    px = np.empty(d + 2)
    py = np.empty(d + 2)
    hx = np.empty(d + 2)
    length = _search(idx, sc, radius, dist, prev, done, px, py, hx, bound)
    slots = np.empty(d, dtype=np.int64)
    m = 0
    if np.isfinite(length):
        u = prev[d + 1]
        while u > 0:
            slots[m] = u - 1
            m += 1
            u = prev[u]
    return length, slots[:m][::-1].copy()


@njit(cache=True)
def _pull(nodes, sc):  # pragma: no cover - numba
    """Greedy string pulling of a global node path (-1 = S first, -2 = T last): from each
    kept node jump to the farthest later node it sees. Returns the kept interior nodes."""
    out = np.empty(nodes.shape[0], dtype=np.int64)
    m = 0
    i = 0
    last = nodes.shape[0] - 1
    while i < last:
        j = last
        while j > i + 1 and not _gnode_los(nodes[i], nodes[j], sc):
            j -= 1
        if nodes[j] != -2:
            out[m] = nodes[j]
            m += 1
        i = j
    return out[:m].copy()


# =========================================================================== problem
@njit(cache=True)
def _clear_centres(cand, sc):  # pragma: no cover - numba
    """For each centre index in ``cand``: is the centre itself farther than the clearance
    from every obstacle (the geometry rule's test of a zero-length segment)?"""
    out = np.zeros(cand.shape[0], dtype=np.bool_)
    tests = sc.counter[2]
    for q in range(cand.shape[0]):
        x = sc.cx[cand[q]]
        y = sc.cy[cand[q]]
        out[q] = _seg_free(x, y, x, y, sc)
    sc.counter[2] = tests  # not line-of-sight tests of the search
    return out


def medial_cells(grid: GridMap, separation: float) -> np.ndarray:
    """(H, W) bool: the free cells on the medial axis of the free space, by the feature
    transform: of two neighbouring free cells (4- or diagonal neighbours) whose nearest
    obstacle cells (the border counts as obstacle) lie more than ``separation`` cells apart,
    the one farther from the obstacles is marked. Such a pair straddles a line equidistant
    from two distinct walls: the middle of a corridor, of a door, of a room. A pair whose
    nearest obstacles are closer than ``separation`` is a spur from a wall's corner and is
    not marked."""
    free = grid.occupancy == 0
    d, (ri, ci) = ndimage.distance_transform_edt(np.pad(free, 1, constant_values=False),
                                                 return_indices=True)
    d = d[1:-1, 1:-1]
    ri = ri[1:-1, 1:-1].astype(float)
    ci = ci[1:-1, 1:-1].astype(float)
    h, w = free.shape
    out = np.zeros((h, w), dtype=bool)
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = (slice(0, h - dr), slice(max(0, -dc), w - max(0, dc)))
        b = (slice(dr, h), slice(max(0, dc), w - max(0, -dc)))
        apart = (ri[a] - ri[b]) ** 2 + (ci[a] - ci[b]) ** 2 > separation ** 2
        apart &= free[a] & free[b]
        first = d[a] >= d[b]
        out[a] |= apart & first
        out[b] |= apart & ~first
    return out


def _box_tiles(boxes: np.ndarray, margin: float, tile: float, ntx: int,
               nty: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR index tile -> boxes whose bounding box grown by ``margin`` touches the tile."""
    def span(lo: np.ndarray, hi: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        a = np.clip(np.floor((lo - margin) / tile).astype(np.int64), 0, n - 1)
        b = np.clip(np.floor((hi + margin) / tile).astype(np.int64), 0, n - 1)
        return a, b

    xa, xb = span(boxes[:, 0], boxes[:, 2], ntx)
    ya, yb = span(boxes[:, 1], boxes[:, 3], nty)
    tiles, ids = [], []
    for k in range(len(boxes)):
        tx, ty = np.meshgrid(np.arange(xa[k], xb[k] + 1), np.arange(ya[k], yb[k] + 1))
        t = (ty * ntx + tx).ravel()
        tiles.append(t)
        ids.append(np.full(len(t), k, dtype=np.int64))
    t = np.concatenate(tiles) if tiles else np.zeros(0, np.int64)
    i = np.concatenate(ids) if ids else np.zeros(0, np.int64)
    order = np.argsort(t, kind="stable")
    counts = np.bincount(t, minlength=ntx * nty)
    ptr = np.zeros(ntx * nty + 1, dtype=np.int64)
    np.cumsum(counts, out=ptr[1:])
    return ptr, np.ascontiguousarray(i[order])


class Problem:
    """Per-query data: the kernel inputs (:class:`Scene`), snapping table, component."""

    def __init__(self, grid: GridMap, start: Point, goal: Point, clearance: float,
                 domain: str = "free") -> None:
        if domain not in DOMAINS:
            raise ValueError(f"waypoint_domain must be one of {DOMAINS}, got {domain!r}")
        h, w = grid.shape
        self.h, self.w = h, w
        self.start = start
        self.goal = goal
        self.boxes = np.ascontiguousarray(grid.boxes, dtype=float)
        self.clearance = float(clearance)
        self.radius = math.inf  # edge radius of the fitness graph (see set_radius)
        lab = np.asarray(grid.components())
        in_comp = lab == int(lab[grid.cell_of(start)])
        self.component_cells = int(in_comp.sum())  # free cells of the start's component
        ntx = max(1, math.ceil(w / _TILE))
        nty = max(1, math.ceil(h / _TILE))
        self._tiles = (ntx, nty, *_box_tiles(self.boxes, self.clearance + CULL_EPS, _TILE,
                                             ntx, nty))
        if domain == "auto":
            domain = "medial" if self.clearance >= 1.0 else "free"
        self.domain = domain
        self._edt = obstacle_edt(grid.occupancy)  # once per query: the domain and the Scene
        self._safe = safe_field(grid.occupancy, self._edt)
        mask = self._medial_domain(grid, lab, in_comp) if domain == "medial" else None
        # the centres the kernels know: every free cell ("free"), the domain ("medial")
        rc = grid.free_cells() if mask is None else np.argwhere(mask)
        self._build(grid, lab, rc)
        if mask is None:
            mask = in_comp
        self.comp_idx = self.cell_index[mask]  # row-major order
        self.sample_idx = self.comp_idx  # where random waypoints are drawn
        _, (ri, ci) = ndimage.distance_transform_edt(~mask, return_indices=True)
        self.snap_table = self.cell_index[ri, ci]

    def _build(self, grid: GridMap, lab: np.ndarray, rc: np.ndarray) -> None:
        """The Scene over the centres of cells ``rc`` (rows, cols; row-major)."""
        k = len(rc)
        cell_index = np.full(grid.shape, -1, dtype=np.int64)
        cell_index[rc[:, 0], rc[:, 1]] = np.arange(k)
        self.cell_index = cell_index
        comp = np.ascontiguousarray(lab[rc[:, 0], rc[:, 1]].astype(np.int64))
        ntx, nty, ptr, tb = self._tiles
        dense = k <= _DENSE_MAX
        cap = 2 if dense else 1 << min(_CACHE_MAX.bit_length() - 1, (k * k).bit_length())
        planes = (k, (k + 63) // 64) if dense else (1, 1)
        start, goal = self.start, self.goal
        self.sc = Scene(
            cx=np.ascontiguousarray(rc[:, 1] + 0.5, dtype=float),
            cy=np.ascontiguousarray(rc[:, 0] + 0.5, dtype=float),
            row=np.ascontiguousarray(rc[:, 0], dtype=np.int64),
            col=np.ascontiguousarray(rc[:, 1], dtype=np.int64),
            cell_index=cell_index, occ=np.ascontiguousarray(grid.occupancy, dtype=np.int8),
            safe=self._safe,
            comp=comp, scomp=int(lab[grid.cell_of(start)]), boxes=self.boxes,
            clearance=self.clearance, tile=_TILE, ntx=ntx, nty=nty, tile_ptr=ptr,
            tile_box=tb, stamp=np.zeros(len(self.boxes), dtype=np.int64),
            counter=np.zeros(3, dtype=np.int64),
            known=np.zeros(planes, dtype=np.uint64), free=np.zeros(planes, dtype=np.uint64),
            keys=np.full(cap, -1, dtype=np.int64),
            vals=np.zeros(cap, dtype=np.int8), win=0, wknown=np.zeros((1, 1), np.uint64),
            wfree=np.zeros((1, 1), np.uint64), los_s=np.full(k, -1, dtype=np.int8),
            los_t=np.full(k, -1, dtype=np.int8), st=False,
            sx=float(start[0]), sy=float(start[1]), tx=float(goal[0]), ty=float(goal[1]),
        )
        st = bool(_seg_free(self.sc.sx, self.sc.sy, self.sc.tx, self.sc.ty, self.sc))
        self.sc = self.sc._replace(st=st)

    def _medial_domain(self, grid: GridMap, lab: np.ndarray, in_comp: np.ndarray) -> np.ndarray:
        """The cells of the "medial" waypoint domain: cells of the start's component on the
        medial axis (:func:`medial_cells`, separation max(2, clearance) cells) or on the rim
        of the robot's free space (centre to nearest obstacle centre at most clearance + 0.5
        + RIM_CELLS: where shortest paths bend round corners) whose centre is clear of every
        obstacle by the clearance (exact); the clear centres of the component if none of
        those is clear, the component if none is clear."""
        d = self._edt
        # the centre is within d - 0.5 of the nearest obstacle cell: a cheap exclusion
        near = in_comp & (d - 0.5 > self.clearance)
        med = near & medial_cells(grid, max(2.0, self.clearance))
        if RIM_CELLS > 0:
            med |= near & (d - 0.5 <= self.clearance + RIM_CELLS)
        for cand in (med, near):
            if cand.any():
                self._build(grid, lab, np.argwhere(cand))  # a scene to test them with
                ok = _clear_centres(np.arange(len(self.sc.cx)), self.sc)
                if ok.any():
                    clear = np.zeros_like(in_comp)
                    clear[self.sc.row[ok], self.sc.col[ok]] = True
                    return clear
        return in_comp

    def set_radius(self, radius: float) -> None:
        """Rank nests on the graph of edge ``radius`` (inf: complete). On a map of more than
        _DENSE_MAX free centres a finite radius also allocates the window planes (every
        centre pair within floor(radius) + 1 cells in both coordinates gets two bits, so the
        radius graph's lookups skip the hash table), unless they would take more than
        _WIN_MAX_BYTES."""
        self.radius = float(radius)
        k = len(self.sc.cx)
        if k <= _DENSE_MAX or not math.isfinite(self.radius):
            return
        win = int(math.floor(self.radius)) + 1
        words = (win + win * (2 * win + 1) + 63) // 64
        if 2 * 8 * k * words > _WIN_MAX_BYTES:
            return
        self.sc = self.sc._replace(win=win, wknown=np.zeros((k, words), np.uint64),
                                   wfree=np.zeros((k, words), np.uint64))

    @property
    def los_tests(self) -> int:
        return int(self.sc.counter[2])

    def snap(self, pos: np.ndarray) -> np.ndarray:
        """Nearest component centre index of each waypoint; pos (..., 2) -> (...)."""
        c = np.clip(np.floor(pos[..., 0]).astype(np.int64), 0, self.w - 1)
        r = np.clip(np.floor(pos[..., 1]).astype(np.int64), 0, self.h - 1)
        return self.snap_table[r, c]

    def coords(self, idx: np.ndarray) -> np.ndarray:
        return np.stack([self.sc.cx[idx], self.sc.cy[idx]], axis=-1)

    def clip(self, pos: np.ndarray) -> np.ndarray:
        pos[..., 0] = np.clip(pos[..., 0], 0.0, float(self.w))
        pos[..., 1] = np.clip(pos[..., 1], 0.0, float(self.h))
        return pos

    def evaluate(self, idx: np.ndarray, bound: float | np.ndarray | None = None) -> np.ndarray:
        """Fitness (Sec. 2.3 local search) of nests ``idx`` (N, D) of centre indices, on the
        graph of radius ``self.radius`` (inf: the complete graph). ``bound`` (a number or
        one per nest; None: inf): a nest whose fitness is not below its bound gets inf, one
        below it its exact fitness; the search of such a nest stops early. A caller that
        only keeps a nest shorter than the one it would replace (greedy replacement) gets
        the same decisions, faster."""
        idx = np.ascontiguousarray(idx, dtype=np.int64)
        b = np.full(len(idx), np.inf) if bound is None else np.broadcast_to(
            np.asarray(bound, dtype=float), (len(idx),))
        return _evaluate(idx, self.sc, self.radius, np.ascontiguousarray(b, dtype=float))

    def path_nodes(self, idx: np.ndarray, radius: float | None = None,
                   bound: float = math.inf) -> tuple[float, np.ndarray]:
        r = self.radius if radius is None else float(radius)
        return _path_nodes(np.ascontiguousarray(idx, dtype=np.int64), self.sc, r, float(bound))

    def los_nodes(self, a: int, b: int) -> bool:
        """Line of sight between path nodes: -1 = start, -2 = goal, else a centre index."""
        return bool(_gnode_los(int(a), int(b), self.sc))

    def path_points(self, idx: np.ndarray,
                    known: float = math.inf) -> tuple[float, np.ndarray]:
        """(length, polyline S, used waypoints, T) of one nest on the complete graph (the
        paper's local search, whatever graph the search ranks nests by), duplicates and
        collinear points dropped. ``known``: the nest's fitness on the graph the search
        ranked it by, if any; the complete graph's is no longer, so the search skips every
        route that cannot beat it (a relative 1e-9 of slack against rounding)."""
        bound = known * (1.0 + 1e-9) + 1e-9
        length, slots = self.path_nodes(idx, math.inf, bound)
        used = np.asarray(idx)[slots]
        pts = np.vstack([np.array(self.start, dtype=float)[None], self.coords(used),
                         np.array(self.goal, dtype=float)[None]])
        return float(length), drop_collinear(dedupe(pts), self.boxes, self.clearance)


def dijkstra_waypoints(prob: Problem, grid: GridMap, clearance: float, d: int) -> np.ndarray:
    """Centre indices for the Dijkstra-seeded nest: the line-of-sight-pulled turning points
    of the 8-connected Dijkstra path (greedy farthest visible path node), topped up to ``d``
    with path cells evenly spaced along it. Raises NoPathError without a grid path."""
    pts = grid_cell_path(grid, prob.start, prob.goal, clearance)
    path = [int(prob.cell_index[grid.cell_of((float(p[0]), float(p[1])))]) for p in pts[1:-1]]
    ends = (tuple(prob.start), tuple(prob.goal))
    path = [u for u in path if (float(prob.sc.cx[u]), float(prob.sc.cy[u])) not in ends]
    key = _pull(np.array([-1, *path, -2], dtype=np.int64), prob.sc).tolist()
    chosen = list(key)
    keyset = set(key)
    rest = [u for u in path if u not in keyset]
    extra = max(d, len(key)) - len(chosen)
    if extra > 0 and rest:
        pick = np.unique(np.linspace(0, len(rest) - 1, min(extra, len(rest))).round().astype(int))
        chosen += [rest[p] for p in pick]
    return np.array(chosen, dtype=np.int64)

