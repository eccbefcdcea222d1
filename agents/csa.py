"""Cuckoo search path planner with a Dijkstra local search (the paper's Sec. 2.2-2.3, Alg. 1).

References
----------
* The paper, Sec. 2.1 (Eq. 1-2: path = [S, wp_1 .. wp_n, T] through cell centres, length =
  sum of Euclidean segments), Sec. 2.2 (Eq. 3-8: Levy flight by Mantegna's method, discovery
  of a fraction p_a of nests), Sec. 2.3 and Algorithm 1 (fitness by a Dijkstra local search,
  greedy replacement, elitism, one nest initialised from Dijkstra's path).
* Yang & Deb (2009), "Cuckoo search via Levy flights" (and their reference code).
* Mantegna (1994), "Fast, accurate algorithm for numerical simulation of Levy stable
  stochastic processes".

Algorithm (what is implemented)
-------------------------------
A nest ``Q^i`` is D waypoints in continuous map coordinates, ``(D, 2)`` in world units (1 unit
= 1 cell). For evaluation each waypoint is *snapped* to the nearest free cell centre of the
start's free component (Euclidean distance transform over cells; a waypoint already in such a
cell keeps that cell), so every path is made of cell centres as Sec. 2.1 says.

Fitness (Sec. 2.3): the complete graph on {S, wp_1 .. wp_D, T}, edge weight the Euclidean
length if the straight segment is collision-free under the geometry rule (with the
planner's clearance) and infinity otherwise; the fitness is the shortest S -> T path length
through any subset of the waypoints, in any order (dense Dijkstra, O((D+2)^2)), infinite if
there is none. Line of sight between centres comes from the shared
:class:`agents.grid_search.VisibilityCache`; all N nests are evaluated by one numba kernel.

Levy flight (Eq. 3-7), per coordinate: ``Q' = Q + alpha0 * eta / |v|^(1/mu) * (Q - Q_best)``,
``eta ~ N(0, sigma^2)``, ``v ~ N(0, 1)``, sigma from Eq. 6 (0.6966 for mu = 1.5). The best
nest itself therefore never moves by a Levy flight (as in Yang & Deb's code, which also
multiplies by an extra N(0, 1) factor that Eq. 7 does not have; we follow Eq. 7). Greedy
replacement: the new nest replaces the old one only if strictly shorter (Alg. 1).

Discovery (Eq. 8): each nest except the current best (elitism, "maintain the best
solutions") is selected with probability ``pa``; a selected nest becomes
``Q^i + r (Q^j - Q^k)`` with r ~ U[0, 1] per nest and j, k from two random permutations (as in
Yang & Deb). ``abandon="replace"`` replaces it unconditionally (the egg is discovered and the
nest is abandoned); ``abandon="greedy"`` keeps the old nest unless the new one is shorter
(Yang & Deb's code).

Choices where the paper is silent (defaults and why; bench/planner_quality.py measures each)
-----------------------------------------------------------------------------------------
* Encoding: continuous coordinates + snapping, so Eq. 3-8 apply literally; snapping targets
  the start's component only, so no waypoint is wasted where no path can use it.
* ``D = n_waypoints = 48``. D sets how often a *random* nest is feasible at all (on a 30x30
  map with 30 % blocks: about 24 % of random nests at D = 24, 85 % at D = 48), and the
  feasible random nests are what lets the search reach other homotopy classes than the
  Dijkstra nest's (D = 16, 24, 32 leave 0.8, 0.6, 0.2 % on the benchmark's harder maps).
  An evaluation costs O((D+2)^2), about 2-6 us. If the Dijkstra initial path needs more
  than D waypoints to stay feasible, D is raised to that number (``info["n_waypoints"]``).
* ``N = 20`` nests, ``T_max = 60`` iterations, ``pa = 0.25`` (Yang & Deb's default): N = 10
  or T_max = 10 leave about 0.2 % on the benchmark's harder maps, T_max = 200 is no better
  and three times slower.
* ``alpha0 = 0.01`` (paper). Steps are in cell units and a waypoint changes only when it
  crosses into another cell, so with ``(Q - Q_best)`` of a few cells a step of
  0.01 * Levy * few cells almost never moves a waypoint: at the paper's alpha0 the Levy
  flight hardly contributes and exploration comes from Eq. 8 and the random initial nests
  (the benchmark shows alpha0 = 0 gives the same result, while alpha0 = 1, steps of about a
  cell, matters when only the best nest is polished). We keep the paper's value; the
  parameter is there.
* Feedback of the local search into the nest (``feedback``): ``"snap"`` (default,
  Lamarckian) writes the snapped centres back into an accepted nest, so the nest is exactly
  the solution that was scored; ``"none"`` keeps the raw continuous coordinates (measured
  worse: about 0.2 % left on the harder maps).
* Memetic step (``memetic_radius = 3``, ``memetic_scope = "all"``): a nest is polished by
  waypoint moves: each waypoint its Dijkstra path uses is tried at every free centre within
  3 cells (Chebyshev) and the best strictly shorter candidate is applied, until a round over
  the used waypoints finds nothing (see ``_memetic``; candidates are scored exactly in O(D)
  from two Dijkstra trees of the nest). With scope "all" every feasible nest is polished
  once after it changes (after initialisation, a Levy flight or Eq. 8), with scope "best"
  only the best nest, each iteration. Polishing never lengthens a nest, so Alg. 1's best
  fitness stays monotone. Why "all": a nest in another homotopy class is usually longer
  than the best *before* polishing and only wins after it; polishing only the best leaves
  the search in the Dijkstra nest's class on maps where that class is a local optimum.
  Radius 3 rather than 1 or 2: those leave about 0.1 % on the benchmark's harder maps.
  ``memetic_insert=True`` also tries each candidate in an unused slot (so the
  local search may keep both points); it measured no better and costs twice the scorings, so
  it is off. ``memetic_radius = 0`` is the paper's plain CSA.
* Initial nests (Alg. 1): nest 0 from the 8-connected ``dijkstra`` path: its
  line-of-sight-pulled turning points (greedy farthest visible path cell), topped up to D
  with path cells evenly spaced along it; the other nests are random free centres of the
  start's component. ``init="random"`` makes every nest random.
* Discovery ``abandon="replace"`` (see above) rather than Yang & Deb's greedy version:
  replacing keeps diversity (greedy, or no discovery at all, leaves about 0.2 % on the
  harder maps); the elite nest is never abandoned.
* ``patience``: stop after this many iterations without improvement (None: run T_max).

``result.info``: ``best_fitness`` (list: index 0 after initialisation and its memetic step,
then one entry per iteration; inf while no nest is feasible), ``n_evals`` (fitness
evaluations, memetic candidate scorings included), ``memetic_evals``, ``memetic_moves``,
``levy_accepted`` (Levy nests that replaced theirs), ``discovered`` (nests selected by
Eq. 8), ``abandoned`` (of those, replaced), ``n_nests``, ``n_waypoints``, ``iterations``,
``init_fitness`` (the Dijkstra nest's fitness before any search), ``fitness`` and
``los_build_s`` (0 when the visibility matrix came from the cache).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from scipy import ndimage

from agents.base import BasePlanner, NoPathError, register
from agents.grid_search import (
    _VIS_CACHE,
    _occupancy_key,
    dedupe,
    drop_collinear,
    get_visibility,
    grid_cell_path,
)
from disinfect_env.maps import GridMap, Point

_INITS = ("dijkstra", "random")
_FEEDBACK = ("snap", "none")
_ABANDON = ("replace", "greedy")
_SCOPES = ("best", "all")


# =========================================================================== Levy flight
def mantegna_sigma(mu: float = 1.5) -> float:
    """sigma_eta of Eq. 6 (Mantegna 1994); sigma_v = 1."""
    num = math.gamma(1.0 + mu) * math.sin(math.pi * mu / 2.0)
    den = math.gamma((1.0 + mu) / 2.0) * mu * 2.0 ** ((mu - 1.0) / 2.0)
    return (num / den) ** (1.0 / mu)


def levy_steps(
    rng: np.random.Generator, size: Any, mu: float = 1.5, sigma: float | None = None
) -> np.ndarray:
    """Levy(mu) steps by Mantegna's method (Eq. 5-6): eta / |v|^(1/mu), eta ~ N(0, sigma^2)
    with sigma from Eq. 6 unless given, v ~ N(0, 1)."""
    sigma = mantegna_sigma(mu) if sigma is None else sigma
    eta = rng.normal(0.0, sigma, size=size)
    v = rng.standard_normal(size=size)
    return eta / np.abs(v) ** (1.0 / mu)


def discovery(
    pos: np.ndarray, rng: np.random.Generator, pa: float, keep: int
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 8 on positions (N, D, 2): nest i is discovered iff p_i < pa (p_i ~ U[0, 1]),
    never the nest ``keep`` (elitism); a discovered nest moves to Q^i + r (Q^j - Q^k) with
    r ~ U[0, 1] per nest and j, k from two random permutations. Returns (new positions, with
    the undiscovered rows unchanged, and the boolean mask of discovered nests)."""
    n = pos.shape[0]
    mask = rng.random(n) < pa
    if 0 <= keep < n:
        mask[keep] = False
    perm1 = rng.permutation(n)
    perm2 = rng.permutation(n)
    r = rng.random(n)[:, None, None]
    new = pos.copy()
    new[mask] = pos[mask] + r[mask] * (pos[perm1[mask]] - pos[perm2[mask]])
    return new, mask


