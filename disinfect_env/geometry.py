"""Segment / box geometry shared by planners, metrics and the env (docs/design.md "Geometry rule").

A straight segment is collision-free iff its distance to every closed obstacle square is
greater than ``clearance`` (touching an edge or a corner is a collision at clearance 0).
Obstacles are axis-aligned boxes ``[xmin, ymin, xmax, ymax]`` (``GridMap.boxes`` merges the
obstacle cells and adds the map border).

Distance from a segment to a box: 0 if they intersect (closed slab test, Liang & Barsky
1984); otherwise the minimum of the endpoint-to-box distances and the corner-to-segment
distances, which is exact for two disjoint convex polygons in the plane. Corner-to-segment
distances use the cross product, so a segment through an integer corner from half-integer
cell centres gives exactly 0 in floating point.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_CHUNK = 1 << 21  # segment-box pairs per vectorised block (bounded memory)
#: boxes farther than clearance + CULL_EPS from a segment's bounding box are skipped by the
#: compiled kernels (a safe margin: a skipped box is provably farther than the clearance)
CULL_EPS = 1e-9


def points_distance(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Distance from each point (P, 2) to the nearest box (B, 4); 0 inside or on a box."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    bx = np.asarray(boxes, dtype=float).reshape(-1, 4)
    if len(bx) == 0:
        return np.full(len(pts), np.inf)
    out = np.empty(len(pts))
    step = max(1, _CHUNK // max(len(bx), 1))
    for i in range(0, len(pts), step):
        p = pts[i:i + step, None, :]
        dx = np.maximum(np.maximum(bx[None, :, 0] - p[..., 0], p[..., 0] - bx[None, :, 2]), 0.0)
        dy = np.maximum(np.maximum(bx[None, :, 1] - p[..., 1], p[..., 1] - bx[None, :, 3]), 0.0)
        out[i:i + step] = np.hypot(dx, dy).min(axis=1)
    return out


def _pair_distances(p0: np.ndarray, p1: np.ndarray, bx: np.ndarray) -> np.ndarray:
    """(S, B) distances between segments p0->p1 (S, 2) and boxes (B, 4)."""
    a = p0[:, None, :]
    d = (p1 - p0)[:, None, :]
    lo = bx[None, :, :2]
    hi = bx[None, :, 2:]
    # closed slab intersection test
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - a) / d
        t2 = (hi - a) / d
    tlo = np.minimum(t1, t2)
    thi = np.maximum(t1, t2)
    flat = d == 0.0
    inside = (a >= lo) & (a <= hi)
    tlo = np.where(flat, np.where(inside, -np.inf, np.inf), tlo)
    thi = np.where(flat, np.where(inside, np.inf, -np.inf), thi)
    t_in = np.maximum(np.maximum(tlo[..., 0], tlo[..., 1]), 0.0)
    t_out = np.minimum(np.minimum(thi[..., 0], thi[..., 1]), 1.0)
    hit = t_in <= t_out

    def pt_box(p: np.ndarray) -> np.ndarray:
        dx = np.maximum(np.maximum(lo[..., 0] - p[..., 0], p[..., 0] - hi[..., 0]), 0.0)
        dy = np.maximum(np.maximum(lo[..., 1] - p[..., 1], p[..., 1] - hi[..., 1]), 0.0)
        return np.hypot(dx, dy)

    dist = np.minimum(pt_box(a), pt_box(p1[:, None, :]))
    dd = (d * d).sum(-1)
    length = np.sqrt(dd)
    nz = dd > 0
    for cx, cy in ((0, 1), (2, 1), (0, 3), (2, 3)):
        qx = bx[None, :, cx] - a[..., 0]
        qy = bx[None, :, cy] - a[..., 1]
        dot = qx * d[..., 0] + qy * d[..., 1]
        cross = np.abs(d[..., 0] * qy - d[..., 1] * qx)
        interior = nz & (dot > 0) & (dot < dd)
        with np.errstate(divide="ignore", invalid="ignore"):
            dc = np.where(interior, cross / length, np.inf)
        dist = np.minimum(dist, dc)
    return np.where(hit, 0.0, dist)


def segment_distances(p0: np.ndarray, p1: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Distance of each segment p0[i] -> p1[i] to the nearest box; shape (S,)."""
    a = np.asarray(p0, dtype=float).reshape(-1, 2)
    b = np.asarray(p1, dtype=float).reshape(-1, 2)
    if a.shape != b.shape:
        raise ValueError(f"p0 and p1 differ in shape: {a.shape} vs {b.shape}")
    bx = np.asarray(boxes, dtype=float).reshape(-1, 4)
    if len(bx) == 0:
        return np.full(len(a), np.inf)
    out = np.empty(len(a))
    step = max(1, _CHUNK // len(bx))
    for i in range(0, len(a), step):
        out[i:i + step] = _pair_distances(a[i:i + step], b[i:i + step], bx).min(axis=1)
    return out


def segments_free(
    p0: np.ndarray, p1: np.ndarray, boxes: np.ndarray, clearance: float = 0.0
) -> np.ndarray:
    """Boolean (S,): True where segment i is farther than ``clearance`` from every box."""
    return segment_distances(p0, p1, boxes) > clearance


def polyline_distance(points: np.ndarray, boxes: np.ndarray) -> float:
    """Minimum distance from a polyline (N, 2) to the boxes (a single point: point distance)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        raise ValueError("empty polyline")
    if len(pts) == 1:
        return float(points_distance(pts, boxes)[0])
    return float(segment_distances(pts[:-1], pts[1:], boxes).min())


def polyline_free(points: np.ndarray, boxes: np.ndarray, clearance: float = 0.0) -> bool:
    """True iff every segment of the polyline is collision-free under the geometry rule."""
    return polyline_distance(points, boxes) > clearance


def path_is_valid(
    points: np.ndarray,
    boxes: np.ndarray,
    start: tuple[float, float],
    goal: tuple[float, float],
    clearance: float = 0.0,
) -> bool:
    """docs/design.md "Geometry rule": valid iff it starts at ``start``, ends at ``goal`` and
    every segment is free."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) < 2:
        return False
    if not (np.allclose(pts[0], start, atol=1e-9) and np.allclose(pts[-1], goal, atol=1e-9)):
        return False
    return polyline_free(pts, boxes, clearance)


def line_of_sight(
    boxes: np.ndarray, a: tuple[float, float], b: tuple[float, float], clearance: float = 0.0
) -> bool:
    """True iff the segment a -> b is collision-free (boxes far from its bounding box skipped)."""
    bx = np.asarray(boxes, dtype=float).reshape(-1, 4)
    x0, x1 = sorted((a[0], b[0]))
    y0, y1 = sorted((a[1], b[1]))
    m = clearance
    near = (bx[:, 0] <= x1 + m) & (bx[:, 2] >= x0 - m) & (bx[:, 1] <= y1 + m) & (bx[:, 3] >= y0 - m)
    if not near.any():
        return True
    return bool(segments_free(np.array([a]), np.array([b]), bx[near], clearance)[0])


# ----------------------------------------------------------------------------- compiled kernels
# The same rule, one segment at a time, for hot loops (planners, the env step). The float
# operations mirror _pair_distances one for one, so the results are bit-identical to
# segment_distances (tests/test_geometry.py checks it).

@njit(cache=True)
def _slab_nb(lo, hi, a, d):  # pragma: no cover - jitted
    """(t_lo, t_hi) with a + t d in [lo, hi] along one axis; a segment parallel to the axis
    is inside for every t or for none ((inf, -inf)). _pair_distances' slab, op for op."""
    if d == 0.0:
        if a >= lo and a <= hi:
            return -np.inf, np.inf
        return np.inf, -np.inf
    t1 = (lo - a) / d
    t2 = (hi - a) / d
    return min(t1, t2), max(t1, t2)


@njit(cache=True)
def _point_box_distance_nb(px, py, x0, y0, x1, y1):  # pragma: no cover - jitted
    """Distance from point p to the closed box [x0, x1] x [y0, y1] (0 inside)."""
    ex = max(max(x0 - px, px - x1), 0.0)
    ey = max(max(y0 - py, py - y1), 0.0)
    return math.hypot(ex, ey)


@njit(cache=True)
def seg_box_distance_nb(ax, ay, bx, by, x0, y0, x1, y1):  # pragma: no cover - jitted
    """Distance from segment a->b to the closed box [x0, x1] x [y0, y1].

    Mirrors _pair_distances operation by operation (slab test, then endpoint-to-box
    and corner-to-segment distances) so the float results are identical.
    """
    dx = bx - ax
    dy = by - ay
    tlox, thix = _slab_nb(x0, x1, ax, dx)
    tloy, thiy = _slab_nb(y0, y1, ay, dy)
    t_in = max(max(tlox, tloy), 0.0)
    t_out = min(min(thix, thiy), 1.0)
    if t_in <= t_out:
        return 0.0
    dist = min(_point_box_distance_nb(ax, ay, x0, y0, x1, y1),
               _point_box_distance_nb(bx, by, x0, y0, x1, y1))
    dd = dx * dx + dy * dy
    if dd > 0.0:
        length = math.sqrt(dd)
        for k in range(4):
            cx = x0 if (k == 0 or k == 2) else x1
            cy = y0 if k < 2 else y1
            qx = cx - ax
            qy = cy - ay
            dot = qx * dx + qy * dy
            if dot > 0.0 and dot < dd:
                cross = abs(dx * qy - dy * qx)
                dc = cross / length
                if dc < dist:
                    dist = dc
    return dist


@njit(cache=True)
def seg_free_nb(ax, ay, bx, by, boxes, clearance):  # pragma: no cover - jitted
    """True iff segment a->b is farther than ``clearance`` from every box (with culling)."""
    for i in range(boxes.shape[0]):
        if seg_box_within_nb(ax, ay, bx, by, boxes, i, clearance):
            return False
    return True


@njit(cache=True)
def seg_box_within_nb(ax, ay, bx, by, boxes, k, clearance):  # pragma: no cover - jitted
    """True iff box k of ``boxes`` is within ``clearance`` of segment a->b: a box beyond
    ``clearance + CULL_EPS`` of the segment's bounding box is skipped without the distance."""
    x0 = boxes[k, 0]
    y0 = boxes[k, 1]
    x1 = boxes[k, 2]
    y1 = boxes[k, 3]
    m = clearance + CULL_EPS
    if (x0 - max(ax, bx) > m or min(ax, bx) - x1 > m or y0 - max(ay, by) > m
            or min(ay, by) - y1 > m):
        return False
    return seg_box_distance_nb(ax, ay, bx, by, x0, y0, x1, y1) <= clearance


@njit(cache=True)
def segment_distances_nb(p0, p1, boxes):  # pragma: no cover - jitted
    """(S,) distance of each segment to the nearest box, no culling (for tests)."""
    out = np.empty(p0.shape[0])
    for s in range(p0.shape[0]):
        d = np.inf
        for i in range(boxes.shape[0]):
            v = seg_box_distance_nb(p0[s, 0], p0[s, 1], p1[s, 0], p1[s, 1],
                              boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3])
            if v < d:
                d = v
        out[s] = d
    return out


