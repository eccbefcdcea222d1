"""The numba kernels of the navigation env (bilinear interpolation of the geodesic field,
the observation fill, the direction to the next cell centre on the shortest path) and
:func:`geodesic_distance_field`, the 8-connected Dijkstra distance field to the goal.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from disinfect_env.lidar import scan_kernel


@njit(cache=True, fastmath=False)
def _interp_field(field, x, y):  # pragma: no cover - jitted
    """Bilinear interpolation of a cell-centre field at (x, y) over finite entries; -1 if none."""
    h = field.shape[0]
    w = field.shape[1]
    fx = x - 0.5
    fy = y - 0.5
    c0 = math.floor(fx)
    r0 = math.floor(fy)
    tx = fx - c0
    ty = fy - r0
    acc = 0.0
    wsum = 0.0
    for dr in range(2):
        r = int(r0) + dr
        if r < 0 or r >= h:
            continue
        wy = ty if dr == 1 else 1.0 - ty
        for dc in range(2):
            c = int(c0) + dc
            if c < 0 or c >= w:
                continue
            v = field[r, c]
            if v < math.inf:
                wt = wy * (tx if dc == 1 else 1.0 - tx)
                acc += wt * v
                wsum += wt
    if wsum <= 1e-12:
        return -1.0
    return acc / wsum


@njit(cache=True, fastmath=False)
def _fill_obs(x, y, h, gx, gy, dist_scale, speed_n, omega_n, offsets, boxes, max_range, noise,
              sigma, out):  # pragma: no cover - jitted
    """The first N + 5 observation entries (see DisinfectNavEnv's Observation Space) into out;
    ``dist_scale`` converts world units to the observation's distance unit."""
    n = offsets.shape[0]
    scan_kernel(x, y, h, offsets, boxes, max_range, noise, sigma, out)
    dx = gx - x
    dy = gy - y
    d = math.hypot(dx, dy)
    if d > 0.0:
        ch = math.cos(h)
        sh = math.sin(h)
        cb = (dx * ch + dy * sh) / d
        sb = (dy * ch - dx * sh) / d
    else:
        cb = 1.0
        sb = 0.0
    out[n] = min(d * dist_scale, 5.0)
    out[n + 1] = min(max(sb, -1.0), 1.0)
    out[n + 2] = min(max(cb, -1.0), 1.0)
    out[n + 3] = min(max(speed_n, -1.0), 1.0)
    out[n + 4] = min(max(omega_n, -1.0), 1.0)


@njit(cache=True, fastmath=False)
def _next_centre_direction(field, x, y, gx, gy):  # pragma: no cover - jitted
    """Unit vector from (x, y) to the centre of the next cell on the shortest 8-connected
    cell-centre path to the goal: the neighbour of the robot's cell with the least geodesic
    distance (a diagonal neighbour only if both side cells are reachable, as in the field),
    or the goal itself from the goal's cell; (0, 0) where undefined (off the field)."""
    h = field.shape[0]
    w = field.shape[1]
    c = int(math.floor(x))
    r = int(math.floor(y))
    if r < 0 or r >= h or c < 0 or c >= w or not field[r, c] < math.inf:
        return 0.0, 0.0
    best = field[r, c]
    tx = gx
    ty = gy
    for dr in range(-1, 2):
        for dc in range(-1, 2):
            if dr == 0 and dc == 0:
                continue
            rr = r + dr
            cc = c + dc
            if rr < 0 or rr >= h or cc < 0 or cc >= w:
                continue
            if dr != 0 and dc != 0 and not (field[r, cc] < math.inf and field[rr, c] < math.inf):
                continue
            v = field[rr, cc]
            if v < best - 1e-12:
                best = v
                tx = cc + 0.5
                ty = rr + 0.5
    dx = tx - x
    dy = ty - y
    d = math.hypot(dx, dy)
    if d < 1e-9:
        return 0.0, 0.0
    return dx / d, dy / d


def geodesic_distance_field(occupancy: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
    """(H, W) geodesic distance (world units) from each free cell centre to ``goal``.

    8-connected Dijkstra from the goal's cell (edges 1 and sqrt(2); a diagonal step needs both
    side cells free), plus the goal's distance from its cell centre; ``inf`` on obstacle cells
    and cells not connected to the goal.
    """
    occ = np.asarray(occupancy) == 0
    h, w = occ.shape
    idx = np.full((h, w), -1, dtype=np.int64)
    n = int(occ.sum())
    idx[occ] = np.arange(n)
    gc = min(int(math.floor(goal[0])), w - 1)
    gr = min(int(math.floor(goal[1])), h - 1)
    field = np.full((h, w), np.inf)
    if not occ[gr, gc]:
        return field
    rows, cols, wts = [], [], []

    def link(a: np.ndarray, b: np.ndarray, ok: np.ndarray, weight: float) -> None:
        rows.append(a[ok])
        cols.append(b[ok])
        wts.append(np.full(int(ok.sum()), weight))

    # right, up, up-right, up-left
    link(idx[:, :-1], idx[:, 1:], occ[:, :-1] & occ[:, 1:], 1.0)
    link(idx[:-1, :], idx[1:, :], occ[:-1, :] & occ[1:, :], 1.0)
    diag = math.sqrt(2.0)
    ok = occ[:-1, :-1] & occ[1:, 1:] & occ[1:, :-1] & occ[:-1, 1:]
    link(idx[:-1, :-1], idx[1:, 1:], ok, diag)
    link(idx[:-1, 1:], idx[1:, :-1], ok, diag)
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    g = coo_matrix((np.concatenate(wts), (r, c)), shape=(n, n)).tocsr()
    d = dijkstra(g, directed=False, indices=int(idx[gr, gc]))
    field[occ] = d + math.hypot(goal[0] - (gc + 0.5), goal[1] - (gr + 0.5))
    field.setflags(write=False)
    return field