# =========================================================================== numba kernels
# Local node numbering of one nest: 0 = S, 1..D = waypoint slots, D+1 = T. Euclidean lengths
# are sqrt(dx*dx + dy*dy) in every kernel here, so all fitness values are computed alike.
@njit(cache=True, inline="always")
def _dist(ax, ay, bx, by):  # pragma: no cover - numba
    dx = bx - ax
    dy = by - ay
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def _shortest(idx, cx, cy, los, los_s, los_t, st, sx, sy, tx, ty, dist, prev, done):
    """Sec. 2.3 local search: dense Dijkstra on {S, wp_1..wp_D, T}; inf if T unreachable."""
    d = idx.shape[0]
    n = d + 2
    t = n - 1
    for i in range(n):
        dist[i] = np.inf
        prev[i] = -1
        done[i] = False
    dist[0] = 0.0
    while True:
        u = -1
        best = np.inf
        for v in range(n):
            if not done[v] and dist[v] < best:
                best = dist[v]
                u = v
        if u == -1:
            return np.inf
        if u == t:
            return dist[t]
        done[u] = True
        if u == 0:
            ux = sx
            uy = sy
            a = -1
        else:
            a = idx[u - 1]
            ux = cx[a]
            uy = cy[a]
        du = dist[u]
        for v in range(1, n):
            if done[v]:
                continue
            if v == t:
                ok = st if a < 0 else los_t[a]
                vx = tx
                vy = ty
            else:
                b = idx[v - 1]
                ok = los_s[b] if a < 0 else los[a, b]
                vx = cx[b]
                vy = cy[b]
            if ok:
                w = du + _dist(ux, uy, vx, vy)
                if w < dist[v]:
                    dist[v] = w
                    prev[v] = u


