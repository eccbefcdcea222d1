"""Path tracking: drive the env along a planned path at a profiled speed.

A regulated pure-pursuit follower (Coulter 1992, "Implementation of the Pure Pursuit Path
Tracking Algorithm"; speed regulation after Macenski et al. 2023, Nav2's Regulated Pure
Pursuit, in our own formulation):

* The reference is the planner's polyline, either as it is (``smooth=False``: the robot turns
  in place at each vertex, as the paper's comparators move) or smoothed by the segmented cubic
  B-spline of :mod:`agents.execution.smoothing` (``smooth=True``).
* Speed along the reference: constant ``v_max`` (``adaptive_speed=False``) or the adaptive
  profile of :mod:`agents.execution.speed` (slow from P1 to P5 of every corner and near
  obstacles, with acceleration limits), further scaled online by the live lidar's nearest return
  (``proximity_scale``, the robot slows when something is closer than ``d_slow``).
* Steering: the lookahead point at arc length s_near + L on the reference; heading error
  alpha to it; curvature command kappa = 2 sin(alpha) / L_d (pure pursuit), omega = v kappa.
  When |alpha| exceeds ``rotate_in_place_deg`` (before the robot first drives off the
  start: ``depart_align_deg``, so it leaves its reset heading in place) the robot stops and
  turns in place; when
  |omega| would exceed the robot's limit the linear speed is reduced so the curve is kept.

Localisation is the env's ground-truth ``info["pose"]`` (docs/design.md), received through
:meth:`PathTracker.observe_info`, which the shared evaluation loop calls before ``predict``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from agents.execution.smoothing import SmoothedPath, SmoothingConfig, smooth_path
from agents.execution.speed import SpeedConfig, proximity_scale, speed_profile, travel_time
from disinfect_env.checks import check_positive, check_real
from disinfect_env.geometry import points_distance


@dataclass(frozen=True)
class TrackerConfig:
    """How a path is executed. Lengths in metres (on the paper's 1 m grids, metres and world
    units coincide; on a 0.1 m grid the tracker converts, so a robot keeps its physical
    lookahead and turning radius at any map resolution).

    Attributes:
        smooth: smooth the corners with the segmented cubic B-spline.
        adaptive_speed: adaptive speed profile and live lidar slow-down; else constant v_max.
        kmax: curvature bound for the smoother, 1/m (> 0).
        c: smoothing length ratio d1/d2 (0 < c <= 1).
        corner_speed_ratio: corner speed as a fraction of v_max.
        v_min_ratio: floor of the proximity slow-down as a fraction of v_max.
        d_slow_m: surface clearance (metres) below which the robot slows down.
        a_max: acceleration and braking limit of the profile, m/s^2.
        lookahead: pure-pursuit lookahead distance on a smoothed path, m.
        lookahead_raw: lookahead on an unsmoothed polyline, m (short, so corners are not cut).
        rotate_in_place_deg: heading error above which the robot turns in place.
        depart_align_deg: heading error above which the robot, before it has left the
            start, turns in place (at most ``rotate_in_place_deg``): it leaves its reset
            heading for the first segment in place, so the departure is no curve of the
            trajectory (docs/design.md "Metrics", turns of an executed trajectory).
        heading_gain: omega = gain * alpha while turning in place (rad/s per rad).
    """

    smooth: bool = True
    adaptive_speed: bool = True
    kmax: float = 1.0
    c: float = 0.5
    corner_speed_ratio: float = 0.3
    v_min_ratio: float = 0.2
    d_slow_m: float = 1.0
    a_max: float = 0.5
    lookahead: float = 0.6
    lookahead_raw: float = 0.3
    rotate_in_place_deg: float = 35.0
    depart_align_deg: float = 2.0
    heading_gain: float = 3.0

    def __post_init__(self) -> None:
        for name in ("kmax", "d_slow_m", "a_max", "lookahead", "lookahead_raw", "heading_gain"):
            check_positive(f"TrackerConfig.{name}", getattr(self, name))
        for name in ("corner_speed_ratio", "v_min_ratio", "c"):
            check_real(f"TrackerConfig.{name}", getattr(self, name), 0.0, 1.0, lo_open=True)
        if self.v_min_ratio > self.corner_speed_ratio:
            raise ValueError("v_min_ratio must be <= corner_speed_ratio")
        check_real("TrackerConfig.rotate_in_place_deg", self.rotate_in_place_deg, 0.0, 180.0,
                   lo_open=True, hi_open=True)
        check_real("TrackerConfig.depart_align_deg", self.depart_align_deg, 0.0, 180.0,
                   lo_open=True, hi_open=True)


def smoothing_config(config: TrackerConfig, cell_size: float, clearance: float):
    """The smoother's settings in world units: ``config.kmax`` (1/m) times the cell size."""
    return SmoothingConfig(kmax=float(config.kmax) * float(cell_size), c=config.c,
                           clearance=clearance)


