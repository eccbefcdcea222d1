"""Sampling-based planners in continuous free space: PRM and RRT* (paper Sec. 4.2, Table 2).

Both sample points of the free space (farther than ``clearance`` from every obstacle square,
the map border included) and join them by straight segments that are collision-free under
the geometry rule of docs/design.md, so their paths are not tied to cell centres (``grid_based`` is
False; their gap to ``grid-optimal`` may dip below 0, never their gap to ``optimal``).

Collision tests run in the numba kernel of :mod:`disinfect_env.geometry` (the closed-slab /
corner-distance computation of its reference), conservative by ``1e-9`` world units (a
segment is accepted only if its distance to every box exceeds ``clearance + 1e-9``), so
whatever it accepts the exact test accepts too.


This module holds what both share (the free-space sampler, the collision kernels, the
unreachability test, shortcutting); the planners are :mod:`agents.planners.prm` and
:mod:`agents.planners.rrt_star`.

Budgets, failure and post-processing
------------------------------------
A query that :func:`provably_unreachable` rules out (exact 4-connectivity for
clearance < 0.5; for larger clearances an 8-connectivity test over the cells that can hold
a point farther than the clearance from every obstacle, a proof of unreachability when it
fails) raises :class:`~agents.base.NoPathError` at once. Both planners also take a
wall-clock budget ``time_limit_s`` (default 60 s, None = none), checked between RRT*'s
chunks of iterations and PRM's rounds while no path has been found; when it is spent they
raise NoPathError saying so (a found path is never cut short, so results stay
deterministic). Collision tests use a bucket index over the boxes
(:class:`~disinfect_env.geometry.BoxIndex`), with the same verdicts as the full scan.

Otherwise the budget grows until a path is found: PRM doubles its sample count up to
``max_rounds`` times; RRT*, still without a path after its budget, doubles the number of
iterations up to ``max_extensions`` times (stopping at the end of the extension in which the
goal was first reached). If PRM still fails on a query that is reachable (clearance < 0.5),
its roadmap is densified once with the usable free cell centres, each joined to its 8
neighbours (a completeness fallback; ``info["fallback"]``); for clearance < 0.5 that lattice
is connected exactly as ``grid.components`` says. A NoPathError is then raised only if even
that fails (or the budget is spent at clearance >= 0.5).

Both shortcut their paths by default (``shortcut=True``), as every practitioner does and as
OMPL's ``PathSimplifier`` does after a sampling planner: :func:`shortcut_path`, greedy
line-of-sight shortcutting (from each kept point jump to the farthest later point it sees,
under the same conservative collision test), so the result is valid whenever the raw path
is and, each jump replacing a sub-path by a straight segment, never longer.
``shortcut=False`` returns the raw roadmap or tree path (as the paper reports them).
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from agents.base import NoPathError, provably_unreachable
from disinfect_env.geometry import BoxIndex, seg_free_idx_nb
from disinfect_env.maps import GridMap

__all__ = ["REF_CELL_M", "default_iterations", "free_at_ref", "provably_unreachable",
           "shortcut_path"]

MARGIN = 1e-9  # conservative margin of the numba collision kernel (world units)


# --------------------------------------------------------------------------- numba kernels
@njit(cache=True, inline="always")
def _point_box(px: float, py: float, x0: float, y0: float, x1: float, y1: float) -> float:
    dx = max(max(x0 - px, px - x1), 0.0)
    dy = max(max(y0 - py, py - y1), 0.0)
    return math.hypot(dx, dy)


@njit(cache=True)
def _seg_clear(ax: float, ay: float, bx: float, by: float, idx, thr: float) -> bool:
    # pragma: no cover - jitted
    """True iff segment a-b is farther than ``thr`` from every box (geometry's kernel, culled
    by the bucket index ``idx`` = BoxIndex.arrays: the same verdicts)."""
    return seg_free_idx_nb(ax, ay, bx, by, idx[0], idx[1], idx[2], idx[3], thr)


@njit(cache=True)
def _segs_clear(p0: np.ndarray, p1: np.ndarray, idx, thr: float) -> np.ndarray:
    out = np.empty(p0.shape[0], dtype=np.bool_)
    for i in range(p0.shape[0]):
        out[i] = _seg_clear(p0[i, 0], p0[i, 1], p1[i, 0], p1[i, 1], idx, thr)
    return out


@njit(cache=True)
def _points_clear(p: np.ndarray, idx, thr: float) -> np.ndarray:
    """Point farther than ``thr`` from every box; only the boxes listed in the point's bucket
    can be within the index margin (>= thr) of it."""
    boxes, ptr, items, params = idx
    ox = params[0]
    oy = params[1]
    s = params[2]
    nx = int(params[3])
    ny = int(params[4])
    out = np.empty(p.shape[0], dtype=np.bool_)
    for i in range(p.shape[0]):
        bi = min(max(int(math.floor((p[i, 0] - ox) / s)), 0), nx - 1)
        bj = min(max(int(math.floor((p[i, 1] - oy) / s)), 0), ny - 1)
        q = bj * nx + bi
        ok = True
        for e in range(ptr[q], ptr[q + 1]):
            j = items[e]
            if _point_box(p[i, 0], p[i, 1], boxes[j, 0], boxes[j, 1], boxes[j, 2],
                          boxes[j, 3]) <= thr:
                ok = False
                break
        out[i] = ok
    return out


@njit(cache=True, inline="always")
def _bucket(x, y, cs, nbx, nby):
    bi = min(max(int(math.floor(x / cs)), 0), nbx - 1)
    bj = min(max(int(math.floor(y / cs)), 0), nby - 1)
    return bi, bj


@njit(cache=True)
def _nearest(nodes, head, nxt, cs, nbx, nby, xr, yr):  # pragma: no cover - jitted
    """(index, squared distance) of the node nearest to (xr, yr): the smallest index among
    the nearest, as a linear scan in index order finds it. Rings of buckets around the
    sample's bucket; after ring k every unseen node is at least (k - 1e-6) cs away."""
    bi, bj = _bucket(xr, yr, cs, nbx, nby)
    best = -1
    bd = np.inf
    kmax = max(nbx, nby)
    for k in range(kmax + 1):
        for j in range(bj - k, bj + k + 1):
            if j < 0 or j >= nby:
                continue
            step = 1 if (j == bj - k or j == bj + k) else 2 * k
            if step == 0:
                step = 1
            i = bi - k
            while i <= bi + k:
                if 0 <= i < nbx:
                    u = head[j * nbx + i]
                    while u != -1:
                        dx = nodes[u, 0] - xr
                        dy = nodes[u, 1] - yr
                        d2 = dx * dx + dy * dy
                        if d2 < bd or (d2 == bd and u < best):
                            bd = d2
                            best = u
                        u = nxt[u]
                i += step
        lim = (k - 1e-6) * cs
        if best >= 0 and lim > 0.0 and bd < lim * lim:
            break
    return best, bd


