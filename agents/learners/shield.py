"""A lidar speed shield: caps a learned policy's speed command so that it can stop in time.

Shielding (Alshiekh et al., AAAI 2018, "Safe Reinforcement Learning via Shielding") puts a
fixed, verifiable filter between a learned policy and the actuators. This one acts on the
speed only and uses only the observation (the lidar rays), so it works on maps it never saw:

* Each lidar return is a point (r cos phi, r sin phi) in the robot frame (r from the robot
  centre, phi the ray angle). Driving straight forward, the body (a disc of radius R, widened
  by ``side_margin_m``, w = R + side_margin_m) first touches a return with |y| < w after a
  travel of ``x - sqrt(w^2 - y^2)``; the least such travel over the returns ahead is the
  *free travel* ``d_f`` (likewise ``d_b`` backwards, with x -> -x). No return: free.
* The commanded speed v is clipped to ``[-v_b, v_f]`` with ``v_f`` the largest speed from
  which the robot, after one control step at v, can brake to rest at the acceleration limit
  within ``d_f - stop_margin_m``: ``v dt + v^2 / (2 a_max) <= d_f - stop_margin_m``. The turn
  rate is never changed (the body is a disc: turning in place never makes a contact).

It is a filter, not a guarantee: it sees only the lidar's rays (a corner between two rays
can be missed), assumes a straight path over the braking distance, and braking starts from
the current speed. ``bench/ppo_generalise.py`` reports the contacts that remain.

Used by :mod:`agents.learners.ppo` (``PPOConfig.shield``): the training envs are wrapped in
:class:`ShieldWrapper` (the policy learns with the filter in the loop) and the saved policy
applies the same :class:`SpeedShield` (``shield.json`` beside ``ppo.zip``) in ``predict``.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from disinfect_env.checks import check_int, check_positive, check_real


@dataclass(frozen=True)
class SpeedShield:
    """The filter's geometry and limits (SI units; see the module docstring).

    Attributes:
        ray_angles: lidar ray angles relative to the heading, rad (observation order).
        max_range_m: lidar maximum range (an observation of 1.0 is no return).
        radius_m: robot radius.
        v_max, a_max: speed and acceleration limits, m/s and m/s^2.
        control_dt: control step, s.
        reverse: whether the action's speed entry spans [-v_max, v_max] (else [0, v_max]).
        stop_margin_m: distance left to the nearest return when braked to rest, m.
        side_margin_m: extra half-width of the swept body, m (a return abeam within it blocks
            travel towards it; 0 lets the robot drive along a wall at any positive gap).
    """

    ray_angles: tuple[float, ...]
    max_range_m: float
    radius_m: float
    v_max: float
    a_max: float
    control_dt: float
    reverse: bool = True
    stop_margin_m: float = 0.05
    side_margin_m: float = 0.05

    def __post_init__(self) -> None:
        c = "SpeedShield."
        check_int(c + "ray_angles (count)", len(self.ray_angles), 1)
        for name in ("max_range_m", "radius_m", "v_max", "a_max", "control_dt"):
            check_positive(c + name, getattr(self, name))
        check_real(c + "stop_margin_m", self.stop_margin_m, 0.0, 1.0)
        check_real(c + "side_margin_m", self.side_margin_m, 0.0, 1.0)
        object.__setattr__(self, "ray_angles", tuple(float(a) for a in self.ray_angles))
        object.__setattr__(self, "reverse", bool(self.reverse))
        ang = np.asarray(self.ray_angles, dtype=np.float64)
        object.__setattr__(self, "_cos", np.cos(ang))
        object.__setattr__(self, "_sin", np.sin(ang))

    @classmethod
    def for_env(cls, env, stop_margin_m: float = 0.05, side_margin_m: float = 0.05
                ) -> SpeedShield:
        """The shield for a DisinfectNavEnv's robot, lidar and control step."""
        from disinfect_env.lidar import ray_offsets

        u = env.unwrapped
        lc, rc, wc = u.lidar_config, u.robot_config, u.world_config
        return cls(tuple(ray_offsets(lc.n_rays, lc.fov_deg)), float(lc.max_range_m),
                   float(rc.radius_m), float(rc.v_max), float(rc.a_max),
                   float(wc.control_dt), bool(rc.reverse), float(stop_margin_m),
                   float(side_margin_m))

    def to_json(self) -> dict:
        return {f.name: (list(getattr(self, f.name)) if f.name == "ray_angles"
                         else getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_json(cls, d: dict) -> SpeedShield:
        return cls(**{**d, "ray_angles": tuple(d["ray_angles"])})

    def free_travel(self, lidar: np.ndarray) -> tuple[float, float]:
        """(forward, backward) straight travel, m, before the widened body touches a return.

        ``lidar``: the observation's lidar entries (range / max_range, in ray order).
        """
        r = np.asarray(lidar, dtype=np.float64)[: len(self.ray_angles)] * self.max_range_m
        hit = r < self.max_range_m * (1.0 - 1e-6)
        x, y = r * self._cos, r * self._sin
        w = self.radius_m + self.side_margin_m
        inside = hit & (np.abs(y) < w)
        if not inside.any():
            return math.inf, math.inf
        x, y = x[inside], y[inside]
        half = np.sqrt(w * w - y * y)
        ahead, behind = x > 1e-9, x < -1e-9  # a return abeam (x = 0) is neither
        fwd = x[ahead] - half[ahead]
        back = -x[behind] - half[behind]
        f = max(0.0, float(fwd.min())) if fwd.size else math.inf
        b = max(0.0, float(back.min())) if back.size else math.inf
        return f, b

    def speed_cap(self, free_m: float) -> float:
        """Largest speed v (m/s, <= v_max) with v dt + v^2 / (2 a_max) <= free_m -
        stop_margin_m."""
        d = free_m - self.stop_margin_m
        if d <= 0.0:
            return 0.0
        if not math.isfinite(d):
            return self.v_max
        a, dt = self.a_max, self.control_dt
        return min(self.v_max, a * (math.sqrt(dt * dt + 2.0 * d / a) - dt))

    def speed_fraction(self, a0: float) -> float:
        """v / v_max that an action's speed entry (clipped to [-1, 1]) asks for."""
        a0 = min(max(float(a0), -1.0), 1.0)
        return a0 if self.reverse else 0.5 * (a0 + 1.0)

    def filter(self, obs: np.ndarray, action: np.ndarray) -> np.ndarray:
        """The action with its speed entry clipped (a copy; float32 like the action space).

        ``obs``/``action``: one observation and action, or a batch (rows).
        """
        obs = np.asarray(obs)
        act = np.array(action, dtype=np.float32, copy=True)
        if obs.ndim == 2:
            for i in range(obs.shape[0]):
                act[i] = self.filter(obs[i], act[i])
            return act
        f, b = self.free_travel(obs)
        vf = self.speed_cap(f) / self.v_max
        a0 = float(np.clip(act[0], -1.0, 1.0))
        if self.reverse:
            a0 = min(max(a0, -self.speed_cap(b) / self.v_max), vf)
        else:  # v = (a0 + 1) / 2 v_max
            a0 = min(a0, 2.0 * vf - 1.0)
        act[0] = a0
        return act


def _taken(action, safe: np.ndarray) -> float:
    """How much of the speed command (clipped to [-1, 1]) the shield took away."""
    asked = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
    return abs(asked - float(safe[0]))


#: the fall of DisinfectRoom-v1's ``target_deficit`` that counts as progress (StuckRecovery)
WORK_PROGRESS = 0.01


@dataclass
class StuckRecovery:
    """A way out of the shield's deadlock, for a deterministic policy at test time.

    A deterministic policy that asks for a blocked speed (it reverses into a wall) gets the
    same observation back and asks again, forever. This counts the steps in which the robot
    stood still (|speed_v| < ``still``) while it asked for a speed of at least
    ``min_command`` and the shield took more than ``share`` of it away; after ``stuck_steps``
    of them in a row it drives straight, for ``recover_steps`` steps, towards the side
    (forward or back) with more free travel, through the shield, then hands back to the
    policy. Like a navigation stack's recovery behaviours (back up, then re-plan). State per
    episode: call :meth:`reset` at each episode start.

    The share is relative to what was asked: a policy that creeps backwards into a wall at a
    fifth of full speed is as stuck as one that reverses at full speed.

    A second trigger, for a policy that dithers without being blocked (it stands half a metre
    from a goal behind it, turning left and right; it circles): with ``progress_steps`` > 0,
    after ``progress_steps`` steps in which the way to the goal (the observation's
    ``geodesic_distance``, else ``goal_distance``) did not shrink by ``progress_m`` metres
    since the last progress, the robot turns in place towards the way (``geodesic_dir``,
    else the goal's bearing) until within ``align_deg``, then drives ``recover_steps`` steps
    forward through the shield: a navigation stack's "spin, then go" recovery (a turn not
    aligned after ``spin_steps`` steps hands back to the policy without the drive). Off (0)
    in files of earlier versions. On ``DisinfectRoom-v1``'s observation the way is the one to
    the target viewpoint, and dosing is progress too: a rise of ``room_coverage`` or a fall
    of ``target_deficit`` by ``WORK_PROGRESS``. Not for ``DisinfectRoom-v0``'s observation,
    whose goal entries are the way home (it has the navigation observation's length, so it
    cannot be told apart). Distances beyond the observation's cap (100 m) show no progress.
    """

    shield: SpeedShield
    stuck_steps: int = 10
    recover_steps: int = 15
    share: float = 0.5
    min_command: float = 0.05
    still: float = 0.02
    progress_steps: int = 0
    progress_m: float = 0.1
    align_deg: float = 20.0
    spin_steps: int = 40

    def __post_init__(self) -> None:
        check_int("StuckRecovery.stuck_steps", self.stuck_steps, 1)
        check_int("StuckRecovery.recover_steps", self.recover_steps, 1)
        check_real("StuckRecovery.share", self.share, 0.0, 1.0)
        check_real("StuckRecovery.min_command", self.min_command, 0.0, 1.0)
        check_real("StuckRecovery.still", self.still, 0.0, 1.0)
        check_int("StuckRecovery.progress_steps", self.progress_steps, 0)
        check_positive("StuckRecovery.progress_m", self.progress_m)
        check_real("StuckRecovery.align_deg", self.align_deg, 0.0, 180.0, lo_open=True)
        check_int("StuckRecovery.spin_steps", self.spin_steps, 1)
        from disinfect_env.envs import observation_names

        n = len(self.shield.ray_angles)
        self._speed_index = observation_names(n).index("speed_v")
        self._n_flat = len(observation_names(n))
        plain, geo = observation_names(n), observation_names(n, geodesic=True)
        from disinfect_env.envs.interface import GOAL_DISTANCE_SCALE_M
        from disinfect_env.envs.room import GUIDANCE_NAMES

        self._scale_m = GOAL_DISTANCE_SCALE_M  # observation distances are m / this

        geo_way = tuple(geo.index(k) for k in
                        ("geodesic_distance", "geodesic_dir_sin", "geodesic_dir_cos"))
        room = len(geo) + len(GUIDANCE_NAMES)  # DisinfectRoom-v1: the way to the target
        self._way = {  # (distance, direction sin, direction cos) entries, by obs length
            len(plain): tuple(plain.index(k) for k in
                              ("goal_distance", "goal_bearing_sin", "goal_bearing_cos")),
            len(geo): geo_way,
            room: geo_way,
        }
        # the room task's work entries (room_coverage, target_deficit): dosing is progress
        self._work = {room: (len(geo), len(geo) + 1)}
        self.reset()

    def reset(self) -> None:
        self.count = 0  # stuck steps in a row
        self.left = 0  # recovery steps still to drive
        self.direction = 0.0
        self.recoveries = 0  # recoveries this episode (both triggers)
        self.spin_left = 0  # steps of turning in place still allowed
        self.best = math.inf  # way-to-goal distance at the last progress, m
        self.best_work = (-math.inf, math.inf)  # (room coverage, target deficit) then
        self.since = 0  # steps since the last progress

    def to_json(self) -> dict:
        return {"stuck_steps": self.stuck_steps, "recover_steps": self.recover_steps,
                "share": self.share, "min_command": self.min_command, "still": self.still,
                "progress_steps": self.progress_steps, "progress_m": self.progress_m,
                "align_deg": self.align_deg, "spin_steps": self.spin_steps}

    @classmethod
    def from_json(cls, shield: SpeedShield, d: dict) -> StuckRecovery:
        """The inverse of :meth:`to_json`. A ``recovery.json`` of disinfect-nav's first
        shielded version has ``clip`` (the share of *full* speed taken away, a test that
        missed a slow creep into a wall): it loads with this version's stuck test, with a
        warning. Other unknown keys raise ValueError."""
        d = dict(d)
        if "clip" in d:
            d.pop("clip")
            warnings.warn("recovery.json has the earlier 'clip' stuck test; using this "
                          f"version's (share {cls.share} of the asked speed, at least "
                          f"{cls.min_command} of full speed)", stacklevel=2)
        names = {f.name for f in dataclasses.fields(cls)} - {"shield"}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"recovery.json: unknown keys {unknown}; expected {sorted(names)}")
        return cls(shield, **d)

    def _way_to_goal(self, obs: np.ndarray) -> tuple[float, float]:
        """(distance in m, direction in rad relative to the heading) of the way to the goal."""
        idx = self._way.get(len(obs))
        if idx is None:
            raise ValueError(f"StuckRecovery: an observation of {len(obs)} entries is not a "
                             f"flat DisinfectNav observation ({self._n_flat} or "
                             f"{self._n_flat + 3})")
        d, si, co = (float(obs[i]) for i in idx)
        return d * self._scale_m, math.atan2(si, co)

    def act(self, obs: np.ndarray, action: np.ndarray) -> np.ndarray:
        """The shielded action for one observation and the policy's raw action."""
        obs = np.asarray(obs)
        if self.progress_steps:
            dist, angle = self._way_to_goal(obs)
            progress = dist < self.best - self.progress_m
            w = self._work.get(len(obs))
            work = (-math.inf, math.inf) if w is None else (float(obs[w[0]]), float(obs[w[1]]))
            if w is not None and (work[0] > self.best_work[0] + 1e-6
                                  or work[1] < self.best_work[1] - WORK_PROGRESS):
                progress = True
            if progress:
                self.best, self.best_work, self.since = dist, work, 0
            else:
                self.since += 1
            if self.spin_left > 0:
                if abs(angle) > math.radians(self.align_deg):
                    self.spin_left -= 1
                    turn = np.array(action, dtype=np.float32, copy=True)
                    turn[0] = 0.0 if self.shield.reverse else -1.0  # rest
                    turn[1] = min(max(angle / 0.5, -1.0), 1.0)
                    return self.shield.filter(obs, turn)
                self.spin_left = 0
                self.left, self.direction = self.recover_steps, 1.0
        if self.left > 0:
            self.left -= 1
            drive = np.array(action, dtype=np.float32, copy=True)
            drive[0], drive[1] = self.direction, 0.0
            return self.shield.filter(obs, drive)
        safe = self.shield.filter(obs, action)
        # in speed (v / v_max), not command units: a forward-only robot's command -1 is rest
        asked = self.shield.speed_fraction(np.asarray(action).reshape(-1)[0])
        taken = abs(asked - self.shield.speed_fraction(safe[0]))
        blocked = abs(asked) >= self.min_command and taken > self.share * abs(asked)
        if blocked and abs(float(obs[self._speed_index])) < self.still:
            self.count += 1
        else:
            self.count = 0
        if self.count >= self.stuck_steps:
            f, b = self.shield.free_travel(obs)
            self.direction = 1.0 if f >= b or not self.shield.reverse else -1.0
            self.left, self.count = self.recover_steps, 0
            self.recoveries += 1
        elif self.progress_steps and self.since >= self.progress_steps:
            self.spin_left, self.since = self.spin_steps, 0
            self.best = self._way_to_goal(obs)[0]
            self.recoveries += 1
        return safe


class ShieldWrapper(gym.Wrapper):
    """Applies a :class:`SpeedShield` to every action of a continuous DisinfectNav env.

    ``penalty``: reward cost per second per unit of speed command the shield took away
    (``|a0 - filtered a0|``, up to 2), added to the reward and reported as
    ``info["reward_shield"]`` (<= 0). A policy that keeps asking for a blocked speed (a
    deterministic policy that reverses into a wall asks again at every step, and stays) pays
    for it, so it learns to ask for what it can do (shielding with punishment, as in Alshiekh
    et al.). 0: no cost, and no ``reward_shield`` key.
    """

    def __init__(self, env: gym.Env, stop_margin_m: float = 0.05,
                 side_margin_m: float = 0.05, penalty: float = 0.0) -> None:
        super().__init__(env)
        if getattr(env.unwrapped, "discrete", False):
            raise ValueError("the speed shield needs continuous actions (discrete=False)")
        check_real("ShieldWrapper.penalty", penalty, 0.0)
        self.shield = SpeedShield.for_env(env, stop_margin_m, side_margin_m)
        self.penalty = float(penalty)
        self._dt = float(env.unwrapped.world_config.control_dt)
        self._obs: np.ndarray | None = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        safe = self.shield.filter(self._obs, action)
        obs, reward, terminated, truncated, info = self.env.step(safe)
        self._obs = obs
        if self.penalty > 0.0:
            cost = -self.penalty * self._dt * _taken(action, safe)
            info["reward_shield"] = cost
            reward = float(reward) + cost
        return obs, reward, terminated, truncated, info