def speed_config_for(config: TrackerConfig, v_max: float, cell_size: float) -> SpeedConfig:
    """The speed limits (world units) of a tracker that cruises at ``v_max`` (world units per
    second): corner speed and proximity floor as fractions of ``v_max``, ramped from and to
    ``v_min_ratio * v_max`` at ``config.a_max``."""
    return SpeedConfig(
        v_max=v_max,
        v_min=config.v_min_ratio * v_max,
        corner_speed=config.corner_speed_ratio * v_max,
        d_slow=config.d_slow_m / cell_size,
        a_max=config.a_max / cell_size,
        d_max=config.a_max / cell_size,
        v_start=config.v_min_ratio * v_max,
        v_end=config.v_min_ratio * v_max,
    )


def polyline_samples(waypoints: np.ndarray, step: float = 0.05) -> SmoothedPath:
    """An unsmoothed polyline sampled every ``step`` as a SmoothedPath with no corners."""
    wp = np.asarray(waypoints, dtype=float)
    pts = [wp[:1]]
    for a, b in zip(wp[:-1], wp[1:]):
        n = max(1, int(math.ceil(np.hypot(*(b - a)) / step)))
        t = np.arange(1, n + 1)[:, None] / n
        pts.append(a + t * (b - a))
    p = np.vstack(pts)
    d = np.diff(p, axis=0)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(d[:, 0], d[:, 1]))])
    h = np.arctan2(d[:, 1], d[:, 0])
    heading = np.concatenate([h, h[-1:]]) if len(h) else np.zeros(1)
    return SmoothedPath(p, s, np.zeros(len(p)), heading, [], wp)


