"""Adaptive speed profile (paper Sec. 3.2) against analytic kinematics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.execution.smoothing import SmoothingConfig, smooth_path
from agents.execution.speed import (
    SpeedConfig,
    proximity_scale,
    speed_profile,
    time_stamps,
    travel_time,
)
from disinfect_env.geometry import points_distance


def trapezoid_time(length: float, v_max: float, a: float, d: float) -> float:
    """Rest-to-rest time on a straight line: accelerate at a, cruise, brake at d."""
    ramp = v_max**2 / (2 * a) + v_max**2 / (2 * d)
    if length >= ramp:
        return v_max / a + v_max / d + (length - ramp) / v_max
    peak = math.sqrt(2 * a * d * length / (a + d))
    return peak / a + peak / d


def assert_within_limits(s: np.ndarray, v: np.ndarray, cfg: SpeedConfig) -> None:
    ds = np.diff(s)
    dv2 = np.diff(v**2)
    assert np.all(dv2 <= 2 * cfg.a_max * ds + 1e-9)
    assert np.all(-dv2 <= 2 * cfg.d_max * ds + 1e-9)
    assert np.all(v >= 0) and np.all(v <= cfg.v_max + 1e-12)


# ---------------------------------------------------------------- straight line
@pytest.mark.parametrize("adaptive", [False, True])
@pytest.mark.parametrize(
    ("length", "v_max", "a", "d"),
    [(20.0, 1.0, 1.0, 0.5), (7.0, 1.5, 2.0, 1.0), (1.0, 2.0, 1.0, 1.0)],
)
def test_straight_line_matches_trapezoid(length, v_max, a, d, adaptive):
    path = smooth_path(np.array([[0.0, 0.0], [length, 0.0]]), SmoothingConfig(samples_per_unit=50))
    cfg = SpeedConfig(v_max=v_max, v_min=0.1, corner_speed=0.2, a_max=a, d_max=d)
    v = speed_profile(path, cfg, adaptive=adaptive)
    assert v.shape == path.s.shape
    assert v[0] == 0.0 and v[-1] == 0.0
    assert_within_limits(path.s, v, cfg)
    ramp = v_max**2 / (2 * a) + v_max**2 / (2 * d)
    if length >= ramp:
        assert v.max() == pytest.approx(v_max, rel=1e-12)
    else:
        assert v.max() == pytest.approx(math.sqrt(2 * a * d * length / (a + d)), rel=1e-2)
    assert travel_time(path.s, v) == pytest.approx(trapezoid_time(length, v_max, a, d), rel=1e-3)
    # v^2 is linear in s on the ramps: exactly the analytic profile at the samples
    accel = path.s <= min(v_max**2 / (2 * a), d * length / (a + d)) * 0.99
    np.testing.assert_allclose(v[accel], np.sqrt(2 * a * path.s[accel]), rtol=1e-9, atol=1e-12)


def test_start_and_end_speeds_are_honoured():
    path = smooth_path(np.array([[0.0, 0.0], [10.0, 0.0]]))
    cfg = SpeedConfig(v_start=0.5, v_end=0.3)
    v = speed_profile(path, cfg)
    assert v[0] == pytest.approx(0.5) and v[-1] == pytest.approx(0.3)


# ---------------------------------------------------------------- corners
def corner_path():
    wp = np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 20.0], [0.0, 20.0]])
    return smooth_path(wp, SmoothingConfig(kmax=1.0, c=0.5))


def test_corner_speed_braking_and_recovery():
    path = corner_path()
    cfg = SpeedConfig(v_max=1.0, v_min=0.2, corner_speed=0.4, a_max=0.8, d_max=0.5)
    v = speed_profile(path, cfg)
    s = path.s
    assert_within_limits(s, v, cfg)
    brake = (cfg.v_max**2 - cfg.corner_speed**2) / (2 * cfg.d_max)  # braking distance
    speed_up = (cfg.v_max**2 - cfg.corner_speed**2) / (2 * cfg.a_max)
    assert len(path.corners) == 2
    for corner in path.corners:
        on = (s >= corner.s_start) & (s <= corner.s_end)
        assert on.sum() > 10
        assert np.all(v[on] <= cfg.corner_speed + 1e-12)
        # there is room, so the robot is exactly at corner speed on the curve
        np.testing.assert_allclose(v[on], cfg.corner_speed, rtol=1e-12)
        # braking starts before P1, not at it
        just_before = np.interp(corner.s_start - 0.2, s, v)
        assert just_before > cfg.corner_speed + 0.01
        np.testing.assert_allclose(
            just_before, math.sqrt(cfg.corner_speed**2 + 2 * cfg.d_max * 0.2), rtol=1e-4
        )
        # monotone non-increasing over the braking stretch, from cruise speed down to P1
        window = (s >= corner.s_start - brake - 1.0) & (s <= corner.s_start)
        assert np.all(np.diff(v[window]) <= 1e-12)
        assert np.interp(corner.s_start - brake - 0.5, s, v) == pytest.approx(cfg.v_max)
        # ... and speeds up after P5 at the acceleration limit, back to cruise
        window = (s >= corner.s_end) & (s <= corner.s_end + speed_up + 1.0)
        assert np.all(np.diff(v[window]) >= -1e-12)
        assert np.interp(corner.s_end + speed_up + 0.5, s, v) == pytest.approx(cfg.v_max)
    # the non-adaptive profile ignores the corners and is faster
    flat = speed_profile(path, cfg, adaptive=False)
    assert flat.max() == pytest.approx(cfg.v_max)
    assert np.all(flat >= v - 1e-12)
    assert travel_time(s, flat) < travel_time(s, v)


def test_short_segments_never_reach_cruise_between_corners():
    wp = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [4.0, 2.0]])
    path = smooth_path(wp, SmoothingConfig(kmax=2.0))
    cfg = SpeedConfig(corner_speed=0.3, a_max=0.5, d_max=0.5)
    v = speed_profile(path, cfg)
    assert_within_limits(path.s, v, cfg)
    for corner in path.corners:
        on = (path.s >= corner.s_start) & (path.s <= corner.s_end)
        assert np.all(v[on] <= cfg.corner_speed + 1e-12)
    assert v.max() < cfg.v_max


def test_lateral_acceleration_cap():
    path = corner_path()
    cfg = SpeedConfig(v_max=2.0, corner_speed=2.0, lateral_acc_max=0.25)
    v = speed_profile(path, cfg)
    kappa = np.abs(path.curvature)
    bend = kappa > 0
    assert np.all(v[bend] ** 2 * kappa[bend] <= cfg.lateral_acc_max * (1 + 1e-9))
    # at the apex (kappa = kmax = 1) the cap binds: v = sqrt(0.25 / 1)
    assert v[np.argmax(kappa)] == pytest.approx(0.5, rel=1e-3)


# ---------------------------------------------------------------- clearance scaling
def test_clearance_scaling_and_floor():
    wall = np.array([[-5.0, -1.0, 45.0, 0.0]])  # the robot drives along y = h above it
    cfg = SpeedConfig(v_max=1.0, v_min=0.2, corner_speed=0.4, d_slow=1.5)
    for h, expected in ((0.6, 0.4), (1.2, 0.8), (0.1, 0.2), (3.0, 1.0)):
        path = smooth_path(np.array([[0.0, h], [40.0, h]]))
        clearance = points_distance(path.points, wall)
        np.testing.assert_allclose(clearance, h)
        v = speed_profile(path, cfg, clearance=clearance)
        assert_within_limits(path.s, v, cfg)
        bound = np.maximum(cfg.v_max * clearance / cfg.d_slow, cfg.v_min)
        assert np.all(v <= np.minimum(bound, cfg.v_max) + 1e-12)
        middle = (path.s > 10) & (path.s < 30)
        np.testing.assert_allclose(v[middle], expected, rtol=1e-12)


def test_clearance_varies_along_path():
    rng = np.random.default_rng(3)
    path = corner_path()
    clearance = rng.uniform(0.0, 3.0, size=len(path.s))
    cfg = SpeedConfig()
    v = speed_profile(path, cfg, clearance=clearance)
    assert_within_limits(path.s, v, cfg)
    near = clearance < cfg.d_slow
    bound = np.maximum(cfg.v_max * clearance[near] / cfg.d_slow, cfg.v_min)
    assert np.all(v[near] <= bound + 1e-12)
    with pytest.raises(ValueError):
        speed_profile(path, cfg, clearance=clearance[:-1])


def test_proximity_scale():
    cfg = SpeedConfig(v_max=2.0, v_min=0.5, corner_speed=0.5, d_slow=2.0)
    assert proximity_scale(0.0, cfg) == pytest.approx(0.25)  # the floor v_min / v_max
    assert proximity_scale(1.0, cfg) == pytest.approx(0.5)
    assert proximity_scale(1.5, cfg) == pytest.approx(0.75)
    assert proximity_scale(10.0, cfg) == 1.0
    assert proximity_scale(math.inf, cfg) == 1.0
    assert isinstance(proximity_scale(1.0, cfg), float)
    out = proximity_scale(np.array([[0.2, 1.0], [3.0, np.nan]]), cfg)
    np.testing.assert_allclose(out, [[0.25, 0.5], [1.0, 1.0]])


# ---------------------------------------------------------------- travel time
def test_travel_time_exact_for_constant_speed_and_acceleration():
    s = np.linspace(0.0, 10.0, 11)
    assert travel_time(s, np.full(11, 2.0)) == pytest.approx(5.0)
    # v^2 = 2 a s from rest: t = sqrt(2 s / a), even with a coarse grid
    a = 0.5
    v = np.sqrt(2 * a * s)
    assert travel_time(s, v) == pytest.approx(math.sqrt(2 * 10.0 / a), rel=1e-12)
    t = time_stamps(s, v)
    np.testing.assert_allclose(t, np.sqrt(2 * s / a), rtol=1e-12)
    assert travel_time(s, np.r_[1.0, 0.0, 0.0, np.ones(8)]) == math.inf
    assert travel_time(np.zeros(3), np.zeros(3)) == 0.0
    with pytest.raises(ValueError):
        travel_time(s, np.ones(5))
    with pytest.raises(ValueError):
        travel_time(s, -np.ones(11))


# ---------------------------------------------------------------- config validation
@pytest.mark.parametrize(
    "kwargs",
    [
        {"v_max": 0.0},
        {"v_max": -1.0},
        {"v_min": 0.0},
        {"v_min": 1.5, "corner_speed": 1.5},
        {"corner_speed": 1.5},
        {"corner_speed": 0.1},
        {"d_slow": 0.0},
        {"a_max": -1.0},
        {"d_max": 0.0},
        {"a_max": math.nan},
        {"v_max": math.inf},
        {"v_start": -0.1},
        {"v_end": 1.1},
        {"lateral_acc_max": 0.0},
        {"v_max": True},
    ],
)
def test_bad_configs_raise(kwargs):
    with pytest.raises(ValueError):
        SpeedConfig(**kwargs)