@njit(cache=True)
def segments_free_nb(p0, p1, boxes, clearance):  # pragma: no cover - jitted
    out = np.empty(p0.shape[0], dtype=np.bool_)
    for s in range(p0.shape[0]):
        out[s] = seg_free_nb(p0[s, 0], p0[s, 1], p1[s, 0], p1[s, 1], boxes, clearance)
    return out


@njit(cache=True)
def seg_boxes_distance_nb(ax, ay, bx, by, boxes):  # pragma: no cover - jitted
    """Distance from segment a->b to the nearest box (no culling)."""
    d = np.inf
    for i in range(boxes.shape[0]):
        v = seg_box_distance_nb(ax, ay, bx, by, boxes[i, 0], boxes[i, 1], boxes[i, 2],
                                boxes[i, 3])
        if v < d:
            d = v
    return d


# ----------------------------------------------------------------------------- spatial index
#: extra outward slack of the bucket index (world units): it only ever adds candidate boxes
_INDEX_SLACK = 1e-6


class BoxIndex:
    """A uniform bucket grid over boxes, for culled segment and ray queries on large maps.

    Bucket (i, j) covers x in [ox + i s, ox + (i + 1) s], y in [oy + j s, oy + (j + 1) s]
    (s = ``size``); it lists every box whose extent grown by ``margin`` (plus a 1e-6 slack)
    meets it. A query visits every bucket that a closed segment touches (over-approximated
    column by column, the same slack) and tests only the boxes listed there, with the very
    kernels used without the index. Every box within ``margin`` of a segment is visited (a
    point of the segment lies in its grown extent, and in a visited bucket), so for
    clearance <= margin - CULL_EPS the indexed answers equal the unindexed ones bit for bit
    (the skipped boxes are those the unindexed kernels find farther than the clearance; the
    tests check it on random segments).

    ``arrays`` = (boxes, ptr, items, params) is what the compiled kernels take; ``params`` =
    [ox, oy, size, nx, ny, margin].
    """

    def __init__(self, boxes: np.ndarray, margin: float = 0.0, size: float = 4.0) -> None:
        bx = np.ascontiguousarray(np.asarray(boxes, dtype=np.float64).reshape(-1, 4))
        if not (math.isfinite(margin) and margin >= 0):
            raise ValueError(f"margin must be finite and >= 0, got {margin!r}")
        if not (math.isfinite(size) and size > 0):
            raise ValueError(f"size must be finite and > 0, got {size!r}")
        g = float(margin) + _INDEX_SLACK
        if len(bx):
            ox = float(bx[:, 0].min()) - g - 1.0
            oy = float(bx[:, 1].min()) - g - 1.0
            nx = int(math.ceil((float(bx[:, 2].max()) + g + 1.0 - ox) / size))
            ny = int(math.ceil((float(bx[:, 3].max()) + g + 1.0 - oy) / size))
        else:
            ox = oy = 0.0
            nx = ny = 1
        i0 = np.clip(np.floor((bx[:, 0] - g - ox) / size).astype(np.int64), 0, nx - 1)
        i1 = np.clip(np.floor((bx[:, 2] + g - ox) / size).astype(np.int64), 0, nx - 1)
        j0 = np.clip(np.floor((bx[:, 1] - g - oy) / size).astype(np.int64), 0, ny - 1)
        j1 = np.clip(np.floor((bx[:, 3] + g - oy) / size).astype(np.int64), 0, ny - 1)
        counts = (i1 - i0 + 1) * (j1 - j0 + 1)
        owner = np.repeat(np.arange(len(bx)), counts)
        # bucket ids of each box's rectangle of buckets, box by box
        start = np.repeat(np.cumsum(counts) - counts, counts)
        k = np.arange(int(counts.sum())) - start
        w = np.repeat(i1 - i0 + 1, counts)
        bi = np.repeat(i0, counts) + k % w
        bj = np.repeat(j0, counts) + k // w
        bucket = bj * nx + bi
        order = np.argsort(bucket, kind="stable")  # box order kept within a bucket
        self.items = np.ascontiguousarray(owner[order], dtype=np.int64)
        self.ptr = np.zeros(nx * ny + 1, dtype=np.int64)
        np.cumsum(np.bincount(bucket, minlength=nx * ny), out=self.ptr[1:])
        self.boxes = bx
        self.margin = float(margin)
        self.params = np.array([ox, oy, float(size), nx, ny, float(margin)], dtype=np.float64)
        for a in (self.items, self.ptr, self.params):
            a.setflags(write=False)

    @property
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return (self.boxes, self.ptr, self.items, self.params)

    def segment_free(self, a, b, clearance: float = 0.0) -> bool:
        """Indexed twin of :func:`seg_free_nb` (clearance <= margin)."""
        if clearance > self.margin:
            raise ValueError(f"clearance {clearance} exceeds the index margin {self.margin}")
        return bool(seg_free_idx_nb(float(a[0]), float(a[1]), float(b[0]), float(b[1]),
                                    self.boxes, self.ptr, self.items, self.params,
                                    float(clearance)))