class PathTracker:
    """A Policy (SB3 ``predict`` signature) that follows one path in a DisinfectNav env.

    Build it with :meth:`for_env`; the evaluation loop calls :meth:`observe_info` with the
    env's info before every ``predict``.
    """

    def __init__(
        self,
        waypoints: np.ndarray,
        boxes: np.ndarray,
        *,
        cell_size: float,
        v_max_mps: float,
        omega_max: float,
        robot_radius: float,
        clearance: float,
        command_to_action,
        lidar_distance=None,
        config: TrackerConfig = TrackerConfig(),
    ) -> None:
        self.config = config
        self.cell_size = float(cell_size)
        self.v_max = float(v_max_mps) / self.cell_size  # world units per second
        self.omega_max = float(omega_max)
        self.robot_radius = float(robot_radius)
        self._to_action = command_to_action
        self._lidar_distance = lidar_distance
        wp = np.asarray(waypoints, dtype=float)
        if config.smooth:
            sc = smoothing_config(config, self.cell_size, clearance)
            self.path = smooth_path(wp, sc, boxes=boxes)
        else:
            self.path = polyline_samples(wp)
        self.speed_config = speed_config_for(config, self.v_max, self.cell_size)
        surface = points_distance(self.path.points, boxes) - self.robot_radius
        self.surface_clearance = surface
        self.speeds = speed_profile(
            self.path, self.speed_config, clearance=surface, adaptive=config.adaptive_speed
        )
        lookahead_m = config.lookahead if config.smooth else config.lookahead_raw
        self.lookahead = lookahead_m / self.cell_size
        self._pose: np.ndarray | None = None
        self._index = 0
        self._departed = False

    # ------------------------------------------------------------------ construction
    @classmethod
    def for_env(cls, env, waypoints: np.ndarray, config: TrackerConfig = TrackerConfig(),
                v_max_mps: float | None = None):
        """A tracker for ``env`` (wrapped or not), reading its map, robot and lidar settings;
        ``v_max_mps`` (default: the robot's v_max) is the cruise speed of the profile."""
        u = env.unwrapped
        return cls(
            waypoints,
            u.grid.boxes,
            cell_size=u.grid.cell_size,
            v_max_mps=u.robot_config.v_max if v_max_mps is None else v_max_mps,
            omega_max=u.robot_config.omega_max,
            robot_radius=u.robot_config.radius_m / u.grid.cell_size,
            clearance=u.clearance,
            command_to_action=u.command_to_action,
            lidar_distance=u.lidar_min_distance,
            config=config,
        )

    # ------------------------------------------------------------------ policy interface
    def reset(self) -> None:
        self._pose = None
        self._index = 0
        self._departed = False

    def _turns_in_place(self, alpha: float) -> bool:
        """True if the robot turns in place at heading error ``alpha`` (rad): above
        ``rotate_in_place_deg``, or above ``depart_align_deg`` until it first drives off."""
        lim = self.config.rotate_in_place_deg
        if not self._departed:
            lim = min(lim, self.config.depart_align_deg)
        if abs(alpha) > math.radians(lim):
            return True
        self._departed = True
        return False

    def observe_info(self, info: dict[str, Any]) -> None:
        self._pose = np.asarray(info["pose"], dtype=float)

    def _progress(self, xy: np.ndarray) -> int:
        """Nearest sample within a window ahead of the last one (monotone progress)."""
        pts = self.path.points
        i0 = self._index
        i1 = min(len(pts), i0 + 200)
        d = np.hypot(pts[i0:i1, 0] - xy[0], pts[i0:i1, 1] - xy[1])
        self._index = i0 + int(np.argmin(d))
        return self._index

    def command(self, pose: np.ndarray, obs: np.ndarray | None = None) -> tuple[float, float]:
        """(v in m/s, omega in rad/s) for a pose (x, y, heading) in world units."""
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        i = self._progress(np.array([x, y]))
        s_near = self.path.s[i]
        target = self.path.point_at(s_near + self.lookahead)
        dx, dy = target[0] - x, target[1] - y
        dist = math.hypot(dx, dy)
        if dist < 1e-9:
            return 0.0, 0.0
        alpha = math.atan2(dy, dx) - th
        alpha = (alpha + math.pi) % (2 * math.pi) - math.pi
        if self._turns_in_place(alpha):
            w = math.copysign(min(self.omega_max, self.config.heading_gain * abs(alpha)), alpha)
            return 0.0, w
        v = float(self.speeds[i])
        if self.config.adaptive_speed and self._lidar_distance is not None and obs is not None:
            d_live = self._lidar_distance(obs)
            if d_live is not None and np.isfinite(d_live):
                surface = d_live - self.robot_radius
                v = min(v, self.v_max * float(proximity_scale(surface, self.speed_config)))
        kappa = 2.0 * math.sin(alpha) / dist
        w = v * kappa
        if abs(w) > self.omega_max:
            v *= self.omega_max / abs(w)
            w = math.copysign(self.omega_max, w)
        return v * self.cell_size, w

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        if episode_start is not None and bool(np.asarray(episode_start).any()):
            self._index = 0
            self._departed = False
        if self._pose is None:
            raise RuntimeError("PathTracker.predict needs observe_info(info) first (the pose)")
        v, w = self.command(self._pose, observation)
        return np.asarray(self._to_action(v, w), dtype=np.float32), state


