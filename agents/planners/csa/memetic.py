"""The memetic step of ``csa-memetic`` (not in the paper).

The memetic step (``csa-memetic`` only)
---------------------------------------
A nest is polished by waypoint moves: each waypoint its Dijkstra path uses is tried at every
free centre within ``memetic_radius`` cells (Chebyshev) and the best strictly shorter
candidate is applied, until a round over the used waypoints finds nothing (see ``_memetic``;
candidates are scored exactly in O(D) from two Dijkstra trees of the nest (by
:func:`agents.planners.visibility.dense_dijkstra` on the nest's weight matrix), and each scored
candidate counts as one fitness evaluation, as does the re-scoring of an applied move). With
``memetic_scope="all"`` every feasible nest is polished once after it changes, with "best"
only the best nest, each iteration. Polishing never lengthens a nest, so Alg. 1's best
fitness stays monotone. ``memetic_insert=True`` also tries each candidate in an unused slot.
The seeded nest: the line-of-sight-pulled turning points of the 8-connected ``dijkstra``
path, topped up with path cells evenly spaced along it (D is raised if the pulled path needs
more waypoints).

"""

from __future__ import annotations

import numpy as np
from numba import njit

from agents.planners.csa.fitness import _path_nodes
from agents.planners.csa.kernels import (
    _bits_state,
    _dist,
    _local_state,
    _los_goal,
    _los_pair,
    _los_start,
    _node_coords,
    _node_los,
)
from agents.planners.visibility import dense_dijkstra


# ---------------------------------------------------------------- memetic kernels
# Per nest the memetic step keeps the local coordinates px, py and the dense weight matrix w
# (n x n): w[i, j] = |ij| if i, j are at most the graph radius apart and see each other,
# else inf. Its shortest paths are agents.planners.visibility.dense_dijkstra's.
@njit(cache=True)
def _row_weights(i, idx, sc, px, py, w, gr):  # pragma: no cover - numba
    """Row/column i of w from the line-of-sight caches, testing the pairs not yet known;
    inf (no edge) for pairs farther apart than the graph radius ``gr`` (inf: the complete
    graph)."""
    n = idx.shape[0] + 2
    st, los_s, los_t = sc.st, sc.los_s, sc.los_t
    comp, known, free, keys, vals = sc.comp, sc.known, sc.free, sc.keys, sc.vals
    row, col, win, wknown, wfree = sc.row, sc.col, sc.win, sc.wknown, sc.wfree
    for j in range(n):
        e = _dist(px[i], py[i], px[j], py[j])
        if j == i or e > gr:
            e = np.inf
        else:
            q = _local_state(i, j, idx, st, los_s, los_t, comp, known, free, keys, vals, row,
                             col, win, wknown, wfree)
            if q == 0 or (q < 0 and not _node_los(i, j, idx, sc)):
                e = np.inf
        w[i, j] = e
        w[j, i] = e


@njit(cache=True)
def _weights(idx, sc, px, py, w, gr):  # pragma: no cover - numba
    """Local coordinates and the weight matrix of a nest (edges of the graph of radius
    ``gr``)."""
    _node_coords(idx, sc, px, py)
    for i in range(idx.shape[0] + 2):
        _row_weights(i, idx, sc, px, py, w, gr)


@njit(cache=True)
def _set_slot(s, c, idx, sc, px, py, w, gr):  # pragma: no cover - numba
    """Put centre c into slot s and refresh row/column s + 1."""
    idx[s] = c
    i = s + 1
    px[i] = sc.cx[c]
    py[i] = sc.cy[c]
    _row_weights(i, idx, sc, px, py, w, gr)


@njit(cache=True)
def _sssp(src, excl, w, dist, parent, done):  # pragma: no cover - numba
    """Distances from S (src = 0) or from T (src = n-1) with node ``excl`` removed (-1:
    none). The other terminal is a sink (entered, never left), so the distances are those of
    S -> slots* paths (resp. slots* -> T paths), as in the fitness."""
    n = w.shape[0]
    dense_dijkstra(w, src, n - 1 if src == 0 else 0, excl, dist, parent, done)


