"""``optimal``: the exact continuous shortest path for a disc robot (a tangent graph).

References
----------
* Lozano-Perez & Wesley (1979). Visibility graphs for collision-free paths.
* Liu & Arimoto (1992). Path planning using a tangent graph for mobile robots among
  polygonal and curved obstacles.
* Chew (1985). Planning the shortest path for a disc in O(n^2 log n) time.

Problem
-------
The robot centre moves in the plane; a path is valid when its distance to every obstacle
square and to the map border is greater than the clearance r (docs/design.md "Geometry
rule"). The obstacles are the union U of the closed obstacle squares (merged into the
rectangles of ``GridMap.obstacle_rects``); the configuration-space obstacle is U grown by a
disc of radius r, and the border walls shrink the free space to the inside of
[r, W - r] x [r, H - r]. ``optimal`` returns the infimum of the lengths of valid paths.

Theorem and why the graph contains the optimum
----------------------------------------------
A shortest path among obstacles whose boundaries are made of straight pieces and convex
arcs is *taut*: where it does not touch an obstacle it is straight (otherwise a local
shortcut exists); where it touches one it follows the boundary only along convex parts
(pulling a string against a concave part lifts it off), and it joins a straight piece
tangentially (a kink could be cut). The boundary of U grown by r consists of the edges of
U moved out by r and of circular arcs of radius r around the *convex* corners of U (a grid
vertex with exactly one obstacle cell among its four, the cells outside the map counting as
obstacles); concave and diagonal (pinch) vertices of U contribute no arc, and the border
contributes straight walls only. Every straight boundary piece that a taut path follows ends
at two such arcs (both ends of a moved-out edge are arcs at convex corners, or it meets
another straight piece at a concave vertex, where the path leaves it), so the path is a
sequence of: a segment from the start tangent to a circle (or straight to the goal), arcs
along circles joined by *bitangent* segments (outer or inner common tangents of two circles
of equal radius; a moved-out edge is an outer bitangent of its two end circles), and a
tangent segment to the goal (Lozano-Perez & Wesley for r = 0, where the circles are the
convex corners themselves; Chew and Liu & Arimoto for a disc). The graph built here has
one node per tangent point of every start-, goal- and bitangent line that touches a free
part of its circles, the straight edges that are collision-free, and an arc edge between
consecutive tangent points of a circle that lie on the same free arc of it; every graph
path is a valid path of the same length, and the shortest path above is a graph path, so
the graph's shortest path is the optimum.

Tolerances (the strict rule)
----------------------------
The shortest path *touches* the grown obstacles, which the strict rule forbids; the
optimum is an infimum. The circles get the radius R = r + delta with delta = 1e-9 (less if
the start or goal is closer than r + 2e-9 to an obstacle), segments and arcs are accepted
when their distance to every box is greater than rho = r + delta / 2, so everything the
graph holds is valid under the rule with a margin of delta / 2, and ``exact_length`` is the
optimum at radius R: within about delta times the path's total turning (below 1e-8 world
units) of the infimum. A gap exactly as wide as the robot (two corners 2 r apart, the
degenerate door) is closed, as the rule says: no valid path passes it (every point in it is
exactly r from a wall), so a route through it is not a valid route, and the optimum is the
one around it (or there is none: NoPathError). Angles within 1e-9 rad of a free arc's end
count as on it (a tangent along a wall touches its circles exactly at the arc's end).

The plan
--------
``PlanResult.waypoints`` is a polyline: the tangent segments as they are, each arc replaced
by the circumscribed polygon of its circle (vertices at radius R / cos(h), pieces tangent to
the circle, so the polygon stays outside it), with enough pieces that the polyline is at
most 0.05 % longer than ``exact_length``; if the polygon would touch another obstacle the
pieces are refined. ``info["exact_length"]`` is the exact length (segments plus arcs).

Speed
-----
The search is A* from the start with the Euclidean heuristic (consistent: no edge is
shorter than its chord) over the graph with *lazy* straight edges: a segment is tested (by
the bucket-indexed kernels of :mod:`disinfect_env.geometry`) only when it would improve its
far node's label, and an arc needs no test (it lies on a free arc by construction). The
free arcs of each circle are computed once from the boxes near it; a bitangent candidate
is kept only if both tangent points lie on free arcs, which removes most of the n^2 pairs
before any segment test.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from agents.base import BasePlanner, NoPathError, register
from agents.planners.grid_search import _pop, _push
from agents.planners.sampling import provably_unreachable
from disinfect_env.geometry import BoxIndex, points_distance
from disinfect_env.geometry import seg_free_idx_nb as _seg_free_idx
from disinfect_env.geometry import segments_free_idx_nb as _segs_free_idx
from disinfect_env.maps import GridMap, Point
from disinfect_env.metrics import path_length

#: radius margin added to the clearance (see the module docstring)
DELTA = 1e-9
#: angular tolerance at the ends of a free arc (rad)
ANGLE_EPS = 1e-9
#: the polyline may be this much longer than the exact length (relative; the contract is 1e-3)
POLY_EXCESS = 5e-4
_TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi


# =========================================================================== corners
def convex_corners(grid: GridMap) -> tuple[np.ndarray, np.ndarray]:
    """Convex corners of the obstacle union, (N, 2) points and (N,) start angle a0 of the
    free quarter [a0, a0 + pi/2] each one's circle arc faces.

    A corner is a vertex of the merged rectangles with exactly one obstacle cell among its
    four cells (cells outside the map count as obstacles), so the count scales with the
    walls, not with the cells. Sorted by (y, x), hence deterministic.
    """
    rects = grid.obstacle_rects
    if len(rects) == 0:
        return np.zeros((0, 2)), np.zeros(0)
    xs = np.concatenate([rects[:, 0], rects[:, 2], rects[:, 0], rects[:, 2]])
    ys = np.concatenate([rects[:, 1], rects[:, 1], rects[:, 3], rects[:, 3]])
    v = np.unique(np.column_stack([ys, xs]).astype(np.int64), axis=0)  # (y, x) rows
    pad = np.pad(grid.occupancy == 1, 1, constant_values=True)
    y, x = v[:, 0], v[:, 1]
    ll = pad[y, x]  # cell (row y-1, col x-1)
    lr = pad[y, x + 1]  # (y-1, x)
    ul = pad[y + 1, x]  # (y, x-1)
    ur = pad[y + 1, x + 1]  # (y, x)
    one = (ll.astype(int) + lr + ul + ur) == 1
    a0 = np.where(ll, 0.0, np.where(lr, _HALF_PI, np.where(ur, math.pi, 1.5 * math.pi)))
    return np.column_stack([x, y]).astype(float)[one], a0[one]


# =========================================================================== free arcs
@njit(cache=True)
def _pt_box(px, py, x0, y0, x1, y1):  # pragma: no cover - numba
    ex = max(max(x0 - px, px - x1), 0.0)
    ey = max(max(y0 - py, py - y1), 0.0)
    return math.hypot(ex, ey)


@njit(cache=True)
def _in_frame(t, a0):  # pragma: no cover - numba
    """Angle t as a0 + (t - a0 mod 2 pi), in [a0 - ANGLE_EPS, a0 + 2 pi - ANGLE_EPS)."""
    u = (t - a0) % _TWO_PI
    if u > _TWO_PI - ANGLE_EPS:
        u -= _TWO_PI
    return a0 + u


@njit(cache=True)
def _free_arcs(cx, cy, a0, boxes, rr, rho):  # pragma: no cover - numba
    """Free arcs of every circle (centre (cx, cy)[i], radius rr) within its quarter
    [a0, a0 + pi/2]: the angles whose point is farther than rho from every box.

    Break angles: the quarter's ends and every crossing of the circle with the lines and
    corner circles that bound a nearby box grown by rho (a superset of the boundary
    crossings); each piece between consecutive break angles is free iff its midpoint is.
    Returns (ptr (N + 1,), lo, hi): circle i's free arcs are [lo[k], hi[k]] for k in
    ptr[i]:ptr[i + 1], in the frame [a0, a0 + pi/2], sorted.
    """
    n = cx.shape[0]
    nb = boxes.shape[0]
    ptr = np.zeros(n + 1, dtype=np.int64)
    lo_l = []
    hi_l = []
    near = np.empty(nb, dtype=np.int64)
    brk = np.empty(2 + 16 * nb)
    for i in range(n):
        c0 = cx[i]
        c1 = cy[i]
        m = 0
        for b in range(nb):
            reach = rr + rho + 1e-9
            if _pt_box(c0, c1, boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]) < reach:
                near[m] = b
                m += 1
        a = a0[i]
        e = a + _HALF_PI
        k = 0
        brk[k] = a
        k += 1
        brk[k] = e
        k += 1
        for q in range(m):
            b = near[q]
            x0 = boxes[b, 0] - rho
            x1 = boxes[b, 2] + rho
            y0 = boxes[b, 1] - rho
            y1 = boxes[b, 3] + rho
            for xl in (x0, x1):
                v = (xl - c0) / rr
                if -1.0 <= v <= 1.0:
                    t = math.acos(v)
                    for s in (t, -t):
                        u = _in_frame(s, a)
                        if a < u < e:
                            brk[k] = u
                            k += 1
            for yl in (y0, y1):
                v = (yl - c1) / rr
                if -1.0 <= v <= 1.0:
                    t = math.asin(v)
                    for s in (t, math.pi - t):
                        u = _in_frame(s, a)
                        if a < u < e:
                            brk[k] = u
                            k += 1
            for corner in range(4):
                kx = boxes[b, 0] if corner % 2 == 0 else boxes[b, 2]
                ky = boxes[b, 1] if corner < 2 else boxes[b, 3]
                dx = kx - c0
                dy = ky - c1
                d = math.hypot(dx, dy)
                if d <= 0.0 or d > rr + rho or d < abs(rr - rho):
                    continue
                v = (rr * rr + d * d - rho * rho) / (2.0 * rr * d)
                v = min(1.0, max(-1.0, v))
                w = math.acos(v)
                ph = math.atan2(dy, dx)
                for s in (ph - w, ph + w):
                    u = _in_frame(s, a)
                    if a < u < e:
                        brk[k] = u
                        k += 1
        br = np.sort(brk[:k])
        open_lo = np.nan
        hi_end = 0.0
        for j in range(k - 1):
            t0 = br[j]
            t1 = br[j + 1]
            if not t1 > t0:
                continue
            tm = 0.5 * (t0 + t1)
            px = c0 + rr * math.cos(tm)
            py = c1 + rr * math.sin(tm)
            free = True
            for q in range(m):
                b = near[q]
                if _pt_box(px, py, boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]) <= rho:
                    free = False
                    break
            if free:
                if np.isnan(open_lo):
                    open_lo = t0
                hi_end = t1
            elif not np.isnan(open_lo):
                lo_l.append(open_lo)
                hi_l.append(hi_end)
                open_lo = np.nan
        if not np.isnan(open_lo):
            lo_l.append(open_lo)
            hi_l.append(hi_end)
        ptr[i + 1] = len(lo_l)
    lo = np.empty(len(lo_l))
    hi = np.empty(len(hi_l))
    for j in range(len(lo_l)):
        lo[j] = lo_l[j]
        hi[j] = hi_l[j]
    return ptr, lo, hi


@njit(cache=True)
def _on_free_arc(i, t, a0, ptr, lo, hi):  # pragma: no cover - numba
    """(arc index, angle in the arc's frame clamped into it) of angle t on circle i, or
    (-1, nan) if t is not on a free arc (ANGLE_EPS tolerance at the ends)."""
    u = _in_frame(t, a0[i])
    for k in range(ptr[i], ptr[i + 1]):
        if lo[k] - ANGLE_EPS <= u <= hi[k] + ANGLE_EPS:
            return k, min(max(u, lo[k]), hi[k])
    return -1, np.nan


# =========================================================================== candidates
@njit(cache=True)
def _candidates(cx, cy, a0, ptr, lo, hi, rr, sx, sy, gx, gy):  # pragma: no cover - numba
    """Tangent points on free arcs and the straight edges between them (untested).

    Nodes: 0 start, 1 goal, then tangent points (x, y, circle, free-arc index, angle).
    Edges (u, v, length): start -> tangent point, tangent point -> goal, bitangents, and
    start -> goal; all of them still to be tested for collisions.
    """
    n = cx.shape[0]
    nx = [sx, gx]
    ny = [sy, gy]
    ncirc = [-1, -1]
    narc = [-1, -1]
    nang = [0.0, 0.0]
    eu = [0]
    ev = [1]
    ew = [math.hypot(gx - sx, gy - sy)]
    for end in range(2):
        px = sx if end == 0 else gx
        py = sy if end == 0 else gy
        for i in range(n):
            dx = px - cx[i]
            dy = py - cy[i]
            d = math.hypot(dx, dy)
            if d <= rr:
                continue
            psi = math.atan2(dy, dx)
            beta = math.acos(rr / d)
            for t in (psi - beta, psi + beta):
                k, u = _on_free_arc(i, t, a0, ptr, lo, hi)
                if k < 0:
                    continue
                qx = cx[i] + rr * math.cos(t)
                qy = cy[i] + rr * math.sin(t)
                node = len(nx)
                nx.append(qx)
                ny.append(qy)
                ncirc.append(i)
                narc.append(k)
                nang.append(u)
                eu.append(end)
                ev.append(node)
                ew.append(math.hypot(qx - px, qy - py))
    for i in range(n):
        if ptr[i + 1] == ptr[i]:
            continue
        for j in range(i + 1, n):
            if ptr[j + 1] == ptr[j]:
                continue
            dx = cx[j] - cx[i]
            dy = cy[j] - cy[i]
            d = math.hypot(dx, dy)
            ph = math.atan2(dy, dx)
            for kind in range(4):
                if kind < 2:  # outer tangents: the same angle on both circles
                    ti = ph + (_HALF_PI if kind == 0 else -_HALF_PI)
                    tj = ti
                else:  # inner tangents, if the circles are apart
                    if d <= 2.0 * rr:
                        continue
                    bt = math.acos(2.0 * rr / d)
                    ti = ph + (bt if kind == 2 else -bt)
                    tj = ti + math.pi
                ki, ui = _on_free_arc(i, ti, a0, ptr, lo, hi)
                if ki < 0:
                    continue
                kj, uj = _on_free_arc(j, tj, a0, ptr, lo, hi)
                if kj < 0:
                    continue
                pix = cx[i] + rr * math.cos(ti)
                piy = cy[i] + rr * math.sin(ti)
                pjx = cx[j] + rr * math.cos(tj)
                pjy = cy[j] + rr * math.sin(tj)
                a = len(nx)
                nx.append(pix)
                ny.append(piy)
                ncirc.append(i)
                narc.append(ki)
                nang.append(ui)
                nx.append(pjx)
                ny.append(pjy)
                ncirc.append(j)
                narc.append(kj)
                nang.append(uj)
                eu.append(a)
                ev.append(a + 1)
                ew.append(math.hypot(pjx - pix, pjy - piy))
    m = len(nx)
    x = np.empty(m)
    y = np.empty(m)
    circ = np.empty(m, dtype=np.int64)
    arc = np.empty(m, dtype=np.int64)
    ang = np.empty(m)
    for k in range(m):
        x[k] = nx[k]
        y[k] = ny[k]
        circ[k] = ncirc[k]
        arc[k] = narc[k]
        ang[k] = nang[k]
    e = len(eu)
    u_ = np.empty(e, dtype=np.int64)
    v_ = np.empty(e, dtype=np.int64)
    w_ = np.empty(e)
    for k in range(e):
        u_[k] = eu[k]
        v_[k] = ev[k]
        w_[k] = ew[k]
    return x, y, circ, arc, ang, u_, v_, w_


# =========================================================================== search
@njit(cache=True)
def _astar(ptr, nbr, wt, eid, x, y, t, boxes, bptr, items, params, rho):
    # pragma: no cover - numba
    """A* from node 0 to node t over a CSR graph whose edges with eid >= 0 are segments
    tested lazily (once each, when they would improve their far node); eid < 0: arcs, free.
    Heuristic: the Euclidean distance to t. Returns (g_t, parent, by_arc, tests); by_arc[v]:
    v's label came over an arc edge."""
    n = ptr.shape[0] - 1
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    by_arc = np.zeros(n, dtype=np.bool_)
    closed = np.zeros(n, dtype=np.bool_)
    state = np.zeros(int(eid.max()) + 1 if eid.shape[0] else 1, dtype=np.int8)  # 0 ?, 1 ok, 2 no
    cap = nbr.shape[0] + 1
    hf = np.empty(cap)
    hg = np.empty(cap)
    hu = np.empty(cap, dtype=np.int64)
    tx = x[t]
    ty = y[t]
    g[0] = 0.0
    size = _push(hf, hg, hu, 0, math.hypot(tx - x[0], ty - y[0]), 0.0, 0)
    tests = 0
    while size > 0:
        gu = hg[0]
        u = hu[0]
        size = _pop(hf, hg, hu, size)
        if closed[u] or gu > g[u]:
            continue
        if u == t:
            return gu, parent, by_arc, tests
        closed[u] = True
        for k in range(ptr[u], ptr[u + 1]):
            v = nbr[k]
            if closed[v]:
                continue
            nv = gu + wt[k]
            if not nv < g[v]:
                continue
            e = eid[k]
            if e >= 0:
                if state[e] == 0:
                    tests += 1
                    ok = _seg_free_idx(x[u], y[u], x[v], y[v], boxes, bptr, items, params, rho)
                    state[e] = 1 if ok else 2
                if state[e] == 2:
                    continue
            g[v] = nv
            parent[v] = u
            by_arc[v] = e < 0
            if size == hf.shape[0]:
                hf = np.concatenate((hf, np.empty(size)))
                hg = np.concatenate((hg, np.empty(size)))
                hu = np.concatenate((hu, np.empty(size, dtype=np.int64)))
            size = _push(hf, hg, hu, size, nv + math.hypot(tx - x[v], ty - y[v]), nv, v)
    return np.inf, parent, by_arc, tests


def _graph(x, circ, arc, ang, eu, ev, ew, rr):
    """CSR arrays (ptr, nbr, wt, eid) of the straight edges (eid = their index) and the
    arcs between consecutive tangent points of the same free arc (eid = -1)."""
    on = np.flatnonzero(circ >= 0)
    order = on[np.lexsort((on, ang[on], arc[on]))]  # by free arc, then angle (ties: node id)
    same = arc[order[1:]] == arc[order[:-1]]
    au = order[:-1][same]
    av = order[1:][same]
    aw = rr * (ang[av] - ang[au])
    k = len(eu)
    src = np.concatenate([eu, ev, au, av])
    dst = np.concatenate([ev, eu, av, au])
    w = np.concatenate([ew, ew, aw, aw])
    ids = np.concatenate([np.arange(k), np.arange(k), np.full(2 * len(au), -1)])
    srt = np.argsort(src, kind="stable")
    ptr = np.zeros(len(x) + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=len(x)), out=ptr[1:])
    return (ptr, np.ascontiguousarray(dst[srt]), np.ascontiguousarray(w[srt]),
            np.ascontiguousarray(ids[srt]))


