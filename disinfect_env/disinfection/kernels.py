"""The numba kernels of the dose model (``fastmath=False``: IEEE arithmetic, bit-identical
across processes): the exact segment-box occlusion tests (per-cell candidate lists and the
column sweep), the builder of one cell's candidate lists with its shadow cull, and the
irradiance and dose-accumulation kernels, with their inputs by name (:class:`DoseParams`,
:class:`DoseGeometry`, :class:`CellLists`) and return codes (:class:`KernelStatus`).
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

import numpy as np
from numba import njit


class KernelStatus(IntEnum):
    """Return codes of :func:`_accumulate_kernel` (a value >= 0 is instead the index of the
    first position whose cell has no lists yet)."""

    DONE = -1
    NOT_FINITE = -2


class DoseParams(NamedTuple):
    """The scalar inputs of the dose kernels, by name (SI units unless said)."""

    cell_size: float  # metres per world unit
    coef: float  # P / (4 pi), W
    dmin_m: float  # floor of the lamp-target distance, m
    uv_target: float  # target dose, J/m^2
    spray_r_m: float  # spray reach, m
    spray_rate: float  # deposit per second
    spray_target: float  # target deposit
    uv_on: bool
    spray_on: bool
    spray_los: bool
    range_m: float  # UV cut-off distance, m (inf: none)


class DoseGeometry(NamedTuple):
    """The occupancy-dependent arrays of the kernels."""

    tgt: np.ndarray  # (T, 4) midpoint x, y, normal x, y
    own: np.ndarray  # (T, 3) own box, row, col
    boxes: np.ndarray  # (B, 4) GridMap.boxes
    occ: np.ndarray  # (H, W) int8 occupancy


class CellLists(NamedTuple):
    """Per-block occluder candidates (see :class:`_Geometry`): the lamp's block is ``block``
    x ``block`` cells, ``slot[(r // block) * ceil(W / block) + c // block]`` (-1: not built),
    ``act[act_rng[s, 0]:act_rng[s, 1]]`` the active targets of slot s and, for the active
    entry a, ``pool[aptr[a]:aptr[a + 1]]`` its candidate boxes."""

    slot: np.ndarray
    aptr: np.ndarray
    pool: np.ndarray
    act_rng: np.ndarray
    act: np.ndarray
    block: int


_SWEEP = 0  # slot of lamps outside the map and of cells without candidate lists
_SWEEP_EPS = 1e-6  # outward margin of the sweep's (superset) row ranges, world units
_SHADOW_EPS = 1e-6  # inward margin of the boxes that prove a target shadowed from a cell


@njit(cache=True, fastmath=False)
def _cell_slot(lx, ly, lists, width, height):
    """Slot of the lamp's block (closed squares: floor, the far map edge to the last cell);
    the sweep slot outside the map; -1 if the block has not been visited yet."""
    if lx >= 0.0 and lx <= width and ly >= 0.0 and ly <= height:
        b = lists.block
        c = min(int(math.floor(lx)), width - 1) // b
        r = min(int(math.floor(ly)), height - 1) // b
        return lists.slot[r * ((width + b - 1) // b) + c]
    return _SWEEP


@njit(cache=True, fastmath=False)
def _meets_box(mx, my, ux, uy, xlo, xhi, ylo, yhi, bx0, by0, bx1, by1):
    """Does the closed segment M -> M + u (bounding box [xlo, xhi] x [ylo, yhi]) meet the
    closed box [bx0, bx1] x [by0, by1]? Separating axes: x and y (bounding boxes), and the
    segment's normal (all four corners strictly on one side of its line)."""
    if bx0 > xhi or bx1 < xlo or by0 > yhi or by1 < ylo:
        return False
    wx0 = bx0 - mx
    wx1 = bx1 - mx
    wy0 = by0 - my
    wy1 = by1 - my
    s00 = ux * wy0 - uy * wx0
    s10 = ux * wy0 - uy * wx1
    s01 = ux * wy1 - uy * wx0
    s11 = ux * wy1 - uy * wx1
    if s00 > 0.0 and s10 > 0.0 and s01 > 0.0 and s11 > 0.0:
        return False
    if s00 < 0.0 and s10 < 0.0 and s01 < 0.0 and s11 < 0.0:
        return False
    return True


@njit(cache=True, fastmath=False)
def _blocked_lists(lx, ly, mx, my, ux, uy, c0, c1, pool, boxes):
    """True iff the closed segment [L, M] meets one of the boxes boxes[pool[c0:c1]]."""
    xlo = min(lx, mx)
    xhi = max(lx, mx)
    ylo = min(ly, my)
    yhi = max(ly, my)
    for j in range(c0, c1):
        b = pool[j]
        if _meets_box(mx, my, ux, uy, xlo, xhi, ylo, yhi,
                      boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]):
            return True
    return False


@njit(cache=True, fastmath=False)
def _blocked_sweep(lx, ly, mx, my, ux, uy, own_r, own_c, occ, boxes):
    """True iff the closed segment [L, M] meets an obstacle cell other than (own_r, own_c) or
    one of the four border walls (the last four boxes).

    Column by column, the rows the segment can touch are over-approximated (its y range over
    the column, widened by _SWEEP_EPS, clipped to its bounding box) and every obstacle cell
    there gets the exact box test; memory-free, cost proportional to the segment's length.
    """
    h = occ.shape[0]
    w = occ.shape[1]
    xlo = min(lx, mx)
    xhi = max(lx, mx)
    ylo = min(ly, my)
    yhi = max(ly, my)
    if xlo <= 0.0 or ylo <= 0.0 or xhi >= w or yhi >= h:
        for b in range(boxes.shape[0] - 4, boxes.shape[0]):
            if _meets_box(mx, my, ux, uy, xlo, xhi, ylo, yhi,
                          boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]):
                return True
    c0 = max(0, int(math.ceil(xlo)) - 1)
    c1 = min(w - 1, int(math.floor(xhi)))
    slope = uy / ux if ux != 0.0 else 0.0
    for c in range(c0, c1 + 1):
        if ux != 0.0:
            ya = my + (max(xlo, c) - mx) * slope
            yb = my + (min(xhi, c + 1.0) - mx) * slope
            y0 = max(min(ya, yb) - _SWEEP_EPS, ylo)
            y1 = min(max(ya, yb) + _SWEEP_EPS, yhi)
        else:
            y0 = ylo
            y1 = yhi
        r0 = max(0, int(math.ceil(y0)) - 1)
        r1 = min(h - 1, int(math.floor(y1)))
        for r in range(r0, r1 + 1):
            if occ[r, c] != 0 and not (r == own_r and c == own_c):
                if _meets_box(mx, my, ux, uy, xlo, xhi, ylo, yhi, c, r, c + 1.0, r + 1.0):
                    return True
    return False