@njit(cache=True)
def seg_free_idx_nb(ax, ay, bx, by, boxes, ptr, items, params, clearance):
    # pragma: no cover - jitted
    """True iff segment a->b is farther than ``clearance`` from every box (BoxIndex arrays).

    Same decisions as :func:`seg_free_nb` for clearance <= the index margin (see BoxIndex).
    """
    return seg_blocker_idx_nb(ax, ay, bx, by, boxes, ptr, items, params, clearance) < 0


@njit(cache=True)
def _bucket_columns(ax, bx, params):  # pragma: no cover - jitted
    """First and last BoxIndex column (params as in BoxIndex) that segment a->b can touch."""
    ox = params[0]
    s = params[2]
    nx = int(params[3])
    eps = _INDEX_SLACK
    i0 = max(int(math.floor((min(ax, bx) - eps - ox) / s)), 0)
    i1 = min(int(math.floor((max(ax, bx) + eps - ox) / s)), nx - 1)
    return i0, i1


@njit(cache=True)
def _bucket_rows(ax, ay, bx, by, i, params):  # pragma: no cover - jitted
    """First and last BoxIndex row that segment a->b can touch within column i (the y range
    of the segment over the column's x range, widened by the index slack)."""
    ox = params[0]
    oy = params[1]
    s = params[2]
    ny = int(params[4])
    eps = _INDEX_SLACK
    lox = min(ax, bx)
    hix = max(ax, bx)
    loy = min(ay, by)
    hiy = max(ay, by)
    dx = bx - ax
    dy = by - ay
    xa = max(lox, ox + i * s)
    xb = min(hix, ox + (i + 1) * s)
    if dx != 0.0:
        ya = ay + (xa - ax) * (dy / dx)
        yb = ay + (xb - ax) * (dy / dx)
        y0 = max(min(ya, yb) - eps, loy - eps)
        y1 = min(max(ya, yb) + eps, hiy + eps)
    else:
        y0 = loy - eps
        y1 = hiy + eps
    j0 = max(int(math.floor((y0 - oy) / s)), 0)
    j1 = min(int(math.floor((y1 - oy) / s)), ny - 1)
    return j0, j1


