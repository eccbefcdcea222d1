"""Segmented cubic B-spline corner smoothing (paper Sec. 3.1, Eq. 9-15).

Reference: "A Nature-Inspired Algorithm to Adaptively Safe Navigation of a Covid-19
Disinfection Robot", Section 3.1 (segmented cubic B-spline path smoother), which follows the
segmented corner-smoothing idea of Yang & Sukkarieh ("cubic B-spline corner smoothing with
G2 continuity"): every corner of a polyline is replaced *separately* by a short curve, and the
straight segments between the corners are kept as they are.

The curve at an interior waypoint ``W`` with incoming unit direction ``u_in`` (of the line
``W_{i-1} W_i``) and outgoing unit direction ``u_out`` (of ``W_i W_{i+1}``) is a cubic
B-spline (degree 3, order k = 4; Eq. 9) with the five control points of Eq. 12::

    P1 = W - (1 + c) d2 u_in      P2 = W - d2 u_in      P3 = W
    P4 = W + d2 u_out             P5 = W + (1 + c) d2 u_out

and the clamped knot vector ``[0, 0, 0, 0, 0.5, 1, 1, 1, 1]``. The basis functions are
evaluated with the Cox-de Boor recursion of Eq. 10-11 (with the 0/0 = 0 convention); their
derivatives are analytic, so the curvature is exact up to floating point.

Why the join is G2: the curve is clamped, so it starts at P1 with tangent along P2 - P1 (the
incoming line) and ends at P5 with tangent along P5 - P4 (the outgoing line). P1, P2, P3 are
collinear, and so are P3, P4, P5, hence the curvature is exactly zero at P1 and P5, the same as
the straight lines it joins: tangent and curvature are continuous (G2).

Angle convention (``phi``): ``phi`` is **half of the heading change** at the corner, i.e. half of
the angle between the direction vectors ``u_in`` and ``u_out`` (0 for a straight line, pi/2 for
a full reversal). The paper writes phi = alpha / 2 with alpha "the corner angle"; for the
control points of Eq. 12 the closed forms below hold when alpha is the angle between the two
direction vectors (equivalently pi minus the interior angle at W). With this convention and
the knot vector above (the curve passes through C(0.5) = (P2 + 2 P3 + P4) / 4):

    Eq. 13   epsilon = d2 sin(phi) / 2                  distance from W to the curve
    Eq. 14   K_max   = 4 sin(phi) / (3 d2 cos^2(phi))   maximum curvature, reached at C(0.5)

The smoothing length d2 is chosen from the robot's curvature limit by inverting Eq. 14,
``d2 = 4 sin(phi) / (3 K_max cos^2(phi))``; Eq. 15 then gives the corner deviation.

Why ``0 < c <= 1``: the curvature at u = 0.5 depends only on P2, P3, P4 (so it does not depend
on c), but the curvature elsewhere does. For c <= 1 the curvature is maximal at u = 0.5 and
Eq. 14 is the exact maximum. For c > 1 the single peak splits into two off-centre peaks that
exceed Eq. 14 (about +3 % at c = 1.5 for small angles), so Eq. 14 would no longer bound the
curvature and the configured limit would be violated. ``SmoothingConfig`` therefore rejects
c > 1 (``tests/test_smoothing.py`` demonstrates the violation numerically).

Shrinking: if ``(1 + c) d2`` exceeds half of an adjacent segment (so two corners would overlap),
d2 is reduced to fit; if obstacle boxes are given and the sampled corner curve is not
collision-free at the configured clearance, d2 is reduced further (geometric shrinking and then
bisection) until it is. Whenever the final d2 is smaller than the Eq. 14 value, the corner's
curvature exceeds the configured limit and ``CornerInfo.breaks_kmax`` is True. If no positive
d2 is collision-free (the raw corner itself is blocked), or the corner is a full reversal, the
corner is left sharp (``d2 = 0``, infinite curvature).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from disinfect_env.checks import check_int, check_positive, check_real
from disinfect_env.geometry import segments_free

__all__ = [
    "KNOTS",
    "DEGREE",
    "SmoothingConfig",
    "CornerInfo",
    "SmoothedPath",
    "smooth_path",
    "bspline_basis",
    "corner_control_points",
    "evaluate_corner",
    "corner_deviation",
    "corner_max_curvature",
    "d2_for_curvature",
]

#: Knot vector of the corner spline (Sec. 3.1), clamped with one interior knot at 0.5.
KNOTS = np.array([0.0, 0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 1.0])
#: Degree of the corner spline (order k = 4 in the paper's notation).
DEGREE = 3

_TURN_TOL = 1e-6  # rad; heading changes at or below this are "collinear" (metrics.py rule)
_REVERSAL_TOL = 1e-9  # rad; within this of pi the corner is a reversal and is left sharp
_DENSE_U = 2001  # parameter samples used to measure the maximum curvature (includes 0.5)
_JOIN_TOL = 1e-12  # straight pieces shorter than this (between touching corners) are skipped
_MIN_CORNER_INTERVALS = 16  # fewest sample intervals on any corner curve
_SHRINK = 0.7  # geometric shrink factor for the collision search
_MAX_SHRINK_STEPS = 60
_BISECT_STEPS = 12


# --------------------------------------------------------------------------------------
# configuration and results
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SmoothingConfig:
    """Parameters of the corner smoother.

    Attributes:
        kmax: maximum curvature the robot can follow, 1 / world unit (> 0). The smoothing
            length of every corner is chosen so that Eq. 14 equals this value.
        c: smoothing length ratio d1 / d2 of Eq. 12, ``0 < c <= 1``. Beyond 1 the curvature
            maximum leaves the corner point and Eq. 14 no longer bounds it.
        samples_per_unit: sampling density (samples per world unit of arc length) of the
            dense output, on straight segments and corner curves alike (>= 1).
        clearance: distance the corner curves must keep from the obstacle boxes, when boxes
            are given to :func:`smooth_path` (>= 0; 0 means "must not touch").
    """

    kmax: float = 1.0
    c: float = 0.5
    samples_per_unit: int = 20
    clearance: float = 0.0

    def __post_init__(self) -> None:
        check_positive("kmax", self.kmax)
        check_real("c", self.c)
        if not 0.0 < self.c <= 1.0:
            raise ValueError(
                f"c (smoothing length ratio d1/d2) must satisfy 0 < c <= 1, got {self.c}: "
                "for c > 1 the curvature maximum moves off the corner and Eq. 14 no longer "
                "bounds the curvature"
            )
        check_int("samples_per_unit", self.samples_per_unit, 1)
        check_positive("clearance", self.clearance, allow_zero=True)


@dataclass(frozen=True)
class CornerInfo:
    """One smoothed corner.

    Attributes:
        index: index of the corner waypoint in the waypoints given to :func:`smooth_path`.
        phi: half of the heading change at the corner, rad, in (0, pi/2].
        d2: smoothing length actually used (0 for a corner left sharp).
        d2_nominal: the d2 from inverting Eq. 14 at the configured kmax.
        s_start: arc length of P1 along the smoothed path (the curve starts here).
        s_end: arc length of P5 (the curve ends here).
        kmax_measured: maximum |curvature| of the spline, measured numerically.
        kmax_bound: Eq. 14 at the used d2 (inf for a sharp corner).
        breaks_kmax: True when d2 had to shrink so that Eq. 14 exceeds the configured kmax.
        deviation: Eq. 13, the distance from the waypoint to the curve.
        turn: signed heading change, rad (positive = left / counter-clockwise).
        control: (5, 2) control points P1..P5 of Eq. 12 (all equal to W for a sharp corner).
    """

    index: int
    phi: float
    d2: float
    d2_nominal: float
    s_start: float
    s_end: float
    kmax_measured: float
    kmax_bound: float
    breaks_kmax: bool
    deviation: float
    turn: float
    control: np.ndarray = field(repr=False, compare=False)


@dataclass
class SmoothedPath:
    """Dense samples of a corner-smoothed polyline.

    Attributes:
        points: (N, 2) samples along the whole path (straights and corner curves).
        s: (N,) arc length at each sample (cumulative chord length, s[0] = 0).
        curvature: (N,) signed curvature (positive = turning left); 0 on straight parts,
            inf at a corner that had to be left sharp.
        heading: (N,) tangent direction, rad in (-pi, pi].
        corners: one :class:`CornerInfo` per turning waypoint, in path order.
        waypoints: (K, 2) the waypoints that were smoothed.
    """

    points: np.ndarray
    s: np.ndarray
    curvature: np.ndarray
    heading: np.ndarray
    corners: list[CornerInfo]
    waypoints: np.ndarray

    @property
    def length(self) -> float:
        """Arc length of the sampled path, world units."""
        return float(self.s[-1]) if len(self.s) else 0.0

    @property
    def max_curvature(self) -> float:
        """Largest |curvature| over the path (the corners' measured maxima; 0 if straight)."""
        sampled = float(np.max(np.abs(self.curvature))) if len(self.curvature) else 0.0
        return max([sampled] + [c.kmax_measured for c in self.corners])

    def control_points(self) -> list[np.ndarray]:
        """The (5, 2) control points of every corner, for plotting."""
        return [c.control.copy() for c in self.corners]

    def corner_mask(self) -> np.ndarray:
        """(N,) bool, True on samples with s in some corner's [s_start, s_end]."""
        mask = np.zeros(len(self.s), dtype=bool)
        for c in self.corners:
            mask |= (self.s >= c.s_start) & (self.s <= c.s_end)
        return mask

    def point_at(self, s_query: float | np.ndarray) -> np.ndarray:
        """Position(s) at arc length(s) ``s_query`` (linear between samples, clipped)."""
        q = np.clip(np.asarray(s_query, dtype=float), 0.0, self.length)
        x = np.interp(q, self.s, self.points[:, 0])
        y = np.interp(q, self.s, self.points[:, 1])
        return np.stack([x, y], axis=-1)


# --------------------------------------------------------------------------------------
# B-spline primitives (Eq. 9-11) and closed forms (Eq. 13-14)
# --------------------------------------------------------------------------------------


def _safe_div(num: np.ndarray | float, den: np.ndarray | float) -> np.ndarray:
    num = np.asarray(num, dtype=float)
    den = np.asarray(den, dtype=float)
    out = np.zeros(np.broadcast(num, den).shape)
    np.divide(num, den, out=out, where=den != 0)  # 0/0 = 0 convention of Eq. 10
    return out


def bspline_basis(
    u: float | np.ndarray,
    knots: np.ndarray = KNOTS,
    degree: int = DEGREE,
    deriv: int = 0,
) -> np.ndarray:
    """Basis functions (or their ``deriv``-th derivatives) at parameters ``u``.

    Cox-de Boor recursion (Eq. 10-11) with the 0/0 = 0 convention; derivatives use
    ``N'_{i,p} = p N_{i,p-1} / (t_{i+p} - t_i) - p N_{i+1,p-1} / (t_{i+p+1} - t_{i+1})``.
    Spans are half-open except the last one, which includes the end knot.

    Returns an array of shape (len(u), len(knots) - degree - 1); ``C(u) = B @ P``.
    """
    t = np.asarray(knots, dtype=float)
    uu = np.atleast_1d(np.asarray(u, dtype=float))
    if deriv < 0 or deriv > degree:
        raise ValueError(f"deriv must be in [0, {degree}], got {deriv}")
    # degree 0 (Eq. 11), half-open spans; the end knot belongs to the last non-empty span
    n0 = ((t[:-1][None, :] <= uu[:, None]) & (uu[:, None] < t[1:][None, :])).astype(float)
    last = int(np.nonzero(t[:-1] < t[1:])[0][-1])
    at_end = uu >= t[last + 1]
    n0[at_end] = 0.0
    n0[at_end, last] = 1.0
    basis = n0
    value_steps = degree - deriv
    for q in range(degree):  # raise degree q -> q + 1
        i = np.arange(basis.shape[1] - 1)
        left_den = t[i + q + 1] - t[i]
        right_den = t[i + q + 2] - t[i + 1]
        if q < value_steps:
            left = _safe_div(uu[:, None] - t[i][None, :], left_den[None, :])
            right = _safe_div(t[i + q + 2][None, :] - uu[:, None], right_den[None, :])
        else:
            left = np.broadcast_to(_safe_div(q + 1.0, left_den), (len(uu), len(i)))
            right = np.broadcast_to(-_safe_div(q + 1.0, right_den), (len(uu), len(i)))
        basis = left * basis[:, :-1] + right * basis[:, 1:]
    return basis


@lru_cache(maxsize=64)
def _basis_on_grid(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    u = np.linspace(0.0, 1.0, n)
    b = [bspline_basis(u, KNOTS, DEGREE, d) for d in range(3)]
    for arr in b:
        arr.setflags(write=False)
    u.setflags(write=False)
    return u, b[0], b[1], b[2]


def corner_control_points(
    w: np.ndarray, u_in: np.ndarray, u_out: np.ndarray, d2: float, c: float
) -> np.ndarray:
    """The five control points of Eq. 12, shape (5, 2)."""
    w = np.asarray(w, dtype=float)
    u_in = np.asarray(u_in, dtype=float)
    u_out = np.asarray(u_out, dtype=float)
    return np.stack(
        [
            w - (1.0 + c) * d2 * u_in,
            w - d2 * u_in,
            w,
            w + d2 * u_out,
            w + (1.0 + c) * d2 * u_out,
        ]
    )


def _curvature(d1: np.ndarray, dd: np.ndarray) -> np.ndarray:
    cross = d1[:, 0] * dd[:, 1] - d1[:, 1] * dd[:, 0]
    speed = np.hypot(d1[:, 0], d1[:, 1])
    return _safe_div(cross, speed**3)


def evaluate_corner(
    control: np.ndarray, u: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points, tangent headings and signed curvatures of a corner spline at ``u``.

    Returns ``(points (M, 2), heading (M,), curvature (M,))`` for the spline with the given
    (5, 2) control points and the knot vector :data:`KNOTS`.
    """
    control = np.asarray(control, dtype=float)
    uu = np.atleast_1d(np.asarray(u, dtype=float))
    pts = bspline_basis(uu, KNOTS, DEGREE, 0) @ control
    d1 = bspline_basis(uu, KNOTS, DEGREE, 1) @ control
    dd = bspline_basis(uu, KNOTS, DEGREE, 2) @ control
    return pts, np.arctan2(d1[:, 1], d1[:, 0]), _curvature(d1, dd)


def corner_deviation(phi: float, d2: float) -> float:
    """Eq. 13: distance from the corner waypoint to the curve, ``d2 sin(phi) / 2``."""
    return d2 * math.sin(phi) / 2.0


def corner_max_curvature(phi: float, d2: float) -> float:
    """Eq. 14: maximum curvature ``4 sin(phi) / (3 d2 cos^2(phi))`` (inf if d2 = 0)."""
    if d2 <= 0.0:
        return math.inf
    cos2 = math.cos(phi) ** 2
    return math.inf if cos2 == 0.0 else 4.0 * math.sin(phi) / (3.0 * d2 * cos2)


def d2_for_curvature(phi: float, kmax: float) -> float:
    """Eq. 14 inverted: the d2 whose maximum curvature is ``kmax``."""
    cos2 = math.cos(phi) ** 2
    return math.inf if cos2 == 0.0 else 4.0 * math.sin(phi) / (3.0 * kmax * cos2)


# --------------------------------------------------------------------------------------
# one corner
# --------------------------------------------------------------------------------------


class _UnitCorner:
    """The corner shape for d2 = 1, relative to W; the real curve is ``W + d2 * shape``.

    Eq. 12 is linear in d2, so the curve scales with d2 about W: lengths scale by d2 and
    curvatures by 1 / d2. This lets the collision search try many d2 cheaply.
    """

    def __init__(self, u_in: np.ndarray, u_out: np.ndarray, c: float) -> None:
        self.control = corner_control_points(np.zeros(2), u_in, u_out, 1.0, c)
        u, b0, b1, b2 = _basis_on_grid(_DENSE_U)
        d1 = b1 @ self.control
        k = np.abs(_curvature(d1, b2 @ self.control))
        self.kmax = self._refine_kmax(u, k)
        # arc length on the first half (the curve is mirror-symmetric about u = 0.5)
        half = u <= 0.5
        pts = (b0 @ self.control)[half]
        seg = np.hypot(*np.diff(pts, axis=0).T)
        self._u_half = u[half]
        self._s_half = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = 2.0 * float(self._s_half[-1])

    def _refine_kmax(self, u: np.ndarray, k: np.ndarray) -> float:
        """Max |curvature|: a dense grid, then a fine grid between the peak's neighbours."""
        j = int(np.argmax(k))
        lo, hi = float(u[max(j - 1, 0)]), float(u[min(j + 1, len(u) - 1)])
        _, _, fine = evaluate_corner(self.control, np.linspace(lo, hi, 401))
        return max(float(k[j]), float(np.max(np.abs(fine))))

    def sample_u(self, n_half: int) -> np.ndarray:
        """Parameters at 2 * n_half + 1 arc-length-uniform positions, u = 0.5 exactly mid."""
        targets = np.linspace(0.0, self._s_half[-1], n_half + 1)
        first = np.interp(targets, self._s_half, self._u_half)
        first[0], first[-1] = 0.0, 0.5
        return np.concatenate([first, 1.0 - first[-2::-1]])


def _corner_samples(
    w: np.ndarray, unit: _UnitCorner, d2: float, spu: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n_intervals = max(_MIN_CORNER_INTERVALS, math.ceil(unit.length * d2 * spu))
    n_half = (n_intervals + 1) // 2
    u = unit.sample_u(n_half)
    pts, heading, kappa = evaluate_corner(unit.control, u)
    return w + d2 * pts, heading, kappa / d2


def _corner_free(
    w: np.ndarray,
    unit: _UnitCorner,
    d2: float,
    spu: int,
    boxes: np.ndarray,
    clearance: float,
) -> bool:
    pts, _, _ = _corner_samples(w, unit, d2, spu)
    chord = float(np.max(np.hypot(*np.diff(pts, axis=0).T)))
    # the true curve bulges at most kmax h^2 / 8 (the sagitta) off its chords
    margin = unit.kmax / d2 * chord**2 / 8.0
    return bool(np.all(segments_free(pts[:-1], pts[1:], boxes, clearance + margin)))


def _largest_free_d2(
    w: np.ndarray,
    unit: _UnitCorner,
    d2: float,
    spu: int,
    boxes: np.ndarray,
    clearance: float,
) -> float:
    """Largest d2 <= the given one whose corner curve is collision-free (0 if none)."""
    if _corner_free(w, unit, d2, spu, boxes, clearance):
        return d2
    bad = d2
    good = 0.0
    trial = d2
    for _ in range(_MAX_SHRINK_STEPS):
        trial *= _SHRINK
        if _corner_free(w, unit, trial, spu, boxes, clearance):
            good = trial
            break
        bad = trial
    if good == 0.0:
        return 0.0
    for _ in range(_BISECT_STEPS):
        mid = 0.5 * (good + bad)
        if _corner_free(w, unit, mid, spu, boxes, clearance):
            good = mid
        else:
            bad = mid
    return good


# --------------------------------------------------------------------------------------
# whole path
# --------------------------------------------------------------------------------------


def _clean_waypoints(waypoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop repeated and collinear interior points; return (points, original indices).

    Collinear points are not corners, and dropping them lets a neighbouring corner use the
    whole straight run (not just the piece up to the collinear point) for its curve.
    """
    wp = np.asarray(waypoints, dtype=float)
    if wp.ndim != 2 or wp.shape[1] != 2 or len(wp) < 1:
        raise ValueError(f"waypoints must have shape (K, 2) with K >= 1, got {wp.shape}")
    if not np.all(np.isfinite(wp)):
        raise ValueError("waypoints must be finite (no NaN or inf)")
    distinct = [0]
    for i in range(1, len(wp)):
        if np.hypot(*(wp[i] - wp[distinct[-1]])) > 1e-12:
            distinct.append(i)
    keep = [distinct[0]]
    for j, i in enumerate(distinct[1:-1], start=1):
        a = wp[i] - wp[keep[-1]]
        b = wp[distinct[j + 1]] - wp[i]
        turn = math.atan2(a[0] * b[1] - a[1] * b[0], float(a @ b))
        if abs(turn) > _TURN_TOL:
            keep.append(i)
    if len(distinct) > 1:
        keep.append(distinct[-1])
    idx = np.asarray(keep, dtype=int)
    return wp[idx], idx


def _line_samples(a: np.ndarray, b: np.ndarray, spu: int) -> np.ndarray:
    n = max(1, math.ceil(float(np.hypot(*(b - a))) * spu))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    return a + t * (b - a)


def smooth_path(
    waypoints: np.ndarray,
    config: SmoothingConfig = SmoothingConfig(),  # noqa: B008 (immutable default)
    boxes: np.ndarray | None = None,
) -> SmoothedPath:
    """Smooth every corner of a polyline with a segmented cubic B-spline (Sec. 3.1).

    Args:
        waypoints: (K, 2) polyline, world coordinates (repeated points are ignored).
        config: curvature limit, smoothing ratio, sampling density and clearance.
        boxes: optional (B, 4) obstacle rectangles ``[xmin, ymin, xmax, ymax]`` (or any
            object with a ``boxes`` attribute, such as a ``GridMap``). When given, every
            corner curve keeps more than ``config.clearance`` from them, shrinking d2 as
            needed. The straight parts are the input's own segments and are not checked.

    Returns:
        A :class:`SmoothedPath` with dense samples, arc length, curvature, heading and one
        :class:`CornerInfo` per corner.
    """
    if boxes is not None:
        boxes = np.asarray(getattr(boxes, "boxes", boxes), dtype=float).reshape(-1, 4)
    wp, orig_idx = _clean_waypoints(waypoints)
    spu = config.samples_per_unit
    c = config.c

    if len(wp) == 1:
        return SmoothedPath(
            points=wp.copy(),
            s=np.zeros(1),
            curvature=np.zeros(1),
            heading=np.zeros(1),
            corners=[],
            waypoints=np.asarray(waypoints, dtype=float).copy(),
        )

    seg = np.diff(wp, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    dirs = seg / seg_len[:, None]
    seg_heading = np.arctan2(dirs[:, 1], dirs[:, 0])

    # --- choose d2 for each turning waypoint --------------------------------------------
    plans: list[dict] = []
    for i in range(1, len(wp) - 1):
        u_in, u_out = dirs[i - 1], dirs[i]
        cross = u_in[0] * u_out[1] - u_in[1] * u_out[0]
        turn = math.atan2(cross, float(u_in @ u_out))
        if abs(turn) <= _TURN_TOL:  # pragma: no cover - removed by _clean_waypoints
            continue
        phi = float(abs(turn) / 2.0)
        d2_nominal = d2_for_curvature(phi, config.kmax)
        if abs(turn) >= math.pi - _REVERSAL_TOL:
            plans.append(dict(i=i, phi=phi, turn=turn, d2=0.0, d2n=d2_nominal, unit=None))
            continue
        d2_fit = min(seg_len[i - 1], seg_len[i]) / (2.0 * (1.0 + c))
        d2 = min(d2_nominal, d2_fit)
        unit = _UnitCorner(u_in, u_out, c)
        if boxes is not None and len(boxes):
            d2 = _largest_free_d2(wp[i], unit, d2, spu, boxes, config.clearance)
        plans.append(dict(i=i, phi=phi, turn=turn, d2=float(d2), d2n=d2_nominal, unit=unit))

    # --- assemble the dense samples -----------------------------------------------------
    pieces_pts: list[np.ndarray] = []
    pieces_head: list[np.ndarray] = []
    pieces_kappa: list[np.ndarray] = []
    spans: list[tuple[int, int]] = []  # sample index range of each corner (P1, P5)
    n_total = 0

    def add(pts: np.ndarray, head: np.ndarray, kappa: np.ndarray) -> tuple[int, int]:
        nonlocal n_total
        if n_total:  # the first sample repeats the previous piece's last one
            pts, head, kappa = pts[1:], head[1:], kappa[1:]
        start = n_total - 1 if n_total else 0
        pieces_pts.append(pts)
        pieces_head.append(head)
        pieces_kappa.append(kappa)
        n_total += len(pts)
        return start, n_total - 1

    cursor = wp[0]
    for plan in plans:
        i, d2 = plan["i"], plan["d2"]
        p1 = wp[i] - (1.0 + c) * d2 * dirs[i - 1]
        if np.hypot(*(p1 - cursor)) > _JOIN_TOL:
            line = _line_samples(cursor, p1, spu)
            add(line, np.full(len(line), seg_heading[i - 1]), np.zeros(len(line)))
        elif n_total == 0:
            add(cursor[None, :], np.array([seg_heading[i - 1]]), np.zeros(1))
        if d2 > 0.0:
            pts, head, kappa = _corner_samples(wp[i], plan["unit"], d2, spu)
            pts[0], pts[-1] = p1, wp[i] + (1.0 + c) * d2 * dirs[i]  # exact joins
            kappa[0] = kappa[-1] = 0.0  # exactly zero (collinear control points)
            spans.append(add(pts, head, kappa))
        else:  # sharp corner: the straight ends at W; that sample gets infinite curvature
            pieces_kappa[-1] = pieces_kappa[-1].copy()
            pieces_kappa[-1][-1] = math.inf
            spans.append((n_total - 1, n_total - 1))
        cursor = wp[i] + (1.0 + c) * d2 * dirs[i]
    if np.hypot(*(wp[-1] - cursor)) > _JOIN_TOL or n_total == 0:
        line = _line_samples(cursor, wp[-1], spu)
        add(line, np.full(len(line), seg_heading[-1]), np.zeros(len(line)))

    points = np.concatenate(pieces_pts)
    heading = np.concatenate(pieces_head)
    curvature = np.concatenate(pieces_kappa)
    steps = np.hypot(*np.diff(points, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(steps)])

    corners: list[CornerInfo] = []
    for plan, (a, b) in zip(plans, spans, strict=True):
        i, d2, phi = plan["i"], plan["d2"], plan["phi"]
        unit = plan["unit"]
        if d2 > 0.0:
            k_meas = float(unit.kmax / d2)
            control = corner_control_points(wp[i], dirs[i - 1], dirs[i], d2, c)
        else:
            k_meas = math.inf
            control = np.repeat(wp[i][None, :], 5, axis=0)
        bound = corner_max_curvature(phi, d2)
        corners.append(
            CornerInfo(
                index=int(orig_idx[i]),
                phi=phi,
                d2=d2,
                d2_nominal=plan["d2n"],
                s_start=float(s[a]),
                s_end=float(s[b]),
                kmax_measured=k_meas,
                kmax_bound=float(bound),
                breaks_kmax=bool(bound > config.kmax * (1.0 + 1e-9)),
                deviation=float(corner_deviation(phi, d2)),
                turn=float(plan["turn"]),
                control=control,
            )
        )
    return SmoothedPath(
        points=points,
        s=s,
        curvature=curvature,
        heading=heading,
        corners=corners,
        waypoints=np.asarray(waypoints, dtype=float).copy(),
    )
