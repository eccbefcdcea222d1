"""Line-of-sight kernels of the cuckoo search (numba): the per-query :class:`Scene`, the
segment tests, the caches and the complete-graph node coordinates.

Line of sight on demand (no all-pairs matrix)
---------------------------------------------
A segment is tested against the obstacle boxes near it only: the boxes are bucketed into
square tiles of ``_TILE`` cells (a box goes into every tile its bounding box, grown by
clearance + ``CULL_EPS``, touches) and a segment visits the tiles of every tile column it
crosses over the y-range it spans there (conservative), testing each box once with
:func:`disinfect_env.geometry.seg_box_distance_nb` and the same bounding-box cull as
:func:`~disinfect_env.geometry.seg_free_nb`. A box within the clearance of the segment is
within it at some point of the segment, which lies in a visited tile that holds the box, so
the answer equals ``seg_free_nb`` on all boxes (a new primitive of this module; the geometry
module is not changed). Results are kept in a bounded open-addressing hash table per query
(keys = centre pairs, ``fitness._CACHE_MAX`` slots, insertion stops at half load) and in two lazy
arrays for start -> centre and centre -> goal. Centres in different 4-connected components
never see each other (see agents/planners/grid_optimal.py), so such pairs are not tested.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from disinfect_env.geometry import CULL_EPS, seg_box_distance_nb, seg_free_nb

_BRUTE_MAX = 96  # with at most this many boxes a segment is tested against all of them


# =========================================================================== kernel inputs
class Scene(NamedTuple):
    """Everything the numba kernels of one query read (and the lazy caches they fill).

    Node numbering. *Global*: a free cell centre is numbered by its rank in
    ``grid.free_cells()`` (row-major), ``0 .. K-1``; in the Python helpers ``-1`` is the
    start S and ``-2`` the goal T. *Local*, inside one nest of D waypoint slots: ``0`` = S,
    ``1 .. D`` = slots (slot s is local node s + 1, holding global centre ``idx[s]``),
    ``D + 1`` = T.
    """

    cx: np.ndarray  # (K,) float64 centre x
    cy: np.ndarray  # (K,) float64 centre y
    row: np.ndarray  # (K,) int64 cell row of each centre
    col: np.ndarray  # (K,) int64 cell column
    cell_index: np.ndarray  # (H, W) int64 global index of each free cell, -1 for obstacles
    occ: np.ndarray  # (H, W) int8 occupancy (1 = obstacle)
    safe: np.ndarray  # (H, W) float64 lower bound on the clearance near each cell (_safe_field)
    comp: np.ndarray  # (K,) int64 4-connected component label
    scomp: int  # the start's component label
    boxes: np.ndarray  # (B, 4) obstacle boxes [x0, y0, x1, y1] (border walls included)
    clearance: float
    tile: float  # tile side of the box index (world units)
    ntx: int  # tiles per row
    nty: int  # tiles per column
    tile_ptr: np.ndarray  # (ntx * nty + 1,) int64 CSR offsets, tile t = ty * ntx + tx
    tile_box: np.ndarray  # (M,) int64 box ids per tile
    stamp: np.ndarray  # (B,) int64 scratch: last segment test that visited each box
    counter: np.ndarray  # (3,) int64: [segment test id, hash entries, segment tests run]
    known: np.ndarray  # (K, ceil(K/64)) uint64 bit a,b: pair tested (K <= _DENSE_MAX; else 1x1)
    free: np.ndarray  # (K, ceil(K/64)) uint64 bit a,b: pair free (both a,b and b,a are set)
    keys: np.ndarray  # (cap,) int64 hash keys a * K + b (a <= b), -1 = empty (K > _DENSE_MAX)
    vals: np.ndarray  # (cap,) int8 line of sight of each key
    win: int  # window half-width in cells of the window planes (0: none; see _win_bit)
    wknown: np.ndarray  # (K, words) uint64 window bits of centre min(a, b): pair tested
    wfree: np.ndarray  # (K, words) uint64 window bits: pair free
    los_s: np.ndarray  # (K,) int8 segment S -> centre: -1 unknown, 0 blocked, 1 free
    los_t: np.ndarray  # (K,) int8 segment centre -> T
    st: bool  # segment S -> T free
    sx: float
    sy: float
    tx: float
    ty: float



@njit(cache=True, inline="always")
def _dist(ax, ay, bx, by):  # pragma: no cover - numba
    dx = bx - ax
    dy = by - ay
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def _tile_of(v, tile, n):  # pragma: no cover - numba
    t = int(math.floor(v / tile))
    return 0 if t < 0 else (n - 1 if t > n - 1 else t)


@njit(cache=True)
def _seg_free(ax, ay, bx, by, sc):  # pragma: no cover - numba
    """seg_free_nb(a, b, boxes, clearance), over the boxes of the tiles the segment crosses
    when there are more than _BRUTE_MAX boxes (see _seg_free_k)."""
    return _seg_free_k(ax, ay, bx, by, sc.boxes, sc.clearance, sc.occ, sc.tile, sc.ntx,
                       sc.nty, sc.tile_ptr, sc.tile_box, sc.stamp, sc.counter)


@njit(cache=True)
def _quick_blocked(ax, ay, bx, by, occ):  # pragma: no cover - numba
    """True if a sample point of segment a-b (every half cell, from a) lies strictly inside
    an obstacle cell by a margin far above rounding: the segment then has distance 0 to an
    obstacle, so the exact test would say blocked too. False means "not decided"."""
    dx = bx - ax
    dy = by - ay
    steps = int(math.ceil(2.0 * math.sqrt(dx * dx + dy * dy)))
    if steps < 2:
        return False
    h, w = occ.shape
    sx = dx / steps
    sy = dy / steps
    for q in range(1, steps):
        x = ax + q * sx
        y = ay + q * sy
        c = int(math.floor(x))
        r = int(math.floor(y))
        if 0 <= r < h and 0 <= c < w and occ[r, c] == 1:
            fx = x - c
            fy = y - r
            if 1e-6 < fx < 1.0 - 1e-6 and 1e-6 < fy < 1.0 - 1e-6:
                return True
    return False


@njit(cache=True)
def _quick_free(ax, ay, bx, by, occ, clearance):  # pragma: no cover - numba
    """True if every cell that meets the segment's neighbourhood of radius clearance + 2e-6
    (a superset per cell column: the segment's y-range over the column widened by that
    radius on every side) is a free cell of the map: every obstacle square is then farther
    than the clearance from the segment (by more than rounding), and the map's border walls
    too, so seg_free_nb says free. False means "not decided"."""
    r = clearance + 2e-6
    h, w = occ.shape
    lox = min(ax, bx)
    hix = max(ax, bx)
    c0 = int(math.floor(lox - r))
    c1 = int(math.floor(hix + r))
    if c0 < 0 or c1 >= w:
        return False
    dx = bx - ax
    dy = by - ay
    for i in range(c0, c1 + 1):
        if dx == 0.0:
            ya = min(ay, by)
            yb = max(ay, by)
        else:
            xa = max(lox, i - r)
            xb = min(hix, i + 1.0 + r)
            ya = ay + (xa - ax) / dx * dy
            yb = ay + (xb - ax) / dx * dy
            if ya > yb:
                ya, yb = yb, ya
        r0 = int(math.floor(ya - r))
        r1 = int(math.floor(yb + r))
        if r0 < 0 or r1 >= h:
            return False
        for j in range(r0, r1 + 1):
            if occ[j, i] != 0:
                return False
    return True


SAFE_STEP = 0.5  # sample spacing of _quick_free_safe along a segment, cells


def obstacle_edt(occ: np.ndarray) -> np.ndarray:
    """(H, W): distance from each cell's centre to the nearest obstacle cell's centre, the
    cells outside the map counting as obstacles."""
    from scipy import ndimage

    return ndimage.distance_transform_edt(np.pad(occ == 0, 1, constant_values=False))[1:-1, 1:-1]


def safe_field(occ: np.ndarray, edt: np.ndarray | None = None) -> np.ndarray:
    """(H, W): for every cell c, a number below the distance from any point within
    SAFE_STEP / 2 of a point of c to every obstacle square (the border counts as obstacle):
    EDT(c) - sqrt 2 - SAFE_STEP / 2, EDT(c) the distance from c's centre to the nearest
    obstacle cell's centre. (A point p of c is within sqrt 2 / 2 of c's centre, an obstacle
    square within sqrt 2 / 2 of its centre q, so |p - Q| >= |c - q| - sqrt 2.) ``edt``: the
    map's :func:`obstacle_edt`, if the caller has it."""
    d = obstacle_edt(occ) if edt is None else edt
    return np.ascontiguousarray(d - math.sqrt(2.0) - 0.5 * SAFE_STEP)