@njit(cache=True)
def seg_blocker_idx_nb(ax, ay, bx, by, boxes, ptr, items, params, clearance):
    # pragma: no cover - jitted
    """Index of a box within ``clearance`` of segment a->b, or -1 if it is free (the same
    verdict as :func:`seg_free_idx_nb`)."""
    nx = int(params[3])
    i0, i1 = _bucket_columns(ax, bx, params)
    for i in range(i0, i1 + 1):
        j0, j1 = _bucket_rows(ax, ay, bx, by, i, params)
        for j in range(j0, j1 + 1):
            q = j * nx + i
            for p in range(ptr[q], ptr[q + 1]):
                if seg_box_within_nb(ax, ay, bx, by, boxes, items[p], clearance):
                    return items[p]
    return -1


@njit(cache=True)
def segments_free_idx_nb(p0, p1, boxes, ptr, items, params, clearance):
    # pragma: no cover - jitted
    out = np.empty(p0.shape[0], dtype=np.bool_)
    for k in range(p0.shape[0]):
        out[k] = seg_free_idx_nb(p0[k, 0], p0[k, 1], p1[k, 0], p1[k, 1], boxes, ptr, items,
                                 params, clearance)
    return out


@njit(cache=True)
def seg_boxes_nearest_idx_nb(ax, ay, bx, by, boxes, ptr, items, params, r0):
    # pragma: no cover - jitted
    """Distance from segment a->b to the nearest box, exact at any distance (the value of
    :func:`seg_boxes_distance_nb` over every box, bit for bit), from a BoxIndex with margin
    0 (``arrays``), looking near the segment first.

    For r = r0, 2 r0, 4 r0, ...: the boxes listed in the buckets that meet the segment's
    bounding box grown by r. A box within r of the segment has a point there, and is listed
    in that point's bucket, so once the nearest box found is within r, no box left out is
    nearer; when the buckets cover the whole index every box has been tested. The same
    per-box arithmetic as the full scan, and a minimum does not depend on the order. A
    guess r0 >= the true distance answers in one round (the caller's: the last step's
    distance plus the distance moved since)."""
    ox = params[0]
    oy = params[1]
    s = params[2]
    nx = int(params[3])
    ny = int(params[4])
    xlo = min(ax, bx)
    xhi = max(ax, bx)
    ylo = min(ay, by)
    yhi = max(ay, by)
    # (r beyond the index's extent covers it all: capped so the bucket numbers stay ints)
    r = min(max(r0, 1e-3 * s), (nx + ny + 2) * s + abs(xlo - ox) + abs(ylo - oy))
    while True:
        i0 = min(max(int(math.floor((xlo - r - _INDEX_SLACK - ox) / s)), 0), nx - 1)
        i1 = min(max(int(math.floor((xhi + r + _INDEX_SLACK - ox) / s)), 0), nx - 1)
        j0 = min(max(int(math.floor((ylo - r - _INDEX_SLACK - oy) / s)), 0), ny - 1)
        j1 = min(max(int(math.floor((yhi + r + _INDEX_SLACK - oy) / s)), 0), ny - 1)
        d = np.inf
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                q = j * nx + i
                for p in range(ptr[q], ptr[q + 1]):
                    b = items[p]
                    v = seg_box_distance_nb(ax, ay, bx, by, boxes[b, 0], boxes[b, 1],
                                            boxes[b, 2], boxes[b, 3])
                    if v < d:
                        d = v
        if d <= r or (i0 == 0 and j0 == 0 and i1 == nx - 1 and j1 == ny - 1):
            return d
        r *= 2.0
