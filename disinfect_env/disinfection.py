"""UV-C dose model (and an optional spray model) on the obstacle faces of a grid map.

The paper (Sect. 1-2) motivates adaptive speed by the UV-C dose and spray deposit that
obstacles receive; it gives no dose formula, so this module implements the standard
point-source model used for UV-C disinfection robots (e.g. Kowalski, "Ultraviolet Germicidal
Irradiation Handbook", Springer 2009: inverse-square law with Lambert's cosine at the
receiving surface; DESIGN.md "coverage" metric).

Targets
-------
One target per unit edge of an obstacle cell whose neighbour across that edge is a free cell
of the map, placed at the edge midpoint with the outward unit normal (pointing into the free
cell). Edges between two obstacle cells and edges of obstacle cells on the map border are not
targets; the map border itself is not a target. Targets are ordered row-major by cell, and
within a cell -x, +x, -y, +y.

Irradiance (point lamp at the robot position L, target midpoint M, normal n)
----------------------------------------------------------------------------
    u = L - M,   cos(theta) = (u . n) / |u|,   d = max(|u| * cell_size, min_distance_m)

    E = P cos(theta) / (4 pi d^2)     [W/m^2]   if cos(theta) > 0 and M is visible from L,
    E = 0                                       otherwise,

P being the lamp's UV-C radiant power (W). Dose H = integral of E dt [J/m^2], accumulated as
``H += E(L_k) dt`` for every physics-step lamp position L_k in order (so one call with K
positions gives bit-for-bit the same dose as K calls with one position). Coverage is the
fraction of targets with H >= target_dose (100 J/m^2 = 10 mJ/cm^2 by default). Biasin et al.
(2021) report about 3-log (99.9 %) inactivation of SARS-CoV-2 at 3.7 mJ/cm^2 (254 nm, virus in
liquid; dried films on surfaces need more), so the default target is a margin above that
3-log dose, not a D90.

Visibility (exact line of sight)
--------------------------------
The obstacles are the closed boxes of ``GridMap.boxes`` (merged obstacle cells plus the four
walls just outside the map). M is visible from L iff

1. L lies strictly in front of the target's edge, (L - M) . n > 0 (this is cos(theta) > 0), and
2. the closed segment [L, M] meets no box other than the target's own box.

The target's own box needs no test: it lies in the half-plane (x - M) . n <= 0, and under
condition 1 every point of the segment except M is strictly in front of it, so the segment
meets the own box in M alone (the endpoint lying on its own face is not an occlusion). No other
box contains M (it is the midpoint of an edge between an obstacle cell and a free cell). Every
other box counts as closed, as in the planning geometry rule: a segment that touches another
box, grazes its corner or runs along its face is blocked; in particular light does not pass
through the zero-width gap between two obstacle cells that share only a corner. A lamp on or
inside an obstacle box sees nothing: it is not in front of that box's own faces (the box lies
behind each of them), and every other segment starts on the box. (A robot's centre never gets
there: its radius keeps it off the obstacles.) A lamp exactly on the line of a target's edge has
cos(theta) = 0 and gives that target nothing.

The segment-box test is the separating-axis theorem for closed convex sets: the segment and an
axis-aligned box are disjoint iff their bounding boxes are disjoint (x or y axis) or all four
box corners lie strictly on one side of the segment's line. The side test is the sign of the
cross product u x (corner - M); box corners and midpoints are small dyadic numbers, so
(corner - M) is exact and the test is exact whenever the lamp coordinates are short dyadic
numbers (integers, halves, quarters, ...: every grazing case in the tests); for general
positions the decision can differ from the real-number one only for lamps within a relative
~1e-16 of a shadow boundary.

Spray (optional, :class:`SprayConfig`)
--------------------------------------
A nozzle at the robot deposits ``rate`` (deposit units per second) on every target whose
distance |u| * cell_size is at most ``radius_m``; with ``line_of_sight`` the target must also be
visible as above (in front and unoccluded). Spray coverage is the fraction of targets whose
deposit reaches ``target_deposit``.

Implementation
--------------
The fast path is numba (``fastmath=False``: IEEE arithmetic, deterministic, bit-identical
across processes). Occlusion is tested exactly in one of two ways, which agree (except, as said
above, possibly for lamps within rounding of a shadow boundary):

* per-cell candidate lists (default): on a lamp's first visit to a grid cell F, every target
  gets the boxes that could meet a segment from any point of F to it (a superset, proven by
  exact certificates that the others miss hull(F + {M})); typically about one box, so a
  step costs little more than the irradiance arithmetic. The lists are built lazily, shared
  by all models of the same occupancy (cached) and capped in memory;
* a column sweep over the occupancy grid (lamps outside the map, cells beyond the memory
  cap, maps too large for the lists): the rows the segment can touch in each column are
  over-approximated and each obstacle cell there gets the exact test.

A pure numpy reference (``backend="numpy"``) uses neither: it takes the unit obstacle squares
and :func:`disinfect_env.geometry.segment_distances` (distance > 0 means visible), and serves
the tests as an independent check of the kernel.
"""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np
from numba import njit

