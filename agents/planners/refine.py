"""Continuous refinement of a valid polyline: local length minimisation off the cell centres.

A planner whose waypoints sit at free cell centres (``csa-memetic``) returns a path that is
the right route but not the shortest curve along it: it turns at centres, not tightly
around the obstacle corners. :func:`refine_path` shortens such a path while keeping it
valid under the geometry rule (docs/design.md), in the spirit of an elastic band:

1. *Relax*: sweep over the interior vertices; vertex v between p and q may move on the
   straight line towards each of three targets (its projection onto the segment pq, p and
   q); for each target the largest step (all of it, else a 20-step bisection) that keeps
   p-v and v-q collision-free is taken, and the shortest of the three positions replaces v
   if it shortens |pv| + |vq|. Sweeps repeat until one gains less than 1e-9 of the length
   (at most ``sweeps`` of them).
2. *Shortcut*: a vertex whose neighbours see each other is dropped.
3. *Insert*: where the path turns by more than 1e-3 rad at v, two vertices are inserted on
   the adjacent segments near v (at min(half the segment, 2 max(clearance, 0.05))), so that
   the next relaxation can round the corner with more pieces; then relax again. ``rounds``
   insert-relax rounds in all (each roughly halves the angle each piece turns by, so the
   excess over the arc around the corner falls about fourfold per round).

Every accepted move is tested with the bucket-indexed kernel of :mod:`disinfect_env.geometry`
at ``clearance + 1e-9`` (conservative, so the exact rule accepts it), and only shortening
moves are taken, so the result is valid and never longer than the input. It is a local
search: it keeps the input's route around the obstacles (it does not change which side of
an obstacle the path passes) and converges towards the shortest path of that route, made
of tangents and arcs (see :mod:`agents.planners.tangent_graph`). Deterministic.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from agents.planners.visibility import box_index
from disinfect_env.geometry import seg_free_idx_nb as _seg_free_idx
from disinfect_env.maps import GridMap

#: margin added to the clearance in every test (the refined path keeps more than this)
MARGIN = 1e-9


@njit(cache=True)
def _free(ax, ay, bx, by, arrs, c):  # pragma: no cover - numba
    return _seg_free_idx(ax, ay, bx, by, arrs[0], arrs[1], arrs[2], arrs[3], c)


@njit(cache=True)
def _relax(px, py, n, boxes, ptr, items, params, c, sweeps, tol):  # pragma: no cover - numba
    """Relaxation sweeps over vertices 1..n-2 of (px, py)[:n] in place; returns the gain."""
    arrs = (boxes, ptr, items, params)
    total = 0.0
    for _ in range(sweeps):
        gain = 0.0
        length = 0.0
        for i in range(1, n):
            length += math.hypot(px[i] - px[i - 1], py[i] - py[i - 1])
        for i in range(1, n - 1):
            ax = px[i - 1]
            ay = py[i - 1]
            bx = px[i + 1]
            by = py[i + 1]
            vx = px[i]
            vy = py[i]
            cur = math.hypot(vx - ax, vy - ay) + math.hypot(bx - vx, by - vy)
            best = cur
            bestx = vx
            besty = vy
            dx = bx - ax
            dy = by - ay
            dd = dx * dx + dy * dy
            t = 0.0
            if dd > 0.0:
                t = min(1.0, max(0.0, ((vx - ax) * dx + (vy - ay) * dy) / dd))
            for k in range(3):
                if k == 0:
                    tx = ax + t * dx
                    ty = ay + t * dy
                elif k == 1:
                    tx = ax
                    ty = ay
                else:
                    tx = bx
                    ty = by
                wx = tx
                wy = ty
                if not (_free(ax, ay, wx, wy, arrs, c) and _free(wx, wy, bx, by, arrs, c)):
                    lo = 0.0
                    hi = 1.0
                    for _b in range(20):
                        mid = 0.5 * (lo + hi)
                        mx = vx + mid * (tx - vx)
                        my = vy + mid * (ty - vy)
                        if _free(ax, ay, mx, my, arrs, c) and _free(mx, my, bx, by, arrs, c):
                            lo = mid
                        else:
                            hi = mid
                    if lo == 0.0:
                        continue
                    wx = vx + lo * (tx - vx)
                    wy = vy + lo * (ty - vy)
                val = math.hypot(wx - ax, wy - ay) + math.hypot(bx - wx, by - wy)
                if val < best:
                    best = val
                    bestx = wx
                    besty = wy
            if best < cur:
                px[i] = bestx
                py[i] = besty
                gain += cur - best
        total += gain
        if gain <= tol * length:
            break
    return total


def _shortcut(pts: np.ndarray, arrs, c: float) -> np.ndarray:
    """Drop every vertex whose neighbours (in the kept path) see each other."""
    out = [pts[0]]
    for i in range(1, len(pts) - 1):
        a, b = out[-1], pts[i + 1]
        if not _free(a[0], a[1], b[0], b[1], arrs, c):
            out.append(pts[i])
    out.append(pts[-1])
    return np.array(out)


def _insert(pts: np.ndarray, step: float) -> np.ndarray:
    """Two vertices near every vertex where the path turns by more than 1e-3 rad."""
    out = [pts[0]]
    for i in range(1, len(pts) - 1):
        p, v, q = pts[i - 1], pts[i], pts[i + 1]
        u1 = v - p
        u2 = q - v
        l1 = float(np.hypot(*u1))
        l2 = float(np.hypot(*u2))
        if l1 > 0 and l2 > 0:
            cos = float(np.dot(u1, u2)) / (l1 * l2)
            if math.acos(max(-1.0, min(1.0, cos))) > 1e-3:
                out.append(v - u1 / l1 * min(l1 / 2, step))
                out.append(v)
                out.append(v + u2 / l2 * min(l2 / 2, step))
                continue
        out.append(v)
    out.append(pts[-1])
    return np.array(out)


def refine_path(points: np.ndarray, grid: GridMap, clearance: float = 0.0, rounds: int = 4,
                sweeps: int = 200) -> np.ndarray:
    """A valid polyline no longer than ``points`` (a valid path from start to goal), shortened
    by relaxation, shortcutting and vertex insertion (module docstring); endpoints kept."""
    pts = np.array(points, dtype=float).reshape(-1, 2)
    if len(pts) < 3:
        return pts
    c = float(clearance) + MARGIN
    idx = box_index(grid, c)
    arrs = idx.arrays
    step = 2.0 * max(float(clearance), 0.05)
    for rnd in range(rounds + 1):
        px = np.ascontiguousarray(pts[:, 0])
        py = np.ascontiguousarray(pts[:, 1])
        _relax(px, py, len(px), *arrs, c, sweeps, 1e-9)
        pts = _shortcut(np.column_stack([px, py]), arrs, c)
        if rnd < rounds:
            pts = _insert(pts, step)
    return pts
