"""Lower bounds that charge for travel: geodesic distance lower bounds, the radial LP, the
must-visit tour bound (B0) and dwell plus weighted travel (B1).
:class:`agents.room.planners.LowerBound` takes the best of them.

Time model (the one every part is a bound for). The robot's centre moves at speed <= v_max
(world units per second) from ``start`` along a collision-free curve: it stays at least the
robot's radius r from every obstacle box. The env adds ``E_j(p_k) * dt`` to face j after each
physics step k (``p_k`` the position at time ``k dt``); the mission's time ``tau`` is at
least ``n dt`` for the n steps it takes. ``U[j, q]`` bounds ``E_j`` from above on square q
(:func:`agents.room.bound.region_irradiance_bound`) and every ``p_k`` lies in some square.

Geodesic lower bounds (:class:`Geodesic`). The centre avoids every box dilated by
``delta = r / sqrt 2`` (a point of that rectangle is closer than r to the box; tiny margins
below keep every float comparison on the safe side), so any curve of the centre is at least
as long as the shortest curve that avoids the interiors of the dilated boxes, which is a
polyline bending only at their corners. :class:`Geodesic` builds the corners' visibility
graph (an edge unless the closed segment meets a box shrunk by a further 1e-6, so grazing
counts as visible: more edges, shorter paths, still a lower bound) and its all-pairs
shortest paths. A straight piece between two sets A and B (squares) is excluded only when
one box meets all corner-to-corner segments between them: the box is convex, so it then
meets the segment between any point of A and any point of B (fix a corner of B: a convex
combination of the meeting points on the four segments from A's corners lies on the
segment from the matching convex combination of A's corners; then fix that point and do
the same over B's corners). So ``dist(A, B) >= min(direct, via)`` with ``direct`` the least
box-to-box distance over pairs of squares not so excluded and ``via`` the least
``g_A(u) + sp(u, v) + g_B(v)`` over corners u, v, ``g_A(u)`` the least distance from a
square of A not excluded from u. Each relaxation only drops constraints.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numba import njit
from scipy.optimize import linprog
from scipy.sparse import csr_matrix, diags, hstack, vstack
from scipy.sparse.csgraph import shortest_path

from agents.room.bound import _seg_meets_box

__all__ = ["Geodesic", "dwell_dual", "held_karp_path", "must_visit_bound", "radial_bound",
           "weighted_travel_bound"]


# ---------------------------------------------------------------------------- geometry
@njit(cache=True, fastmath=False)
def _box_dist(a0, a1, a2, a3, b0, b1, b2, b3):
    """Euclidean distance between two closed axis-aligned boxes."""
    dx = max(b0 - a2, 0.0, a0 - b2)
    dy = max(b1 - a3, 0.0, a1 - b3)
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True, fastmath=False)
def _excluded(a, b, boxes):
    """True if one box meets every segment between a corner of box ``a`` and one of ``b``
    (then it meets every segment between a point of a and a point of b)."""
    for k in range(boxes.shape[0]):
        if (boxes[k, 0] > max(a[2], b[2]) or boxes[k, 2] < min(a[0], b[0])
                or boxes[k, 1] > max(a[3], b[3]) or boxes[k, 3] < min(a[1], b[1])):
            continue
        ok = True
        for ax in (a[0], a[2]):
            for ay in (a[1], a[3]):
                for bx in (b[0], b[2]):
                    for by in (b[1], b[3]):
                        if not _seg_meets_box(ax, ay, bx, by, boxes[k, 0], boxes[k, 1],
                                              boxes[k, 2], boxes[k, 3]):
                            ok = False
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if not ok:
                break
        if ok:
            return True
    return False


@njit(cache=True, fastmath=False)
def _vis_graph(verts, boxes):
    """(V, V) lengths of the corner-to-corner segments meeting no box (inf otherwise)."""
    n = verts.shape[0]
    out = np.full((n, n), np.inf)
    for i in range(n):
        out[i, i] = 0.0
        for j in range(i + 1, n):
            ax, ay, bx, by = verts[i, 0], verts[i, 1], verts[j, 0], verts[j, 1]
            free = True
            for k in range(boxes.shape[0]):
                if _seg_meets_box(ax, ay, bx, by, boxes[k, 0], boxes[k, 1], boxes[k, 2],
                                  boxes[k, 3]):
                    free = False
                    break
            if free:
                d = math.sqrt((ax - bx) ** 2 + (ay - by) ** 2)
                out[i, j] = d
                out[j, i] = d
    return out


@njit(cache=True, fastmath=False)
def _entry(sets, verts, boxes):
    """(V,) least distance from a box of ``sets`` (M, 4) to each corner, over the boxes not
    excluded from it (inf if all are)."""
    nv = verts.shape[0]
    out = np.full(nv, np.inf)
    m = sets.shape[0]
    d = np.empty(m)
    pt = np.empty(4)
    for v in range(nv):
        for i in range(m):
            d[i] = _box_dist(sets[i, 0], sets[i, 1], sets[i, 2], sets[i, 3],
                             verts[v, 0], verts[v, 1], verts[v, 0], verts[v, 1])
        order = np.argsort(d)
        pt[0] = verts[v, 0]
        pt[1] = verts[v, 1]
        pt[2] = verts[v, 0]
        pt[3] = verts[v, 1]
        for i in order:
            if d[i] >= out[v]:
                break
            if not _excluded(sets[i], pt, boxes):
                out[v] = d[i]
                break
    return out


@njit(cache=True, fastmath=False)
def _direct_many(A, B, owner, cap, boxes):
    """For every set c (B_c: the boxes of B with ``owner == c``), the least box-to-box
    distance between a box of A and one of B_c over the pairs not excluded, if below
    ``cap[c]`` (else the cap). A pair is tested for exclusion only when it would lower its
    set's value, so the order of the pairs does not matter."""
    out = cap.copy()
    for i in range(A.shape[0]):
        for j in range(B.shape[0]):
            c = owner[j]
            d = _box_dist(A[i, 0], A[i, 1], A[i, 2], A[i, 3], B[j, 0], B[j, 1], B[j, 2],
                          B[j, 3])
            if d < out[c] and (d == 0.0 or not _excluded(A[i], B[j], boxes)):
                out[c] = d
    return out