def _arc_polygon(c, rr, t0, t1, pieces):
    """Vertices strictly between the tangent points at angles t0, t1 of the circumscribed
    polygon (``pieces`` pieces, each tangent to the circle of radius rr around c)."""
    h = (t1 - t0) / (2 * pieces)
    rad = rr / math.cos(h)
    t = t0 + h * (2 * np.arange(pieces) + 1)
    return np.column_stack([c[0] + rad * np.cos(t), c[1] + rad * np.sin(t)])


def tangent_path(
    grid: GridMap, start: Point, goal: Point, clearance: float = 0.0
) -> tuple[np.ndarray, float, dict]:
    """The exact shortest valid path (module docstring): (polyline (K, 2), exact length, info).

    Raises NoPathError if the goal cannot be reached at this clearance.
    """
    r = float(clearance)
    s = (float(start[0]), float(start[1]))
    g = (float(goal[0]), float(goal[1]))
    if provably_unreachable(grid, s, g, r):
        raise NoPathError(f"optimal: the goal is not reachable from the start at clearance {r:g}")
    boxes = np.ascontiguousarray(grid.boxes, dtype=np.float64)
    d_end = float(points_distance(np.array([s, g]), boxes).min())
    delta = min(DELTA, 0.5 * (d_end - r))
    if not delta > 0:
        raise ValueError(f"start or goal within the clearance {r:g} of an obstacle")
    rr = r + delta
    rho = r + 0.5 * delta
    corners, a0 = convex_corners(grid)
    cx = np.ascontiguousarray(corners[:, 0])
    cy = np.ascontiguousarray(corners[:, 1])
    aptr, lo, hi = _free_arcs(cx, cy, a0, boxes, rr, rho)
    x, y, circ, arc, ang, eu, ev, ew = _candidates(cx, cy, a0, aptr, lo, hi, rr, s[0], s[1],
                                                   g[0], g[1])
    ptr, nbr, wt, eid = _graph(x, circ, arc, ang, eu, ev, ew, rr)
    index = BoxIndex(boxes, margin=rho + 1e-6)
    length, parent, by_arc, tests = _astar(ptr, nbr, wt, eid, x, y, 1, *index.arrays, rho)
    if not np.isfinite(length):
        raise NoPathError(f"no collision-free path at clearance {r:g}")
    seq = [1]
    while seq[-1] != 0:
        seq.append(int(parent[seq[-1]]))
    seq.reverse()
    # the path as pieces: ("seg", a, b) or ("arc", a, b); consecutive arc edges on the same
    # free arc are merged into one arc (a path along a circle passes many tangent points)
    pieces = []
    for a, b in zip(seq[:-1], seq[1:], strict=True):
        if by_arc[b]:
            if pieces and pieces[-1][0] == "arc" and pieces[-1][2] == a:
                pieces[-1] = ("arc", pieces[-1][1], b)
            else:
                pieces.append(("arc", a, b))
        else:
            pieces.append(("seg", a, b))
    arcs = [(a, b) for kind, a, b in pieces if kind == "arc" and ang[a] != ang[b]]
    total_arc = sum(rr * abs(ang[b] - ang[a]) for a, b in arcs)
    # a polygon of p pieces over angle phi is longer than its arc by the factor
    # tan(h)/h ~ 1 + h^2/3 (h = phi / 2p); give every arc the same h so the total excess is
    # at most POLY_EXCESS of the length (arcs are a part of it), and at most pi/8
    h_max = min(math.pi / 8, math.sqrt(3 * POLY_EXCESS * length / total_arc)
                if total_arc > 0 else math.pi / 8)
    info = {"exact_length": float(length), "corners": int(len(cx)),
            "nodes": int(len(x)), "segments": int(len(eu)), "los_tests": int(tests),
            "arcs": len(arcs), "radius_margin": float(delta)}
    for _ in range(12):
        pts = _polyline(pieces, x, y, circ, ang, corners, rr, h_max)
        if _valid(pts, index, s, g, r):
            break
        h_max /= 2  # a polygon grazes another obstacle near a free arc's end: refine
    else:  # pragma: no cover - the arcs lie on free arcs, so some refinement is valid
        raise RuntimeError("optimal: no valid polygon for the arcs (a bug)")
    info["polyline_excess"] = float(path_length(pts) / length - 1.0)
    return pts, float(length), info