@njit(cache=True, fastmath=False)
def _shadows_cell(mx, my, fx, fy, bx0, by0, bx1, by1):
    """True if the box shrunk by _SHADOW_EPS meets the closed segment from each corner
    (fx[i], fy[i]) of a cell F to M. The set of lamps L whose segment [L, M] meets a convex
    box is convex (if b1 lies on [L1, M] and b2 on [L2, M], a convex combination of b1 and
    b2 lies on [L, M] for every L on [L1, L2]), so then every segment from F to M passes
    through the box at depth at least _SHADOW_EPS: M is never lit from F, and the kernels'
    own (rounded) test would say blocked at every lamp position of F as well."""
    e = _SHADOW_EPS
    if bx1 - bx0 <= 2.0 * e or by1 - by0 <= 2.0 * e:
        return False
    for i in range(4):
        ux = fx[i] - mx
        uy = fy[i] - my
        if not _meets_box(mx, my, ux, uy, min(mx, fx[i]), max(mx, fx[i]), min(my, fy[i]),
                          max(my, fy[i]), bx0 + e, by0 + e, bx1 - e, by1 - e):
            return False
    return True


#: shadowing boxes :func:`_build_cell` tries first (the last ones found)
_N_RECENT = 4


@njit(cache=True, fastmath=False)
def _build_cell(x0, y0, x1, y1, geo, reach, bidx, out_ptr, out_idx, out_act, stamp, cull,
                row_ptr, tcol):
    """Occluder candidates of every target for lamps in the closed block of cells F = [x0, x1]
    x [y0, y1] (integer corners).

    Any segment from a point of F to M lies in hull(F + {M}). A box is kept unless it is the
    target's own box or a certificate shows it disjoint from that hull: it does not reach into
    the open half-plane in front of the target (there the segment lives, but for M, which the
    box does not contain), its bounding box misses the hull's, or a line through M and a corner
    of F has F on one closed side and the box strictly on the other. Targets whose face F lies
    wholly behind get no candidates (they are never lit from F), nor do targets farther than
    ``reach`` (world units) from F, nor targets that one candidate box shadows from all of F
    (:func:`_shadows_cell`: exact, so the doses are unchanged); the others are listed in
    ``out_act``, and entry a gets the candidates out_idx[out_ptr[a]:out_ptr[a + 1]]. The boxes
    are gathered from the bucket index ``bidx`` (every box is listed in every bucket it meets)
    column by column over the buckets the hull can meet (its y-range over each column's strip,
    padded), not over the hull's whole bounding box, so a far target costs buckets in
    proportion to its distance, not to its distance squared; ``stamp`` removes repeats. The
    box tests use small dyadic numbers only, so they are exact (the column bounds are
    rounded, but padded, and only choose buckets). Returns the numbers of candidates and of active
    targets written.

    With a finite ``reach`` only the targets of cell rows and columns that can lie within
    reach are visited, still in target order: targets are row-major by cell (``row_ptr[r]``
    is the first target of cell row r, ``tcol`` each target's cell column), a target's
    midpoint lies in its closed cell, and the rows and columns skipped (one cell of padding
    on every side) are farther than ``reach`` from F, so the reach test would skip them:
    the same lists, at a cost that follows the targets in reach, not the map's (an empty
    ``row_ptr`` visits every target: the tests compare the two).
    """
    tgt = geo.tgt
    own = geo.own
    boxes = geo.boxes
    ox = bidx[3][0]
    oy = bidx[3][1]
    bs = bidx[3][2]
    nbx = int(bidx[3][3])
    nby = int(bidx[3][4])
    bptr = bidx[1]
    bitems = bidx[2]
    n = 0
    n_act = 0
    out_ptr[0] = 0
    fx = (x0, x1, x0, x1)
    fy = (y0, y0, y1, y1)
    reach2 = reach * reach
    recent = np.full(_N_RECENT, -1, dtype=np.int64)
    n_recent = 0
    n_rows = row_ptr.shape[0] - 1
    # (a reach beyond any map, 1e30 say, takes every target: the windows' integers would
    # overflow, and the reach test keeps them all anyway)
    by_rows = reach < 1e12 and n_rows >= 0
    if by_rows:
        r_lo = max(int(math.floor(y0 - reach)) - 2, 0)
        r_hi = min(int(math.ceil(y1 + reach)) + 1, n_rows - 1)
    else:
        r_lo = 0
        r_hi = 0
    for row in range(r_lo, r_hi + 1):
        if by_rows:
            # cell row `row` spans [row, row + 1]: its targets are at least gy from F
            gy_lb = max(max(y0 - (row + 1.0), row - y1), 0.0) - 1.0
            if gy_lb > reach:
                continue
            gy_lb = max(gy_lb, 0.0)
            half = math.sqrt(max(reach2 - gy_lb * gy_lb, 0.0)) + 1.0  # x-reach in this row
            ta = row_ptr[row]
            tb = row_ptr[row + 1]
            if ta == tb:
                continue
            c_lo = int(math.floor(x0 - half)) - 1
            c_hi = int(math.ceil(x1 + half)) + 1
            row_t = tcol[ta:tb]
            tb = ta + np.searchsorted(row_t, c_hi, side="right")
            ta = ta + np.searchsorted(row_t, c_lo)
        else:
            ta = 0
            tb = tgt.shape[0]
        for t in range(ta, tb):
            mx = tgt[t, 0]
            my = tgt[t, 1]
            nx = tgt[t, 2]
            ny = tgt[t, 3]
            gx = max(max(x0 - mx, mx - x1), 0.0)
            gy = max(max(y0 - my, my - y1), 0.0)
            if gx * gx + gy * gy > reach2:
                continue
            front = False
            for i in range(4):
                if (fx[i] - mx) * nx + (fy[i] - my) * ny > 0.0:
                    front = True
            if not front:
                continue
            # the boxes that shadowed the last few shadowed targets (targets come row by row, so
            # one of them often shadows this one too): a few tests instead of a walk. A box that
            # shadows the target meets the hull and passes every filter below, so the walk would
            # find a shadow too: the verdict is the walk's
            hit = False
            if cull:
                for q in range(_N_RECENT):
                    b = recent[q]
                    if b >= 0 and b != own[t, 0] and _shadows_cell(
                            mx, my, fx, fy, boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]):
                        hit = True
                        break
            if hit:
                continue
            out_act[n_act] = t
            n_start = n
            shadowed = False
            level = mx * nx + my * ny
            hx0 = min(x0, mx)
            hx1 = max(x1, mx)
            hy0 = min(y0, my)
            hy1 = max(y1, my)
            i0 = min(max(int(math.floor((hx0 - ox) / bs)), 0), nbx - 1)
            i1 = min(max(int(math.floor((hx1 - ox) / bs)), 0), nbx - 1)
            j0 = min(max(int(math.floor((hy0 - oy) / bs)), 0), nby - 1)
            j1 = min(max(int(math.floor((hy1 - oy) / bs)), 0), nby - 1)
            mark = t + 1  # stamps of this target (reset by the caller per cell)
            # from F's end towards M: a box that shadows the target is usually near the lamp
            fi = min(max(int(math.floor((x0 + 0.5 - ox) / bs)), 0), nbx - 1)
            fj = min(max(int(math.floor((y0 + 0.5 - oy) / bs)), 0), nby - 1)
            step_i = 1 if fi <= i0 else -1
            step_j = 1 if fj <= j0 else -1
            for ki in range(i1 - i0 + 1):
                bi = i0 + ki if step_i > 0 else i1 - ki
                # the buckets of this column that the hull can meet: over the column's strip the
                # hull lies between its boundary pieces there (F's edges and the segments from
                # F's corners to M), so their y-range over the strip, padded, bounds it
                sx0 = max(ox + bi * bs, hx0)
                sx1 = min(ox + (bi + 1) * bs, hx1)
                ylo = math.inf
                yhi = -math.inf
                if sx0 <= x1 and sx1 >= x0:
                    ylo = y0
                    yhi = y1
                for i in range(4):
                    ax = max(sx0, min(fx[i], mx))
                    bx_ = min(sx1, max(fx[i], mx))
                    if ax > bx_:
                        continue
                    if fx[i] == mx:
                        ylo = min(ylo, min(fy[i], my))
                        yhi = max(yhi, max(fy[i], my))
                        continue
                    slope = (my - fy[i]) / (mx - fx[i])
                    ya = fy[i] + slope * (ax - fx[i])
                    yb = fy[i] + slope * (bx_ - fx[i])
                    ylo = min(ylo, min(ya, yb))
                    yhi = max(yhi, max(ya, yb))
                if ylo > yhi:
                    continue
                cj0 = max(j0, min(max(int(math.floor((ylo - 1e-7 - oy) / bs)), 0), nby - 1))
                cj1 = min(j1, min(max(int(math.floor((yhi + 1e-7 - oy) / bs)), 0), nby - 1))
                for kj in range(cj1 - cj0 + 1):
                    bj = cj0 + kj if step_j > 0 else cj1 - kj
                    q = bj * nbx + bi
                    for e in range(bptr[q], bptr[q + 1]):
                        b = bitems[e]
                        if stamp[b] == mark or b == own[t, 0]:
                            continue
                        stamp[b] = mark
                        bx0 = boxes[b, 0]
                        by0 = boxes[b, 1]
                        bx1 = boxes[b, 2]
                        by1 = boxes[b, 3]
                        # max over the box of x . n for an axis-aligned n
                        reach_n = (bx1 if nx > 0 else -bx0 if nx < 0 else 0.0) * abs(nx) + (
                            by1 if ny > 0 else -by0 if ny < 0 else 0.0
                        ) * abs(ny)
                        if not reach_n > level:
                            continue
                        if bx0 > hx1 or bx1 < hx0 or by0 > hy1 or by1 < hy0:
                            continue
                        bx = (bx0, bx1, bx0, bx1)
                        by = (by0, by0, by1, by1)
                        separated = False
                        for i in range(4):
                            dx = fx[i] - mx
                            dy = fy[i] - my
                            f_min = math.inf
                            f_max = -math.inf
                            b_min = math.inf
                            b_max = -math.inf
                            for k in range(4):
                                sf = dx * (fy[k] - my) - dy * (fx[k] - mx)
                                sb = dx * (by[k] - my) - dy * (bx[k] - mx)
                                f_min = min(f_min, sf)
                                f_max = max(f_max, sf)
                                b_min = min(b_min, sb)
                                b_max = max(b_max, sb)
                            if (f_min >= 0.0 and b_max < 0.0) or (f_max <= 0.0 and b_min > 0.0):
                                separated = True
                                break
                        if not separated:
                            if cull and _shadows_cell(mx, my, fx, fy, bx0, by0, bx1, by1):
                                shadowed = True
                                recent[n_recent % _N_RECENT] = b
                                n_recent += 1
                                break
                            if n >= out_idx.shape[0]:
                                return -1, n_act  # buffer full: the caller grows it and retries
                            out_idx[n] = b
                            n += 1
                    if shadowed:
                        break
                if shadowed:
                    break
            if shadowed:
                n = n_start  # never lit from F: not active, its candidates dropped
                continue
            n_act += 1
            out_ptr[n_act] = n
    return n, n_act