@njit(cache=True, fastmath=False)
def _point_field(sq, sx, sy, gv, verts, boxes):
    """(R,) lower bound of the geodesic from the point (sx, sy) to each square: the least
    ``g(w) + dist(w, square)`` over the start and the corners w not excluded from it."""
    R = sq.shape[0]
    nv = verts.shape[0]
    out = np.full(R, np.inf)
    cand = np.empty(nv + 1)
    wx = np.empty(nv + 1)
    wy = np.empty(nv + 1)
    wx[0] = sx
    wy[0] = sy
    for v in range(nv):
        wx[v + 1] = verts[v, 0]
        wy[v + 1] = verts[v, 1]
    pt = np.empty(4)
    for q in range(R):
        cand[0] = _box_dist(sq[q, 0], sq[q, 1], sq[q, 2], sq[q, 3], sx, sy, sx, sy)
        for v in range(nv):
            cand[v + 1] = gv[v] + _box_dist(sq[q, 0], sq[q, 1], sq[q, 2], sq[q, 3],
                                            verts[v, 0], verts[v, 1], verts[v, 0],
                                            verts[v, 1])
        order = np.argsort(cand)
        for w in order:
            if not np.isfinite(cand[w]):
                break
            pt[0] = wx[w]
            pt[1] = wy[w]
            pt[2] = wx[w]
            pt[3] = wy[w]
            if not _excluded(sq[q], pt, boxes):
                out[q] = cand[w]
                break
    return out


