"""Path metrics with one definition used everywhere (docs/design.md "Metrics").

* length: sum of Euclidean segment lengths (paper Eq. 2), world units.
* turns of a plan: interior waypoints whose heading changes by more than 1e-6 rad.
* turns of an executed trajectory: one turn per maximal stretch of heading change whose
  total exceeds 10 degrees, so one smoothed corner counts once (see :func:`trajectory_turns`).
* clearance: minimum distance from the path to any obstacle square (map border included).
* curvature: numerically from a sampled curve, kappa = |x'y'' - y'x''| / |r'|^3.
* optimality gap: length / optimum - 1.
* dose sufficiency: mean over targets of min(H, H_target) / H_target, in [0, 1].
* dose per second: mean dose / travel time.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from disinfect_env.geometry import polyline_distance

PLAN_TURN_TOL = 1e-6
TRAJ_RDP_TOL = 0.1
TRAJ_TURN_DEG = 10.0
# the turn rule of executed trajectories, in metres (trajectory_turns converts to world units
# with the map's cell_size, so a corner counts the same at every resolution)
TRAJ_RESAMPLE = 0.1  # arc-length step of the turn rule, m
TRAJ_KAPPA_MIN = 0.05  # heading change per metre (rad/m) below which a trajectory runs straight
TRAJ_TURN_GAP = 0.5  # straight arc length (m) that ends a stretch of turning


def _pts(points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"expected an (N, 2) array of points, got shape {p.shape}")
    return p


def path_length(points: np.ndarray) -> float:
    """Sum of Euclidean segment lengths (paper Eq. 2)."""
    p = _pts(points)
    if len(p) < 2:
        return 0.0
    return float(np.hypot(*np.diff(p, axis=0).T).sum())


def heading_changes(points: np.ndarray) -> np.ndarray:
    """Absolute heading change (rad, in [0, pi]) at each interior vertex; zero-length
    segments are dropped first so repeated points do not count."""
    p = _pts(points)
    if len(p) >= 2:
        keep = np.ones(len(p), dtype=bool)
        keep[1:] = np.hypot(*np.diff(p, axis=0).T) > 1e-12
        p = p[keep]
    if len(p) < 3:
        return np.zeros(0)
    d = np.diff(p, axis=0)
    h = np.arctan2(d[:, 1], d[:, 0])
    dh = np.diff(h)
    return np.abs((dh + np.pi) % (2 * np.pi) - np.pi)


def count_turns(points: np.ndarray, tol: float = PLAN_TURN_TOL) -> int:
    """Number of interior waypoints of a plan whose heading changes by more than ``tol``."""
    return int((heading_changes(points) > tol).sum())


def rdp(points: np.ndarray, tol: float = TRAJ_RDP_TOL) -> np.ndarray:
    """Ramer-Douglas-Peucker simplification (iterative, keeps the endpoints)."""
    p = _pts(points)
    n = len(p)
    if n < 3:
        return p.copy()
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        a, b = p[i], p[j]
        seg = b - a
        q = p[i + 1:j] - a
        L = np.hypot(*seg)
        if L < 1e-12:
            d = np.hypot(q[:, 0], q[:, 1])
        else:
            d = np.abs(seg[0] * q[:, 1] - seg[1] * q[:, 0]) / L
        k = int(np.argmax(d))
        if d[k] > tol:
            m = i + 1 + k
            keep[m] = True
            stack.append((i, m))
            stack.append((m, j))
    return p[keep]


def resample(points: np.ndarray, step: float) -> np.ndarray:
    """The polyline resampled at equal arc-length steps of (at most) ``step``, its corners
    cut by linear interpolation, endpoints kept; repeated points dropped."""
    p = _pts(points)
    if len(p) < 2:
        return p.copy()
    seg = np.hypot(*np.diff(p, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-12])
    p = p[keep]
    if len(p) < 2:
        return p[:1].copy()
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    n = max(1, int(np.ceil(s[-1] / step)))
    t = np.linspace(0.0, s[-1], n + 1)
    return np.column_stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])])


def turn_stretches(
    points: np.ndarray,
    step: float = TRAJ_RESAMPLE,
    kappa_min: float = TRAJ_KAPPA_MIN,
    gap: float = TRAJ_TURN_GAP,
) -> list[float]:
    """Total heading change (rad, signed) of each maximal stretch of turning along a path.

    ``step`` and ``gap`` are in the points' unit and ``kappa_min`` in rad per that unit
    (:func:`trajectory_turns` passes the metre constants converted to world units).
    The path is resampled at arc-length ``step``; a sample turns when its heading changes
    by more than ``kappa_min * step``. A stretch is a maximal run of turning samples that
    turn the same way (left or right) with no more than ``gap`` of straight path between
    consecutive ones (so a coarsely sampled arc, whose heading changes only at its
    samples, is still one stretch); a turn the other way or a longer straight ends it."""
    q = resample(points, step)
    if len(q) < 3:
        return []
    d = np.diff(q, axis=0)
    seg = float(np.hypot(*d[0]))
    h = np.arctan2(d[:, 1], d[:, 0])
    dh = (np.diff(h) + np.pi) % (2 * np.pi) - np.pi
    turning = np.flatnonzero(np.abs(dh) > kappa_min * seg)
    return [float(x) for x in _stretches(dh, turning, seg, float(gap))]


@njit(cache=True)
def _stretches(dh, turning, seg, gap):  # pragma: no cover - numba
    """The stretch totals of :func:`turn_stretches` (its loop, compiled: a 0.05 m map's
    trajectories have tens of thousands of samples)."""
    out = np.empty(len(turning))
    n = 0
    total = 0.0
    sign = 0
    last = -1
    for k in range(len(turning)):
        i = turning[k]
        x = dh[i]
        sx = 1 if x > 0 else -1
        if sign != 0 and sx == sign and (i - last) * seg <= gap + 1e-12:
            total += x
        else:
            if sign != 0:
                out[n] = total
                n += 1
            total = x
            sign = sx
        last = i
    if sign != 0:
        out[n] = total
        n += 1
    return out[:n]


def trajectory_turns(points: np.ndarray, threshold_deg: float = TRAJ_TURN_DEG,
                     cell_size: float = 1.0) -> int:
    """Turns of an executed trajectory: one per maximal stretch of heading change (see
    :func:`turn_stretches`) whose total exceeds ``threshold_deg``; a smoothed corner is one
    stretch, so it counts once, as its polyline corner does.

    ``points`` in world units of a map of ``cell_size`` metres per cell: the rule's lengths
    (:data:`TRAJ_RESAMPLE`, :data:`TRAJ_TURN_GAP`, :data:`TRAJ_KAPPA_MIN`) are metres, so
    the same drive counts the same turns on a 1 m and a 0.05 m map."""
    p = _pts(points)
    if len(p) < 3:
        return 0
    cs = float(cell_size)
    if not (math.isfinite(cs) and cs > 0):
        raise ValueError(f"cell_size must be a positive number, got {cell_size!r}")
    lim = np.deg2rad(threshold_deg)
    st = turn_stretches(p, TRAJ_RESAMPLE / cs, TRAJ_KAPPA_MIN * cs, TRAJ_TURN_GAP / cs)
    return sum(1 for t in st if abs(t) > lim)


def path_clearance(points: np.ndarray, boxes: np.ndarray) -> float:
    """Minimum distance from the polyline to any obstacle box (``GridMap.boxes``)."""
    return polyline_distance(_pts(points), boxes)


def curvature(points: np.ndarray) -> np.ndarray:
    """Unsigned curvature at each sample of a densely sampled curve (finite differences in
    arc length); use the spline's own derivatives where available."""
    p = _pts(points)
    if len(p) < 3:
        return np.zeros(len(p))
    ds = np.hypot(*np.diff(p, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    keep = np.concatenate([[True], ds > 1e-12])
    p, s = p[keep], s[keep]
    if len(p) < 3:
        return np.zeros(len(p))
    dx = np.gradient(p[:, 0], s)
    dy = np.gradient(p[:, 1], s)
    ddx = np.gradient(dx, s)
    ddy = np.gradient(dy, s)
    return np.abs(dx * ddy - dy * ddx) / np.maximum((dx * dx + dy * dy) ** 1.5, 1e-12)


def max_curvature(points: np.ndarray) -> float:
    c = curvature(points)
    return float(c.max()) if len(c) else 0.0


def optimality_gap(length: float, optimal_length: float) -> float:
    """length / optimum - 1 (NaN when either is missing or the optimum is zero)."""
    if not (np.isfinite(length) and np.isfinite(optimal_length)) or optimal_length <= 0:
        return float("nan")
    return float(length / optimal_length - 1.0)


def dose_sufficiency(dose: np.ndarray, target: float | np.ndarray) -> float:
    """Mean over targets of min(H, H_target) / H_target, in [0, 1] (NaN with no targets):
    the continuous companion of coverage, without its knife edge at the threshold."""
    h = np.asarray(dose, dtype=float).ravel()
    t = np.broadcast_to(np.asarray(target, dtype=float), h.shape)
    if not np.all(np.isfinite(t)) or np.any(t <= 0):
        raise ValueError(f"target dose must be finite and > 0, got {target!r}")
    if np.any(np.isnan(h)) or np.any(h < 0):
        raise ValueError("dose must hold non-negative numbers")
    if h.size == 0:
        return float("nan")
    return float(np.mean(np.minimum(h, t) / t))


def dose_per_s(dose: np.ndarray, time_s: float) -> float:
    """Mean dose (J/m^2) per second of travel (NaN for no targets or no time)."""
    h = np.asarray(dose, dtype=float).ravel()
    time_s = float(time_s)
    if h.size == 0 or not np.isfinite(time_s) or time_s <= 0:
        return float("nan")
    return float(h.mean() / time_s)