def _valid(pts, index, s, g, r):
    """path_is_valid through the bucket index (the same verdicts, see BoxIndex)."""
    if not (np.allclose(pts[0], s, atol=1e-9) and np.allclose(pts[-1], g, atol=1e-9)):
        return False
    p = np.ascontiguousarray(pts)
    return bool(_segs_free_idx(p[:-1], p[1:], *index.arrays, float(r)).all())


def _polyline(pieces, x, y, circ, ang, corners, rr, h_max):
    """The plan's polyline: segments as they are, arcs as circumscribed polygons whose
    pieces span at most 2 h_max each; repeated points dropped."""
    out = [np.array([[x[pieces[0][1]], y[pieces[0][1]]]])]
    for kind, a, b in pieces:
        phi = abs(ang[b] - ang[a])
        if kind == "arc" and phi > 0:
            n = max(1, math.ceil(phi / (2 * h_max)))
            out.append(_arc_polygon(corners[circ[a]], rr, ang[a], ang[b], n))
        out.append(np.array([[x[b], y[b]]]))
    pts = np.vstack(out)
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
    return pts[keep]


@register("optimal")
class OptimalPlanner(BasePlanner):
    """Exact continuous shortest path for a disc of radius ``clearance`` (module docstring);
    ``info["exact_length"]`` is the exact length, the waypoints a valid polyline within
    0.05 % of it."""

    grid_based = False

    def _plan(self, grid, start, goal, rng):
        pts, _, info = tangent_path(grid, start, goal, self.clearance)
        return pts, info