@njit(cache=True)
def _evaluate(nests, cx, cy, los, los_s, los_t, st, sx, sy, tx, ty):  # pragma: no cover
    """Fitness of every nest (rows of centre indices), (N,)."""
    n_nests, d = nests.shape
    out = np.empty(n_nests)
    dist = np.empty(d + 2)
    prev = np.empty(d + 2, dtype=np.int64)
    done = np.empty(d + 2, dtype=np.bool_)
    for i in range(n_nests):
        out[i] = _shortest(nests[i], cx, cy, los, los_s, los_t, st, sx, sy, tx, ty,
                           dist, prev, done)
    return out


@njit(cache=True)
def _path_nodes(idx, cx, cy, los, los_s, los_t, st, sx, sy, tx, ty):  # pragma: no cover
    """(length, used waypoint slots in path order) of one nest."""
    d = idx.shape[0]
    dist = np.empty(d + 2)
    prev = np.empty(d + 2, dtype=np.int64)
    done = np.empty(d + 2, dtype=np.bool_)
    length = _shortest(idx, cx, cy, los, los_s, los_t, st, sx, sy, tx, ty, dist, prev, done)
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
def _node_los(i, j, idx, los, los_s, los_t, st, n):  # pragma: no cover - numba
    """Line of sight between local nodes i and j (S -> c and c -> T orientation kept)."""
    if i > j:
        i, j = j, i
    if i == 0:
        if j == n - 1:
            return st
        return los_s[idx[j - 1]]
    if j == n - 1:
        return los_t[idx[i - 1]]
    return los[idx[i - 1], idx[j - 1]]