@njit(cache=True)
def _through(cands, count, excl, idx, sc, ds, dt, px, py, out,
             gr):  # pragma: no cover - numba
    """out[q] = shortest S -> T length through centre cands[q] (q < count) added to the nest
    without node ``excl``, given distances ds from S and dt to T in that nest:
    min_u ds[u] + |u c| + min_v |c v| + dt[v] over nodes u, v within the graph radius ``gr``
    of c (inf: the complete graph). Exact: a walk through c splits at c into an
    S -> c and a c -> T part, and a shortest walk is a path. (One call per batch: a call per
    candidate that passes the Scene costs more than the candidate.)"""
    n = idx.shape[0] + 2
    comp, known, free = sc.comp, sc.known, sc.free
    los_s, los_t = sc.los_s, sc.los_t
    nk = comp.shape[0]
    bits = known.shape[0] == nk
    for qq in range(count):
        out[qq] = np.inf
        c = cands[qq]
        x = sc.cx[c]
        y = sc.cy[c]
        a = np.inf
        for u in range(n - 1):
            if u == excl or not ds[u] < a:
                continue
            e = _dist(px[u], py[u], x, y)
            val = ds[u] + e
            if e <= gr and val < a:
                if u == 0:
                    q = los_s[c]
                    ok = q == 1 or (q < 0 and _los_start(c, sc))
                else:
                    e = idx[u - 1]
                    q = _bits_state(e, c, comp, bits, known, free)
                    ok = q == 1 or (q < 0 and _los_pair(e, c, sc))
                if ok:
                    a = val
        if a == np.inf:
            continue
        b = np.inf
        for v in range(1, n):
            if v == excl or not dt[v] < b:
                continue
            e = _dist(x, y, px[v], py[v])
            val = e + dt[v]
            if e <= gr and val < b:
                if v == n - 1:
                    q = los_t[c]
                    ok = q == 1 or (q < 0 and _los_goal(c, sc))
                else:
                    e = idx[v - 1]
                    q = _bits_state(e, c, comp, bits, known, free)
                    ok = q == 1 or (q < 0 and _los_pair(e, c, sc))
                if ok:
                    b = val
        out[qq] = a + b


@njit(cache=True)
def _candidate_lengths(idx, slot, cands, sc, gr):  # pragma: no cover - numba
    """Fitness of the nest with ``idx[slot]`` replaced by each candidate centre, scored as the
    memetic step does: min(length without the slot, shortest path through c)."""
    n = idx.shape[0] + 2
    px = np.empty(n)
    py = np.empty(n)
    ds = np.empty(n)
    dt = np.empty(n)
    done = np.empty(n, dtype=np.bool_)
    parent = np.empty(n, dtype=np.int64)
    w = np.empty((n, n))
    _weights(idx, sc, px, py, w, gr)
    e = slot + 1
    _sssp(0, e, w, ds, parent, done)
    _sssp(n - 1, e, w, dt, parent, done)
    out = np.empty(cands.shape[0])
    _through(cands, cands.shape[0], e, idx, sc, ds, dt, px, py, out, gr)
    return np.minimum(out, ds[n - 1])


@njit(cache=True)
def _neighbours(c, sc, radius, out):  # pragma: no cover - numba
    """Free centres of the start's component within ``radius`` cells (Chebyshev) of centre
    c, row by row; returns how many were written to ``out``."""
    h, w = sc.cell_index.shape
    r0 = sc.row[c]
    c0 = sc.col[c]
    m = 0
    for dr in range(-radius, radius + 1):
        r = r0 + dr
        if r < 0 or r >= h:
            continue
        for dc in range(-radius, radius + 1):
            if dr == 0 and dc == 0:
                continue
            q = c0 + dc
            if q < 0 or q >= w:
                continue
            k = sc.cell_index[r, q]
            if k >= 0 and sc.comp[k] == sc.scomp:
                out[m] = k
                m += 1
    return m