@njit(cache=True, fastmath=False)
def _irradiance_kernel(lx, ly, geo, lists, prm, out, vis):
    """out[t] = E at target t from a lamp at (lx, ly), vis[t] = visibility (within the
    cut-off); False if the lamp's cell has not been visited yet (nothing written)."""
    s = _cell_slot(lx, ly, lists, geo.occ.shape[1], geo.occ.shape[0])
    if s < 0:
        return False
    tgt = geo.tgt
    own = geo.own
    occ = geo.occ
    boxes = geo.boxes
    aptr = lists.aptr
    pool = lists.pool
    out[:] = 0.0
    vis[:] = False
    for a in range(lists.act_rng[s, 0], lists.act_rng[s, 1]):
        t = lists.act[a]
        ux = lx - tgt[t, 0]
        uy = ly - tgt[t, 1]
        proj = ux * tgt[t, 2] + uy * tgt[t, 3]
        if not proj > 0.0:
            continue
        dist = math.sqrt(ux * ux + uy * uy)
        if dist * prm.cell_size > prm.range_m:
            continue
        if s == _SWEEP:
            hidden = _blocked_sweep(lx, ly, tgt[t, 0], tgt[t, 1], ux, uy, own[t, 1], own[t, 2],
                                    occ, boxes)
        else:
            hidden = aptr[a] != aptr[a + 1] and _blocked_lists(
                lx, ly, tgt[t, 0], tgt[t, 1], ux, uy, aptr[a], aptr[a + 1], pool, boxes)
        if not hidden:
            vis[t] = True
            d_m = max(dist * prm.cell_size, prm.dmin_m)
            out[t] = prm.coef * (proj / dist) / (d_m * d_m)
    return True