@njit(cache=True)
def _weights(idx, cx, cy, los, los_s, los_t, st, sx, sy, tx, ty, px, py, w):  # pragma: no cover
    """Local coordinates px, py and the dense weight matrix w (inf = blocked) of a nest."""
    n = idx.shape[0] + 2
    px[0] = sx
    py[0] = sy
    px[n - 1] = tx
    py[n - 1] = ty
    for i in range(1, n - 1):
        px[i] = cx[idx[i - 1]]
        py[i] = cy[idx[i - 1]]
    for i in range(n):
        w[i, i] = np.inf
        for j in range(i + 1, n):
            if _node_los(i, j, idx, los, los_s, los_t, st, n):
                v = _dist(px[i], py[i], px[j], py[j])
            else:
                v = np.inf
            w[i, j] = v
            w[j, i] = v


@njit(cache=True)
def _set_slot(s, c, idx, cx, cy, los, los_s, los_t, st, px, py, w):  # pragma: no cover
    """Put centre c into slot s and update row/column s + 1 of w."""
    n = idx.shape[0] + 2
    idx[s] = c
    i = s + 1
    px[i] = cx[c]
    py[i] = cy[c]
    for j in range(n):
        if j == i:
            continue
        if _node_los(i, j, idx, los, los_s, los_t, st, n):
            v = _dist(px[i], py[i], px[j], py[j])
        else:
            v = np.inf
        w[i, j] = v
        w[j, i] = v


@njit(cache=True)
def _sssp(src, excl, w, dist, done):  # pragma: no cover - numba
    """Dense Dijkstra from S (src = 0) or from T (src = n-1) with node ``excl`` removed (-1:
    none). The other terminal is a sink (entered, never left), so the distances are those of
    S -> slots* paths (resp. slots* -> T paths), as in the fitness."""
    n = w.shape[0]
    sink = n - 1 if src == 0 else 0
    for i in range(n):
        dist[i] = np.inf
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


@njit(cache=True)
def _through(c, excl, idx, cx, cy, los, los_s, los_t, ds, dt, px, py):  # pragma: no cover
    """Shortest S -> T length through centre c added to the nest without node ``excl``,
    given distances ds from S and dt to T in that nest:
    min_u ds[u] + |u c| + min_v |c v| + dt[v]. Exact: a walk through c splits at c into an
    S -> c and a c -> T part, and a shortest walk is a path."""
    n = idx.shape[0] + 2
    x = cx[c]
    y = cy[c]
    a = np.inf
    for u in range(n - 1):
        if u == excl or not ds[u] < a:
            continue
        ok = los_s[c] if u == 0 else los[idx[u - 1], c]
        if ok:
            val = ds[u] + _dist(px[u], py[u], x, y)
            if val < a:
                a = val
    if a == np.inf:
        return np.inf
    b = np.inf
    for v in range(1, n):
        if v == excl or not dt[v] < b:
            continue
        ok = los_t[c] if v == n - 1 else los[c, idx[v - 1]]
        if ok:
            val = _dist(x, y, px[v], py[v]) + dt[v]
            if val < b:
                b = val
    return a + b


@njit(cache=True)
def _candidate_lengths(idx, slot, cands, cx, cy, los, los_s, los_t, st, sx, sy, tx, ty):
    """Fitness of the nest with ``idx[slot]`` replaced by each candidate centre, scored as the
    memetic step does: min(length without the slot, shortest path through c)."""
    n = idx.shape[0] + 2
    px = np.empty(n)
    py = np.empty(n)
    ds = np.empty(n)
    dt = np.empty(n)
    done = np.empty(n, dtype=np.bool_)
    w = np.empty((n, n))
    _weights(idx, cx, cy, los, los_s, los_t, st, sx, sy, tx, ty, px, py, w)
    e = slot + 1
    _sssp(0, e, w, ds, done)
    _sssp(n - 1, e, w, dt, done)
    out = np.empty(cands.shape[0])
    for q in range(cands.shape[0]):
        v = _through(cands[q], e, idx, cx, cy, los, los_s, los_t, ds, dt, px, py)
        out[q] = min(ds[n - 1], v)
    return out