@njit(cache=True)
def _quick_free_safe(ax, ay, bx, by, safe, clearance):  # pragma: no cover - numba
    """True if the segment is farther than the clearance (+ 2e-6) from every obstacle by the
    distance field (:func:`safe_field`): samples every SAFE_STEP cells, ends included, each
    in a cell whose bound beats the clearance, so every point of the segment (within
    SAFE_STEP / 2 of a sample) does; the exact test would say free too. False means "not
    decided". O(length) cells."""
    r = clearance + 2e-6
    h, w = safe.shape
    dx = bx - ax
    dy = by - ay
    steps = int(math.ceil(math.sqrt(dx * dx + dy * dy) / SAFE_STEP))
    if steps < 1:
        steps = 1
    sx = dx / steps
    sy = dy / steps
    for q in range(steps + 1):
        c = int(math.floor(ax + q * sx))
        rr = int(math.floor(ay + q * sy))
        if c < 0 or c >= w or rr < 0 or rr >= h or not safe[rr, c] > r:
            return False
    return True


BAND_MAX = 2.0  # up to this clearance (cells) _quick_free2 also tries the band scan


@njit(cache=True)
def _quick_free2(ax, ay, bx, by, safe, occ, clearance):  # pragma: no cover - numba
    """The two "free" shortcuts: the distance field's (O(length), :func:`_quick_free_safe`),
    then, at a clearance of at most BAND_MAX cells, the band scan (:func:`_quick_free`: it
    decides segments closer to the walls, at O(length x clearance))."""
    if _quick_free_safe(ax, ay, bx, by, safe, clearance):
        return True
    return clearance <= BAND_MAX and _quick_free(ax, ay, bx, by, occ, clearance)