@njit(cache=True)
def _near(nodes, head, nxt, cs, nbx, nby, xn, yn, r2, near):  # pragma: no cover - jitted
    """Nodes within squared distance r2 of (xn, yn) into near[:count], ascending index."""
    r = math.sqrt(r2)
    i0, j0 = _bucket(xn - r, yn - r, cs, nbx, nby)
    i1, j1 = _bucket(xn + r, yn + r, cs, nbx, nby)
    i0 = max(i0 - 1, 0)
    j0 = max(j0 - 1, 0)
    i1 = min(i1 + 1, nbx - 1)
    j1 = min(j1 + 1, nby - 1)
    nn = 0
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            u = head[j * nbx + i]
            while u != -1:
                dx = nodes[u, 0] - xn
                dy = nodes[u, 1] - yn
                if dx * dx + dy * dy <= r2:
                    near[nn] = u
                    nn += 1
                u = nxt[u]
    # insertion sort: the linear scan visited them in index order
    for a in range(1, nn):
        v = near[a]
        b = a - 1
        while b >= 0 and near[b] > v:
            near[b + 1] = near[b]
            b -= 1
        near[b + 1] = v
    return nn


@njit(cache=True)
def _rrt_extend(nodes, parent, cost, child_head, child_next, n, samples, idx, thr, step,
                gamma, gx, gy, goal_r, cand, n_cand, dgoal, curve, near, stack, head, nxt,
                cs, nbx, nby):
    """Run one RRT* iteration per row of ``samples``; returns (n, n_cand).

    Arrays are preallocated for ``n + len(samples)`` nodes; ``curve[s]`` receives the best
    goal cost after iteration s (inf before the first solution). Nearest neighbour and the
    rewiring ball come from the bucket grid (head, nxt; bucket side cs >= the ball radius),
    with the tie-breaking of a linear scan, so the tree equals the brute-force one.
    """
    best = np.inf
    for c in range(n_cand):
        v = cost[cand[c]] + dgoal[cand[c]]
        if v < best:
            best = v
    for s in range(samples.shape[0]):
        xr = samples[s, 0]
        yr = samples[s, 1]
        inear, bd = _nearest(nodes, head, nxt, cs, nbx, nby, xr, yr)
        dist = math.sqrt(bd)
        if dist == 0.0:
            curve[s] = best
            continue
        if dist > step:
            xn = nodes[inear, 0] + (xr - nodes[inear, 0]) * (step / dist)
            yn = nodes[inear, 1] + (yr - nodes[inear, 1]) * (step / dist)
        else:
            xn = xr
            yn = yr
        if not _seg_clear(nodes[inear, 0], nodes[inear, 1], xn, yn, idx, thr):
            curve[s] = best
            continue
        m = n + 1
        r = min(gamma * math.sqrt(math.log(m) / m), step)
        r2 = r * r
        nn = _near(nodes, head, nxt, cs, nbx, nby, xn, yn, r2, near)
        # choose parent
        p = inear
        cmin = cost[inear] + math.hypot(xn - nodes[inear, 0], yn - nodes[inear, 1])
        for k in range(nn):
            j = near[k]
            if j == inear:
                continue
            cj = cost[j] + math.hypot(xn - nodes[j, 0], yn - nodes[j, 1])
            if cj < cmin and _seg_clear(nodes[j, 0], nodes[j, 1], xn, yn, idx, thr):
                p = j
                cmin = cj
        new = n
        nodes[new, 0] = xn
        nodes[new, 1] = yn
        parent[new] = p
        cost[new] = cmin
        child_head[new] = -1
        child_next[new] = child_head[p]
        child_head[p] = new
        bi, bj = _bucket(xn, yn, cs, nbx, nby)
        nxt[new] = head[bj * nbx + bi]
        head[bj * nbx + bi] = new
        n += 1
        # rewire
        for k in range(nn):
            j = near[k]
            if j == p:
                continue
            cj = cmin + math.hypot(xn - nodes[j, 0], yn - nodes[j, 1])
            if cj < cost[j] and _seg_clear(xn, yn, nodes[j, 0], nodes[j, 1], idx, thr):
                old = parent[j]
                # unlink j from its old parent's children
                prev = -1
                c = child_head[old]
                while c != j:
                    prev = c
                    c = child_next[c]
                if prev == -1:
                    child_head[old] = child_next[j]
                else:
                    child_next[prev] = child_next[j]
                parent[j] = new
                child_next[j] = child_head[new]
                child_head[new] = j
                delta = cj - cost[j]
                cost[j] = cj
                top = 0
                c = child_head[j]
                while c != -1:
                    stack[top] = c
                    top += 1
                    c = child_next[c]
                while top > 0:
                    top -= 1
                    u = stack[top]
                    cost[u] += delta
                    c = child_head[u]
                    while c != -1:
                        stack[top] = c
                        top += 1
                        c = child_next[c]
        dg = math.hypot(gx - xn, gy - yn)
        if dg <= goal_r and _seg_clear(xn, yn, gx, gy, idx, thr):
            cand[n_cand] = new
            dgoal[new] = dg
            n_cand += 1
        best = np.inf
        for c in range(n_cand):
            v = cost[cand[c]] + dgoal[cand[c]]
            if v < best:
                best = v
        curve[s] = best
    return n, n_cand



