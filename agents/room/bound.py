"""The true lower bound's ingredients: the free space cut into squares the robot's centre can
occupy, and an upper bound of each face's irradiance anywhere in each square (numba). The
bound itself, the LP over these, is :class:`agents.room.planners.LowerBound`."""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.sparse import csc_matrix

from disinfect_env.maps import GridMap

__all__ = ["bound_regions", "region_irradiance_bound"]


# ---------------------------------------------------------------------------- true bound
@njit(cache=True, fastmath=False)
def _seg_meets_box(mx, my, cx, cy, b0, b1, b2, b3):
    """Does the closed segment [M, C] meet the closed box [b0, b2] x [b1, b3]?"""
    if b0 > max(mx, cx) or b2 < min(mx, cx) or b1 > max(my, cy) or b3 < min(my, cy):
        return False
    ux = cx - mx
    uy = cy - my
    pos = 0
    neg = 0
    for bx in (b0, b2):
        for by in (b1, b3):
            sgn = ux * (by - my) - uy * (bx - mx)
            if sgn > 0.0:
                pos += 1
            elif sgn < 0.0:
                neg += 1
    return not (pos == 4 or neg == 4)


@njit(cache=True, fastmath=False)
def _region_bound_kernel(sq, tgt, own, boxes, r_min, cs, coef, dmin_m, range_m, out_r, out_c,
                         out_v):
    """Upper bounds of the irradiance of every target over every square (see
    :func:`region_irradiance_bound`); returns the number of non-zeros written."""
    n = 0
    for q in range(sq.shape[0]):
        x0 = sq[q, 0]
        y0 = sq[q, 1]
        x1 = sq[q, 2]
        y1 = sq[q, 3]
        for t in range(tgt.shape[0]):
            mx = tgt[t, 0]
            my = tgt[t, 1]
            nx = tgt[t, 2]
            ny = tgt[t, 3]
            # largest u . n over the square (a linear function: at a corner)
            fmax = max(max((x0 - mx) * nx + (y0 - my) * ny, (x1 - mx) * nx + (y0 - my) * ny),
                       max((x0 - mx) * nx + (y1 - my) * ny, (x1 - mx) * nx + (y1 - my) * ny))
            if not fmax > 0.0:
                continue
            dx = max(x0 - mx, 0.0, mx - x1)
            dy = max(y0 - my, 0.0, my - y1)
            dd = max(math.sqrt(dx * dx + dy * dy), r_min)
            if dd * cs > range_m:
                continue
            # one box that meets all four corner segments occludes the whole square
            blocked = False
            for b in range(boxes.shape[0]):
                if b == own[t]:
                    continue
                if (_seg_meets_box(mx, my, x0, y0, boxes[b, 0], boxes[b, 1], boxes[b, 2],
                                   boxes[b, 3])
                        and _seg_meets_box(mx, my, x1, y0, boxes[b, 0], boxes[b, 1],
                                           boxes[b, 2], boxes[b, 3])
                        and _seg_meets_box(mx, my, x0, y1, boxes[b, 0], boxes[b, 1],
                                           boxes[b, 2], boxes[b, 3])
                        and _seg_meets_box(mx, my, x1, y1, boxes[b, 0], boxes[b, 1],
                                           boxes[b, 2], boxes[b, 3])):
                    blocked = True
                    break
            if blocked:
                continue
            d_m = max(dd * cs, dmin_m)
            out_r[n] = t
            out_c[n] = q
            out_v[n] = coef * min(1.0, fmax / dd) / (d_m * d_m)
            n += 1
    return n


