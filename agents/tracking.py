"""Path tracking: drive the env along a planned path at a profiled speed.

A regulated pure-pursuit follower (Coulter 1992, "Implementation of the Pure Pursuit Path
Tracking Algorithm"; speed regulation after Macenski et al. 2023, Nav2's Regulated Pure
Pursuit, in our own formulation):

* The reference is the planner's polyline, either as it is (``smooth=False``: the robot turns
  in place at each vertex, as the paper's comparators move) or smoothed by the segmented cubic
  B-spline of :mod:`agents.smoothing` (``smooth=True``).
* Speed along the reference: constant ``v_max`` (``adaptive_speed=False``) or the adaptive
  profile of :mod:`agents.speed` (slow from P1 to P5 of every corner and near obstacles, with
  acceleration limits), further scaled online by the live lidar's nearest return
  (``proximity_scale``, the robot slows when something is closer than ``d_slow``).
* Steering: the lookahead point at arc length s_near + L on the reference; heading error
  alpha to it; curvature command kappa = 2 sin(alpha) / L_d (pure pursuit), omega = v kappa.
  When |alpha| exceeds ``rotate_in_place_deg`` the robot stops and turns in place; when
  |omega| would exceed the robot's limit the linear speed is reduced so the curve is kept.

Localisation is the env's ground-truth ``info["pose"]`` (DESIGN.md), received through
:meth:`PathTracker.observe_info`, which the shared evaluation loop calls before ``predict``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.smoothing import SmoothedPath, SmoothingConfig, smooth_path
from agents.speed import SpeedConfig, proximity_scale, speed_profile
from disinfect_env.geometry import points_distance


@dataclass(frozen=True)
class TrackerConfig:
    """How a path is executed. Distances in world units (cells) unless marked ``_m``.

    Attributes:
        smooth: smooth the corners with the segmented cubic B-spline.
        adaptive_speed: adaptive speed profile and live lidar slow-down; else constant v_max.
        kmax: curvature bound for the smoother, 1/world unit (> 0).
        c: smoothing length ratio d1/d2 (0 < c <= 1).
        corner_speed_ratio: corner speed as a fraction of v_max.
        v_min_ratio: floor of the proximity slow-down as a fraction of v_max.
        d_slow_m: surface clearance (metres) below which the robot slows down.
        a_max: acceleration and braking limit of the profile, m/s^2.
        lookahead: pure-pursuit lookahead distance on a smoothed path.
        lookahead_raw: lookahead on an unsmoothed polyline (short, so corners are not cut).
        rotate_in_place_deg: heading error above which the robot turns in place.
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
    heading_gain: float = 3.0

    def __post_init__(self) -> None:
        for name in ("kmax", "d_slow_m", "a_max", "lookahead", "lookahead_raw", "heading_gain"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"TrackerConfig.{name} must be > 0, got {v!r}")
        for name in ("corner_speed_ratio", "v_min_ratio"):
            v = getattr(self, name)
            if not 0 < v <= 1:
                raise ValueError(f"TrackerConfig.{name} must be in (0, 1], got {v!r}")
        if self.v_min_ratio > self.corner_speed_ratio:
            raise ValueError("v_min_ratio must be <= corner_speed_ratio")
        if not 0 < self.rotate_in_place_deg < 180:
            raise ValueError("rotate_in_place_deg must be in (0, 180)")
        if not 0 < self.c <= 1:
            raise ValueError(f"c must be in (0, 1], got {self.c}")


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
            sc = SmoothingConfig(kmax=config.kmax, c=config.c, clearance=clearance)
            self.path = smooth_path(wp, sc, boxes=boxes)
        else:
            self.path = polyline_samples(wp)
        self.speed_config = SpeedConfig(
            v_max=self.v_max,
            v_min=config.v_min_ratio * self.v_max,
            corner_speed=config.corner_speed_ratio * self.v_max,
            d_slow=config.d_slow_m / self.cell_size,
            a_max=config.a_max / self.cell_size,
            d_max=config.a_max / self.cell_size,
            v_start=config.v_min_ratio * self.v_max,
            v_end=config.v_min_ratio * self.v_max,
        )
        surface = points_distance(self.path.points, boxes) - self.robot_radius
        self.surface_clearance = surface
        self.speeds = speed_profile(
            self.path, self.speed_config, clearance=surface, adaptive=config.adaptive_speed
        )
        self.lookahead = config.lookahead if config.smooth else config.lookahead_raw
        self._pose: np.ndarray | None = None
        self._index = 0

    # ------------------------------------------------------------------ construction
    @classmethod
    def for_env(cls, env, waypoints: np.ndarray, config: TrackerConfig = TrackerConfig()):
        """A tracker for ``env`` (wrapped or not), reading its map, robot and lidar settings."""
        u = env.unwrapped
        return cls(
            waypoints,
            u.grid.boxes,
            cell_size=u.grid.cell_size,
            v_max_mps=u.robot_config.v_max,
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
        if abs(alpha) > math.radians(self.config.rotate_in_place_deg):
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
        if self._pose is None:
            raise RuntimeError("PathTracker.predict needs observe_info(info) first (the pose)")
        v, w = self.command(self._pose, observation)
        return np.asarray(self._to_action(v, w), dtype=np.float32), state