#: lamp positions of one block run whose UV increments are held at once (rows of the
#: ``scratch`` array beyond its four gathered target columns)
RUN_CHUNK = 4


def scratch_for(n_targets: int) -> np.ndarray:
    """The ``scratch`` array :func:`_accumulate_kernel` needs for a map of ``n_targets``."""
    return np.empty((4 + RUN_CHUNK, max(1, int(n_targets))))


@njit(cache=True, fastmath=False, error_model="numpy")
def _uv_increments(lx, ly, gx, gy, gnx, gny, n, cell_size, range_m, dmin_m, coef, dt, out):
    """out[i] = E dt at target i (gx[i], gy[i], normal gnx[i], gny[i]) from a lamp at (lx, ly),
    before occlusion; 0 behind the target or beyond the cut-off. Branch-free over contiguous
    columns, so the compiler runs it in SIMD lanes; IEEE arithmetic in the same order as one
    target at a time (the lanes round exactly as the scalar code does), and the masked lanes
    (a lamp on the target's line, where 0 / 0 appears) are discarded, not trapped."""
    xs = gx[:n]
    ys = gy[:n]
    nxs = gnx[:n]
    nys = gny[:n]
    o = out[:n]
    for i in range(n):
        ux = lx - xs[i]
        uy = ly - ys[i]
        proj = ux * nxs[i] + uy * nys[i]
        dist = math.sqrt(ux * ux + uy * uy)
        dd = dist * cell_size
        d_m = dd if dd > dmin_m else dmin_m
        v = coef * (proj / dist) / (d_m * d_m) * dt
        o[i] = v if (proj > 0.0) & (dd <= range_m) else 0.0