class Geodesic:
    """Lower bounds of the length of the robot centre's collision-free curves (module
    docstring): between a point and squares, and between two sets of squares.

    Args:
        boxes: (B, 4) obstacle boxes [x0, y0, x1, y1] (world units, the map's).
        robot_radius: the robot's radius in world units (> 0).
    """

    def __init__(self, boxes: np.ndarray, robot_radius: float) -> None:
        b = np.asarray(boxes, dtype=float).reshape(-1, 4)
        delta = float(robot_radius) / math.sqrt(2.0)
        # corners a hair inside the dilation, blocking boxes a hair inside the corners
        dv = max(delta * (1.0 - 1e-6) - 1e-9, 0.0)
        db = dv - 1e-6
        self.boxes = np.ascontiguousarray(b + np.array([-db, -db, db, db]))
        cb = b + np.array([-dv, -dv, dv, dv])
        verts = np.vstack([cb[:, [0, 1]], cb[:, [2, 1]], cb[:, [0, 3]], cb[:, [2, 3]]])
        # a corner inside another box is never on a shortest curve
        inside = np.zeros(len(verts), dtype=bool)
        for x0, y0, x1, y1 in self.boxes:
            inside |= ((verts[:, 0] > x0) & (verts[:, 0] < x1) & (verts[:, 1] > y0)
                       & (verts[:, 1] < y1))
        self.verts = np.ascontiguousarray(np.unique(verts[~inside], axis=0))
        g = _vis_graph(self.verts, self.boxes)
        self.sp = shortest_path(csr_matrix(np.where(np.isfinite(g), g, 0.0)), directed=False)
        np.fill_diagonal(self.sp, 0.0)

    def point_to_squares(self, point, squares: np.ndarray) -> np.ndarray:
        """(R,) lower bounds of the geodesic from ``point`` to any point of each square."""
        sx, sy = float(point[0]), float(point[1])
        pt = np.array([[sx, sy, sx, sy]])
        g0 = _entry(pt, self.verts, self.boxes)
        gv = np.min(g0[:, None] + self.sp, axis=0) if len(g0) else g0
        sq = np.ascontiguousarray(squares, dtype=float).reshape(-1, 4)
        return _point_field(sq, sx, sy, np.ascontiguousarray(gv), self.verts, self.boxes)

    def entry(self, sets: np.ndarray) -> np.ndarray:
        """(V,) least distance from a square of ``sets`` to each corner (not excluded)."""
        return _entry(np.ascontiguousarray(sets, dtype=float).reshape(-1, 4), self.verts,
                      self.boxes)

    def reach(self, g: np.ndarray) -> np.ndarray:
        """(V,) ``min_u g(u) + sp(u, v)``: from a set with entries g to each corner."""
        return np.min(g[:, None] + self.sp, axis=0) if len(g) else g

    def set_distances(self, A: np.ndarray, gA: np.ndarray, hA: np.ndarray,
                      sets: _Sets) -> np.ndarray:
        """:meth:`set_distance` from A to each of ``sets`` at once."""
        A = np.ascontiguousarray(A, dtype=float).reshape(-1, 4)
        if sets.m == 0:
            return np.zeros(0)
        via = np.min(hA[None, :] + sets.g, axis=1) if len(gA) else np.full(sets.m, math.inf)
        return _direct_many(A, sets.boxes, sets.owner, np.ascontiguousarray(via), self.boxes)

    def set_distance(self, A: np.ndarray, B: np.ndarray, gA=None, gB=None,
                     hA=None) -> float:
        """Lower bound of the distance between a point of a square of A and one of B
        (``gA``, ``gB``: their :meth:`entry`; ``hA``: A's :meth:`reach`, if known)."""
        A = np.ascontiguousarray(A, dtype=float).reshape(-1, 4)
        B = np.ascontiguousarray(B, dtype=float).reshape(-1, 4)
        gA = self.entry(A) if gA is None else gA
        gB = self.entry(B) if gB is None else gB
        hA = self.reach(gA) if hA is None else hA
        via = float(np.min(hA + gB)) if len(gA) else math.inf
        return float(_direct_many(A, B, np.zeros(len(B), dtype=np.int64), np.array([via]),
                                  self.boxes)[0])