from disinfect_env.checks import check_bool, check_positive
from disinfect_env.geometry import BoxIndex, segment_distances
from disinfect_env.maps import GridMap, merge_rectangles

__all__ = [
    "UVConfig",
    "SprayConfig",
    "DoseModel",
    "edge_targets",
]

# outward normals of the four edges of a cell, in target order within a cell
_EDGE_NORMALS = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
# (d_row, d_col) of the neighbour across each edge
_EDGE_NEIGHBOUR = np.array([[0, -1], [0, 1], [-1, 0], [1, 0]])
# midpoint offset from the cell's lower-left corner (x, y)
_EDGE_MID = np.array([[0.0, 0.5], [1.0, 0.5], [0.5, 0.0], [0.5, 1.0]])


@dataclass(frozen=True)
class UVConfig:
    """UV-C point lamp carried at the robot's position.

    Attributes:
        enabled: lamp on; when False no UV dose accumulates (coverage stays 0).
        power_w: UV-C radiant power of the lamp P, W (> 0).
        target_dose: dose H a target needs to count as disinfected, J/m^2 (> 0).
            100 J/m^2 = 10 mJ/cm^2, above the ~3.7 mJ/cm^2 that Biasin et al. (2021) report
            for about 3-log SARS-CoV-2 inactivation at 254 nm (in liquid).
        min_distance_m: floor of the lamp-target distance in E = P cos / (4 pi d^2), m (> 0),
            which removes the singularity at d = 0.
        range_m: the lamp's useful range, m (> 0; default inf = no cut-off): targets farther
            than this from the lamp get no dose from it. The dose lost is at most
            P / (4 pi range_m^2) J/m^2 per second of exposure per target (the irradiance
            bound at that distance, cos <= 1), so after t seconds every target's dose is
            within P t / (4 pi range_m^2) of the uncut model's (and never above it). A
            finite range lets the model consider only the targets near the lamp, which is
            what makes large maps fast.
    """

    enabled: bool = True
    power_w: float = 150.0
    target_dose: float = 100.0
    min_distance_m: float = 0.05
    range_m: float = math.inf

    def __post_init__(self) -> None:
        check_bool("UVConfig.enabled", self.enabled)
        check_positive("UVConfig.power_w", self.power_w)
        check_positive("UVConfig.target_dose", self.target_dose)
        check_positive("UVConfig.min_distance_m", self.min_distance_m)
        check_positive("UVConfig.range_m", self.range_m, allow_inf=True)

    def dose_error_bound(self, seconds: float) -> float:
        """Largest dose (J/m^2) the cut-off can remove from a target in ``seconds``."""
        return float(self.power_w) * seconds / (4.0 * math.pi * float(self.range_m) ** 2)


@dataclass(frozen=True)
class SprayConfig:
    """Disinfectant spray nozzle carried at the robot's position (off by default).

    Attributes:
        enabled: spray on; when False the deposit stays 0.
        radius_m: nozzle reach, m (> 0): targets within this distance receive spray.
        rate: deposit per second on a target within reach (deposit units/s, > 0).
        target_deposit: deposit a target needs to count as sprayed (> 0), same units x s.
        line_of_sight: if True a target must also be visible (in front of its face and not
            occluded, as for UV); if False the mist reaches every target within the radius.
    """

    enabled: bool = False
    radius_m: float = 1.0
    rate: float = 1.0
    target_deposit: float = 2.0
    line_of_sight: bool = True

    def __post_init__(self) -> None:
        check_bool("SprayConfig.enabled", self.enabled)
        check_positive("SprayConfig.radius_m", self.radius_m)
        check_positive("SprayConfig.rate", self.rate)
        check_positive("SprayConfig.target_deposit", self.target_deposit)
        check_bool("SprayConfig.line_of_sight", self.line_of_sight)