@njit(cache=True, fastmath=False)
def _accumulate_kernel(pos, k0, dt, geo, lists, prm, acc, stats, scratch):
    """Add E(L_k) dt to acc[0] (and the spray deposit to acc[1]) for L_k = pos[k], k >= k0.

    Returns KernelStatus.DONE, KernelStatus.NOT_FINITE (checked when k0 == 0, before any
    change), or the index k of the first position whose cell has not been visited yet
    (positions before it are done; prepare the cell and call again from k). Only the cell's
    active targets are visited (in front of some point of it and within the list reach);
    spray without line of sight has its own pass over every target. ``stats`` holds [number
    of UV-covered targets, number of sprayed targets, sum of doses, sum over targets of
    min(H, H_target) / H_target] and is updated by the increments as they are added (doses
    only grow, so a target crosses a threshold once): the work per step scales with the
    targets the lamp reaches, not with the map. The sums are running sums (sequential in
    target and position order: deterministic, within a few ulps per step of a fresh sum).

    Consecutive positions in the same block are taken together, RUN_CHUNK at a time: the
    block's active targets are gathered into the first four rows of ``scratch``
    (:func:`scratch_for`), their UV increments computed into the next rows
    (:func:`_uv_increments`, in SIMD lanes), the ones an occluder hides zeroed, and then
    added target by target, each target's positions in order: a target's dose is the same
    sum in the same order as one position at a time (bit for bit). The running sums add the
    same terms target by target within a chunk, so a run longer than RUN_CHUNK positions
    (never an env step's four substeps) orders them chunk by chunk: the same to rounding.
    """
    k_n = pos.shape[0]
    if k0 == 0:
        for k in range(k_n):
            if not (math.isfinite(pos[k, 0]) and math.isfinite(pos[k, 1])):
                return KernelStatus.NOT_FINITE
    tgt = geo.tgt
    cell_size = prm.cell_size
    spray_amount = prm.spray_rate * dt
    uv_on = prm.uv_on
    spray_on = prm.spray_on
    spray_los = prm.spray_los
    n_t = tgt.shape[0]
    uv_t = prm.uv_target
    sp_t = prm.spray_target
    n_uv = stats[0]
    n_sp = stats[1]
    total = stats[2]
    suff = stats[3]
    w_map = geo.occ.shape[1]
    h_map = geo.occ.shape[0]
    own = geo.own
    occ = geo.occ
    boxes = geo.boxes
    aptr = lists.aptr
    pool = lists.pool
    act = lists.act
    gx = scratch[0]
    gy = scratch[1]
    gnx = scratch[2]
    gny = scratch[3]
    k = k0
    while k < k_n:
        s = _cell_slot(pos[k, 0], pos[k, 1], lists, w_map, h_map)
        if s < 0:
            stats[0] = n_uv
            stats[1] = n_sp
            stats[2] = total
            stats[3] = suff
            return k
        k2 = k + 1
        while k2 < k_n and _cell_slot(pos[k2, 0], pos[k2, 1], lists, w_map, h_map) == s:
            k2 += 1
        a0 = lists.act_rng[s, 0]
        na = lists.act_rng[s, 1] - a0
        if uv_on:
            for i in range(na):
                t = act[a0 + i]
                gx[i] = tgt[t, 0]
                gy[i] = tgt[t, 1]
                gnx[i] = tgt[t, 2]
                gny[i] = tgt[t, 3]
            c = k
            while c < k2:
                nq = min(RUN_CHUNK, k2 - c)
                for q in range(nq):
                    _uv_increments(pos[c + q, 0], pos[c + q, 1], gx, gy, gnx, gny, na,
                                   cell_size, prm.range_m, prm.dmin_m, prm.coef, dt,
                                   scratch[4 + q])
                # an entry without candidate boxes is visible (most are): no test. The tests
                # get the arrays themselves, not the geometry tuples: passing those to a
                # call cost more than the rest of a target's work
                for i in range(na):
                    a = a0 + i
                    if s == _SWEEP or aptr[a] != aptr[a + 1]:
                        t = act[a]
                        mx = gx[i]
                        my = gy[i]
                        for q in range(nq):
                            if scratch[4 + q, i] != 0.0:
                                lx = pos[c + q, 0]
                                ly = pos[c + q, 1]
                                if s == _SWEEP:
                                    hidden = _blocked_sweep(lx, ly, mx, my, lx - mx, ly - my,
                                                            own[t, 1], own[t, 2], occ, boxes)
                                else:
                                    hidden = _blocked_lists(lx, ly, mx, my, lx - mx, ly - my,
                                                            aptr[a], aptr[a + 1], pool, boxes)
                                if hidden:
                                    scratch[4 + q, i] = 0.0
                for i in range(na):
                    t = act[a0 + i]
                    cur = acc[0, t]
                    for q in range(nq):
                        inc = scratch[4 + q, i]
                        if inc != 0.0:
                            before = cur
                            cur = before + inc
                            total += inc
                            if before < uv_t:
                                suff += (min(cur, uv_t) - before) / uv_t
                                if cur >= uv_t:
                                    n_uv += 1
                    acc[0, t] = cur
                c += nq
        if spray_on and spray_los:
            for a in range(a0, a0 + na):
                t = act[a]
                mx = tgt[t, 0]
                my = tgt[t, 1]
                check = s == _SWEEP or aptr[a] != aptr[a + 1]
                for q in range(k, k2):
                    lx = pos[q, 0]
                    ly = pos[q, 1]
                    ux = lx - mx
                    uy = ly - my
                    proj = ux * tgt[t, 2] + uy * tgt[t, 3]
                    if not (proj > 0.0 and math.sqrt(ux * ux + uy * uy) * cell_size
                            <= prm.spray_r_m):
                        continue
                    if check:
                        if s == _SWEEP:
                            if _blocked_sweep(lx, ly, mx, my, ux, uy, own[t, 1], own[t, 2],
                                              occ, boxes):
                                continue
                        elif _blocked_lists(lx, ly, mx, my, ux, uy, aptr[a], aptr[a + 1],
                                            pool, boxes):
                            continue
                    before = acc[1, t]
                    acc[1, t] = before + spray_amount
                    if before < sp_t <= acc[1, t]:
                        n_sp += 1
        if spray_on and not spray_los:
            for q in range(k, k2):
                lx = pos[q, 0]
                ly = pos[q, 1]
                for t in range(n_t):
                    ux = lx - tgt[t, 0]
                    uy = ly - tgt[t, 1]
                    if math.sqrt(ux * ux + uy * uy) * cell_size <= prm.spray_r_m:
                        before = acc[1, t]
                        acc[1, t] = before + spray_amount
                        if before < sp_t <= acc[1, t]:
                            n_sp += 1
        k = k2
    stats[0] = n_uv
    stats[1] = n_sp
    stats[2] = total
    stats[3] = suff
    return KernelStatus.DONE