# ---------------------------------------------------------------------------- radial LP
def radial_bound(U, required: np.ndarray, dist: np.ndarray, v_max: float, dose_step_s: float,
                 levels: int = 24) -> float:
    """The radial LP: ``min T`` over (tau >= 0, T) s.t. ``U tau >= required``,
    ``sum tau <= T`` and, for each distance level rho, ``sum_{q: dist_q >= rho} tau_q <= T
    - rho / v_max + dose_step_s``.

    Proof. Take a trajectory of duration tau* that covers every face, and let tau_q be
    ``dt`` times the number of its dose steps whose position lies in square q (each step
    counted once). Then U tau >= required (module docstring) and sum tau <= tau*. A step k
    whose position is at geodesic distance >= rho from the start has ``k dt >= rho / v_max``
    (the curve to it is at least rho long, driven at <= v_max), so the steps at distance >= rho
    are among the last ``tau* / dt - (rho / v_max) / dt + 1`` and their time is at most
    ``tau* - rho / v_max + dt``. ``dist_q`` is a lower bound of the distance of every point of
    q (:meth:`Geodesic.point_to_squares`), so a step in q with dist_q >= rho is at distance
    >= rho. Hence (tau, tau*) is feasible and tau* >= the LP's optimum. The levels are
    quantiles of ``dist`` (any subset of the constraints is a relaxation).
    """
    U = csr_matrix(U)
    req = np.asarray(required, dtype=float)
    need = np.flatnonzero(req > 0)
    dist = np.asarray(dist, dtype=float)
    R = U.shape[1]
    # coverage rows scaled by their requirement (conditioning), a zero column for T
    cov = hstack([-(diags(1.0 / req[need]) @ U[need]), csr_matrix((len(need), 1))])
    rows = [csr_matrix(np.hstack([np.ones(R), [-1.0]])[None])]
    b = [0.0]
    fin = dist[np.isfinite(dist)]
    rhos = (np.unique(np.quantile(fin, np.linspace(0.0, 1.0, int(levels) + 1)[1:]))
            if len(fin) else np.zeros(0))
    for rho in rhos[rhos > 0]:
        rows.append(csr_matrix(np.hstack([(dist >= rho).astype(float), [-1.0]])[None]))
        b.append(-rho / v_max + dose_step_s)
    A = vstack([cov, *rows], format="csr")
    b_ub = np.concatenate([-np.ones(len(need)), b])
    c = np.zeros(R + 1)
    c[-1] = 1.0
    res = linprog(c, A_ub=A, b_ub=b_ub, bounds=[(0, None)] * (R + 1), method="highs")
    if res.status != 0:
        raise RuntimeError(f"radial LP failed: {res.message}")
    # HiGHS's optimum is within its tolerances (1e-7): step below them
    return float(res.fun) * (1.0 - 1e-6)


# ---------------------------------------------------------------------------- must-visit
@njit(cache=True, fastmath=False)
def _held_karp(D):
    n = D.shape[0] - 1
    full = 1 << n
    dp = np.full((full, n), np.inf)
    for j in range(n):
        dp[1 << j, j] = D[0, j + 1]
    for mask in range(1, full):
        for i in range(n):
            di = dp[mask, i]
            if not (mask & (1 << i)) or di == np.inf:
                continue
            for j in range(n):
                if mask & (1 << j):
                    continue
                val = di + D[i + 1, j + 1]
                nm = mask | (1 << j)
                if val < dp[nm, j]:
                    dp[nm, j] = val
    best = np.inf
    for j in range(n):
        best = min(best, dp[full - 1, j])
    return best


@njit(cache=True, fastmath=False)
def _closure(D):
    """Floyd-Warshall shortest-path closure of a dense matrix (zeros are zero-length
    edges, unlike scipy's dense convention)."""
    n = D.shape[0]
    out = D.copy()
    for k in range(n):
        for i in range(n):
            dik = out[i, k]
            for j in range(n):
                if dik + out[k, j] < out[i, j]:
                    out[i, j] = dik + out[k, j]
    return out


@njit(cache=True, fastmath=False)
def _through_sets(Dw, B, C):
    """The shortest-path closure among n nodes joined directly (``Dw``, (n, n)) and through
    m sets (``B[i, c]`` node to set, ``C`` the sets' own closed (m, m) distances): a path
    between two nodes that runs through sets only costs at least ``B[i, c] + C[c, c'] +
    B[j, c']``; the closure over the nodes then allows any alternation."""
    n, m = B.shape
    X = np.full((n, m), np.inf)
    for i in range(n):
        for c in range(m):
            b = B[i, c]
            if b == np.inf:
                continue
            for c2 in range(m):
                v = b + C[c, c2]
                if v < X[i, c2]:
                    X[i, c2] = v
    D = Dw.copy()
    for i in range(n):
        for j in range(n):
            for c2 in range(m):
                v = X[i, c2] + B[j, c2]
                if v < D[i, j]:
                    D[i, j] = v
    return _closure(D)