def edge_targets(occupancy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Targets of an occupancy grid: (midpoints (T, 2), normals (T, 2), cells (T, 2) [row, col]).

    One target per unit edge of an obstacle cell whose neighbour across the edge is an in-map
    free cell; row-major by cell, then -x, +x, -y, +y.
    """
    occ = np.asarray(occupancy) == 1
    h, w = occ.shape
    padded = np.pad(occ, 1, constant_values=True)  # outside the map: never a free neighbour
    cells = np.argwhere(occ)  # row-major
    if len(cells) == 0:
        empty = np.zeros((0, 2))
        return empty, empty.copy(), np.zeros((0, 2), dtype=np.int64)
    nb = cells[:, None, :] + _EDGE_NEIGHBOUR[None, :, :] + 1
    free_nb = ~padded[nb[..., 0], nb[..., 1]]  # (C, 4)
    ci, ei = np.nonzero(free_nb)  # row-major over (cell, edge): the documented order
    rc = cells[ci]
    mid = np.column_stack([rc[:, 1], rc[:, 0]]).astype(float) + _EDGE_MID[ei]
    return mid, _EDGE_NORMALS[ei].copy(), rc.astype(np.int64)


# ============================================================================ numba kernels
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
    """Per-cell occluder candidates (see :class:`_Geometry`): ``slot[r * W + c]`` (-1: not
    built), ``act[act_rng[s, 0]:act_rng[s, 1]]`` the active targets of slot s and, for the
    active entry a, ``pool[aptr[a]:aptr[a + 1]]`` its candidate boxes."""

    slot: np.ndarray
    aptr: np.ndarray
    pool: np.ndarray
    act_rng: np.ndarray
    act: np.ndarray


_SWEEP = 0  # slot of lamps outside the map and of cells without candidate lists
_SWEEP_EPS = 1e-6  # outward margin of the sweep's (superset) row ranges, world units
_SHADOW_EPS = 1e-6  # inward margin of the boxes that prove a target shadowed from a cell


@njit(cache=True, fastmath=False)
def _cell_slot(lx, ly, slot, width, height):
    """Slot of the lamp's cell (closed squares: floor, the far map edge to the last cell); the
    sweep slot outside the map; -1 if the cell has not been visited yet."""
    if lx >= 0.0 and lx <= width and ly >= 0.0 and ly <= height:
        c = min(int(math.floor(lx)), width - 1)
        r = min(int(math.floor(ly)), height - 1)
        return slot[r * width + c]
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


@njit(cache=True, fastmath=False)
def _build_cell(x0, y0, geo, reach, bidx, out_ptr, out_idx, out_act, stamp, cull):
    """Occluder candidates of every target for lamps in the closed cell F = [x0, x0+1] x
    [y0, y0+1].

    Any segment from a point of F to M lies in hull(F + {M}). A box is kept unless it is the
    target's own box or a certificate shows it disjoint from that hull: it does not reach into
    the open half-plane in front of the target (there the segment lives, but for M, which the
    box does not contain), its bounding box misses the hull's, or a line through M and a corner
    of F has F on one closed side and the box strictly on the other. Targets whose face F lies
    wholly behind get no candidates (they are never lit from F), nor do targets farther than
    ``reach`` (world units) from F, nor targets that one candidate box shadows from all of F
    (:func:`_shadows_cell`: exact, so the doses are unchanged); the others are listed in
    ``out_act``, and entry a gets the candidates out_idx[out_ptr[a]:out_ptr[a + 1]]. The boxes
    are gathered from the bucket index ``bidx`` over the hull's bounding box (every box meeting
    it is listed in a bucket it overlaps; ``stamp`` removes repeats). All quantities are small
    dyadic numbers, so these tests are exact. Returns the numbers of candidates and of active
    targets written.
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
    x1 = x0 + 1.0
    y1 = y0 + 1.0
    fx = (x0, x1, x0, x1)
    fy = (y0, y0, y1, y1)
    reach2 = reach * reach
    for t in range(tgt.shape[0]):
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
        for bj in range(j0, j1 + 1):
            for bi in range(i0, i1 + 1):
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
def _visible(lx, ly, t, ux, uy, a, s, geo, lists):
    """Visibility of target t (active entry a of slot s) from the lamp (lx, ly)."""
    tgt = geo.tgt
    if s == _SWEEP:
        return not _blocked_sweep(lx, ly, tgt[t, 0], tgt[t, 1], ux, uy, geo.own[t, 1],
                                  geo.own[t, 2], geo.occ, geo.boxes)
    return not _blocked_lists(lx, ly, tgt[t, 0], tgt[t, 1], ux, uy, lists.aptr[a],
                              lists.aptr[a + 1], lists.pool, geo.boxes)