@njit(cache=True)
def _best_for_slot(s, spare, idx, nbr, cx, cy, los, los_s, los_t, px, py, w, ds, dt,
                   done):  # pragma: no cover - numba
    """Best (length, target slot, centre) among the moves of slot s to its neighbours and the
    inserts of those neighbours into slot ``spare`` (-1: none)."""
    n = idx.shape[0] + 2
    best = np.inf
    best_slot = -1
    best_c = -1
    e = s + 1
    _sssp(0, e, w, ds, done)
    _sssp(n - 1, e, w, dt, done)
    base = ds[n - 1]
    for q in range(nbr.shape[1]):
        c = nbr[idx[s], q]
        if c < 0:
            continue
        val = min(base, _through(c, e, idx, cx, cy, los, los_s, los_t, ds, dt, px, py))
        if val < best:
            best = val
            best_slot = s
            best_c = c
    if spare >= 0:
        e = spare + 1
        _sssp(0, e, w, ds, done)
        _sssp(n - 1, e, w, dt, done)
        for q in range(nbr.shape[1]):
            c = nbr[idx[s], q]
            if c < 0:
                continue
            val = _through(c, e, idx, cx, cy, los, los_s, los_t, ds, dt, px, py)
            if val < best:
                best = val
                best_slot = spare
                best_c = c
    return best, best_slot, best_c


@njit(cache=True)
def _memetic(idx, nbr, max_moves, insert, cx, cy, los, los_s, los_t, st, sx, sy, tx, ty):
    """Waypoint moves of one nest (in place) until no move shortens its path.

    The waypoint slots used by the nest's Dijkstra path are visited round-robin in path
    order. For slot s the candidates are the free centres c in s's neighbourhood table: c
    replaces s ("move") or, if ``insert`` and the nest has an unused slot, c goes into that
    unused slot ("insert": the local search may then use both s and c). The slot's best
    candidate is applied if strictly shorter; the search stops when a full round over the
    used slots finds nothing, or after ``max_moves`` moves. A candidate is scored exactly in
    O(D) from two Dijkstra trees of the nest without the changed slot (``_through``); an
    applied move is re-scored by the full local search. Returns (length, evals, moves),
    evals counting candidate scorings.
    """
    d = idx.shape[0]
    n = d + 2
    px = np.empty(n)
    py = np.empty(n)
    ds = np.empty(n)
    dt = np.empty(n)
    done = np.empty(n, dtype=np.bool_)
    w = np.empty((n, n))
    length, slots = _path_nodes(idx, cx, cy, los, los_s, los_t, st, sx, sy, tx, ty)
    evals = 1
    moves = 0
    if not np.isfinite(length) or slots.shape[0] == 0:
        return length, evals, moves
    _weights(idx, cx, cy, los, los_s, los_t, st, sx, sy, tx, ty, px, py, w)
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
        val, slot, c = _best_for_slot(s, spare, idx, nbr, cx, cy, los, los_s, los_t,
                                      px, py, w, ds, dt, done)
        evals += nbr.shape[1] * (2 if spare >= 0 else 1)
        applied = False
        if slot >= 0 and val < length - 1e-12:
            old = idx[slot]
            _set_slot(slot, c, idx, cx, cy, los, los_s, los_t, st, px, py, w)
            new_len, new_slots = _path_nodes(idx, cx, cy, los, los_s, los_t, st,
                                             sx, sy, tx, ty)
            if new_len < length:
                length = new_len
                slots = new_slots
                moves += 1
                applied = True
                idle = 0
            else:  # a float tie between the two summation orders: undo
                _set_slot(slot, old, idx, cx, cy, los, los_s, los_t, st, px, py, w)
        if not applied:
            idle += 1
            pos += 1
        if slots.shape[0] == 0:
            break
    return length, evals, moves