# --------------------------------------------------------------------------- helpers
def _sample_free(rng: np.random.Generator, m: int, W: int, H: int, idx, thr: float
                 ) -> np.ndarray:
    """``m`` uniform points of the free space (distance > thr to every box), rejection."""
    out = []
    have = 0
    scale = np.array([W, H], dtype=float)
    tries = 0
    while have < m:
        cand = rng.random((max(2 * (m - have), 64), 2)) * scale
        ok = cand[_points_clear(cand, idx, thr)]
        out.append(ok)
        have += len(ok)
        tries += 1
        if tries > 10_000 and have == 0:  # pragma: no cover - validate_query rules it out
            raise NoPathError("no free point to sample at this clearance")
    return np.vstack(out)[:m] if out else np.empty((0, 2))


def _index(grid: GridMap, thr: float) -> tuple:
    """Bucket index of the map's boxes with a margin covering ``thr`` (BoxIndex.arrays)."""
    return BoxIndex(grid.boxes, margin=thr + 1e-6).arrays


_WARM = False


def _warmup() -> None:
    """Load (or compile) the numba kernels once per process, outside the timed plan()."""
    global _WARM
    if _WARM:
        return
    idx = BoxIndex(np.array([[1.0, 1.0, 2.0, 2.0]]), margin=MARGIN + 1e-6).arrays
    p = np.array([[0.5, 0.5], [2.5, 0.5]])
    _segs_clear(p[:1], p[1:], idx, MARGIN)
    _points_clear(p, idx, MARGIN)
    z = np.zeros(4)
    i = np.full(4, -1, dtype=np.int64)
    nodes = np.zeros((4, 2))
    nodes[0] = (0.5, 0.5)
    head = np.full(4, -1, dtype=np.int64)
    head[0] = 0
    _rrt_extend(nodes, i.copy(), z.copy(), i.copy(), i.copy(), 1, p.copy(), idx, MARGIN, 1.0,
                1.0, 2.5, 0.5, 1.0, np.zeros(4, dtype=np.int64), 0, z.copy(), np.empty(2),
                np.empty(4, dtype=np.int64), np.empty(4, dtype=np.int64), head, i.copy(), 2.0,
                2, 2)
    _WARM = True