@njit(cache=True, fastmath=False)
def _irradiance_kernel(lx, ly, geo, lists, prm, out, vis):
    """out[t] = E at target t from a lamp at (lx, ly), vis[t] = visibility (within the
    cut-off); False if the lamp's cell has not been visited yet (nothing written)."""
    s = _cell_slot(lx, ly, lists.slot, geo.occ.shape[1], geo.occ.shape[0])
    if s < 0:
        return False
    tgt = geo.tgt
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
        if _visible(lx, ly, t, ux, uy, a, s, geo, lists):
            vis[t] = True
            d_m = max(dist * prm.cell_size, prm.dmin_m)
            out[t] = prm.coef * (proj / dist) / (d_m * d_m)
    return True


@njit(cache=True, fastmath=False)
def _accumulate_kernel(pos, k0, dt, geo, lists, prm, acc, stats):
    """Add E(L_k) dt to acc[0] (and the spray deposit to acc[1]) for L_k = pos[k], k >= k0.

    Returns KernelStatus.DONE, KernelStatus.NOT_FINITE (checked when k0 == 0, before any
    change), or the index k of the first position whose cell has not been visited yet
    (positions before it are done; prepare the cell and call again from k). Only the cell's
    active targets are visited (in front of some point of it and within the list reach);
    spray without line of sight has its own pass over every target. When done, ``stats``
    receives [number of UV-covered targets, number of sprayed targets, sum of doses].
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
    for k in range(k0, k_n):
        lx = pos[k, 0]
        ly = pos[k, 1]
        s = _cell_slot(lx, ly, lists.slot, geo.occ.shape[1], geo.occ.shape[0])
        if s < 0:
            return k
        for a in range(lists.act_rng[s, 0], lists.act_rng[s, 1]):
            t = lists.act[a]
            ux = lx - tgt[t, 0]
            uy = ly - tgt[t, 1]
            proj = ux * tgt[t, 2] + uy * tgt[t, 3]
            dist = math.sqrt(ux * ux + uy * uy)
            want_uv = uv_on and proj > 0.0 and dist * cell_size <= prm.range_m
            in_spray = spray_on and spray_los and proj > 0.0 and dist * cell_size <= prm.spray_r_m
            if not (want_uv or in_spray):
                continue
            if not _visible(lx, ly, t, ux, uy, a, s, geo, lists):
                continue
            if want_uv:
                d_m = max(dist * cell_size, prm.dmin_m)
                acc[0, t] += prm.coef * (proj / dist) / (d_m * d_m) * dt
            if in_spray:
                acc[1, t] += spray_amount
        if spray_on and not spray_los:
            for t in range(n_t):
                ux = lx - tgt[t, 0]
                uy = ly - tgt[t, 1]
                if math.sqrt(ux * ux + uy * uy) * cell_size <= prm.spray_r_m:
                    acc[1, t] += spray_amount
    n_uv = 0
    n_sp = 0
    total = 0.0
    for t in range(n_t):
        total += acc[0, t]
        if acc[0, t] >= prm.uv_target:
            n_uv += 1
        if acc[1, t] >= prm.spray_target:
            n_sp += 1
    stats[0] = n_uv
    stats[1] = n_sp
    stats[2] = total
    return KernelStatus.DONE


# ============================================================================ model
class DoseModel:
    """UV-C dose (and spray deposit) on the obstacle-edge targets of a grid map.

    Args:
        grid: the map; targets and occluders come from its occupancy, SI units from
            ``grid.cell_size`` (metres per world unit).
        uv: lamp parameters.
        spray: spray parameters (off by default).
        backend: ``"numba"`` (fast kernel, default) or ``"numpy"`` (slow reference, for tests
            and benchmarks).

    Attributes (read-only arrays; :meth:`reset` clears the dose):
        targets: (T, 2) float64 target midpoints, world units.
        normals: (T, 2) float64 outward unit normals.
        cells: (T, 2) int64 (row, col) of each target's obstacle cell.
        dose: (T,) accumulated UV dose, J/m^2.
        deposit: (T,) accumulated spray deposit (zeros when spray is disabled).
    """

    def __init__(
        self,
        grid: GridMap,
        uv: UVConfig = UVConfig(),  # noqa: B008 - frozen, immutable default
        spray: SprayConfig = SprayConfig(),  # noqa: B008
        *,
        backend: str = "numba",
    ) -> None:
        if not isinstance(grid, GridMap):
            raise ValueError(f"grid must be a GridMap, got {type(grid).__name__}")
        if not isinstance(uv, UVConfig):
            raise ValueError(f"uv must be a UVConfig, got {type(uv).__name__}")
        if not isinstance(spray, SprayConfig):
            raise ValueError(f"spray must be a SprayConfig, got {type(spray).__name__}")
        if backend not in ("numba", "numpy"):
            raise ValueError(f"backend must be 'numba' or 'numpy', got {backend!r}")
        self.grid = grid
        self.uv = uv
        self.spray = spray
        self.backend = backend
        self.cell_size = float(grid.cell_size)
        self._coef = float(uv.power_w) / (4.0 * math.pi)

        # the lists must reach every target the kernels may light or spray (world units)
        reach_m = float(uv.range_m)
        if spray.enabled and spray.line_of_sight:
            reach_m = max(reach_m, float(spray.radius_m))
        self._reach = reach_m / self.cell_size
        self._geo = _geometry(grid, self._reach)
        geo = self._geo
        mid, nrm, cells = geo.mid, geo.nrm, geo.cells
        n = len(mid)
        self._tgt = geo.tgt  # (T, 4): midpoint x, y, normal x, y
        self.targets = _readonly(mid)
        self.normals = _readonly(nrm)
        self.cells = _readonly(cells)
        self._params = DoseParams(
            cell_size=self.cell_size,
            coef=self._coef,
            dmin_m=float(uv.min_distance_m),
            uv_target=float(uv.target_dose),
            spray_r_m=float(spray.radius_m),
            spray_rate=float(spray.rate),
            spray_target=float(spray.target_deposit),
            uv_on=bool(uv.enabled),
            spray_on=bool(spray.enabled),
            spray_los=bool(spray.line_of_sight),
            range_m=float(uv.range_m),
        )
        self._acc = np.zeros((2, n))
        self.dose = _readonly_view(self._acc[0])
        self.deposit = _readonly_view(self._acc[1])
        self._stats = np.zeros(3)

        # the numpy reference occludes with unit squares: every obstacle cell + the border
        occ_cells = np.argwhere(grid.occupancy == 1)
        squares = np.column_stack(
            [occ_cells[:, 1], occ_cells[:, 0], occ_cells[:, 1] + 1, occ_cells[:, 0] + 1]
        ).astype(float)
        self._squares = np.vstack([squares.reshape(-1, 4), grid.boxes[-4:]])
        square_of = np.full(grid.shape, -1, dtype=np.int64)
        square_of[occ_cells[:, 0], occ_cells[:, 1]] = np.arange(len(occ_cells))
        self._own_square = square_of[cells[:, 0], cells[:, 1]]

    # ----------------------------------------------------------------- state
    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        del state["dose"], state["deposit"]  # views of _acc: rebuilt on unpickling
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.dose = _readonly_view(self._acc[0])
        self.deposit = _readonly_view(self._acc[1])

    @property
    def n_targets(self) -> int:
        return int(self._tgt.shape[0])

    def reset(self) -> None:
        """Clear the accumulated dose and deposit."""
        self._acc[:] = 0.0
        self._stats[:] = 0.0

    @property
    def coverage(self) -> float:
        """Fraction of targets with dose >= uv.target_dose (1.0 on a map without targets)."""
        n = self._tgt.shape[0]
        return float(self._stats[0]) / n if n else 1.0

    @property
    def spray_coverage(self) -> float:
        """Fraction of targets with deposit >= spray.target_deposit.

        0.0 with spray disabled; 1.0 with spray enabled on a map without targets.
        """
        if not self.spray.enabled:
            return 0.0
        n = self._tgt.shape[0]
        return float(self._stats[1]) / n if n else 1.0

    @property
    def mean_dose(self) -> float:
        """Mean UV dose over the targets, J/m^2 (0.0 on a map without targets)."""
        n = self._tgt.shape[0]
        return float(self._stats[2]) / n if n else 0.0

    def covered(self) -> np.ndarray:
        """(T,) bool: dose >= uv.target_dose."""
        return self._acc[0] >= self.uv.target_dose

    def sprayed(self) -> np.ndarray:
        """(T,) bool: deposit >= spray.target_deposit (all False with spray disabled)."""
        if not self.spray.enabled:
            return np.zeros(self.n_targets, dtype=bool)
        return self._acc[1] >= self.spray.target_deposit

    # ----------------------------------------------------------------- physics
    def _kernel_irradiance(self, lx: float, ly: float) -> tuple[np.ndarray, np.ndarray]:
        out = np.empty(self.n_targets)
        vis = np.empty(self.n_targets, dtype=np.bool_)
        geo = self._geo
        while not _irradiance_kernel(lx, ly, geo.geo, geo.state, self._params, out, vis):
            geo.prepare(lx, ly)
        return out, vis

    def visible(self, position) -> np.ndarray:
        """(T,) bool: target in front of a lamp at ``position``, not occluded (module doc) and
        within ``uv.range_m``."""
        lx, ly = _as_position(position)
        if self.backend == "numpy":
            vis = self._visible_ref(lx, ly)
            d = np.hypot(lx - self._tgt[:, 0], ly - self._tgt[:, 1]) * self.cell_size
            return vis & (d <= self.uv.range_m)
        return self._kernel_irradiance(lx, ly)[1]

    def irradiance(self, position) -> np.ndarray:
        """(T,) irradiance E, W/m^2, from the lamp at world point ``position`` = (x, y).

        Zeros when the lamp is disabled. Returns a new array.
        """
        lx, ly = _as_position(position)
        if not self.uv.enabled:
            return np.zeros(self.n_targets)
        if self.backend == "numpy":
            return self._irradiance_ref(lx, ly)
        return self._kernel_irradiance(lx, ly)[0]

    def accumulate(self, positions: np.ndarray, dt: float) -> None:
        """Add the dose of K lamp positions (K, 2), each held for ``dt`` seconds, in order.

        One call with K positions gives the same bits as K calls with one position each.
        Raises ValueError for a wrong shape, a non-finite position, or dt not finite >= 0
        (the state is then unchanged).
        """
        if not (dt >= 0.0 and dt < math.inf):
            raise ValueError(f"dt must be finite and >= 0, got {dt!r}")
        pos = positions
        if not (type(pos) is np.ndarray and pos.dtype == np.float64 and pos.flags.c_contiguous):
            pos = np.ascontiguousarray(positions, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 2:
            raise ValueError(f"positions must have shape (K, 2), got {pos.shape}")
        if self.backend == "numpy":
            self._accumulate_ref(pos, float(dt))
            return
        geo = self._geo
        k = 0
        while True:
            k = _accumulate_kernel(pos, k, float(dt), geo.geo, geo.state, self._params,
                                   self._acc, self._stats)
            if k == KernelStatus.DONE:
                return
            if k == KernelStatus.NOT_FINITE:
                raise ValueError("positions must be finite")
            geo.prepare(pos[k, 0], pos[k, 1])  # first visit of this cell (once per map)

    # ----------------------------------------------------------------- numpy reference
    def _visible_ref(self, lx: float, ly: float) -> np.ndarray:
        """Reference visibility: in front, and the closed segment [L, M] at a positive distance
        from every obstacle unit square except the target's own, and from the border walls."""
        ux = lx - self._tgt[:, 0]
        uy = ly - self._tgt[:, 1]
        front = ux * self._tgt[:, 2] + uy * self._tgt[:, 3] > 0.0
        vis = np.zeros(self.n_targets, dtype=bool)
        sq = self._squares
        keep = np.ones(len(sq), dtype=bool)
        lamp = np.array([[lx, ly]])
        for t in np.flatnonzero(front):
            keep[:] = True
            keep[self._own_square[t]] = False
            vis[t] = segment_distances(lamp, self.targets[t:t + 1], sq[keep])[0] > 0.0
        return vis

    def _irradiance_ref(self, lx: float, ly: float) -> np.ndarray:
        ux = lx - self._tgt[:, 0]
        uy = ly - self._tgt[:, 1]
        proj = ux * self._tgt[:, 2] + uy * self._tgt[:, 3]
        vis = self._visible_ref(lx, ly)
        dist = np.sqrt(ux * ux + uy * uy)
        vis &= dist * self.cell_size <= self.uv.range_m
        with np.errstate(divide="ignore", invalid="ignore"):
            d_m = np.maximum(dist * self.cell_size, self.uv.min_distance_m)
            e = self._coef * (proj / dist) / (d_m * d_m)
        return np.where(vis, e, 0.0)

    def _accumulate_ref(self, pos: np.ndarray, dt: float) -> None:
        if not np.isfinite(pos).all():
            raise ValueError("positions must be finite")
        dose, deposit = self._acc
        for lx, ly in pos:
            lx, ly = float(lx), float(ly)
            if self.uv.enabled:
                dose += self._irradiance_ref(lx, ly) * dt
            if self.spray.enabled:
                ux = lx - self._tgt[:, 0]
                uy = ly - self._tgt[:, 1]
                near = np.sqrt(ux * ux + uy * uy) * self.cell_size <= self.spray.radius_m
                if self.spray.line_of_sight:
                    near &= self._visible_ref(lx, ly)
                deposit[near] += self.spray.rate * dt
        self._stats[0] = np.count_nonzero(dose >= self.uv.target_dose)
        self._stats[1] = np.count_nonzero(deposit >= self.spray.target_deposit)
        self._stats[2] = float(np.sum(dose))