def bound_regions(grid: GridMap, start, robot_radius: float, split: int = 2) -> np.ndarray:
    """(R, 4) squares [x0, y0, x1, y1] that hold every position of the robot's centre on a
    collision-free trajectory from ``start``: each free cell of the start's 4-connected region
    of the map (no robot wider than a corner gap gets out of it) cut into ``split`` x ``split``
    squares, less the squares whose four corners are all closer than ``robot_radius`` to one
    obstacle box (the distance to a box is convex, so every point of such a square is)."""
    lab = grid.components()
    r0, c0 = grid.cell_of(start)
    if lab[r0, c0] == 0:
        raise ValueError("start is not in free space")
    cells = np.argwhere(lab == lab[r0, c0])
    h = 1.0 / int(split)
    off = np.arange(int(split)) * h
    ox, oy = np.meshgrid(off, off)
    x0 = (cells[:, 1][:, None] + ox.ravel()[None]).ravel()
    y0 = (cells[:, 0][:, None] + oy.ravel()[None]).ravel()
    sq = np.column_stack([x0, y0, x0 + h, y0 + h])
    boxes = np.asarray(grid.boxes, dtype=float)
    keep = np.ones(len(sq), dtype=bool)
    for b in boxes:
        far = np.zeros(len(sq), dtype=bool)
        for cx, cy in ((0, 1), (2, 1), (0, 3), (2, 3)):
            ddx = np.maximum.reduce([b[0] - sq[:, cx], np.zeros(len(sq)), sq[:, cx] - b[2]])
            ddy = np.maximum.reduce([b[1] - sq[:, cy], np.zeros(len(sq)), sq[:, cy] - b[3]])
            far |= np.hypot(ddx, ddy) >= robot_radius
        keep &= far
    return sq[keep]


def region_irradiance_bound(dose_model, regions: np.ndarray, robot_radius: float) -> csc_matrix:
    """(T, R) sparse U with U[j, q] >= E_j(p) for every lamp position p in square q that is
    at least ``robot_radius`` from every obstacle box (world units), E being the dose
    model's irradiance.

    Why it bounds: E = P cos / (4 pi d^2) with cos = (u . n) / |u|, u = p - M. Over the
    square, u . n is at most its largest corner value f (a linear function) and
    |u| >= dd = max(dist(M, square), robot_radius) (M lies on its own box, so |p - M| is at
    least p's distance to that box); so cos <= min(1, f / dd) and d >= max(dd cs, d_floor).
    f <= 0 means the square is behind the face (E = 0). Occlusion is dropped unless one box
    (not the face's own) meets all four segments from M to the square's corners; then it
    meets the segment from M to every point of the square (the union of those segments is
    the convex hull of M and the square; a convex combination of the four meeting points is
    a point of the box on the segment to any given point), and the model gives 0 there.
    """
    sq = np.ascontiguousarray(regions, dtype=float).reshape(-1, 4)
    dm = dose_model
    tgt = np.ascontiguousarray(np.column_stack([dm.targets, dm.normals]), dtype=float)
    boxes = np.ascontiguousarray(dm.grid.boxes, dtype=float)
    # own box of each face: the box holding a point just inside its obstacle cell
    inside = dm.targets - 0.25 * dm.normals
    own = np.full(len(tgt), -1, dtype=np.int64)
    for b in range(len(boxes)):
        hit = ((inside[:, 0] >= boxes[b, 0]) & (inside[:, 0] <= boxes[b, 2])
               & (inside[:, 1] >= boxes[b, 1]) & (inside[:, 1] <= boxes[b, 3]) & (own < 0))
        own[hit] = b
    if (own < 0).any():
        raise RuntimeError("a face has no own obstacle box")
    uv = dm.uv
    chunk = max(1, 2_000_000 // max(len(tgt), 1))
    rows, cols, vals = [], [], []
    for a in range(0, len(sq), chunk):
        part = np.ascontiguousarray(sq[a:a + chunk])
        cap = len(part) * len(tgt)
        out_r = np.empty(cap, dtype=np.int64)
        out_c = np.empty(cap, dtype=np.int64)
        out_v = np.empty(cap)
        n = _region_bound_kernel(part, tgt, own, boxes, float(robot_radius),
                                 float(dm.cell_size), float(uv.power_w) / (4.0 * math.pi),
                                 float(uv.min_distance_m), float(uv.range_m), out_r, out_c,
                                 out_v)
        rows.append(out_r[:n])
        cols.append(out_c[:n] + a)
        vals.append(out_v[:n])
    return csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(len(tgt), len(sq)))