@njit(cache=True)
def _seg_free_k(ax, ay, bx, by, boxes, cl, occ, tile, ntx, nty, tile_ptr, tile_box, stamp,
                counter):  # pragma: no cover - numba
    """seg_free_nb(a, b, boxes, clearance), over the boxes of the tiles the segment crosses
    when there are more than _BRUTE_MAX boxes."""
    m = cl + CULL_EPS
    lox = min(ax, bx)
    hix = max(ax, bx)
    loy = min(ay, by)
    hiy = max(ay, by)
    counter[2] += 1
    if _quick_blocked(ax, ay, bx, by, occ):
        return False
    dx = bx - ax
    if boxes.shape[0] <= _BRUTE_MAX:
        return seg_free_nb(ax, ay, bx, by, boxes, cl)
    counter[0] += 1
    mark = counter[0]
    i0 = _tile_of(lox, tile, ntx)
    i1 = _tile_of(hix, tile, ntx)
    for i in range(i0, i1 + 1):
        if dx == 0.0:
            ya = loy
            yb = hiy
        else:
            xa = max(lox, i * tile)
            xb = min(hix, (i + 1) * tile)
            ya = ay + (xa - ax) / dx * (by - ay)
            yb = ay + (xb - ax) / dx * (by - ay)
            if ya > yb:
                ya, yb = yb, ya
            ya = max(ya, loy) - 1e-7
            yb = min(yb, hiy) + 1e-7
        j0 = _tile_of(ya, tile, nty)
        j1 = _tile_of(yb, tile, nty)
        for j in range(j0, j1 + 1):
            t = j * ntx + i
            for p in range(tile_ptr[t], tile_ptr[t + 1]):
                k = tile_box[p]
                if stamp[k] == mark:
                    continue
                stamp[k] = mark
                x0 = boxes[k, 0]
                y0 = boxes[k, 1]
                x1 = boxes[k, 2]
                y1 = boxes[k, 3]
                if x0 - hix > m or lox - x1 > m or y0 - hiy > m or loy - y1 > m:
                    continue
                if seg_box_distance_nb(ax, ay, bx, by, x0, y0, x1, y1) <= cl:
                    return False
    return True


# The cache helpers take the arrays they read, not the Scene: they are small plain njit
# functions that LLVM inlines. (numba's own inline="always" on a function taking the Scene
# costs a reference count update per array field per call, far more than the lookup.)
@njit(cache=True)
def _hash_slot(key, keys):  # pragma: no cover - numba
    """Slot of ``key`` in the open-addressing table, or of the empty slot where it goes."""
    mask = keys.shape[0] - 1
    # Fibonacci hashing: the high bits of key * 2^64 / phi (the low bits of a product depend
    # on the low bits of the key only, which clusters the keys a * K + b)
    x = np.uint64(key) * np.uint64(0x9E3779B97F4A7C15)
    h = np.int64(x >> np.uint64(40)) & mask
    while keys[h] != key and keys[h] != -1:
        h = (h + 1) & mask
    return h