class _Geometry:
    """Occupancy-dependent precomputation shared by the DoseModels of one map and list reach
    (cached).

    ``tgt`` (T, 4) targets, ``own`` (T, 3) [own box, row, col], and per-cell occluder candidate
    lists, built on a lamp's first visit to each cell (:meth:`prepare`): ``slot[r * W + c]``
    is a slot s; ``act[act_rng[s, 0]:act_rng[s, 1]]`` are the targets in front of some point
    of the cell and within ``reach`` (world units) of it, and active entry a has the
    candidate boxes ``pool[aptr[a]:aptr[a + 1]]``. Slot 0 (_SWEEP) means "no lists: column
    sweep over the occupancy grid, all targets"; it serves lamps outside the map, cells
    visited once the lists would exceed MEMORY_BYTES, and (without a cut-off) maps where
    building one cell's lists (T x B box tests) would exceed MAX_BUILD.

    The kernels take ``lists`` (a :class:`CellLists`), republished as a whole after each
    change (slot copy-on-write; entries are only ever appended), so a call always sees a
    consistent snapshot.
    """

    MEMORY_BYTES = 1 << 25
    # With the shadow cull, building a cell's lists costs about 10 ms at 256^2 (23k targets,
    # 2k boxes) and 60-90 ms at 512^2, once per cell, against the column sweep's 25-60 ms at
    # every control step there; bench/dose_model.py shows the whole effect on rooms256 (a
    # first walk with every cell built: 0.8 s with lists, 12.8 s with the sweep). So lists
    # are on up to maps far beyond 512^2.
    MAX_BUILD = 4_000_000_000
    # drop the targets one box shadows from the whole cell (exact; False only to measure
    # what it saves, bench/dose_model.py)
    shadow_cull = True

    def __init__(self, grid: GridMap, reach: float = math.inf) -> None:
        self.mid, self.nrm, self.cells = edge_targets(grid.occupancy)
        n_t = len(self.mid)
        self.tgt = np.ascontiguousarray(np.hstack([self.mid, self.nrm]), dtype=np.float64)
        self.boxes = np.ascontiguousarray(grid.boxes, dtype=np.float64)
        self.occ = np.ascontiguousarray(grid.occupancy, dtype=np.int8)
        self.width, self.height = grid.width, grid.height
        self.reach = float(reach)
        rects = merge_rectangles(grid.occupancy)
        if len(rects) != len(self.boxes) - 4 or not np.array_equal(rects, self.boxes[:-4]):
            raise RuntimeError("GridMap.boxes does not start with merge_rectangles(occupancy)")
        cell_box = np.full(grid.shape, -1, dtype=np.int64)
        for i, (x0, y0, x1, y1) in enumerate(rects.astype(np.int64)):
            cell_box[y0:y1, x0:x1] = i
        own_box = cell_box[self.cells[:, 0], self.cells[:, 1]]
        self.own = np.ascontiguousarray(np.column_stack([own_box, self.cells]), dtype=np.int64)
        self.geo = DoseGeometry(self.tgt, self.own, self.boxes, self.occ)
        self.index = BoxIndex(self.boxes, margin=0.0, size=4.0).arrays
        self.slot = np.full(self.width * self.height, -1, dtype=np.int32)
        self.act_rng = np.zeros((8, 2), dtype=np.int32)
        self.aptr = np.zeros(64, dtype=np.int32)
        self.pool = np.zeros(64, dtype=np.int32)
        self.act = np.zeros(max(64, 4 * n_t), dtype=np.int32)
        self.n_slots = self.n_pool = self.n_act = 0
        self.lists = math.isfinite(self.reach) or n_t * len(self.boxes) <= self.MAX_BUILD
        self._idx = np.empty(64, dtype=np.int32)
        self._ptr = np.empty(n_t + 1, dtype=np.int32)
        self._act = np.empty(n_t, dtype=np.int32)
        self._stamp = np.zeros(len(self.boxes), dtype=np.int64)
        self._add(np.zeros(n_t + 1, np.int32), self._idx[:0], np.arange(n_t))  # slot 0: sweep
        self._publish()

    def _publish(self) -> None:
        self.state = CellLists(self.slot, self.aptr, self.pool, self.act_rng, self.act)

    def _bytes(self) -> int:
        return 4 * (2 * self.n_act + self.n_pool + 2 * self.n_slots)

    def _add(self, ptr: np.ndarray, idx: np.ndarray, act: np.ndarray) -> int:
        if self.n_slots == len(self.act_rng):
            self.act_rng = np.concatenate([self.act_rng, np.zeros_like(self.act_rng)])
        self.aptr = _append(self.aptr, self.n_act, ptr[: len(act)] + self.n_pool)
        self.aptr = _append(self.aptr, self.n_act + len(act), ptr[len(act):len(act) + 1]
                            + self.n_pool)
        self.pool = _append(self.pool, self.n_pool, idx)
        self.act = _append(self.act, self.n_act, act)
        self.act_rng[self.n_slots] = (self.n_act, self.n_act + len(act))
        self.n_pool += len(idx)
        self.n_act += len(act)
        self.n_slots += 1
        return self.n_slots - 1

    def prepare(self, lx: float, ly: float) -> None:
        """Give the cell holding the lamp (lx, ly), inside the map, a slot."""
        w, h = self.width, self.height
        c = min(int(math.floor(lx)), w - 1)
        r = min(int(math.floor(ly)), h - 1)
        if self.slot[r * w + c] >= 0:
            return
        slot = _SWEEP
        if self.lists:
            while True:
                self._stamp[:] = 0
                n, n_act = _build_cell(float(c), float(r), self.geo, self.reach, self.index,
                                       self._ptr, self._idx, self._act, self._stamp,
                                       self.shadow_cull)
                if n >= 0:
                    break
                self._idx = np.empty(2 * len(self._idx), dtype=np.int32)  # full: retry bigger
            if self._bytes() + 4 * (2 * n_act + n + 2) <= self.MEMORY_BYTES:
                slot = self._add(self._ptr[: n_act + 1], self._idx[:n], self._act[:n_act])
        new_slot = self.slot.copy()
        new_slot[r * w + c] = slot
        self.slot = new_slot
        self._publish()


