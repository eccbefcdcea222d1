"""Adaptive speed along the arc length of a smoothed path (paper Sec. 3.2).

Reference: "A Nature-Inspired Algorithm to Adaptively Safe Navigation of a Covid-19
Disinfection Robot", Section 3.2 (adaptive speed navigation). The robot drives fast in open
space and slowly near obstacles (so the UV-C lamp dwells where surfaces are, and odometry
errors do not pile up in tight places) and through every smoothed corner: it starts to slow
down on the corner curve's first control point P1 and returns to its cruise speed at P5
(Fig. 2 of the paper).

The proximity rule is inspired by the cost/proximity regulation of Nav2's Regulated Pure
Pursuit controller, in our own formulation: below a chosen distance ``d_slow`` from the
nearest obstacle the allowed speed shrinks in proportion to the distance,
``v = v_max * d / d_slow``, but never below a floor ``v_min`` so the robot keeps moving.

:func:`speed_profile` builds the offline profile in three steps:

1. a target speed per sample: ``v_max``; at most ``corner_speed`` on every corner
   ``[s_start, s_end]`` (optionally also at most ``sqrt(a_lat / |kappa|)``); at most
   ``v_max * proximity_scale(clearance)`` near obstacles; ``v_start`` / ``v_end`` at the ends;
2. a forward pass, ``v_i <= sqrt(v_{i-1}^2 + 2 a_max ds)`` (the acceleration limit);
3. a backward pass, ``v_i <= sqrt(v_{i+1}^2 + 2 d_max ds)`` (the braking limit), so the robot
   is already at the corner speed when it reaches P1 and speeds up again after P5.

Between two samples ``v^2`` is linear in arc length, i.e. the acceleration is constant, so
``dt = 2 ds / (v_i + v_{i+1})`` is exact; :func:`travel_time` uses it. Both passes are
vectorised: ``v_i^2 = min_j (t_j^2 + 2 a |s_i - s_j|)`` over the samples j behind (ahead of)
i is a running minimum.

:func:`proximity_scale` is the same proximity rule for online use with a live lidar reading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.execution.smoothing import SmoothedPath
from disinfect_env.checks import check_positive, check_real

__all__ = ["SpeedConfig", "speed_profile", "proximity_scale", "travel_time", "time_stamps"]


@dataclass(frozen=True)
class SpeedConfig:
    """Speed limits, world units per second (accelerations per second squared).

    Attributes:
        v_max: cruise speed in open space (> 0).
        v_min: floor of the proximity slow-down (0 < v_min <= corner_speed).
        corner_speed: speed limit on a smoothed corner, from P1 to P5
            (v_min <= corner_speed <= v_max).
        d_slow: clearance below which the speed scales by ``clearance / d_slow`` (> 0).
        a_max: acceleration limit (> 0).
        d_max: deceleration (braking) limit (> 0).
        v_start: speed at the first sample (0 = starts at rest), 0 <= v_start <= v_max.
        v_end: speed at the last sample (0 = stops at the goal), 0 <= v_end <= v_max.
        lateral_acc_max: optional lateral acceleration limit; where set, the speed is also
            at most ``sqrt(lateral_acc_max / |curvature|)`` (not floored at v_min: it is a
            physical limit).
    """

    v_max: float = 1.0
    v_min: float = 0.2
    corner_speed: float = 0.4
    d_slow: float = 1.5
    a_max: float = 1.0
    d_max: float = 1.0
    v_start: float = 0.0
    v_end: float = 0.0
    lateral_acc_max: float | None = None

    def __post_init__(self) -> None:
        for name in ("v_max", "v_min", "corner_speed", "d_slow", "a_max", "d_max"):
            check_positive(name, getattr(self, name))
        if self.v_min > self.v_max:
            raise ValueError(f"v_min ({self.v_min}) must be <= v_max ({self.v_max})")
        if not self.v_min <= self.corner_speed <= self.v_max:
            raise ValueError(
                f"corner_speed ({self.corner_speed}) must lie in [v_min, v_max] = "
                f"[{self.v_min}, {self.v_max}]"
            )
        for name in ("v_start", "v_end"):
            check_real(name, getattr(self, name), 0.0, self.v_max)
        if self.lateral_acc_max is not None:
            check_positive("lateral_acc_max", self.lateral_acc_max)


def proximity_scale(distance: float | np.ndarray, config: SpeedConfig) -> float | np.ndarray:
    """Speed factor for an obstacle at ``distance``: ``min(1, d / d_slow)``, floored at
    ``v_min / v_max``. Multiply by ``v_max`` for the allowed speed.

    A scalar in gives a float out; an array gives an array of the same shape. NaN is
    treated as "no reading" (factor 1); negative distances as 0 (the floor).
    """
    d = np.asarray(distance, dtype=float)
    d = np.where(np.isnan(d), np.inf, d)
    scale = np.clip(d / config.d_slow, config.v_min / config.v_max, 1.0)
    if scale.ndim == 0:
        return float(scale)
    return scale


def _limit_passes(s: np.ndarray, target: np.ndarray, a_max: float, d_max: float) -> np.ndarray:
    """Forward (acceleration) and backward (braking) passes over a target profile."""
    w = target**2
    # forward: w_i = min_{j <= i} (w_j + 2 a (s_i - s_j))
    w = np.minimum(w, 2.0 * a_max * s + np.minimum.accumulate(w - 2.0 * a_max * s))
    # backward: w_i = min_{j >= i} (w_j + 2 d (s_j - s_i))
    back = np.minimum.accumulate((w + 2.0 * d_max * s)[::-1])[::-1]
    w = np.minimum(w, back - 2.0 * d_max * s)
    return np.sqrt(np.maximum(w, 0.0))


def speed_profile(
    path: SmoothedPath,
    config: SpeedConfig,
    clearance: np.ndarray | None = None,
    adaptive: bool = True,
) -> np.ndarray:
    """Speed at every sample of ``path.s`` (see the module docstring for the rule).

    Args:
        path: a smoothed path (its ``s``, ``curvature`` and ``corners`` are used).
        config: speed limits.
        clearance: optional (N,) distance from each sample to the nearest obstacle, e.g.
            ``geometry.points_distance(path.points, grid.boxes)``; inf means "far".
        adaptive: False gives the constant-``v_max`` profile (corners and clearance
            ignored), still ramped up from ``v_start`` and down to ``v_end``.

    Returns:
        (N,) speeds, world units per second, within the acceleration and braking limits.
    """
    s = np.asarray(path.s, dtype=float)
    n = len(s)
    if n == 0:
        return np.zeros(0)
    if np.any(np.diff(s) < 0):
        raise ValueError("path.s must be non-decreasing")
    target = np.full(n, float(config.v_max))
    if adaptive:
        for corner in path.corners:
            on = (s >= corner.s_start) & (s <= corner.s_end)
            target[on] = np.minimum(target[on], config.corner_speed)
        if config.lateral_acc_max is not None:
            kappa = np.abs(np.asarray(path.curvature, dtype=float))
            bend = kappa > 0
            with np.errstate(divide="ignore"):
                cap = np.sqrt(config.lateral_acc_max / kappa[bend])
            target[bend] = np.minimum(target[bend], cap)
        if clearance is not None:
            d = np.asarray(clearance, dtype=float)
            if d.shape != (n,):
                raise ValueError(f"clearance must have shape ({n},), got {d.shape}")
            target = np.minimum(target, config.v_max * proximity_scale(d, config))
    target[0] = min(target[0], config.v_start)
    target[-1] = min(target[-1], config.v_end)
    return _limit_passes(s, target, config.a_max, config.d_max)


def _check_profile(s: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = np.asarray(s, dtype=float)
    v = np.asarray(v, dtype=float)
    if s.ndim != 1 or s.shape != v.shape:
        raise ValueError(f"s and v must be 1-D of the same length, got {s.shape} and {v.shape}")
    if np.any(np.diff(s) < 0):
        raise ValueError("s must be non-decreasing")
    if np.any(v < 0) or not np.all(np.isfinite(v)):
        raise ValueError("speeds must be finite and >= 0")
    return s, v


def time_stamps(s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Time at which each sample is reached (t[0] = 0), constant acceleration in between.

    ``dt = 2 ds / (v_i + v_{i+1})``; an interval of positive length with both speeds 0 is
    never traversed (inf).
    """
    s, v = _check_profile(s, v)
    if len(s) == 0:
        return np.zeros(0)
    ds = np.diff(s)
    vsum = v[:-1] + v[1:]
    dt = np.zeros(len(ds))
    moving = ds > 0
    stuck = moving & (vsum <= 0)
    ok = moving & ~stuck
    dt[ok] = 2.0 * ds[ok] / vsum[ok]
    dt[stuck] = np.inf
    return np.concatenate([[0.0], np.cumsum(dt)])


def travel_time(s: np.ndarray, v: np.ndarray) -> float:
    """Time to traverse the profile ``v(s)``, seconds (exact for constant acceleration)."""
    t = time_stamps(s, v)
    return float(t[-1]) if len(t) else 0.0