def held_karp_path(D: np.ndarray) -> float:
    """Length of the shortest path that starts at node 0 and visits every other node once
    (exact dynamic programme over subsets; D need not be symmetric or metric)."""
    D = np.ascontiguousarray(D, dtype=float)
    if len(D) <= 1:
        return 0.0
    if len(D) > 21:
        raise ValueError(f"Held-Karp over {len(D) - 1} nodes would need 2^{len(D) - 1} states")
    return float(_held_karp(D))


class _MustVisit:
    """The must-visit sets of B0 and B1 at a time T: the start, then ``n_faces`` faces' sets
    ``S_j(T) = {squares q : U[j, q] >= H_j / T}`` picked farthest-first (the distance of a
    set's centroid to the start and the sets picked before, less twice the set's RMS radius:
    a heuristic, any pick is valid), each as the whole cells that hold its squares (a larger
    set: smaller distances, still lower bounds), their corner entries and the lower bounds of
    their pairwise distances."""

    def __init__(self, U, required: np.ndarray, squares: np.ndarray, start, geo: Geodesic,
                 n_faces: int) -> None:
        U = csr_matrix(U)
        self.req = np.asarray(required, dtype=float)
        self.faces = np.flatnonzero(self.req > 0)
        self.sq = np.asarray(squares, dtype=float)
        self.cells = np.floor(self.sq[:, :2] + 1e-9).astype(np.int64)
        self.Uf = U[self.faces].tocsr()
        self.rmax = np.asarray(self.Uf.max(axis=1).toarray()).ravel()
        self.s = np.array([float(start[0]), float(start[1])])
        self.geo = geo
        self.n_faces = int(n_faces)

    def at(self, T: float):
        """(boxes, entries, reaches, D, picked faces) at T, or None when some face cannot
        get its dose in T at all (then no trajectory of duration <= T covers)."""
        req = self.req[self.faces]
        if np.any(self.rmax < req / T):
            return None
        Uf, sq, s = self.Uf, self.sq, self.s
        S = []
        for i in range(len(self.faces)):
            a, b = Uf.indptr[i], Uf.indptr[i + 1]
            S.append(Uf.indices[a:b][Uf.data[a:b] >= req[i] / T])
        mid = [0.5 * (sq[c, :2] + sq[c, 2:]) for c in S]
        cent = np.array([m.mean(axis=0) for m in mid])
        # a spread-out set is near everything: farthest-first, less twice its RMS radius
        rad = np.array([math.sqrt(float(((m - c) ** 2).sum(axis=1).mean()))
                        for m, c in zip(mid, cent, strict=True)])
        pick: list[int] = []
        dmin = np.hypot(*(cent - s).T)
        for _ in range(min(self.n_faces, len(S))):
            k = int(np.argmax(dmin - 2.0 * rad))
            if dmin[k] <= 0 and pick:
                break
            pick.append(k)
            dmin = np.minimum(dmin, np.hypot(*(cent - cent[k]).T))
        boxes = [np.array([[s[0], s[1], s[0], s[1]]])]
        for k in pick:
            cc = np.unique(self.cells[S[k]], axis=0)
            boxes.append(np.column_stack([cc, cc + 1]).astype(float))
        ents = [self.geo.entry(bx) for bx in boxes]
        reach = [self.geo.reach(g) for g in ents]
        n = len(boxes)
        D = np.zeros((n, n))
        for i, j in itertools.combinations(range(n), 2):
            D[i, j] = D[j, i] = self.geo.set_distance(boxes[i], boxes[j], ents[i], ents[j],
                                                      reach[i])
        return boxes, ents, reach, D, [int(self.faces[k]) for k in pick]


def _largest_certified(certified, lo: float, iters: int) -> tuple[float, float]:
    """The largest T found certified (0 if none) by doubling up from ``lo`` and then
    bisection, and the least T found not certified. Every certified T is a bound on its
    own, so the scan is only a heuristic for tightness."""
    best = 0.0
    T = max(float(lo), 1e-6)
    if certified(T):
        best = T
        hi = T * 2.0
        while certified(hi):
            best = hi
            hi *= 2.0
            if hi > 1e12:  # certified at every T: no trajectory covers at all
                return math.inf, math.inf
        lo_t = best
    else:
        hi, lo_t = T, 0.0
    for _ in range(int(iters)):
        mid = 0.5 * (lo_t + hi)
        if mid <= 0:
            break
        if certified(mid):
            lo_t = best = max(best, mid)
        else:
            hi = mid
    return best, hi