def _append(buf: np.ndarray, n: int, values: np.ndarray) -> np.ndarray:
    """buf[n:n + len(values)] = values, growing buf (doubling) if needed; returns buf."""
    end = n + len(values)
    if end > len(buf):
        grown = np.zeros(max(end, 2 * len(buf)), dtype=buf.dtype)
        grown[:n] = buf[:n]
        buf = grown
    buf[n:end] = values
    return buf


_GEOMETRY_CACHE: OrderedDict[tuple, _Geometry] = OrderedDict()
_GEOMETRY_CACHE_SIZE = 32


def _geometry(grid: GridMap, reach: float = math.inf) -> _Geometry:
    occ = grid.occupancy
    key = (f"{occ.shape}:" + hashlib.sha256(np.ascontiguousarray(occ).tobytes()).hexdigest(),
           float(reach))
    geo = _GEOMETRY_CACHE.get(key)
    if geo is None:
        geo = _Geometry(grid, reach)
        _GEOMETRY_CACHE[key] = geo
        while len(_GEOMETRY_CACHE) > _GEOMETRY_CACHE_SIZE:
            _GEOMETRY_CACHE.popitem(last=False)
    else:
        _GEOMETRY_CACHE.move_to_end(key)
    return geo


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a).copy()
    a.setflags(write=False)
    return a


def _readonly_view(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.setflags(write=False)
    return v


def _as_position(position) -> tuple[float, float]:
    p = np.asarray(position, dtype=float).reshape(-1)
    if p.shape != (2,) or not np.isfinite(p).all():
        raise ValueError(f"position must be a finite (x, y) pair, got {position!r}")
    return float(p[0]), float(p[1])