@njit(cache=True)
def _hash_get(key, keys, vals):  # pragma: no cover - numba
    h = _hash_slot(key, keys)
    return -1 if keys[h] == -1 else vals[h]


@njit(cache=True)
def _win_bit(a, b, row, col, win):  # pragma: no cover - numba
    """Bit of the centre pair a < b in the window planes of a, or -1 if b is more than
    ``win`` cells from a in a coordinate (win = 0: always -1). Centres are numbered row-major,
    so b is in the half window (dr > 0, or dr = 0 and dc > 0): bits 0 .. win - 1 for dr = 0,
    then rows of 2 win + 1."""
    dr = row[b] - row[a]
    dc = col[b] - col[a]
    if dr > win or dc > win or dc < -win:
        return -1
    if dr == 0:
        return dc - 1
    return win + (dr - 1) * (2 * win + 1) + dc + win


@njit(cache=True)
def _win_state(a, b, row, col, win, wknown, wfree):  # pragma: no cover - numba
    """Window-plane line of sight of centres a, b (any order): 1, 0, -1 not yet tested, -2
    outside the window."""
    if a > b:
        a, b = b, a
    q = _win_bit(a, b, row, col, win)
    if q < 0:
        return -2
    m = np.uint64(1) << np.uint64(q & 63)
    if wknown[a, q >> 6] & m == 0:
        return -1
    return 1 if wfree[a, q >> 6] & m else 0


@njit(cache=True)
def _bits_state(e, c, comp, bits, known, free):  # pragma: no cover - numba
    """Cached line of sight of centres e, c in the bit planes (row e): 0 across components,
    1 / 0 when tested, -1 not yet tested or no bit planes (``bits`` False)."""
    if comp[e] != comp[c]:
        return 0
    if not bits:
        return -1
    m = np.uint64(1) << np.uint64(c & 63)
    if known[e, c >> 6] & m == 0:
        return -1
    return 1 if free[e, c >> 6] & m else 0


@njit(cache=True)
def _pair_state(a, b, comp, known, free, keys, vals, row, col, win, wknown,
                wfree):  # pragma: no cover - numba
    """Cached line of sight of centres a, b: 1 free, 0 blocked, -1 not yet tested."""
    if comp[a] != comp[b]:
        return 0
    k = comp.shape[0]
    if known.shape[0] == k:
        w = b >> 6
        m = np.uint64(1) << np.uint64(b & 63)
        if known[a, w] & m == 0:
            return -1
        return 1 if free[a, w] & m else 0
    q = _win_state(a, b, row, col, win, wknown, wfree)
    if q > -2:
        return q
    return _hash_get(min(a, b) * k + max(a, b), keys, vals)


@njit(cache=True)
def _local_state(i, j, idx, st, los_s, los_t, comp, known, free, keys, vals, row, col, win,
                 wknown, wfree):  # pragma: no cover - numba
    """Cached line of sight between local nodes i and j of a nest (see _pair_state)."""
    n = idx.shape[0] + 2
    if i > j:
        i, j = j, i
    if i == 0:
        if j == n - 1:
            return 1 if st else 0
        return los_s[idx[j - 1]]
    if j == n - 1:
        return los_t[idx[i - 1]]
    return _pair_state(idx[i - 1], idx[j - 1], comp, known, free, keys, vals, row, col, win,
                       wknown, wfree)


@njit(cache=True)
def _los_pair(a, b, sc):  # pragma: no cover - numba
    """Line of sight between centres a and b (tested as segment min -> max), cached."""
    if a > b:
        a, b = b, a
    if sc.comp[a] != sc.comp[b]:
        return False
    k = sc.cx.shape[0]
    hashed = sc.known.shape[0] != k
    q = _win_bit(a, b, sc.row, sc.col, sc.win) if hashed else -1
    if q >= 0:
        m = np.uint64(1) << np.uint64(q & 63)
        if sc.wknown[a, q >> 6] & m:
            return sc.wfree[a, q >> 6] & m != 0
    elif hashed:
        if _quick_blocked(sc.cx[a], sc.cy[a], sc.cx[b], sc.cy[b], sc.occ):
            return False  # decided without the (large, cache-unfriendly) hash table
        v = _hash_get(a * k + b, sc.keys, sc.vals)
        if v >= 0:
            return v == 1
    else:
        v = _pair_state(a, b, sc.comp, sc.known, sc.free, sc.keys, sc.vals, sc.row, sc.col,
                        sc.win, sc.wknown, sc.wfree)
        if v >= 0:
            return v == 1
    if hashed and _quick_free2(sc.cx[a], sc.cy[a], sc.cx[b], sc.cy[b], sc.safe, sc.occ,
                               sc.clearance):
        sc.counter[2] += 1
        ok = True
    else:
        ok = _seg_free(sc.cx[a], sc.cy[a], sc.cx[b], sc.cy[b], sc)
    if not hashed:
        for x, y in ((a, b), (b, a)):
            w = y >> 6
            m = np.uint64(1) << np.uint64(y & 63)
            sc.known[x, w] |= m
            if ok:
                sc.free[x, w] |= m
    elif q >= 0:
        m = np.uint64(1) << np.uint64(q & 63)
        sc.wknown[a, q >> 6] |= m
        if ok:
            sc.wfree[a, q >> 6] |= m
    elif 2 * sc.counter[1] < sc.keys.shape[0]:
        h = _hash_slot(a * k + b, sc.keys)
        sc.keys[h] = a * k + b
        sc.vals[h] = 1 if ok else 0
        sc.counter[1] += 1
    return ok