def driven_samples(env, points: np.ndarray, goal) -> int:
    """How many leading samples of a path (``points``, (N, 2)) a nav episode in ``env``
    drives when its goal is ``goal``: up to and including the first sample within the env's
    ``goal_tolerance`` of it (the episode ends there); all N in a room mission (no goal) or
    if no sample comes that close. The goal is passed, not read from the env: a tracker is
    built before the reset that sets the env's goal (:func:`executors.execute_path` resets
    to the path's end)."""
    u = env.unwrapped
    pts = np.asarray(points, dtype=float)
    tol = getattr(u, "goal_tolerance", None)
    if getattr(u, "room_mission", False) or goal is None or tol is None:
        return len(pts)
    d = np.hypot(pts[:, 0] - float(goal[0]), pts[:, 1] - float(goal[1]))
    inside = np.flatnonzero(d <= tol)
    return int(inside[0]) + 1 if len(inside) else len(pts)


def adaptive_run(env, waypoints: np.ndarray,
                 config: TrackerConfig = TrackerConfig()) -> tuple[PathTracker, float]:
    """The ``adaptive`` executor's tracker for ``waypoints`` in ``env`` (``config`` with
    ``smooth`` and ``adaptive_speed`` on) and the travel time of its planned speed profile
    along the smoothed path, s (:func:`agents.execution.speed.travel_time`: the offline
    profile, so the live lidar slow-down and turning in place are not in it). The time budget
    of ``dose-optimal`` and ``constant-time`` ("the adaptive run's time")."""
    tr = PathTracker.for_env(env, waypoints, replace(config, smooth=True, adaptive_speed=True))
    return tr, travel_time(tr.path.s, tr.speeds)


