"""Segmented cubic B-spline corner smoothing against the paper's closed forms (Eq. 12-14)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import BSpline

from agents.execution.smoothing import (
    KNOTS,
    SmoothingConfig,
    bspline_basis,
    smooth_path,
)
from disinfect_env.geometry import points_distance, segments_free
from disinfect_env.maps import GridMap

REL = 1e-3


# ---------------------------------------------------------------- closed forms (the paper)
def eq13(phi: float, d2: float) -> float:
    return d2 * math.sin(phi) / 2.0


def eq14(phi: float, d2: float) -> float:
    return 4.0 * math.sin(phi) / (3.0 * d2 * math.cos(phi) ** 2)


def eq14_inverse(phi: float, kmax: float) -> float:
    return 4.0 * math.sin(phi) / (3.0 * kmax * math.cos(phi) ** 2)


def eq12(w, u_in, u_out, d2, c) -> np.ndarray:
    w, u_in, u_out = (np.asarray(x, dtype=float) for x in (w, u_in, u_out))
    return np.array(
        [
            w - (1 + c) * d2 * u_in,
            w - d2 * u_in,
            w,
            w + d2 * u_out,
            w + (1 + c) * d2 * u_out,
        ]
    )


def dense_curvature(control: np.ndarray, n: int = 200_001) -> tuple[np.ndarray, np.ndarray]:
    """(u, |curvature|) of the cubic B-spline with KNOTS, via scipy (independent of ours)."""
    spline = BSpline(np.array([0, 0, 0, 0, 0.5, 1, 1, 1, 1.0]), control, 3)
    u = np.linspace(0.0, 1.0, n)
    d1 = spline.derivative(1)(u)
    d2 = spline.derivative(2)(u)
    k = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(d1[:, 0], d1[:, 1]) ** 3
    return u, k


def unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def corner_path(turn_deg: float, leg: float = 40.0, base: float = 0.3) -> tuple[np.ndarray, ...]:
    """Start -> W -> end with the given heading change; the first leg heads at ``base`` rad."""
    u_in = unit(base)
    u_out = unit(base + math.radians(turn_deg))
    w = np.array([3.0, -2.0])
    wp = np.array([w - leg * u_in, w, w + leg * u_out])
    return wp, w, u_in, u_out


def wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


# ---------------------------------------------------------------- Cox-de Boor basis
def test_basis_matches_scipy_including_derivatives_and_end_knot():
    u = np.array([0.0, 0.01, 0.25, 0.4999, 0.5, 0.5001, 0.9, 1.0])
    for deriv in range(4):
        ours = bspline_basis(u, KNOTS, 3, deriv)
        ref = np.stack(
            [BSpline(KNOTS, np.eye(5)[j], 3).derivative(deriv)(u) for j in range(5)]
            if deriv
            else [BSpline(KNOTS, np.eye(5)[j], 3)(u) for j in range(5)],
            axis=1,
        )
        np.testing.assert_allclose(ours, ref, atol=1e-9)
    # partition of unity and the curve through (P2 + 2 P3 + P4) / 4 at the interior knot
    np.testing.assert_allclose(bspline_basis(u).sum(axis=1), 1.0)
    np.testing.assert_allclose(bspline_basis(0.5)[0], [0, 0.25, 0.5, 0.25, 0], atol=1e-15)


# ---------------------------------------------------------------- Eq. 13 / Eq. 14
@pytest.mark.parametrize("c", [0.3, 0.5, 1.0])
@pytest.mark.parametrize("turn_deg", [20.0, 45.0, 90.0, 120.0, -70.0])
def test_single_corner_matches_eq13_eq14(turn_deg: float, c: float):
    kmax = 0.8
    wp, w, u_in, u_out = corner_path(turn_deg)
    path = smooth_path(wp, SmoothingConfig(kmax=kmax, c=c))
    assert len(path.corners) == 1
    corner = path.corners[0]
    phi = math.radians(abs(turn_deg)) / 2.0
    d2 = eq14_inverse(phi, kmax)

    assert corner.index == 1
    assert corner.phi == pytest.approx(phi, rel=1e-12)
    assert corner.d2 == pytest.approx(d2, rel=1e-9)
    assert not corner.breaks_kmax
    np.testing.assert_allclose(corner.control, eq12(w, u_in, u_out, d2, c), atol=1e-9)

    # measured maximum curvature, independently from a dense scipy evaluation
    _, k = dense_curvature(eq12(w, u_in, u_out, d2, c))
    assert k.max() == pytest.approx(eq14(phi, d2), rel=REL)
    assert k.max() == pytest.approx(kmax, rel=REL)
    assert corner.kmax_measured == pytest.approx(kmax, rel=REL)
    assert corner.kmax_bound == pytest.approx(kmax, rel=1e-9)
    assert path.max_curvature == pytest.approx(kmax, rel=REL)
    # the sampled curvature never exceeds the bound and reaches it at the corner
    assert np.abs(path.curvature).max() == pytest.approx(kmax, rel=REL)
    assert np.sign(path.curvature[np.argmax(np.abs(path.curvature))]) == np.sign(turn_deg)

    # corner deviation: distance from W to the curve (dense scipy curve and our samples)
    spline = BSpline(KNOTS, eq12(w, u_in, u_out, d2, c), 3)
    curve = spline(np.linspace(0, 1, 200_001))
    assert np.hypot(*(curve - w).T).min() == pytest.approx(eq13(phi, d2), rel=REL)
    assert np.hypot(*(path.points - w).T).min() == pytest.approx(eq13(phi, d2), rel=REL)
    assert corner.deviation == pytest.approx(eq13(phi, d2), rel=1e-9)


@pytest.mark.parametrize("turn_deg", [20.0, 90.0, 150.0])
def test_zero_curvature_at_p1_p5_and_continuous_tangent(turn_deg: float):
    cfg = SmoothingConfig(kmax=1.0, c=0.5)
    wp, w, u_in, u_out = corner_path(turn_deg)
    path = smooth_path(wp, cfg)
    corner = path.corners[0]
    p1, p5 = corner.control[0], corner.control[4]

    spline = BSpline(KNOTS, corner.control, 3)
    d1, dd = spline.derivative(1), spline.derivative(2)
    for uu, direction in ((0.0, u_in), (1.0, u_out)):
        a, b = d1(uu), dd(uu)
        kappa = (a[0] * b[1] - a[1] * b[0]) / np.hypot(*a) ** 3
        assert abs(kappa) < 1e-9  # G2 with the straight line
        t = a / np.hypot(*a)
        assert t @ direction == pytest.approx(1.0, abs=1e-12)  # tangent along the line
    # near the ends the curvature tends to 0 continuously
    _, k = dense_curvature(corner.control, 10_001)
    assert k[1] < 1e-2 * k.max() and k[-2] < 1e-2 * k.max()

    i1 = int(np.argmin(np.hypot(*(path.points - p1).T)))
    i5 = int(np.argmin(np.hypot(*(path.points - p5).T)))
    np.testing.assert_allclose(path.points[i1], p1, atol=1e-12)
    np.testing.assert_allclose(path.points[i5], p5, atol=1e-12)
    assert path.s[i1] == corner.s_start and path.s[i5] == corner.s_end
    assert abs(path.curvature[i1]) < 1e-9 and abs(path.curvature[i5]) < 1e-9
    assert wrap(path.heading[i1] - math.atan2(u_in[1], u_in[0])) == pytest.approx(0, abs=1e-9)
    assert wrap(path.heading[i5] - math.atan2(u_out[1], u_out[0])) == pytest.approx(0, abs=1e-9)

    # no heading jump anywhere: each step turns by at most kmax * ds (plus rounding)
    jumps = np.abs(wrap(np.diff(path.heading)))
    ds = np.diff(path.s)
    assert np.all(jumps <= corner.kmax_measured * ds * 1.05 + 1e-9)
    # samples before P1 lie on the incoming leg, after P5 on the outgoing leg
    before = path.points[path.s <= corner.s_start] - wp[0]
    after = path.points[path.s >= corner.s_end] - w
    assert np.abs(before[:, 0] * u_in[1] - before[:, 1] * u_in[0]).max() < 1e-9
    assert np.abs(after[:, 0] * u_out[1] - after[:, 1] * u_out[0]).max() < 1e-9
    # heading agrees with the direction of travel between samples
    chord = np.arctan2(*np.diff(path.points, axis=0).T[::-1])
    assert np.abs(wrap(chord - path.heading[:-1])).max() < corner.kmax_measured * ds.max()


def test_c_beyond_one_breaks_eq14_and_is_rejected():
    # c = 1 is exactly the limit: the peak stays at the corner ...
    for c in (0.99, 1.0):
        for turn_deg in (20.0, 45.0):
            phi = math.radians(turn_deg) / 2
            u, k = dense_curvature(eq12([0, 0], [1, 0], unit(2 * phi), 1.0, c))
            assert k.max() == pytest.approx(eq14(phi, 1.0), rel=1e-9)
            assert u[np.argmax(k)] == pytest.approx(0.5, abs=1e-4)
    # ... beyond it the maximum moves off the corner and exceeds Eq. 14
    for turn_deg in (20.0, 45.0):
        phi = math.radians(turn_deg) / 2
        u, k = dense_curvature(eq12([0, 0], [1, 0], unit(2 * phi), 1.0, 1.5))
        assert k.max() > 1.02 * eq14(phi, 1.0)
        assert abs(u[np.argmax(k)] - 0.5) > 0.01
    with pytest.raises(ValueError, match="c"):
        SmoothingConfig(c=1.5)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"kmax": 0.0},
        {"kmax": -1.0},
        {"kmax": math.inf},
        {"kmax": math.nan},
        {"c": 0.0},
        {"c": -0.2},
        {"c": 1.0001},
        {"samples_per_unit": 0},
        {"samples_per_unit": 2.5},
        {"clearance": -0.1},
    ],
)
def test_bad_configs_raise(kwargs):
    with pytest.raises(ValueError):
        SmoothingConfig(**kwargs)


def test_bad_waypoints_raise():
    with pytest.raises(ValueError):
        smooth_path(np.zeros((3, 3)))
    with pytest.raises(ValueError):
        smooth_path(np.array([[0.0, 0.0], [np.nan, 1.0]]))


# ---------------------------------------------------------------- shrinking
def test_tight_corners_break_kmax_without_overlapping():
    cfg = SmoothingConfig(kmax=1.0, c=0.5)
    wp = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 1.0], [2.0, 3.0]])
    path = smooth_path(wp, cfg)
    assert [c.index for c in path.corners] == [1, 2, 3]
    phi = math.pi / 4
    seg = np.hypot(*np.diff(wp, axis=0).T)
    for corner in path.corners:
        i = corner.index
        fit = min(seg[i - 1], seg[i]) / (2 * (1 + cfg.c))
        assert corner.d2 == pytest.approx(fit, rel=1e-12)
        assert corner.d2 < eq14_inverse(phi, cfg.kmax)
        assert corner.breaks_kmax
        assert corner.kmax_bound == pytest.approx(eq14(phi, corner.d2), rel=1e-9)
        assert corner.kmax_bound > cfg.kmax
        _, k = dense_curvature(corner.control)
        assert corner.kmax_measured == pytest.approx(k.max(), rel=REL)
        # P1 and P5 stay within half of each adjacent leg
        assert np.hypot(*(corner.control[0] - wp[i])) <= seg[i - 1] / 2 + 1e-12
        assert np.hypot(*(corner.control[4] - wp[i])) <= seg[i] / 2 + 1e-12
    for a, b in zip(path.corners, path.corners[1:], strict=False):
        assert a.s_end <= b.s_start + 1e-12
    assert np.all(np.diff(path.s) > 0)
    assert path.max_curvature == pytest.approx(max(c.kmax_measured for c in path.corners))


def test_corner_shrinks_to_stay_clear_of_an_obstacle():
    occ = np.zeros((10, 10), dtype=int)
    occ[5, 2] = 1  # the cell x in [2, 3], y in [5, 6], inside the corner at W = (1.5, 6.5)
    grid = GridMap.from_array(occ, start=(1.5, 1.5), goal=(6.5, 6.5))
    wp = np.array([[1.5, 1.5], [1.5, 6.5], [6.5, 6.5]])
    clearance = 0.3
    assert np.all(segments_free(wp[:-1], wp[1:], grid.boxes, clearance))  # raw path is fine

    cfg = SmoothingConfig(kmax=1.0, c=0.5, clearance=clearance)
    loose = smooth_path(wp, cfg)  # without the obstacle the curve cuts into the clearance
    assert not np.all(segments_free(loose.points[:-1], loose.points[1:], grid.boxes, clearance))

    path = smooth_path(wp, cfg, boxes=grid.boxes)
    assert np.all(segments_free(path.points[:-1], path.points[1:], grid.boxes, clearance))
    assert points_distance(path.points, grid.boxes).min() > clearance
    corner = path.corners[0]
    assert 0 < corner.d2 < loose.corners[0].d2
    assert corner.breaks_kmax
    # the search keeps as much smoothing as it can: 1 % more d2 would collide
    phi = math.pi / 4
    bigger = BSpline(KNOTS, eq12(wp[1], [0, 1], [1, 0], corner.d2 * 1.01, 0.5), 3)
    curve = bigger(np.linspace(0, 1, 20_001))
    assert points_distance(curve, grid.boxes).min() < clearance + 0.01
    assert corner.kmax_measured == pytest.approx(eq14(phi, corner.d2), rel=REL)
    # a GridMap itself is accepted as the obstacle source
    same = smooth_path(wp, cfg, boxes=grid)
    assert same.corners[0].d2 == pytest.approx(corner.d2)


def test_blocked_corner_is_left_sharp():
    occ = np.zeros((6, 6), dtype=int)
    occ[3, 1] = 1  # x in [1, 2], y in [3, 4]: inside the left turn at W = (2, 3)
    grid = GridMap.from_array(occ)
    # the raw corner legs themselves touch the obstacle: no d2 can help
    wp = np.array([[0.5, 3.0], [2.0, 3.0], [2.0, 5.5]])
    path = smooth_path(wp, SmoothingConfig(), boxes=grid.boxes)
    corner = path.corners[0]
    assert corner.d2 == 0.0 and corner.breaks_kmax
    assert math.isinf(corner.kmax_measured) and math.isinf(path.max_curvature)
    assert np.any(np.all(np.isclose(path.points, wp[1]), axis=1))


# ---------------------------------------------------------------- degenerate paths
def test_collinear_path_has_no_corners():
    wp = np.array([[0.0, 0.0], [1.0, 1.0], [3.0, 3.0], [3.0, 3.0], [4.0, 4.0]])
    path = smooth_path(wp, SmoothingConfig(samples_per_unit=10))
    assert path.corners == []
    assert np.abs(path.points[:, 0] - path.points[:, 1]).max() < 1e-12
    assert np.all(path.curvature == 0)
    assert path.length == pytest.approx(4 * math.sqrt(2), rel=1e-12)
    np.testing.assert_allclose(path.heading, math.pi / 4)
    np.testing.assert_allclose(path.points[[0, -1]], wp[[0, -1]])
    assert np.diff(path.s).max() <= 0.1 + 1e-12  # the configured sampling density


def test_single_point_path():
    path = smooth_path(np.array([[2.0, 3.0]]))
    assert path.length == 0.0 and path.corners == [] and path.points.shape == (1, 2)


@pytest.mark.parametrize("seed", range(8))
def test_smoothed_is_no_longer_than_raw_and_keeps_endpoints(seed: int):
    rng = np.random.default_rng(seed)
    wp = np.cumsum(rng.uniform(-3, 3, size=(7, 2)), axis=0)
    raw = float(np.hypot(*np.diff(wp, axis=0).T).sum())
    path = smooth_path(wp, SmoothingConfig(kmax=rng.uniform(0.3, 3.0), c=rng.uniform(0.1, 1.0)))
    assert path.length <= raw + 1e-9
    assert len(path.corners) == 5
    assert path.length < raw
    np.testing.assert_allclose(path.points[0], wp[0])
    np.testing.assert_allclose(path.points[-1], wp[-1])
    assert np.all(np.diff(path.s) > 0)
    for corner in path.corners:
        _, k = dense_curvature(corner.control, 20_001)
        assert corner.kmax_measured == pytest.approx(k.max(), rel=REL)
        assert corner.kmax_measured == pytest.approx(corner.kmax_bound, rel=REL)
    assert len(path.control_points()) == 5
    mask = path.corner_mask()
    assert np.all(path.curvature[~mask] == 0)
    np.testing.assert_allclose(path.point_at(path.s[10]), path.points[10])


def test_collinear_points_do_not_shorten_the_neighbouring_corner():
    cfg = SmoothingConfig(kmax=1.0, c=0.5)
    plain = smooth_path(np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]]), cfg)
    split = smooth_path(np.array([[0.0, 0.0], [3.0, 0.0], [4.0, 0.0], [4.0, 4.0]]), cfg)
    assert [c.index for c in split.corners] == [2]
    assert split.corners[0].d2 == pytest.approx(plain.corners[0].d2)
    assert split.corners[0].d2 == pytest.approx(2.0 / 1.5)  # half of the 4-unit legs
    assert split.length == pytest.approx(plain.length, rel=1e-12)