@njit(cache=True)
def _win_test(a, b, q, cx, cy, safe, occ, cl, boxes, tile, ntx, nty, tile_ptr, tile_box,
              stamp, counter, wknown, wfree):  # pragma: no cover - numba
    """Test centres a < b (window bit q, not yet known) as _los_pair does and record the
    answer in the window planes. It takes the arrays, not the Scene: a function that passes
    the Scene on to another call is slow to enter even when it returns early (numba), and
    this one runs once per new segment in the radius-graph search."""
    if _quick_free2(cx[a], cy[a], cx[b], cy[b], safe, occ, cl):
        counter[2] += 1
        ok = True
    else:
        ok = _seg_free_k(cx[a], cy[a], cx[b], cy[b], boxes, cl, occ, tile, ntx, nty, tile_ptr,
                         tile_box, stamp, counter)
    m = np.uint64(1) << np.uint64(q & 63)
    wknown[a, q >> 6] |= m
    if ok:
        wfree[a, q >> 6] |= m
    return ok


@njit(cache=True)
def _los_start(c, sc):  # pragma: no cover - numba
    """Segment S -> centre c free (lazy)."""
    v = sc.los_s[c]
    if v < 0:
        v = 1 if _seg_free(sc.sx, sc.sy, sc.cx[c], sc.cy[c], sc) else 0
        sc.los_s[c] = v
    return v == 1


@njit(cache=True)
def _los_goal(c, sc):  # pragma: no cover - numba
    """Segment centre c -> T free (lazy)."""
    v = sc.los_t[c]
    if v < 0:
        v = 1 if _seg_free(sc.cx[c], sc.cy[c], sc.tx, sc.ty, sc) else 0
        sc.los_t[c] = v
    return v == 1


@njit(cache=True)
def _gnode_los(a, b, sc):  # pragma: no cover - numba
    """Line of sight between global nodes (-1 = S, -2 = T, else a centre)."""
    if a < b:
        a, b = b, a  # now a >= b: a centre or -1, b <= a
    if a == -1 and b == -2:
        return sc.st
    if b == -1:
        return _los_start(a, sc)
    if b == -2:
        return _los_goal(a, sc)
    return _los_pair(a, b, sc)


@njit(cache=True)
def _node_los(i, j, idx, sc):  # pragma: no cover - numba
    """Line of sight between local nodes i and j of a nest (S -> c and c -> T kept)."""
    n = idx.shape[0] + 2
    if i > j:
        i, j = j, i
    if i == 0:
        if j == n - 1:
            return sc.st
        return _los_start(idx[j - 1], sc)
    if j == n - 1:
        return _los_goal(idx[i - 1], sc)
    return _los_pair(idx[i - 1], idx[j - 1], sc)


@njit(cache=True)
def _node_coords(idx, sc, px, py):  # pragma: no cover - numba
    """Local coordinates of a nest's nodes: 0 = S, 1..D the waypoints, D + 1 = T."""
    n = idx.shape[0] + 2
    px[0] = sc.sx
    py[0] = sc.sy
    px[n - 1] = sc.tx
    py[n - 1] = sc.ty
    for i in range(1, n - 1):
        px[i] = sc.cx[idx[i - 1]]
        py[i] = sc.cy[idx[i - 1]]


@njit(cache=True)
def _coords(idx, sc, px, py, hx):  # pragma: no cover - numba
    """Local coordinates of a nest's nodes and their Euclidean distance to T."""
    _node_coords(idx, sc, px, py)
    for i in range(idx.shape[0] + 2):
        hx[i] = _dist(px[i], py[i], sc.tx, sc.ty)

