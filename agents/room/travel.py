"""Lower bounds that charge for travel: geodesic distance lower bounds, the radial LP and the
must-visit tour bound (B0). :class:`agents.room.planners.LowerBound` takes the best of them.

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

__all__ = ["Geodesic", "held_karp_path", "must_visit_bound", "radial_bound"]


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
def _direct(A, B, boxes, cap):
    """Least box-to-box distance over pairs (a in A, b in B) not excluded, if below ``cap``
    (else ``cap``)."""
    na, nb = A.shape[0], B.shape[0]
    d = np.empty(na * nb)
    for i in range(na):
        for j in range(nb):
            d[i * nb + j] = _box_dist(A[i, 0], A[i, 1], A[i, 2], A[i, 3],
                                      B[j, 0], B[j, 1], B[j, 2], B[j, 3])
    order = np.argsort(d)
    for k in order:
        if d[k] >= cap:
            return cap
        if d[k] == 0.0 or not _excluded(A[k // nb], B[k % nb], boxes):
            return d[k]
    return cap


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

    def set_distance(self, A: np.ndarray, B: np.ndarray, gA=None, gB=None) -> float:
        """Lower bound of the distance between a point of a square of A and one of B."""
        A = np.ascontiguousarray(A, dtype=float).reshape(-1, 4)
        B = np.ascontiguousarray(B, dtype=float).reshape(-1, 4)
        gA = self.entry(A) if gA is None else gA
        gB = self.entry(B) if gB is None else gB
        via = float(np.min(gA[:, None] + self.sp + gB[None, :])) if len(gA) else math.inf
        return float(_direct(A, B, self.boxes, via))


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
def held_karp_path(D: np.ndarray) -> float:
    """Length of the shortest path that starts at node 0 and visits every other node once
    (exact dynamic programme over subsets; D need not be symmetric or metric)."""
    D = np.asarray(D, dtype=float)
    n = len(D) - 1
    if n <= 0:
        return 0.0
    full = 1 << n
    dp = np.full((full, n), np.inf)
    for j in range(n):
        dp[1 << j, j] = D[0, j + 1]
    Dn = D[1:, 1:]
    for mask in range(1, full):
        row = dp[mask]
        if not np.isfinite(row).any():
            continue
        for j in range(n):
            if mask & (1 << j):
                continue
            val = np.min(row + Dn[:, j])
            nm = mask | (1 << j)
            if val < dp[nm, j]:
                dp[nm, j] = val
    return float(dp[full - 1].min())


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
    farthest-first (by the distance of their sets' centroids, a heuristic that only affects
    tightness). T is scanned by bisection from ``lo`` (also a heuristic: every certified T is
    a bound on its own, monotone or not). Returns (best certified T or 0, info).
    """
    U = csr_matrix(U)
    req = np.asarray(required, dtype=float)
    faces = np.flatnonzero(req > 0)
    sq = np.asarray(squares, dtype=float)
    cells = np.floor(sq[:, :2] + 1e-9).astype(np.int64)
    Uf = U[faces].tocsr()
    rmax = np.asarray(Uf.max(axis=1).toarray()).ravel()
    s = np.array([float(start[0]), float(start[1])])

    def sets_at(T):
        thr = req[faces] / T
        out = []
        for i in range(len(faces)):
            a, b = Uf.indptr[i], Uf.indptr[i + 1]
            cols = Uf.indices[a:b][Uf.data[a:b] >= thr[i]]
            out.append(cols)
        return out

    def length(T):
        if np.any(rmax < req[faces] / T):
            return math.inf, []  # some face cannot get its dose in T at all
        S = sets_at(T)
        cent = np.array([0.5 * (sq[c, :2] + sq[c, 2:]).mean(axis=0) for c in S])
        # farthest-first from the start
        pick: list[int] = []
        dmin = np.hypot(*(cent - s).T)
        for _ in range(min(n_faces, len(S))):
            k = int(np.argmax(dmin))
            if dmin[k] <= 0 and pick:
                break
            pick.append(k)
            dmin = np.minimum(dmin, np.hypot(*(cent - cent[k]).T))
        boxes = [np.array([[s[0], s[1], s[0], s[1]]])]
        for k in pick:
            cc = np.unique(cells[S[k]], axis=0)
            boxes.append(np.column_stack([cc, cc + 1]).astype(float))
        ents = [geo.entry(bx) for bx in boxes]
        n = len(boxes)
        D = np.zeros((n, n))
        for i, j in itertools.combinations(range(n), 2):
            D[i, j] = D[j, i] = geo.set_distance(boxes[i], boxes[j], ents[i], ents[j])
        return held_karp_path(D), [int(faces[k]) for k in pick]

    best, best_faces = 0.0, []
    T = max(float(lo), 1e-6)
    L, f = length(T)
    if L > v_max * T:
        best, best_faces = T, f
        hi = T * 2.0
        while True:
            L, f = length(hi)
            if not L > v_max * hi:
                break
            best, best_faces = hi, f
            hi *= 2.0
        lo_t = best
    else:
        hi, lo_t = T, 0.0
    for _ in range(int(iters)):
        mid = 0.5 * (lo_t + hi)
        if mid <= 0:
            break
        L, f = length(mid)
        if L > v_max * mid:
            lo_t = mid
            if mid > best:
                best, best_faces = mid, f
        else:
            hi = mid
    return best, {"faces": best_faces, "T_not_certified": hi}
