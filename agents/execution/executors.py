"""Executors: how a plan is driven in the env, a factor of every experiment (docs/design.md).

=============  ==============================================================================
``raw``        the polyline as planned at constant v_max, turning in place at each vertex
               (the paper's comparator setting): ``TrackerConfig(smooth=False,
               adaptive_speed=False)``
``spline``     the segmented cubic B-spline corners of :mod:`agents.execution.smoothing` at constant
               v_max: ``TrackerConfig(smooth=True, adaptive_speed=False)``
``adaptive``   spline plus the paper's adaptive speed (Sec. 3.2) and the live lidar
               slow-down: ``TrackerConfig(smooth=True, adaptive_speed=True)``
``constant-time`` the spline and tracker of ``adaptive`` at one constant speed chosen so that
               the run takes the adaptive run's planned time
               (:mod:`agents.execution.constant_time`): a control that spends the same
               time without the speed rule's choice of where
``dose-optimal`` spline plus the LP speed profile of :mod:`agents.execution.dose_speed` that
gives the
               most dose sufficiency within the adaptive executor's travel time on the same
               path (``mode="max-dose"``: same time, more dose; dwelling allowed; where
               that time is below the path's least time from rest, the least time). The
               minimum-time profile (every visible face at the target dose) is
               ``make_dose_optimal_tracker(..., mode="min-time")``; on a start-goal path it
               can take hours, so it is not an executor of the nav experiment
=============  ==============================================================================

:func:`execute_path` runs one plan under one executor and returns the episode and the
policy that drove it (its ``.path`` is the reference the robot followed).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Mapping
from typing import Any

import numpy as np

from agents.execution.rollout import Episode, rollout
from agents.execution.tracking import PathTracker, TrackerConfig

__all__ = [
    "DEFAULT_EXECUTORS",
    "EXECUTORS",
    "EXECUTOR_MODES",
    "TRACKER_EXCLUDED",
    "check_executor",
    "execute_path",
    "executor_available",
    "make_executor",
    "max_curvature",
]

EXECUTORS = ("raw", "spline", "adaptive", "constant-time", "dose-optimal")
DEFAULT_EXECUTORS = ("raw", "spline", "adaptive")
#: the TrackerConfig switches each tracker-based executor sets
EXECUTOR_MODES: dict[str, dict[str, bool]] = {
    "raw": {"smooth": False, "adaptive_speed": False},
    "spline": {"smooth": True, "adaptive_speed": False},
    "adaptive": {"smooth": True, "adaptive_speed": True},
}
#: TrackerConfig fields an executor sets itself (a [tracker] table may not)
TRACKER_EXCLUDED = ("smooth", "adaptive_speed")


def executor_available(name: str) -> bool:
    """True if ``name`` can run here (``dose-optimal`` needs agents.execution.dose_speed)."""
    if name in EXECUTOR_MODES or name == "constant-time":
        return True
    if name == "dose-optimal":
        return importlib.util.find_spec("agents.execution.dose_speed") is not None
    return False


def check_executor(name: Any) -> str:
    """``name`` if it is a known executor that can run here, else ValueError saying why."""
    if not isinstance(name, str) or name not in EXECUTORS:
        raise ValueError(f"unknown executor {name!r}; valid: {', '.join(EXECUTORS)}")
    if not executor_available(name):
        raise ValueError(
            f"executor {name!r} needs agents.execution.dose_speed "
            "(make_dose_optimal_tracker), which "
            "is not installed in this version"
        )
    return name


def _tracker_table(name: str, tracker: Mapping[str, Any] | None) -> dict[str, Any]:
    tracker = dict(tracker or {})
    bad = [k for k in TRACKER_EXCLUDED if k in tracker]
    if bad:
        raise ValueError(
            f"tracker option(s) {', '.join(bad)} are set by the executor ({name!r}), not "
            "by the tracker table"
        )
    return tracker


def _tracker_config(name: str, tracker: Mapping[str, Any] | None) -> TrackerConfig:
    return TrackerConfig(**EXECUTOR_MODES[name], **_tracker_table(name, tracker))


def make_executor(env, waypoints: np.ndarray, executor: str,
                  tracker: Mapping[str, Any] | None = None):
    """The policy that drives ``waypoints`` in ``env`` under ``executor``."""
    check_executor(executor)
    wp = np.asarray(waypoints, dtype=float)
    if executor == "dose-optimal":
        from agents.execution.dose_speed import make_dose_optimal_tracker

        return make_dose_optimal_tracker(env, wp, dict(tracker or {}), mode="max-dose")
    if executor == "constant-time":
        from agents.execution.constant_time import make_constant_time_tracker

        return make_constant_time_tracker(env, wp, _tracker_table(executor, tracker))
    return PathTracker.for_env(env, wp, _tracker_config(executor, tracker))


def execute_path(
    env,
    waypoints: np.ndarray,
    *,
    seed: int,
    executor: str,
    tracker: dict | None = None,
    max_steps: int | None = None,
) -> tuple[Episode, Any]:
    """Follow ``waypoints`` in ``env`` under ``executor`` from their first to their last
    point on the env's current map; returns the episode and the policy.

    The env's own horizon is sized for driving at v_max (DisinfectNavEnv's default), which
    the slow executors may exceed on a long path; so the executor passes its own limit, never
    below the env's: :func:`executor_time_limit_s` of the path."""
    pol = make_executor(env, waypoints, executor, tracker)
    wp = np.asarray(waypoints, dtype=float)
    u = env.unwrapped
    grid = u.grid
    if hasattr(u, "set_max_episode_steps"):
        dt = float(u.world_config.control_dt)
        need = int(np.ceil(executor_time_limit_s(u, wp, pol) / dt))
        if need > u.max_episode_steps:
            u.set_max_episode_steps(need)
    opts = {"start": tuple(wp[0]), "goal": tuple(wp[-1]), "map": grid}
    return rollout(env, pol, seed=seed, options=opts, max_steps=max_steps), pol


def executor_time_limit_s(env, waypoints: np.ndarray, policy: Any = None) -> float:
    """A time limit (s) that lets any executor finish ``waypoints``: twice the path's time at
    the tracker's slowest cruising speed (``v_min_ratio * v_max``), or twice the planned time
    of a time-parameterised profile if that is longer, plus 60 s for turning in place."""
    u = env.unwrapped
    wp = np.asarray(waypoints, dtype=float)
    length_m = float(np.hypot(*np.diff(wp, axis=0).T).sum()) * float(u.grid.cell_size)
    cfg = getattr(policy, "config", None) or TrackerConfig()
    v_slow = float(u.robot_config.v_max) * float(cfg.v_min_ratio)
    limit = 2.0 * length_m / v_slow
    plan = getattr(policy, "speed_plan", None)
    planned = getattr(plan, "total_time_s", None)
    if planned is not None and np.isfinite(planned):
        limit = max(limit, 2.0 * float(planned))
    return limit + 60.0


def max_curvature(policy: Any, executor: str, plan_turns: int) -> float:
    """The maximum curvature of the reference an executor followed: the spline's (1/world
    unit) for a smoothed one, inf for a polyline with a corner, 0 for a straight one."""
    if executor == "raw":
        return float("inf") if plan_turns > 0 else 0.0
    return float(policy.path.max_curvature)
