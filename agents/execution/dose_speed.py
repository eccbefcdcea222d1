"""Dose-optimal speed along a path: linear programs over the time spent on each segment.

The UV-C dose a face receives from a lamp moving along a fixed path is linear in the time the
lamp spends on each piece of the path (the dose model of :mod:`disinfect_env.disinfection`:
``H = sum_k E(L_k) dt``). Cut the path into N short segments of length ``l_i`` (default
0.1 m: 0.1 world units on a 1 m grid, 1 on a 0.1 m one) and let ``t_i`` be the time spent
on segment i; then

    H_j = sum_i A[j, i] t_i,     A[j, i] = mean irradiance of face j over segment i  [W/m^2]

with ``A`` from the env's own dose kernel (exact occlusion; the mean over ``n_sub`` points
evenly inside the segment), stored as a scipy sparse matrix (faces x segments). The speed on
segment i is ``l_i / t_i``, so the speed limit is the linear bound ``t_i >= l_i / v_max``; a
time above it is a slower pass or, below ``dwell_ratio * v_max``, a stop ("dwell") at the
segment's midpoint. Two linear programs (scipy ``linprog``, HiGHS):

* ``mode="min-time"``: minimise ``sum t_i`` subject to ``H_j >= (1 + margin) H_target`` for
  every face that the path can see at all (a row of A with a positive entry). Faces that no
  segment sees are reported in ``SpeedPlan.unseen``, never silently dropped. This LP is always
  feasible (a visible face can be dwelt on for as long as needed).
* ``mode="max-dose"``: maximise ``dose_sufficiency`` = mean over all faces of
  ``min(H_j, H_target) / H_target`` within ``sum t_i <= time_budget_s``, linearised with one
  auxiliary ``y_j in [0, 1]`` per face, ``y_j <= H_j / H_target``. Infeasible (ValueError)
  when the budget is below the full-speed traversal time.

Acceleration (a documented post-pass, not LP constraints): ``v^2`` changing by at most
``2 a_max ds`` is not linear in the times. After the LP, a forward and a backward pass lower
the segment speeds until consecutive segments respect ``a_max`` (from rest at the start, to
rest at the end, and to the dwell speed at every stop). The pass only lowers speeds, so every
segment time only grows and, the irradiance being non-negative, every dose constraint of the
LP still holds; the reported time is the time after the pass. In ``max-dose`` mode the budget
is then re-solved with the pass's overhead subtracted (a few rounds) so the final time stays
within the budget.

Sub-segment details the LP does not see (a stop at a segment midpoint instead of a slow pass
over the whole segment, the robot's tracking error) are what ``margin`` is for.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import csc_matrix, csr_matrix, diags, hstack, issparse, vstack
from scipy.sparse import eye as speye

from agents.execution.smoothing import SmoothedPath, smooth_path
from disinfect_env.checks import check_int, check_positive

__all__ = [
    "SEGMENT_M",
    "MODES",
    "SpeedPlan",
    "segment_boundaries",
    "irradiance_matrix",
    "min_time_lp",
    "max_sufficiency_lp",
    "acceleration_pass",
    "dose_optimal_profile",
    "make_dose_optimal_tracker",
]

MODES = ("min-time", "max-dose")
# default LP segment length, metres (0.1 world units on the paper's 1 m grids)
SEGMENT_M = 0.1


def _positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    # wrong types are a TypeError in this module's contract
    return check_positive(name, value, allow_zero=allow_zero, wrong_type=TypeError)


@dataclass
class SpeedPlan:
    """A time-parameterised path: segment boundaries, the time on each segment, stops.

    Attributes:
        s: (N + 1,) arc length of the segment boundaries, world units.
        points: (N + 1, 2) boundary points.
        lp_times: (N,) the LP's seconds per segment.
        times: (N,) seconds per segment after the acceleration pass (moving + dwell).
        move_speed: (N,) moving speed on each segment, world units per second.
        dwell_s: (N,) seconds of a stop at each segment's midpoint (0 = no stop).
        dose: (T,) predicted dose of every face, J/m^2 (A @ times).
        visible: (T,) faces that some segment sees.
        covered: (T,) faces whose predicted dose reaches the target.
        marked: (T,) faces the LP is required (min-time) or chose (max-dose, y = 1) to cover.
        unseen: indices of the faces that no segment sees (reported, not dropped).
        target_dose: H_target, J/m^2.
        mode: ``"min-time"`` or ``"max-dose"``.
        info: solver status, solve time, LP objective.
    """

    s: np.ndarray
    points: np.ndarray
    lp_times: np.ndarray
    times: np.ndarray
    move_speed: np.ndarray
    dwell_s: np.ndarray
    dose: np.ndarray
    visible: np.ndarray
    covered: np.ndarray
    marked: np.ndarray
    unseen: np.ndarray
    target_dose: float
    mode: str
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def total_time_s(self) -> float:
        return float(np.sum(self.times))

    @property
    def lp_time_s(self) -> float:
        return float(np.sum(self.lp_times))

    @property
    def coverage(self) -> float:
        """Predicted share of all faces at the target dose (1.0 without faces)."""
        return float(np.mean(self.covered)) if len(self.covered) else 1.0

    @property
    def dose_sufficiency(self) -> float:
        """Predicted mean of min(H, H_target) / H_target over all faces."""
        if not len(self.dose):
            return 1.0
        return float(np.mean(np.minimum(self.dose, self.target_dose) / self.target_dose))

    @property
    def lengths(self) -> np.ndarray:
        return np.diff(self.s)

    def stops(self) -> list[tuple[float, float]]:
        """(arc length, seconds) of every stop, in path order."""
        mid = 0.5 * (self.s[:-1] + self.s[1:])
        return [(float(mid[i]), float(self.dwell_s[i])) for i in np.flatnonzero(self.dwell_s > 0)]


# ---------------------------------------------------------------------------- geometry
def segment_boundaries(path_points: np.ndarray, s: np.ndarray | None = None,
                       segment_length: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Cut a sampled path into equal segments of at most ``segment_length`` arc length.

    Returns (s_b (N + 1,), points (N + 1, 2)); the points are interpolated on the samples.
    """
    pts = np.asarray(path_points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
        raise ValueError(f"path must be an (N >= 2, 2) array of points, got shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise ValueError("path points must be finite")
    seg = _positive("segment_length", segment_length)
    if s is None:
        d = np.diff(pts, axis=0)
        s = np.concatenate([[0.0], np.cumsum(np.hypot(d[:, 0], d[:, 1]))])
    s = np.asarray(s, dtype=float)
    total = float(s[-1])
    if not total > 0:
        raise ValueError("path has zero length")
    n = max(1, int(math.ceil(total / seg - 1e-9)))
    sb = np.linspace(0.0, total, n + 1)
    xy = np.column_stack([np.interp(sb, s, pts[:, 0]), np.interp(sb, s, pts[:, 1])])
    return sb, xy


def irradiance_matrix(dose_model, points: np.ndarray, n_sub: int = 2) -> csc_matrix:
    """(T, N) sparse mean irradiance (W/m^2) of every face over each of the N segments of the
    polyline ``points`` (N + 1, 2), from ``dose_model.irradiance`` (the env's exact kernel) at
    ``n_sub`` points evenly inside each segment (at fractions (k + 1/2) / n_sub)."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
        raise ValueError(f"points must be an (N + 1 >= 2, 2) array, got shape {pts.shape}")
    check_int("n_sub", n_sub, 1)
    n_t = int(dose_model.n_targets)
    n = len(pts) - 1
    frac = (np.arange(n_sub) + 0.5) / n_sub
    rows, cols, vals = [], [], []
    a, b = pts[:-1], pts[1:]
    for f in frac:
        q = a + f * (b - a)
        for i in range(n):
            e = dose_model.irradiance(q[i])
            nz = np.flatnonzero(e)
            if len(nz):
                rows.append(nz)
                cols.append(np.full(len(nz), i))
                vals.append(e[nz] / n_sub)
    if rows:
        r = np.concatenate(rows)
        c = np.concatenate(cols)
        v = np.concatenate(vals)
    else:
        r = c = np.zeros(0, dtype=np.int64)
        v = np.zeros(0)
    return csc_matrix((v, (r, c)), shape=(n_t, n))


def point_irradiance_matrix(dose_model, points: np.ndarray) -> csc_matrix:
    """(T, K) sparse irradiance (W/m^2) of every face from a lamp held at each of K points."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    rows, cols, vals = [], [], []
    for i, p in enumerate(pts):
        e = dose_model.irradiance(p)
        nz = np.flatnonzero(e)
        rows.append(nz)
        cols.append(np.full(len(nz), i))
        vals.append(e[nz])
    n_t = int(dose_model.n_targets)
    if not pts.size:
        return csc_matrix((n_t, 0))
    return csc_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(n_t, len(pts)),
    )


# ---------------------------------------------------------------------------- the two LPs
def _check_matrix(A, t_min: np.ndarray) -> csr_matrix:
    if not issparse(A):
        A = csr_matrix(np.asarray(A, dtype=float))
    A = csr_matrix(A, dtype=float)
    if A.shape[1] != len(t_min):
        raise ValueError(f"irradiance matrix has {A.shape[1]} columns for {len(t_min)} segments")
    if A.nnz and (not np.isfinite(A.data).all() or A.data.min() < 0):
        raise ValueError("irradiance must be finite and >= 0")
    return A


def min_time_lp(A, t_min: np.ndarray, required: np.ndarray,
                t_fixed: np.ndarray | None = None) -> tuple[np.ndarray, dict[str, Any]]:
    """min sum t  s.t.  A t >= required (rows with required > 0), t >= t_min.

    ``t_fixed`` (bool per column) pins t to t_min there. Rows with required > 0 and no positive
    entry among the free columns make the LP infeasible: ValueError naming them.
    Returns (t, info).
    """
    t_min = np.asarray(t_min, dtype=float)
    if t_min.ndim != 1 or len(t_min) == 0:
        raise ValueError("there must be at least one segment (t_min is empty)")
    if not np.isfinite(t_min).all() or t_min.min() < 0:
        raise ValueError("t_min must be finite and >= 0")
    A = _check_matrix(A, t_min)
    req = np.asarray(required, dtype=float)
    if req.shape != (A.shape[0],):
        raise ValueError(f"required must have shape ({A.shape[0]},), got {req.shape}")
    fixed = np.zeros(len(t_min), bool) if t_fixed is None else np.asarray(t_fixed, bool)
    base = A @ t_min
    need = np.flatnonzero((req > 0) & (base < req * (1 - 1e-12)))
    free = np.flatnonzero(~fixed)
    t = t_min.copy()
    info: dict[str, Any] = {"status": 0, "message": "trivial", "solve_time_s": 0.0}
    if len(need) == 0:
        return t, info
    sub = A[need][:, free].tocsr()
    reach = np.asarray(sub.sum(axis=1)).ravel() > 0
    if not reach.all():
        bad = need[~reach]
        raise ValueError(
            f"infeasible: {len(bad)} face(s) need dose but no free segment sees them "
            f"(first: {bad[:5].tolist()})"
        )
    # scale each row by its requirement: A t / req >= 1 (conditioning)
    scale = 1.0 / (req[need] - (A[need] @ np.where(fixed, t_min, 0.0)))
    sub = diags(scale) @ sub
    bounds = np.column_stack([t_min[free], np.full(len(free), np.inf)])
    t0 = time.perf_counter()
    res = linprog(np.ones(len(free)), A_ub=-sub, b_ub=-np.ones(len(need)), bounds=bounds,
                  method="highs")
    info = {"status": int(res.status), "message": str(res.message),
            "solve_time_s": time.perf_counter() - t0}
    if res.status != 0:
        raise ValueError(f"min-time LP failed: {res.message}")
    t[free] = np.maximum(res.x, t_min[free])
    return t, info


def max_sufficiency_lp(A, t_min: np.ndarray, target: float, budget_s: float,
                       t_fixed: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """max mean_j y_j  s.t.  y_j <= (A t)_j / target, 0 <= y <= 1, sum t <= budget, t >= t_min.

    Returns (t, y, info). ValueError if the budget is below sum(t_min).
    """
    t_min = np.asarray(t_min, dtype=float)
    if t_min.ndim != 1 or len(t_min) == 0:
        raise ValueError("there must be at least one segment (t_min is empty)")
    A = _check_matrix(A, t_min)
    target = _positive("target", target)
    budget = _positive("time_budget_s", budget_s)
    if budget < t_min.sum() * (1 - 1e-12):
        raise ValueError(
            f"infeasible: time_budget_s = {budget:.6g} s is below the full-speed traversal "
            f"time {t_min.sum():.6g} s"
        )
    n_t, n = A.shape
    fixed = np.zeros(n, bool) if t_fixed is None else np.asarray(t_fixed, bool)
    seen = np.flatnonzero(np.asarray(A.sum(axis=1)).ravel() > 0)
    m = len(seen)
    info: dict[str, Any] = {"status": 0, "message": "trivial", "solve_time_s": 0.0}
    if m == 0:
        return t_min.copy(), np.zeros(n_t), info
    As = A[seen] / target
    # variables [t (n), y (m)]; rows: y - As t <= 0 ; sum t <= budget
    top = hstack([-As, speye(m)])
    bottom = hstack([csr_matrix(np.ones((1, n))), csr_matrix((1, m))])
    a_ub = vstack([top, bottom]).tocsc()
    b_ub = np.concatenate([np.zeros(m), [budget]])
    t_hi = np.where(fixed, t_min, np.inf)
    bounds = np.vstack([np.column_stack([t_min, t_hi]), np.column_stack([np.zeros(m), np.ones(m)])])
    c = np.concatenate([np.zeros(n), -np.ones(m) / n_t])
    t0 = time.perf_counter()
    res = linprog(c, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    info = {"status": int(res.status), "message": str(res.message),
            "solve_time_s": time.perf_counter() - t0}
    if res.status != 0:
        raise ValueError(f"max-dose LP failed: {res.message}")
    t = np.maximum(res.x[:n], t_min)
    y = np.zeros(n_t)
    y[seen] = np.clip(res.x[n:], 0.0, 1.0)
    return t, y, info


# ---------------------------------------------------------------------------- acceleration
def acceleration_pass(lengths: np.ndarray, speed: np.ndarray, a_max: float,
                      v_start: float = 0.0, v_end: float = 0.0) -> np.ndarray:
    """Lower per-segment speeds so that consecutive segment speeds (taken at the segment
    midpoints) satisfy |v_{i+1}^2 - v_i^2| <= 2 a_max (l_i + l_{i+1}) / 2, starting from
    ``v_start`` at s = 0 and ending at ``v_end`` at the end. Only ever lowers a speed."""
    ln = np.asarray(lengths, dtype=float)
    w = np.asarray(speed, dtype=float) ** 2
    a = _positive("a_max", a_max)
    if len(w) == 0:
        return w
    gap = 0.5 * (ln[:-1] + ln[1:])
    w = w.copy()
    w[0] = min(w[0], v_start**2 + a * ln[0])
    for i in range(1, len(w)):
        w[i] = min(w[i], w[i - 1] + 2 * a * gap[i - 1])
    w[-1] = min(w[-1], v_end**2 + a * ln[-1])
    for i in range(len(w) - 2, -1, -1):
        w[i] = min(w[i], w[i + 1] + 2 * a * gap[i])
    return np.sqrt(np.maximum(w, 0.0))


def _times_from_lp(lengths: np.ndarray, t_lp: np.ndarray, v_max: float, a_max: float,
                   dwell_ratio: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times, move_speed, dwell_s) after turning slow segments into stops and the pass."""
    with np.errstate(divide="ignore"):
        u = np.where(t_lp > 0, lengths / t_lp, v_max)
    u = np.minimum(u, v_max)
    v_dwell = dwell_ratio * v_max
    stop = u < v_dwell * (1 - 1e-9)
    move = np.where(stop, v_dwell, u)
    dwell = np.where(stop, t_lp - lengths / v_dwell, 0.0)
    move = acceleration_pass(lengths, move, a_max)
    times = lengths / move + dwell
    return np.maximum(times, t_lp), move, dwell


# ---------------------------------------------------------------------------- profile
def dose_optimal_profile(
    path: SmoothedPath | np.ndarray,
    dose_model,
    *,
    v_max: float,
    a_max: float,
    mode: str = "min-time",
    time_budget_s: float | None = None,
    segment_length: float | None = None,
    margin: float = 0.02,
    dwell_ratio: float = 0.1,
    n_sub: int = 2,
    active_length: float | None = None,
    raise_budget: bool = False,
) -> SpeedPlan:
    """The dose-optimal time on every segment of ``path`` (module docstring).

    Args:
        path: a SmoothedPath or an (N, 2) polyline, world units.
        dose_model: a :class:`disinfect_env.disinfection.DoseModel` (its map, lamp and target).
        v_max, a_max: speed (world units/s) and acceleration (world units/s^2) limits.
        mode: ``"min-time"`` or ``"max-dose"`` (then ``time_budget_s`` is required).
        segment_length: LP segment length, world units (None: :data:`SEGMENT_M` metres,
            i.e. ``SEGMENT_M / cell_size``, so the LP's size follows the path's length in
            metres, not the map's resolution).
        margin: min-time asks for (1 + margin) H_target on every visible face.
        dwell_ratio: a segment slower than dwell_ratio * v_max becomes a stop at its midpoint.
        n_sub: irradiance sample points per segment.
        active_length: only the first ``active_length`` of arc length counts (the rest is
            driven at v_max and gives no dose: e.g. the part inside a nav env's goal radius).
        raise_budget: max-dose only. A ``time_budget_s`` below the path's least time (every
            segment at v_max, ramped from and to rest at ``a_max``; ``info["least_time_s"]``)
            is a ValueError by default; with True it is raised to the least time and
            ``info["budget_raised_from_s"]`` keeps the budget asked for. (A profile that
            starts and ends at a crawl instead of at rest, as the adaptive heuristic's does,
            can be a little faster than that on a path driven at v_max throughout.)
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    v_max = _positive("v_max", v_max)
    a_max = _positive("a_max", a_max)
    margin = _positive("margin", margin, allow_zero=True)
    dwell_ratio = _positive("dwell_ratio", dwell_ratio)
    if dwell_ratio >= 1:
        raise ValueError(f"dwell_ratio must be < 1, got {dwell_ratio}")
    if segment_length is None:
        segment_length = SEGMENT_M / float(dose_model.cell_size)
    if isinstance(path, SmoothedPath):
        sb, pts = segment_boundaries(path.points, path.s, segment_length)
    else:
        sb, pts = segment_boundaries(path, None, segment_length)
    lengths = np.diff(sb)
    t_min = lengths / v_max
    A = irradiance_matrix(dose_model, pts, n_sub=n_sub).tocsr()
    fixed = None
    if active_length is not None:
        mid = 0.5 * (sb[:-1] + sb[1:])
        fixed = mid > float(active_length)
        A = (A @ diags((~fixed).astype(float))).tocsr()
    target = float(dose_model.uv.target_dose)
    visible = np.asarray(A.sum(axis=1)).ravel() > 0
    info: dict[str, Any] = {"n_segments": len(lengths), "nnz": int(A.nnz)}
    t0 = time.perf_counter()
    if mode == "min-time":
        required = np.where(visible, target * (1.0 + margin), 0.0)
        t_lp, lp_info = min_time_lp(A, t_min, required, fixed)
        times, move, dwell = _times_from_lp(lengths, t_lp, v_max, a_max, dwell_ratio)
        marked = visible.copy()
    else:
        if time_budget_s is None:
            raise ValueError("mode='max-dose' needs time_budget_s")
        budget = _positive("time_budget_s", time_budget_s)
        least = float(np.sum(lengths / acceleration_pass(lengths, np.full(len(lengths), v_max),
                                                         a_max)))
        info["least_time_s"] = least
        if budget < least:
            if not raise_budget:
                raise ValueError(
                    f"infeasible: time_budget_s = {budget:.6g} s is below this path's least "
                    f"time {least:.6g} s (v_max throughout, ramped from and to rest at a_max)"
                )
            info["budget_raised_from_s"] = budget
            budget = least
        def solve(b_lp):
            t_lp, y, lp_info = max_sufficiency_lp(A, t_min, target, b_lp, fixed)
            return (t_lp, y, lp_info, *_times_from_lp(lengths, t_lp, v_max, a_max, dwell_ratio))

        tol = 1e-6 * budget
        b = budget
        for _ in range(6):
            t_lp, y, lp_info, times, move, dwell = sol = solve(b)
            over = times.sum() - budget
            if over <= tol:
                break
            if b - over >= t_min.sum():
                b -= over
                continue
            # the overrun step would go below the full-speed time: bisect the LP's budget
            # between the full-speed profile (it fits: budget >= least) and b (it does not)
            lo, hi = float(t_min.sum()), b
            sol = solve(lo)
            for _ in range(30):
                if hi - lo <= 1e-4 * budget:
                    break
                mid = 0.5 * (lo + hi)
                cand = solve(mid)
                if cand[3].sum() - budget <= tol:
                    lo, sol = mid, cand
                else:
                    hi = mid
            t_lp, y, lp_info, times, move, dwell = sol
            break
        marked = y >= 1 - 1e-7
        info["budget_s"] = budget
    info.update(lp_info)
    info["total_solve_time_s"] = time.perf_counter() - t0
    dose = A @ times
    return SpeedPlan(
        s=sb, points=pts, lp_times=t_lp, times=times, move_speed=move, dwell_s=dwell,
        dose=dose, visible=visible, covered=dose >= target * (1 - 1e-9), marked=marked,
        unseen=np.flatnonzero(~visible), target_dose=target, mode=mode, info=info,
    )


def sample_speeds(plan: SpeedPlan, s_samples: np.ndarray) -> np.ndarray:
    """Speed command at arc lengths ``s_samples``: the moving speed of the segment holding it,
    the lower of the two at a boundary (world units per second)."""
    s = np.asarray(s_samples, dtype=float)
    k = np.clip(np.searchsorted(plan.s, s, side="right") - 1, 0, len(plan.move_speed) - 1)
    kl = np.clip(np.searchsorted(plan.s, s, side="left") - 1, 0, len(plan.move_speed) - 1)
    return np.minimum(plan.move_speed[k], plan.move_speed[kl])


# ---------------------------------------------------------------------------- tracker
def make_dose_optimal_tracker(
    env,
    waypoints: np.ndarray,
    tracker: dict | None = None,
    mode: str = "min-time",
    time_budget_s: float | None = None,
    *,
    segment_length: float | None = None,
    margin: float = 0.02,
    dwell_ratio: float = 0.1,
    smooth: bool = True,
):
    """A :class:`~agents.execution.tracking.ProfileTracker` that drives ``waypoints``
    (spline-smoothed
    unless ``smooth=False``) in ``env`` at the dose-optimal speed profile.

    ``tracker`` holds TrackerConfig overrides (kmax, c, a_max, lookahead, ...). With
    ``mode="max-dose"`` and no ``time_budget_s`` the budget is the travel time of the paper's
    adaptive profile on the same smoothed path (``agents.execution.speed.speed_profile`` as
    PathTracker builds it): same time, more dose. The LP ramps from and to rest at
    ``min(tracker a_max, half the robot's)``, the heuristic from and to a crawl at the
    tracker's a_max, so on a path that the heuristic drives at v_max throughout it can be
    faster than this profile can be; the budget is then raised to the path's least time
    (``speed_plan.info["least_time_s"]``) and ``info["budget_raised_from_s"]`` holds the
    heuristic's time. In a nav env, whose episode ends within ``goal_tolerance`` of the goal
    (the path's end, which :func:`~agents.execution.executors.execute_path` resets the env
    to), the part of the path inside that radius gives no dose in the LP. The returned
    tracker has ``.path`` (SmoothedPath) and ``.speed_plan`` (:class:`SpeedPlan`).
    """
    from dataclasses import replace

    from agents.execution.tracking import (
        ProfileTracker,
        TrackerConfig,
        adaptive_run,
        driven_samples,
        polyline_samples,
        smoothing_config,
    )

    u = env.unwrapped
    cfg = TrackerConfig(**{"adaptive_speed": False, "smooth": smooth, **(tracker or {})})
    wp = np.asarray(waypoints, dtype=float)
    if wp.ndim != 2 or wp.shape[1] != 2 or len(wp) < 2:
        raise ValueError(f"waypoints must be a (K >= 2, 2) array, got shape {wp.shape}")
    cell = float(u.grid.cell_size)
    if cfg.smooth:
        path = smooth_path(wp, smoothing_config(cfg, u.grid.cell_size, u.clearance),
                           boxes=u.grid.boxes)
    else:
        path = polyline_samples(wp)
    v_max = float(u.robot_config.v_max) / cell
    # plan at most at half the robot's acceleration limit (room for the tracker to follow);
    # the tracker brakes at the robot's own limit
    a_robot = float(u.robot_config.a_max)
    a_max = min(float(cfg.a_max), 0.5 * a_robot) / cell
    auto_budget = mode == "max-dose" and time_budget_s is None
    if auto_budget:
        _, time_budget_s = adaptive_run(env, wp, cfg)
    active = None
    if not getattr(u, "room_mission", False):
        # the goal is the path's end (the env is reset to it after the tracker is built)
        active = float(path.s[driven_samples(env, path.points, wp[-1]) - 1])
    plan = dose_optimal_profile(
        path, u.dose_model, v_max=v_max, a_max=a_max, mode=mode, time_budget_s=time_budget_s,
        segment_length=segment_length, margin=margin, dwell_ratio=dwell_ratio,
        active_length=active, raise_budget=auto_budget,
    )
    track_cfg = replace(cfg, a_max=a_robot) if math.isfinite(a_robot) else cfg
    pol = ProfileTracker.for_env(env, path, plan.s, plan.move_speed, plan.stops(), track_cfg)
    pol.speed_plan = plan
    return pol
