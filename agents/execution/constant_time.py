"""The ``constant-time`` executor: the adaptive run's time spent at one constant speed.

A control for the ``adaptive`` executor (issue "controls"): the same smoothed path and the
same tracker (:class:`~agents.execution.tracking.PathTracker`, pure pursuit, the same
lookahead and turning in place), but instead of the paper's speed rule one cruise speed
``v_c`` along the whole path, chosen so that the planned run takes the adaptive run's time
(:func:`~agents.execution.tracking.adaptive_run`, the time ``dose-optimal`` is also given).
``adaptive`` against ``constant-time`` then compares *where* the time is spent at an equal
amount of time; ``dose-optimal`` against ``constant-time`` likewise.

The profile is :func:`~agents.execution.speed.speed_profile` with ``adaptive=False`` at cruise
speed ``v_c``: constant ``v_c`` except the ramps every tracker profile has, from
``v_min_ratio * v_c`` at the start up to ``v_c`` and from ``v_c`` down to
``v_min_ratio * v_c`` at the end, at the tracker's ``a_max`` (0.5 m/s^2 by default: about
0.1 m of path at each end at the robot's default speeds). There is no live-lidar slow-down
(that is part of the adaptive rule) and no corner slow-down. The travel time of that profile
decreases strictly with ``v_c``, and at ``v_c = v_max`` it is at most the adaptive profile's
(the adaptive one is never faster anywhere), so ``v_c`` in (0, v_max] is found by bisection
to a relative time error below 1e-9.

What is matched is the planned time of both profiles over the part of the path the robot
drives: up to the first sample within the env's ``goal_tolerance`` of the path's end (the
goal :func:`~agents.execution.executors.execute_path` resets the env to, where a nav episode
ends), the whole path in a room mission
(:func:`~agents.execution.tracking.driven_samples`). Turning in place (the same for both: same
path, same start heading) and the adaptive run's live-lidar slow-down are outside the planned
times; tests/test_controls.py checks the run times in physics against each other.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from agents.execution.speed import speed_profile, travel_time
from agents.execution.tracking import (
    PathTracker,
    TrackerConfig,
    adaptive_run,
    driven_samples,
    speed_config_for,
)

__all__ = ["constant_speed_for_time", "make_constant_time_tracker"]


def constant_speed_for_time(path, time_s: float, config: TrackerConfig, v_max: float,
                            cell_size: float, n_samples: int | None = None) -> float:
    """The cruise speed ``v_c`` (world units per second, in (0, ``v_max``]) whose
    constant-speed profile (ramps as :func:`~agents.execution.tracking.speed_config_for`)
    takes ``time_s`` over the first ``n_samples`` samples of ``path`` (all by default);
    ``v_max`` if even that profile takes longer."""
    s = np.asarray(path.s, dtype=float)
    n = len(s) if n_samples is None else int(n_samples)
    if not (np.isfinite(time_s) and time_s > 0):
        raise ValueError(f"time_s must be finite and > 0, got {time_s!r}")

    def t_of(v: float) -> float:
        sp = speed_profile(path, speed_config_for(config, v, cell_size), adaptive=False)
        return travel_time(s[:n], sp[:n])

    if t_of(v_max) >= time_s:
        return float(v_max)
    lo, hi = 0.0, float(v_max)  # t_of(hi) < time_s <= t_of(lo -> 0) = inf
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        t = t_of(mid)
        if abs(t - time_s) <= 1e-10 * time_s:
            return mid
        if t > time_s:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def make_constant_time_tracker(env, waypoints: np.ndarray,
                               tracker: dict[str, Any] | None = None) -> PathTracker:
    """The ``constant-time`` executor's tracker for ``waypoints`` in ``env`` (module
    docstring); ``tracker`` holds TrackerConfig overrides other than ``smooth`` and
    ``adaptive_speed``. The tracker also has ``adaptive_time_s`` (the time matched),
    ``cruise_speed_mps`` and ``planned_time_s`` (its own profile's time over the driven
    part)."""
    u = env.unwrapped
    wp = np.asarray(waypoints, dtype=float)
    cfg = TrackerConfig(**{**(tracker or {}), "smooth": True, "adaptive_speed": False})
    adaptive, _ = adaptive_run(env, wp, cfg)
    cell = float(u.grid.cell_size)
    path = adaptive.path
    n = driven_samples(env, path.points, wp[-1])
    t_adapt = travel_time(path.s[:n], adaptive.speeds[:n])
    v_robot = float(u.robot_config.v_max) / cell
    v_c = constant_speed_for_time(path, t_adapt, cfg, v_robot, cell, n)
    pol = PathTracker.for_env(env, wp, replace(cfg), v_max_mps=v_c * cell)
    pol.adaptive_time_s = float(t_adapt)
    pol.cruise_speed_mps = float(v_c * cell)
    pol.planned_time_s = float(travel_time(pol.path.s[:n], pol.speeds[:n]))
    return pol
