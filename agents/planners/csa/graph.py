"""The radius graph: how the cuckoo search ranks nests on large maps.

At scale: the radius graph (what changes on large maps, and why)
-----------------------------------------------------------------
On the complete graph an evaluation costs O(D^2), and D grows with the map: on a 256x256
map ``csa`` has D of about 530 (``csa-memetic`` about 360), and a plan of the default budget
took minutes. So when D exceeds ``complete_max`` (``graph="auto"``, the default) the search
ranks nests by the same local search on the *radius graph*: the same nodes, an edge only
between two nodes at most ``R = sqrt(graph_neighbours * K / (pi D))`` cells apart (K the
free cells of the start's component: with D nodes spread over K cells a node has
``graph_neighbours`` others within R on average; R >= 1.5, see ``CSAConfig.graph_radius``).

This changes the fitness: a path may only use segments of length <= R, so a nest's
radius-graph fitness is >= its complete-graph fitness (the paper's), and a nest can be
infeasible on it while feasible on the complete graph. Everything else of Algorithm 1 is
unchanged (random nests, Levy flights, Eq. 8, greedy replacement, elitism, the budget), and
the memetic step ranks on the same graph (its candidate scores stay exact on it). The
returned path is the best nest re-scored by the paper's own local search on the complete
graph, so it is never longer than the nest's search fitness (``info["search_fitness"]``)
and, being a path through cell centres, never shorter than ``grid-optimal``.

The radius-graph search is A* with lazy edge evaluation over square buckets of side R
(O(D k log D) per evaluation for k neighbours, see ``_shortest_radius``). Line of sight of
centre pairs within R is cached in per-centre window bit planes (``Problem.set_radius``)
instead of the hash table, and most segments are decided by two O(length) cell walks
(``_quick_free_safe`` over a distance field, ``_quick_blocked``) before the exact box test;
both shortcuts agree with the geometry rule by construction (their docstrings; tests check
them against it).

A greedy caller passes a bound per nest (``Problem.evaluate(idx, bound)``: the old nest's
fitness for a Levy egg, the best so far in ``random-search``, a particle's personal best in
``pso-dls``): entries whose key reaches it are not pushed, so the search of a nest that cannot
be shorter stops early and the nest gets inf. Its decisions are those of the exact fitness
(a nest replaces another only if strictly shorter), so the search is the same, bit for bit;
on the 40 m floor plan at 0.03 m it took ``csa`` from 26 s to 18 s.

On every map where D <= complete_max nothing changes: the same nests, fitness and result,
bit for bit. At the defaults that is every start component of up to about 2800 free cells
for ``csa`` and 6400 for ``csa-memetic`` (paper20, rooms30, the maps of
bench/planner_quality.py and of the tests). ``graph="complete"`` keeps the complete graph
at every size, ``graph="radius"`` forces the radius graph. ``graph_neighbours = 24`` was
chosen by comparing 12, 16 and 24 on generated 256x256 maps of seed 1 (bench/scale.py
scores seed 0): 24 gave the shortest paths, fewer neighbours were faster.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from agents.planners.csa.kernels import _coords, _dist, _node_los, _win_bit, _win_state, _win_test


# ---------------------------------------------------------------- radius-graph local search
@njit(cache=True)
def _push(hk, hu, hv, size, key, u, v):  # pragma: no cover - numba
    """Push entry (key, u, v) on the binary min-heap of edge entries; new size. The arrays
    have room (the caller sizes them by _bucket_nodes's bound)."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= key:
            break
        hk[i] = hk[p]
        hu[i] = hu[p]
        hv[i] = hv[p]
        i = p
    hk[i] = key
    hu[i] = u
    hv[i] = v
    return size + 1


@njit(cache=True)
def _pop(hk, hu, hv, size):  # pragma: no cover - numba
    """Remove the entry of least key; returns (u, v, new size)."""
    u0 = hu[0]
    v0 = hv[0]
    size -= 1
    key = hk[size]
    u = hu[size]
    v = hv[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and hk[c + 1] < hk[c]:
            c += 1
        if hk[c] >= key:
            break
        hk[i] = hk[c]
        hu[i] = hu[c]
        hv[i] = hv[c]
        i = c
    if size > 0:
        hk[i] = key
        hu[i] = u
        hv[i] = v
    return u0, v0, size


@njit(cache=True)
def _bucket(x, radius, nb):  # pragma: no cover - numba
    b = int(x / radius)
    return nb - 1 if b > nb - 1 else b


@njit(cache=True)
def _bucket_nodes(idx, sc, radius, px, py, hx, head, nxt, cnt):  # pragma: no cover - numba
    """Local coordinates (_coords) and the buckets of a nest's nodes: squares of side
    ``radius``, ``head`` (rows, cols) chain heads, ``nxt`` the chains, ``cnt`` the counts.
    Returns a bound on the edge entries of one search (sum over nodes of the nodes in the
    3 x 3 buckets around them)."""
    n = idx.shape[0] + 2
    _coords(idx, sc, px, py, hx)
    nby, nbx = head.shape
    for i in range(nby):
        for j in range(nbx):
            head[i, j] = -1
            cnt[i, j] = 0
    for i in range(n):
        bx = _bucket(px[i], radius, nbx)
        by = _bucket(py[i], radius, nby)
        nxt[i] = head[by, bx]
        head[by, bx] = i
        cnt[by, bx] += 1
    bound = 0
    for i in range(nby):
        for j in range(nbx):
            if cnt[i, j]:
                m = 0
                for yy in range(max(i - 1, 0), min(i + 2, nby)):
                    for xx in range(max(j - 1, 0), min(j + 2, nbx)):
                        m += cnt[yy, xx]
                bound += cnt[i, j] * m
    return bound


@njit(cache=True)
def _shortest_radius(idx, sc, radius, dist, prev, done, px, py, hx, head, nxt, hk, hu, hv,
                     gv, bound):  # pragma: no cover - numba
    """The local search of :func:`_shortest` on the radius graph: the same nodes, an edge only
    between two nodes at most ``radius`` apart (buckets from :func:`_bucket_nodes`, which the
    caller runs first). A* with lazy edge evaluation: closing node u pushes an entry
    (g(u) + |uv| + h(v), u, v) for each open neighbour v whose edge is not known to be
    blocked; the line of sight of an entry is tested only when it is popped while v is open,
    and the first entry of v that passes closes v. With the consistent Euclidean heuristic
    that first entry is v's shortest distance (every other path to v has an entry of no
    smaller key), so the length is exact on this graph; the segments tested are those of
    the popped entries, not of every relaxation. ``hv`` holds v for an entry whose edge is
    known free, -1 - v for one still to test. ``gv[v]`` is the least g of v's entries known
    free: an entry of no smaller g is not pushed (v is closed by then, at that g). An entry
    of key >= ``bound`` is not pushed either: it lies on no path shorter than ``bound``, so
    the length is exact if below ``bound`` and inf otherwise."""
    n = idx.shape[0] + 2
    t = n - 1
    nby, nbx = head.shape
    for i in range(n):
        dist[i] = np.inf
        prev[i] = -1
        done[i] = False
        gv[i] = np.inf
    st, los_s, los_t = sc.st, sc.los_s, sc.los_t
    comp, known, free = sc.comp, sc.known, sc.free
    row, col, win, wknown, wfree = sc.row, sc.col, sc.win, sc.wknown, sc.wfree
    cx, cy, occ, cl, boxes, tile = sc.cx, sc.cy, sc.occ, sc.clearance, sc.boxes, sc.tile
    safe = sc.safe
    ntx, nty, tile_ptr, tile_box, stamp, counter = (sc.ntx, sc.nty, sc.tile_ptr, sc.tile_box,
                                                    sc.stamp, sc.counter)
    bits = known.shape[0] == comp.shape[0]
    dist[0] = 0.0
    u = 0
    size = 0
    while True:
        done[u] = True
        if u == t:
            return dist[t]
        du = dist[u]
        bx = _bucket(px[u], radius, nbx)
        by = _bucket(py[u], radius, nby)
        for yy in range(max(by - 1, 0), min(by + 2, nby)):
            for xx in range(max(bx - 1, 0), min(bx + 2, nbx)):
                v = head[yy, xx]
                while v >= 0:
                    if not done[v]:
                        e = _dist(px[u], py[u], px[v], py[v])
                        if e <= radius:
                            if u == 0:
                                ok = (1 if st else 0) if v == t else los_s[idx[v - 1]]
                            elif v == t:
                                ok = los_t[idx[u - 1]]
                            else:
                                a = idx[u - 1]
                                b = idx[v - 1]
                                if comp[a] != comp[b]:
                                    ok = 0
                                elif bits:
                                    m = np.uint64(1) << np.uint64(b & 63)
                                    if known[a, b >> 6] & m == 0:
                                        ok = -1
                                    else:
                                        ok = 1 if free[a, b >> 6] & m else 0
                                else:
                                    ok = _win_state(a, b, row, col, win, wknown, wfree)
                            g = du + e
                            if ok != 0 and g < gv[v] and g + hx[v] < bound:
                                if ok == 1:
                                    gv[v] = g
                                size = _push(hk, hu, hv, size, g + hx[v], u,
                                             v if ok == 1 else -1 - v)
                    v = nxt[v]
        # the next node to close: the least entry whose node is open and whose edge is free
        while True:
            if size == 0:
                return np.inf
            pu, pv, size = _pop(hk, hu, hv, size)
            v = pv if pv >= 0 else -1 - pv
            if done[v]:
                continue
            if pv < 0:
                q = -1
                if pu != 0 and v != t and win > 0:
                    a = min(idx[pu - 1], idx[v - 1])
                    b = max(idx[pu - 1], idx[v - 1])
                    q = _win_bit(a, b, row, col, win)
                if q >= 0:  # a window pair: tested here, without the Scene (_win_test)
                    if not _win_test(a, b, q, cx, cy, safe, occ, cl, boxes, tile, ntx, nty,
                                     tile_ptr, tile_box, stamp, counter, wknown, wfree):
                        continue
                elif not _node_los(pu, v, idx, sc):
                    continue
            dist[v] = dist[pu] + _dist(px[pu], py[pu], px[v], py[v])
            prev[v] = pu
            u = v
            break


@njit(cache=True)
def _radius_work(sc, radius, n):  # pragma: no cover - numba
    """Scratch arrays of the radius-graph search for nests of n nodes."""
    h, w = sc.occ.shape
    shape = (max(1, math.ceil(h / radius)), max(1, math.ceil(w / radius)))
    cap = 16 * n
    return (np.empty(shape, dtype=np.int64), np.empty(shape, dtype=np.int64),
            np.empty(n, dtype=np.int64), np.empty(cap), np.empty(cap, dtype=np.int64),
            np.empty(cap, dtype=np.int64), np.empty(n))