def must_visit_bound(U, required: np.ndarray, squares: np.ndarray, start, geo: Geodesic,
                     v_max: float, lo: float, n_faces: int = 12, iters: int = 14,
                     ) -> tuple[float, dict]:
    """B0: the largest scanned T certified infeasible by a must-visit tour.

    Proof. Let a trajectory cover every face in tau* <= T. Face j's dose is ``sum_k E_j(p_k)
    dt <= (tau* / dt) dt max_k U[j, q(p_k)] <= T max_k U[j, q(p_k)]`` so some position p_k
    lies in ``S_j(T) = {squares q : U[j, q] >= H_j / T}``. The trajectory passes, in some
    order, through a point of each chosen S_j, so its length is at least the shortest path
    from the start through one set after another in that order, which is at least the sum of
    the set-to-set lower bounds (:meth:`Geodesic.set_distance`, each set taken as the whole
    cells that hold its squares: a larger set, a smaller distance); Held-Karp gives the least
    such sum over all orders, L(T). The length is at most v_max tau* <= v_max T, so
    ``L(T) > v_max T`` certifies that no trajectory of duration <= T covers the faces (an
    empty S_j too). Any subset of faces gives a valid L(T); ``n_faces`` are picked
    farthest-first (:class:`_MustVisit`: by the distance of their sets' centroids less their
    spread, a heuristic that only affects tightness). T is scanned by bisection from ``lo``
    (also a heuristic: every certified T is a bound on its own, monotone or not). Returns
    (best certified T or 0, info).
    """
    if not np.any(np.asarray(required, dtype=float) > 0):
        return 0.0, {"faces": [], "T_not_certified": 0.0}
    mv = _MustVisit(U, required, squares, start, geo, n_faces)
    seen: dict[float, list] = {}

    def certified(T):
        got = mv.at(T)
        if got is None:
            seen[T] = []
            return True
        seen[T] = got[4]
        return held_karp_path(got[3]) > v_max * T

    best, hi = _largest_certified(certified, lo, iters)
    return best, {"faces": seen.get(best, []), "T_not_certified": hi}