def _free_area(grid: GridMap) -> float:
    return float((grid.occupancy == 0).sum())


def shortcut_path(points: np.ndarray, boxes: np.ndarray, clearance: float = 0.0) -> np.ndarray:
    """Greedy line-of-sight shortcutting: from each kept point, jump to the farthest later
    point it sees (conservative numba test). The result is valid if the input is."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    thr = clearance + MARGIN
    idx = BoxIndex(boxes, margin=thr + 1e-6).arrays
    out = [pts[0]]
    i = 0
    last = len(pts) - 1
    while i < last:
        j = last
        while j > i + 1 and not _seg_clear(pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1], idx,
                                           thr):
            j -= 1
        out.append(pts[j])
        i = j
    return np.array(out)


def _unique_rows(e: np.ndarray) -> np.ndarray:
    """np.unique(e, axis=0) for (E, 2) non-negative int pairs, via one int64 key per row
    (same lexicographic order, much faster)."""
    e = np.asarray(e, dtype=np.int64).reshape(-1, 2)
    if len(e) == 0:
        return e
    base = int(e.max()) + 1
    key = np.unique(e[:, 0] * base + e[:, 1])
    return np.column_stack([key // base, key % base])


def _dedupe(pts: np.ndarray) -> np.ndarray:
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
    out = pts[keep]
    return out if len(out) >= 2 else np.vstack([pts[0], pts[-1]])


#: metres per cell below which the sampling planners' defaults count floor area, not cells
REF_CELL_M = 0.1


def free_at_ref(grid: GridMap) -> int:
    """The free cells of ``grid``, or on a map finer than ``REF_CELL_M`` the free cells a
    ``REF_CELL_M`` map of the same floor would have (free cells x (cell_size / REF_CELL_M)^2):
    a sampling planner's budget is a property of the floor, not of the map's resolution.
    Maps of 0.1 m cells or coarser (every map of the suite): the free cells."""
    free = int((grid.occupancy == 0).sum())
    scale = (float(grid.cell_size) / REF_CELL_M) ** 2
    return max(1, int(round(free * scale))) if scale < 1.0 else free


def default_iterations(n_free: int) -> int:
    """RRT*'s default iteration budget for a map with ``n_free`` free cells:
    max(3000, min(8 n_free, 16000 + 2 n_free)): 8 per free cell on small maps (as before),
    2 per free cell beyond 2667 cells, where a tree that dense costs more in rewiring than it
    gains in length."""
    return max(3000, min(8 * n_free, 16000 + 2 * n_free))


class _Clock:
    """Wall-clock budget; raises NoPathError naming the planner once it is spent."""

    def __init__(self, name: str, limit: float | None) -> None:
        self.name = name
        self.limit = limit
        self.t0 = time.perf_counter()

    def check(self, what: str) -> None:
        if self.limit is not None and time.perf_counter() - self.t0 > self.limit:
            raise NoPathError(
                f"{self.name}: time budget of {self.limit:g} s spent without a path ({what})"
            )