@njit(cache=True)
def _best_for_slot(s, spare, idx, sc, cand, m, px, py, w, ds, dt, done, parent,
                   gr):  # pragma: no cover - numba
    """Best (length, target slot, centre) among the moves of slot s to its candidates
    cand[:m] and the inserts of those into slot ``spare`` (-1: none)."""
    n = idx.shape[0] + 2
    best = np.inf
    best_slot = -1
    best_c = -1
    e = s + 1
    _sssp(0, e, w, ds, parent, done)
    _sssp(n - 1, e, w, dt, parent, done)
    base = ds[n - 1]
    out = np.empty(m)
    _through(cand, m, e, idx, sc, ds, dt, px, py, out, gr)
    for q in range(m):
        c = cand[q]
        val = min(base, out[q])
        if val < best:
            best = val
            best_slot = s
            best_c = c
    if spare >= 0:
        e = spare + 1
        _sssp(0, e, w, ds, parent, done)
        _sssp(n - 1, e, w, dt, parent, done)
        _through(cand, m, e, idx, sc, ds, dt, px, py, out, gr)
        for q in range(m):
            c = cand[q]
            val = out[q]
            if val < best:
                best = val
                best_slot = spare
                best_c = c
    return best, best_slot, best_c


@njit(cache=True)
def _memetic(idx, sc, radius, max_moves, insert, budget, gr):  # pragma: no cover - numba
    """Waypoint moves of one nest (in place) until no move shortens its path.

    The waypoint slots used by the nest's Dijkstra path are visited round-robin in path
    order. For slot s the candidates are the free centres within ``radius`` cells of it: c
    replaces s ("move") or, if ``insert`` and the nest has an unused slot, c goes into that
    unused slot ("insert": the local search may then use both s and c). The slot's best
    candidate is applied if strictly shorter; the search stops when a full round over the
    used slots finds nothing, after ``max_moves`` moves, or when the next slot's candidates
    (plus the re-scoring of a move) would exceed ``budget`` evaluations. A candidate is scored
    exactly in O(D) from two Dijkstra trees of the nest without the changed slot
    (``_through``); an applied move is re-scored by the full local search. Returns (length,
    evals, moves); evals counts the initial scoring, candidate scorings and re-scorings.
    """
    d = idx.shape[0]
    n = d + 2
    px = np.empty(n)
    py = np.empty(n)
    ds = np.empty(n)
    dt = np.empty(n)
    done = np.empty(n, dtype=np.bool_)
    parent = np.empty(n, dtype=np.int64)
    w = np.empty((n, n))
    cand = np.empty((2 * radius + 1) ** 2, dtype=np.int64)
    length, slots = _path_nodes(idx, sc, gr, np.inf)
    evals = 1
    moves = 0
    if not np.isfinite(length) or slots.shape[0] == 0:
        return length, evals, moves
    _weights(idx, sc, px, py, w, gr)
    used = np.zeros(d, dtype=np.bool_)
    pos = 0
    idle = 0
    while moves < max_moves and idle < slots.shape[0]:
        s = slots[pos % slots.shape[0]]
        spare = -1
        if insert:
            used[:] = False
            for u in slots:
                used[u] = True
            for u in range(d):
                if not used[u]:
                    spare = u
                    break
        m = _neighbours(idx[s], sc, radius, cand)
        cost = m * (2 if spare >= 0 else 1)
        if evals + cost + 1 > budget:
            break
        val, slot, c = _best_for_slot(s, spare, idx, sc, cand, m, px, py, w, ds, dt, done,
                                      parent, gr)
        evals += cost
        applied = False
        if slot >= 0 and val < length - 1e-12:
            old = idx[slot]
            _set_slot(slot, c, idx, sc, px, py, w, gr)
            new_len, new_slots = _path_nodes(idx, sc, gr, np.inf)
            evals += 1
            if new_len < length:
                length = new_len
                slots = new_slots
                moves += 1
                applied = True
                idle = 0
            else:  # a float tie between the two summation orders: undo
                _set_slot(slot, old, idx, sc, px, py, w, gr)
        if not applied:
            idle += 1
            pos += 1
        if slots.shape[0] == 0:
            break
    return length, evals, moves