# =========================================================================== config
@dataclass(frozen=True)
class CSAConfig:
    """Parameters of the cuckoo search (the module docstring explains each default)."""

    n_nests: int = 20
    n_waypoints: int = 48
    max_iter: int = 60
    pa: float = 0.25
    alpha0: float = 0.01
    mu: float = 1.5
    init: str = "dijkstra"
    feedback: str = "snap"
    abandon: str = "replace"
    memetic_radius: int = 3
    memetic_scope: str = "all"
    memetic_insert: bool = False
    memetic_max_moves: int = 200
    patience: int | None = None

    def __post_init__(self) -> None:
        def is_int(v: Any) -> bool:
            return isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_)

        for name, low in (("n_nests", 2), ("n_waypoints", 1), ("max_iter", 1),
                          ("memetic_radius", 0), ("memetic_max_moves", 0)):
            v = getattr(self, name)
            if not is_int(v) or v < low:
                raise ValueError(f"{name} must be an int >= {low}, got {v!r}")
        if not (isinstance(self.pa, int | float) and 0.0 <= self.pa <= 1.0):
            raise ValueError(f"pa must be in [0, 1], got {self.pa!r}")
        if not (isinstance(self.alpha0, int | float) and math.isfinite(self.alpha0)
                and self.alpha0 >= 0):
            raise ValueError(f"alpha0 must be a finite number >= 0, got {self.alpha0!r}")
        if not (isinstance(self.mu, int | float) and 0.0 < self.mu < 2.0):
            raise ValueError(f"mu must be in (0, 2) for Mantegna's method, got {self.mu!r}")
        for name, allowed in (("init", _INITS), ("feedback", _FEEDBACK),
                              ("abandon", _ABANDON), ("memetic_scope", _SCOPES)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        if not isinstance(self.memetic_insert, bool | np.bool_):
            raise ValueError(f"memetic_insert must be a bool, got {self.memetic_insert!r}")
        if self.patience is not None and (not is_int(self.patience) or self.patience < 1):
            raise ValueError(f"patience must be a positive int or None, got {self.patience!r}")


# =========================================================================== planner
class _Problem:
    """Per-query arrays: centres, line of sight (cached), snapping and neighbour tables."""

    def __init__(self, grid: GridMap, start: Point, goal: Point, clearance: float,
                 radius: int) -> None:
        cached = (_occupancy_key(grid), float(clearance)) in _VIS_CACHE
        t0 = time.perf_counter()
        vis = get_visibility(grid, clearance)
        self.los_build_s = 0.0 if cached else time.perf_counter() - t0
        self.vis = vis
        self.los_s, self.los_t, self.st = vis.query(start, goal)
        self.cx = np.ascontiguousarray(vis.centers[:, 0])
        self.cy = np.ascontiguousarray(vis.centers[:, 1])
        self.start = start
        self.goal = goal
        h, w = grid.shape
        self.h, self.w = h, w
        comp = vis.label_grid[grid.cell_of(start)]
        in_comp = vis.label_grid == comp
        self.comp_idx = vis.cell_index[in_comp]  # row-major order, as in vis.centers
        _, (ri, ci) = ndimage.distance_transform_edt(~in_comp, return_indices=True)
        self.snap_table = vis.cell_index[ri, ci]
        # neighbour table: centres within `radius` cells (Chebyshev) in the same component
        offs = [(dr, dc) for dr in range(-radius, radius + 1) for dc in range(-radius, radius + 1)
                if (dr, dc) != (0, 0)]
        nbr = np.full((vis.n, max(len(offs), 1)), -1, dtype=np.int64)
        rc = vis.cells
        for q, (dr, dc) in enumerate(offs):
            r2 = rc[:, 0] + dr
            c2 = rc[:, 1] + dc
            ok = (r2 >= 0) & (r2 < h) & (c2 >= 0) & (c2 < w)
            ok[ok] &= in_comp[r2[ok], c2[ok]]
            nbr[ok, q] = vis.cell_index[r2[ok], c2[ok]]
        self.nbr = nbr
        self.args = (self.cx, self.cy, vis.los, self.los_s, self.los_t, self.st,
                     float(start[0]), float(start[1]), float(goal[0]), float(goal[1]))

    def snap(self, pos: np.ndarray) -> np.ndarray:
        """Nearest component centre index of each waypoint; pos (..., 2) -> (...)."""
        c = np.clip(np.floor(pos[..., 0]).astype(np.int64), 0, self.w - 1)
        r = np.clip(np.floor(pos[..., 1]).astype(np.int64), 0, self.h - 1)
        return self.snap_table[r, c]

    def coords(self, idx: np.ndarray) -> np.ndarray:
        return np.stack([self.cx[idx], self.cy[idx]], axis=-1)

    def clip(self, pos: np.ndarray) -> np.ndarray:
        pos[..., 0] = np.clip(pos[..., 0], 0.0, float(self.w))
        pos[..., 1] = np.clip(pos[..., 1], 0.0, float(self.h))
        return pos

    def evaluate(self, idx: np.ndarray) -> np.ndarray:
        return _evaluate(np.ascontiguousarray(idx, dtype=np.int64), *self.args)

    def los_nodes(self, a: int, b: int) -> bool:
        """Line of sight between path nodes: -1 = start, -2 = goal, else a centre index."""
        if a == -1 and b == -2:
            return bool(self.st)
        if a == -1:
            return bool(self.los_s[b])
        if b == -2:
            return bool(self.los_t[a])
        return bool(self.vis.los[a, b])


def dijkstra_waypoints(prob: _Problem, grid: GridMap, clearance: float, d: int) -> np.ndarray:
    """Centre indices for the Dijkstra-initialised nest: the line-of-sight-pulled turning
    points of the 8-connected Dijkstra path (greedy farthest visible path node), topped up
    to ``d`` with path cells evenly spaced along it. Raises NoPathError without a grid path.
    """
    pts = grid_cell_path(grid, prob.start, prob.goal, clearance)
    path = [int(prob.vis.cell_index[grid.cell_of((float(p[0]), float(p[1])))])
            for p in pts[1:-1]]
    ends = (tuple(prob.start), tuple(prob.goal))
    path = [u for u in path if (float(prob.cx[u]), float(prob.cy[u])) not in ends]
    nodes = [-1, *path, -2]
    key: list[int] = []
    i = 0
    while i < len(nodes) - 1:
        j = len(nodes) - 1
        while j > i + 1 and not prob.los_nodes(nodes[i], nodes[j]):
            j -= 1
        if nodes[j] != -2:
            key.append(nodes[j])
        i = j
    chosen = list(key)
    rest = [u for u in path if u not in set(key)]
    extra = max(d, len(key)) - len(chosen)
    if extra > 0 and rest:
        pick = np.unique(np.linspace(0, len(rest) - 1, min(extra, len(rest))).round().astype(int))
        chosen += [rest[p] for p in pick]
    return np.array(chosen, dtype=np.int64)


class _Population:
    """Nests (continuous positions), their snapped centre indices and fitness."""

    def __init__(self, prob: _Problem, idx: np.ndarray, feedback: str) -> None:
        self.prob = prob
        self.idx = idx
        self.pos = prob.coords(idx).astype(float)
        self.fit = prob.evaluate(idx)
        self.polished = np.zeros(len(idx), dtype=bool)
        self.feedback = feedback

    def accept(self, rows: np.ndarray, new_pos: np.ndarray, new_idx: np.ndarray,
               new_fit: np.ndarray) -> None:
        """Replace nests ``rows`` by candidates (arrays aligned with ``rows``)."""
        if len(rows) == 0:
            return
        self.idx[rows] = new_idx
        self.fit[rows] = new_fit
        self.pos[rows] = self.prob.coords(new_idx) if self.feedback == "snap" else new_pos
        self.polished[rows] = False


@register("csa")
class CSAPlanner(BasePlanner):
    """Cuckoo search + Dijkstra local search (paper Alg. 1); see the module docstring."""

    def __init__(
        self,
        *,
        seed: int | None = None,
        clearance: float = 0.0,
        n_nests: int = 20,
        n_waypoints: int = 48,
        max_iter: int = 60,
        pa: float = 0.25,
        alpha0: float = 0.01,
        mu: float = 1.5,
        init: str = "dijkstra",
        feedback: str = "snap",
        abandon: str = "replace",
        memetic_radius: int = 3,
        memetic_scope: str = "all",
        memetic_insert: bool = False,
        memetic_max_moves: int = 200,
        patience: int | None = None,
    ) -> None:
        super().__init__(seed=seed, clearance=clearance)
        self.config = CSAConfig(
            n_nests=n_nests, n_waypoints=n_waypoints, max_iter=max_iter, pa=pa, alpha0=alpha0,
            mu=mu, init=init, feedback=feedback, abandon=abandon,
            memetic_radius=memetic_radius, memetic_scope=memetic_scope,
            memetic_insert=memetic_insert, memetic_max_moves=memetic_max_moves,
            patience=patience,
        )
        for k, v in vars(self.config).items():
            setattr(self, k, v)

    def _plan(self, grid, start, goal, rng):
        cfg = self.config
        if not grid.is_reachable(start, goal):
            raise NoPathError("start and goal lie in different free regions")
        prob = _Problem(grid, start, goal, self.clearance, cfg.memetic_radius)
        n, d = cfg.n_nests, cfg.n_waypoints
        comp = prob.comp_idx

        # ---- population initialisation (Alg. 1): one Dijkstra nest, the rest random centres
        init_idx = None
        if cfg.init == "dijkstra":
            try:
                init_idx = dijkstra_waypoints(prob, grid, self.clearance, d)
                d = max(d, len(init_idx))
            except NoPathError:  # possible with clearance > 0: the grid graph is poorer
                init_idx = None
        idx = comp[rng.integers(len(comp), size=(n, d))]
        if init_idx is not None:
            idx[0, :len(init_idx)] = init_idx
        pop = _Population(prob, idx, cfg.feedback)
        init_fitness = float(pop.fit[0]) if init_idx is not None else None
        counts = {"n_evals": n, "memetic_evals": 0, "memetic_moves": 0, "levy_accepted": 0,
                  "discovered": 0, "abandoned": 0}
        self._memetic_step(pop, cfg, counts)
        history = [float(pop.fit.min())]
        sigma = mantegna_sigma(cfg.mu)
        stall = 0
        it = 0
        for it in range(1, cfg.max_iter + 1):  # noqa: B007 - `it` is reported in info
            prev_best = float(pop.fit.min())
            # ---- Levy flights (Eq. 7) from every nest, greedy replacement
            b = int(np.argmin(pop.fit))
            step = levy_steps(rng, pop.pos.shape, cfg.mu, sigma)
            new = prob.clip(pop.pos + cfg.alpha0 * step * (pop.pos - pop.pos[b]))
            nidx = prob.snap(new)
            nfit = prob.evaluate(nidx)
            counts["n_evals"] += n
            rows = np.nonzero(nfit < pop.fit)[0]
            pop.accept(rows, new[rows], nidx[rows], nfit[rows])
            counts["levy_accepted"] += len(rows)
            # ---- discovery (Eq. 8) of a fraction pa of the nests, the best kept (elitism)
            new, mask = discovery(pop.pos, rng, cfg.pa, int(np.argmin(pop.fit)))
            sel = np.nonzero(mask)[0]
            if len(sel):
                new = prob.clip(new[sel])
                nidx = prob.snap(new)
                nfit = prob.evaluate(nidx)
                counts["n_evals"] += len(sel)
                ok = np.ones(len(sel), bool) if cfg.abandon == "replace" else nfit < pop.fit[sel]
                pop.accept(sel[ok], new[ok], nidx[ok], nfit[ok])
                counts["discovered"] += len(sel)
                counts["abandoned"] += int(ok.sum())
            # ---- memetic step, then keep the record (Alg. 1: rank, find the current best)
            self._memetic_step(pop, cfg, counts)
            best = float(pop.fit.min())
            history.append(best)
            stall = 0 if best < prev_best else stall + 1
            if cfg.patience is not None and stall >= cfg.patience:
                break

        b = int(np.argmin(pop.fit))
        if not np.isfinite(pop.fit[b]):
            raise NoPathError(f"csa found no collision-free path in {it} iterations")
        length, slots = _path_nodes(pop.idx[b].copy(), *prob.args)
        used = pop.idx[b][slots]
        pts = np.vstack([np.array(start, dtype=float)[None], prob.coords(used),
                         np.array(goal, dtype=float)[None]])
        pts = drop_collinear(dedupe(pts), prob.vis.boxes, self.clearance)
        info = {
            "best_fitness": history,
            **{k: int(v) for k, v in counts.items()},
            "n_nests": n,
            "n_waypoints": d,
            "iterations": it,
            "init_fitness": init_fitness,
            "fitness": float(length),
            "los_build_s": prob.los_build_s,
        }
        return pts, info

    @staticmethod
    def _memetic_step(pop: _Population, cfg: CSAConfig, counts: dict[str, int]) -> None:
        """Polish the best nest (scope "best") or every feasible nest changed since its last
        polish (scope "all"); the polished nest replaces the old one only if shorter."""
        if cfg.memetic_radius == 0 or cfg.memetic_max_moves == 0:
            return
        if cfg.memetic_scope == "best":
            todo = [int(np.argmin(pop.fit))]
        else:
            todo = np.nonzero(~pop.polished)[0].tolist()
        for b in todo:
            if pop.polished[b] or not np.isfinite(pop.fit[b]):
                continue
            cand = pop.idx[b].copy()
            length, ev, moves = _memetic(cand, pop.prob.nbr, cfg.memetic_max_moves,
                                         cfg.memetic_insert, *pop.prob.args)
            counts["n_evals"] += ev
            counts["memetic_evals"] += ev
            counts["memetic_moves"] += moves
            pop.polished[b] = True
            if length < pop.fit[b]:
                pop.idx[b] = cand
                pop.fit[b] = length
                pop.pos[b] = pop.prob.coords(cand)