def dwell_dual(U, required: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """A feasible point of the dual of the dwell LP ``min sum tau s.t. U tau >= H``:
    weights mu >= 0 on the faces with ``phi = U^T mu <= 1`` on every square. By weak duality
    ``sum_j mu_j H_j`` is a lower bound of the dwell time of any trajectory, whatever the LP
    solver's accuracy: mu is HiGHS's dual optimum scaled so that max phi = 1 - 1e-9 (computed
    in floats; the margin covers their rounding). Returns (mu over all faces, phi over the
    squares, sum mu H less 1e-9 of it)."""
    U = csr_matrix(U)
    req = np.asarray(required, dtype=float)
    need = np.flatnonzero(req > 0)
    mu = np.zeros(U.shape[0])
    if len(need) == 0:
        return mu, np.zeros(U.shape[1]), 0.0
    # variables nu_j = mu_j H_j: max sum nu s.t. sum_j nu_j U[j, q] / H_j <= 1 for every q
    Ut = (diags(1.0 / req[need]) @ U[need]).T.tocsr()
    bounds = [(0, None)] * len(need)
    res = linprog(-np.ones(len(need)), A_ub=Ut, b_ub=np.ones(Ut.shape[0]), bounds=bounds,
                  method="highs")
    if res.status != 0:
        raise RuntimeError(f"dwell dual LP failed: {res.message}")
    nu = res.x
    mu[need] = np.maximum(nu, 0.0) / req[need]
    phi = np.asarray(U.T @ mu).ravel()
    top = float(phi.max())
    if top <= 0:
        return np.zeros(U.shape[0]), np.zeros(U.shape[1]), 0.0
    scale = (1.0 - 1e-9) / top
    mu *= scale
    phi *= scale
    # (the sum in floats: 1e-9 below it covers its rounding)
    return mu, phi, float(mu[need] @ req[need]) * (1.0 - 1e-9)


def _free_sets(sq: np.ndarray, inside: np.ndarray, max_sets: int) -> list[np.ndarray]:
    """The free sets of one level: the squares of ``inside`` in 8-connected components of
    their lattice (side h, the squares' own), the smallest merged into the nearest of the
    ``max_sets`` largest (merging frees more travel, so distances only shrink). Returns a
    list of (m, 4) arrays of the input squares, every square in exactly one."""
    from scipy import ndimage

    A = sq[inside]
    if len(A) == 0:
        return []
    h = float(sq[0, 2] - sq[0, 0])
    pts = np.floor(A[:, :2] / h + 0.5).astype(np.int64)
    o = pts.min(axis=0)
    shape = pts.max(axis=0) - o + 1
    mask = np.zeros((int(shape[1]), int(shape[0])), dtype=bool)
    mask[pts[:, 1] - o[1], pts[:, 0] - o[0]] = True
    lab, n = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
    ids = lab[pts[:, 1] - o[1], pts[:, 0] - o[0]] - 1  # each input square's component
    size = np.bincount(ids, minlength=n)
    cent = np.column_stack([np.bincount(ids, pts[:, 0], n),
                            np.bincount(ids, pts[:, 1], n)]) / size[:, None]
    keep = np.argsort(-size, kind="stable")[:max_sets]
    owner = np.empty(n, dtype=np.int64)
    for k in range(n):
        owner[k] = keep[np.argmin(np.hypot(*(cent[keep] - cent[k]).T))]
    owner[keep] = keep
    return [np.ascontiguousarray(A[owner[ids] == k]) for k in keep]


class _Sets:
    """Sets of boxes (each an (m_c, 4) array) stacked for :meth:`Geodesic.set_distances`,
    with their corner entries ``g`` (m, V)."""

    def __init__(self, sets: list[np.ndarray], geo: Geodesic) -> None:
        self.m = len(sets)
        nv = len(geo.verts)
        self.boxes = (np.ascontiguousarray(np.vstack(sets)) if sets else np.zeros((0, 4)))
        self.owner = np.repeat(np.arange(self.m), [len(x) for x in sets]).astype(np.int64)
        self.g = (np.vstack([geo.entry(x) for x in sets]) if sets else np.zeros((0, nv)))


def weighted_travel_bound(U, required: np.ndarray, squares: np.ndarray, start,
                          geo: Geodesic, v_max: float, dose_step_s: float, lo: float,
                          n_faces: tuple[int, ...] = (3, 4, 6, 8), levels: int = 20,
                          max_sets: int = 512, iters: int = 12) -> tuple[float, dict]:
    """B1, dwell plus weighted travel: the largest scanned T certified infeasible.

    Proof. Take mu, phi and LB0 = sum_j mu_j H_j from :func:`dwell_dual` (phi_q = sum_j mu_j
    U[j, q] <= 1 on every square). Let a trajectory cover every face in tau* <= T with dose
    steps p_0 .. p_(n-1) (n dt <= tau*, module docstring). Summing ``H_j <= sum_k U[j,
    q(p_k)] dt`` with weights mu_j gives LB0 <= sum_k phi(p_k) dt, so

        tau* >= sum_k dt = sum_k phi(p_k) dt + sum_k (1 - phi(p_k)) dt
             >= LB0 + dt * integral_0^1 N(lam) dlam,

    with N(lam) the number of steps outside ``A_lam = {squares with phi >= 1 - lam}`` (layer
    cake: ``1 - phi = integral_0^1 [1 - phi > lam] dlam``). Call a step an event when it lies
    in A_lam or is the trajectory's visit to a chosen set S_j(T) (B0's sets and argument,
    :func:`must_visit_bound`; the start counts as an event at time 0). Between two
    consecutive events in sets X and Y lie m steps, all outside A_lam, and the robot covers
    at most ``e = v_max dt`` per step, so ``(m + 1) e >= dist(X, Y)``: m >= w(X, Y) / e with
    ``w = max(dist - e, 0)``. The events pass from the start through every S_j in some order,
    hopping between the S_j and the components of A_lam (:func:`_free_sets`; components
    merged into one only lower the w's), so ``e N(lam) >= L_lam``: Held-Karp over the S_j on
    the shortest-path closure of the lower bounds w among the start, the S_j and the
    components. N(lam) never grows with lam (A_lam grows), so over bands [lam_(i-1), lam_i)
    the integral is at least ``sum_i (lam_i - lam_(i-1)) N(lam_i) >= sum_i (lam_i -
    lam_(i-1)) L_(lam_i) / e``, and ``tau* >= LB0 + W(T) / v_max`` with W(T) = sum_i (lam_i -
    lam_(i-1)) L_(lam_i) (taken 1e-9 below, and the level sets a hair larger, for floats).
    ``dose_step_s`` must be at least the env's physics step: a larger e only lowers the w's.
    So ``T < LB0 + W(T) / v_max`` certifies that no trajectory of duration <= T covers the
    faces. Each face count of ``n_faces`` (faces picked farthest-first, as B0) gives a valid
    bound; the largest is returned (fewer sets often certify more: the set-to-set lower
    bounds may enter and leave a set at different points, so extra sets can shorten the tour
    bound). T is scanned as in B0 (certified at every T up to 1e12 s: inf). Returns (best
    certified T or 0, info: ``lb0`` the dual bound, ``travel_s`` W / v_max, the faces and
    their count).
    """
    if not dose_step_s > 0:
        raise ValueError(f"dose_step_s must be > 0 (the env's physics step), got {dose_step_s}")
    if not np.any(np.asarray(required, dtype=float) > 0):
        return 0.0, {"lb0": 0.0, "travel_s": 0.0, "faces": [], "n_faces": 0,
                     "T_not_certified": 0.0}
    sq = np.asarray(squares, dtype=float)
    _, phi, lb0 = dwell_dual(U, required)
    e = float(v_max) * float(dose_step_s)
    lams = np.linspace(0.0, 1.0, int(levels) + 1)[1:-1]  # the last band (A = all) adds 0
    band = 1.0 / int(levels)
    tiers = []
    for lam in lams:
        sets = _Sets(_free_sets(sq, phi >= 1.0 - lam - 1e-12, max_sets), geo)
        CC = np.zeros((sets.m, sets.m))
        for i in range(sets.m):
            a, b = np.searchsorted(sets.owner, [i, i + 1])
            CC[i] = geo.set_distances(sets.boxes[a:b], sets.g[i], geo.reach(sets.g[i]), sets)
        CC = np.minimum(CC, CC.T)  # each is a lower bound of the same distance
        CC = np.maximum(CC - e, 0.0)
        np.fill_diagonal(CC, 0.0)
        tiers.append((sets, _closure(CC)))
    seen: dict[tuple, tuple] = {}

    def travel(mv: _MustVisit, T: float) -> tuple[float, list]:
        got = mv.at(T)
        if got is None:
            return math.inf, []
        boxes, ents, reach, D, faces = got
        n = len(boxes)
        Dw = np.maximum(D - e, 0.0)
        np.fill_diagonal(Dw, 0.0)
        W = 0.0
        for sets, CC in tiers:
            B = np.zeros((n, sets.m))
            for i in range(n):
                B[i] = np.maximum(geo.set_distances(boxes[i], ents[i], reach[i], sets) - e, 0.0)
            W += band * held_karp_path(_through_sets(Dw, B, CC))
        return W * (1.0 - 1e-9), faces

    counts = (n_faces,) if isinstance(n_faces, int | np.integer) else tuple(n_faces)
    best, hi, info = 0.0, math.inf, {"travel_s": 0.0, "faces": [], "n_faces": 0}
    for k in counts:
        mv = _MustVisit(U, required, sq, start, geo, int(k))

        def certified(T, mv=mv, k=k):
            W, faces = travel(mv, T)
            seen[(k, T)] = (W, faces)
            return lb0 + W / v_max > T

        # a count that cannot certify the best T so far cannot raise the bound
        if best > 0 and not certified(best):
            continue
        got, got_hi = _largest_certified(certified, max(lo, best), iters)
        if got > best:
            W, faces = seen.get((k, got), (math.inf, []))  # (inf: certified at every T)
            best, hi = got, got_hi
            info = {"travel_s": W / v_max, "faces": faces, "n_faces": int(k)}
    return best, {"lb0": lb0, **info, "T_not_certified": hi}