class ProfileTracker(PathTracker):
    """Follow a given speed profile along arc length, with dwell stops (the dose-optimal and
    room-mission executor).

    The profile is piecewise constant: moving speed ``v_seg[k]`` (world units per second) on
    ``[s_knots[k], s_knots[k + 1]]``, so the planned moving time to reach arc length s is
    ``T(s) = integral ds / v``. Each control step, from the robot's progress s (its projection
    on ``path``), the speed command is the one that reaches ``T^-1(T(s) + control_dt)`` in one
    step: the robot spends on every piece of the path the time the plan gives it, even where
    the profile changes faster than one control step resolves. Before every stop the command
    is capped by ``sqrt(2 a_max (s_stop - s))`` and the target by the stop itself; at a stop
    (arc length, seconds) the robot holds still until ``seconds`` of simulated time
    (``info["time_s"]``) have passed since it arrived (rounded up to whole control steps),
    then drives on. At the end of the path (after the last stop) it holds still and ``done``
    is True. Steering is pure pursuit as in :class:`PathTracker` (same lookahead, turn in
    place above ``rotate_in_place_deg`` or, at the start, ``depart_align_deg``, linear speed
    reduced to keep omega within limits); there is no live-lidar slow-down: the profile is
    the plan. :class:`PathTracker`'s own configurations are unchanged.
    """

    _WINDOW = 1.0  # world units of arc length ahead searched for the progress estimate
    _END_TOL = 0.03  # world units: the path counts as driven within this of its end
    _SHARP_DEG = 30.0  # a sample where the heading turns more than this is a sharp corner
    _CORNER_TOL = 0.03  # world units: a sharp corner counts as reached within this

    def __init__(
        self,
        path: SmoothedPath,
        s_knots: np.ndarray,
        v_seg: np.ndarray,
        stops: list[tuple[float, float]] | None = None,
        *,
        cell_size: float,
        v_max_mps: float,
        omega_max: float,
        robot_radius: float,
        command_to_action,
        control_dt: float,
        config: TrackerConfig = TrackerConfig(),
    ) -> None:
        self.config = config
        self.cell_size = float(cell_size)
        self.v_max = float(v_max_mps) / self.cell_size
        self.omega_max = float(omega_max)
        self.robot_radius = float(robot_radius)
        self.control_dt = float(control_dt)
        if not (math.isfinite(self.control_dt) and self.control_dt > 0):
            raise ValueError(f"control_dt must be finite and > 0, got {control_dt!r}")
        self._to_action = command_to_action
        self._lidar_distance = None
        self.path = path
        sk = np.asarray(s_knots, dtype=float)
        vs = np.asarray(v_seg, dtype=float)
        if sk.ndim != 1 or vs.shape != (len(sk) - 1,) or len(vs) == 0:
            raise ValueError(
                f"s_knots (M + 1,) and v_seg (M,) must match, got {sk.shape} and {vs.shape}"
            )
        if np.any(np.diff(sk) < 0) or not np.isfinite(sk).all():
            raise ValueError("s_knots must be finite and non-decreasing")
        if not np.isfinite(vs).all() or vs.min() <= 0:
            raise ValueError("v_seg must be finite and > 0 (a stop is a dwell, not speed 0)")
        self.s_knots = sk
        self.v_seg = np.minimum(vs, self.v_max)
        self.t_knots = np.concatenate([[0.0], np.cumsum(np.diff(sk) / self.v_seg)])
        self.stops = sorted((float(a), float(t)) for a, t in (stops or []))
        for _, secs in self.stops:
            if not (math.isfinite(secs) and secs >= 0):
                raise ValueError(f"stop seconds must be finite and >= 0, got {secs!r}")
        self.a_max = float(config.a_max) / self.cell_size
        # per-sample speeds (for plots and the interface of PathTracker)
        k = np.clip(np.searchsorted(sk, path.s, side="right") - 1, 0, len(vs) - 1)
        self.speeds = self.v_seg[k]
        self.speed_config = None
        self.surface_clearance = None
        lookahead_m = config.lookahead if config.smooth else config.lookahead_raw
        self.lookahead = lookahead_m / self.cell_size
        step = float(np.median(np.diff(path.s))) if len(path.s) > 1 else 1.0
        # progress may advance at most what the robot can drive in two control steps (plus a
        # sample), so it never jumps to a later part of the path that passes close by
        reach = 2.0 * self.v_max * self.control_dt + step
        self._window = max(2, int(math.ceil(min(self._WINDOW, reach) / max(step, 1e-9))) + 1)
        # sharp corners (the robot drives into them, stops and turns in place): the
        # lookahead point and the progress estimate never pass the next one
        d = np.diff(path.points, axis=0)
        seg_h = np.arctan2(d[:, 1], d[:, 0])
        moving = np.hypot(d[:, 0], d[:, 1]) > 1e-12
        sharp = []
        last_h = None
        for k in range(len(seg_h)):
            if not moving[k]:
                continue
            if last_h is not None:
                turn = abs((seg_h[k] - last_h + math.pi) % (2 * math.pi) - math.pi)
                if turn > math.radians(self._SHARP_DEG):
                    sharp.append(k)
            last_h = seg_h[k]
        self._sharp_idx = np.array(sharp, dtype=np.int64)
        self.reset()

    @classmethod
    def for_env(cls, env, path: SmoothedPath, s_knots: np.ndarray,  # type: ignore[override]
                v_seg: np.ndarray, stops: list[tuple[float, float]] | None = None,
                config: TrackerConfig = TrackerConfig()):
        """A profile tracker for ``env`` (wrapped or not), reading its map and robot."""
        u = env.unwrapped
        return cls(
            path, s_knots, v_seg, stops,
            cell_size=u.grid.cell_size,
            v_max_mps=u.robot_config.v_max,
            omega_max=u.robot_config.omega_max,
            robot_radius=u.robot_config.radius_m / u.grid.cell_size,
            command_to_action=u.command_to_action,
            control_dt=u.world_config.control_dt,
            config=config,
        )

    def reset(self) -> None:
        self._pose = None
        self._index = 0
        self._time = 0.0
        self._stop_k = 0
        self._stop_since: float | None = None
        self._corner_k = 0
        self._debt = 0.0  # planned seconds of arc skipped by snapping to a corner or the end
        self._debt_since: float | None = None
        self._end_paid = False
        self._departed = False
        self.done = False

    def _t_of(self, s: float) -> float:
        return float(np.interp(s, self.s_knots, self.t_knots))

    def _pay_debt(self) -> bool:
        """Hold still for the planned time of an arc snapped over; True while holding."""
        if self._debt <= 0:
            return False
        if self._debt_since is None:
            self._debt_since = self._time
        if self._time - self._debt_since < self._debt - 1e-9:
            return True
        self._debt = 0.0
        self._debt_since = None
        return False

    def observe_info(self, info: dict[str, Any]) -> None:
        self._pose = np.asarray(info["pose"], dtype=float)
        self._time = float(info.get("time_s", self._time))

    def _next_corner(self) -> int | None:
        """Sample index of the next sharp corner not yet reached (None if none is left)."""
        k = self._corner_k
        return int(self._sharp_idx[k]) if k < len(self._sharp_idx) else None

    def _progress(self, xy: np.ndarray) -> int:
        pts = self.path.points
        i0 = self._index
        i1 = min(len(pts), i0 + self._window)
        corner = self._next_corner()
        if corner is not None:
            i1 = min(i1, corner + 1)
        d = np.hypot(pts[i0:i1, 0] - xy[0], pts[i0:i1, 1] - xy[1])
        self._index = i0 + int(np.argmin(d))
        return self._index

    def arc_position(self, xy: np.ndarray) -> float:
        """The robot's progress: its projection on the path near the nearest sample."""
        i = self._progress(xy)
        pts, s = self.path.points, self.path.s
        best_d, best_s = math.inf, float(s[i])
        for j in (i - 1, i):
            if j < 0 or j + 1 >= len(pts):
                continue
            a, b = pts[j], pts[j + 1]
            ab = b - a
            L2 = float(ab @ ab)
            f = 0.0 if L2 <= 0 else min(1.0, max(0.0, float((xy - a) @ ab) / L2))
            q = a + f * ab
            d = math.hypot(xy[0] - q[0], xy[1] - q[1])
            if d < best_d:
                best_d, best_s = d, float(s[j] + f * (s[j + 1] - s[j]))
        return max(best_s, float(s[self._index - 1]) if self._index > 0 else 0.0)

    def _hold(self) -> np.ndarray:
        return np.asarray(self._to_action(0.0, 0.0), dtype=np.float32)

    def _speed(self, s_now: float) -> float:
        """World-unit speed command for one control step from arc length s_now."""
        t_now = float(np.interp(s_now, self.s_knots, self.t_knots))
        s_goal = float(np.interp(t_now + self.control_dt, self.t_knots, self.s_knots))
        v_cap = math.inf
        if self._stop_k < len(self.stops):
            s_stop = self.stops[self._stop_k][0]
            s_goal = min(s_goal, s_stop)
            v_cap = math.sqrt(2.0 * self.a_max * max(s_stop - s_now, 0.0))
        corner = self._next_corner()
        if corner is not None:
            s_c = float(self.path.s[corner])
            s_goal = min(s_goal, s_c)
            v_cap = min(v_cap, math.sqrt(2.0 * self.a_max * max(s_c - s_now, 0.0)))
        # brake one control step early for every slower piece ahead (the command acts with a
        # step's delay and the physics limits deceleration)
        reach = self.v_max * self.v_max / (2.0 * self.a_max) + 2.0 * self.v_max * self.control_dt
        k0 = int(np.searchsorted(self.s_knots, s_now, side="right"))
        k1 = min(int(np.searchsorted(self.s_knots, s_now + reach, side="right")),
                 len(self.v_seg))
        if k1 > k0:
            ahead = np.maximum(self.s_knots[k0:k1] - s_now - self.v_max * self.control_dt, 0.0)
            vk = self.v_seg[k0:k1]
            v_cap = min(v_cap, float(np.min(np.sqrt(vk * vk + 2.0 * self.a_max * ahead))))
        v = (s_goal - s_now) / self.control_dt
        # never stall short of a target: a crawl reaches it
        return min(max(v, 0.02 * self.v_max), v_cap if v_cap > 0 else 0.02 * self.v_max,
                   self.v_max)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        if self._pose is None:
            raise RuntimeError("ProfileTracker.predict needs observe_info(info) first (the pose)")
        if self.done:
            return self._hold(), state
        if self._pay_debt():
            return self._hold(), state
        x, y, th = float(self._pose[0]), float(self._pose[1]), float(self._pose[2])
        xy = np.array([x, y])
        s_now = self.arc_position(xy)
        tol = 0.5 * float(self.path.s[-1]) / max(len(self.path.s) - 1, 1)
        while self._stop_k < len(self.stops):
            s_stop, secs = self.stops[self._stop_k]
            if s_now < s_stop - max(tol, 1e-3):
                break
            if self._stop_since is None:
                self._stop_since = self._time
            if self._time - self._stop_since < secs - 1e-9:
                return self._hold(), state
            self._stop_k += 1
            self._stop_since = None
        end = self.path.points[-1]
        if self._stop_k >= len(self.stops) and (
            self.path.length - s_now <= self._END_TOL
            and math.hypot(end[0] - x, end[1] - y) <= self._END_TOL
        ):
            debt = self._t_of(self.path.length) - self._t_of(s_now)
            if debt > 1e-9 and self._debt_since is None and not getattr(self, "_end_paid", False):
                self._debt = debt
                self._end_paid = True
                self._pay_debt()
                return self._hold(), state
            self.done = True
            return self._hold(), state
        corner = self._next_corner()
        while corner is not None:
            c_xy = self.path.points[corner]
            if math.hypot(c_xy[0] - x, c_xy[1] - y) > self._CORNER_TOL:
                break
            self._corner_k += 1  # reached: turn in place towards the next leg
            self._index = max(self._index, corner)
            s_c = float(self.path.s[corner])
            if s_c > s_now:
                self._debt = self._t_of(s_c) - self._t_of(s_now)
                s_now = s_c
                if self._pay_debt():
                    return self._hold(), state
            corner = self._next_corner()
        v = self._speed(s_now)
        s_look = s_now + self.lookahead
        if corner is not None:
            s_look = min(s_look, float(self.path.s[corner]))
        target = self.path.point_at(s_look)
        dx, dy = target[0] - x, target[1] - y
        dist = math.hypot(dx, dy)
        if dist < 1e-9:
            self.done = self._stop_k >= len(self.stops)
            return self._hold(), state
        alpha = math.atan2(dy, dx) - th
        alpha = (alpha + math.pi) % (2 * math.pi) - math.pi
        if self._turns_in_place(alpha):
            w = math.copysign(min(self.omega_max, self.config.heading_gain * abs(alpha)), alpha)
            return np.asarray(self._to_action(0.0, w), dtype=np.float32), state
        kappa = 2.0 * math.sin(alpha) / dist
        w = v * kappa
        if abs(w) > self.omega_max:
            v *= self.omega_max / abs(w)
            w = math.copysign(self.omega_max, w)
        return np.asarray(self._to_action(v * self.cell_size, w), dtype=np.float32), state
