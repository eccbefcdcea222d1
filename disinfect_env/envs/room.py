"""DisinfectRoomEnv: disinfect every reachable face of a room (Gymnasium API), no goal.

The whole-room mission of UV-C disinfection robots (e.g. Conroy, Thierauf, Rule, Krause,
Akitaya, Gonczi, Korman and Scheutz, ICRA 2021): start somewhere, bring every obstacle face
that the lamp can reach at all to the target dose, in as little time as possible. Same
robot, world, lidar and dose model as :class:`disinfect_env.envs.nav.DisinfectNavEnv`,
which this class extends.

Reachable faces
---------------
The candidate lamp positions are the free cell centres in the start's free region
(:func:`candidate_stops`; for a robot wider than a cell, on the inflated map); a face is
*reachable* if it is visible (in front and unoccluded, the dose model's rule) from at least
one of them. ``room_coverage`` is the share of the reachable faces at the target dose (1.0
if none is reachable). Faces lit only from positions off every cell centre are not counted.

Hooks used from the parent (kept small on purpose): the constructor's keyword arguments
(``max_episode_steps`` is derived from ``time_limit_s``), ``reset(options={"start", "goal",
"heading", "map"})``, ``step``, and the attributes ``grid``, ``start``, ``dose_model``,
``radius``, ``world.control_dt``, ``reward_config`` and ``goal_tolerance`` (set to -inf so
the parent never ends an episode at its internal goal, which is the start).
"""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict
from typing import Any

import numpy as np
from gymnasium import spaces

from disinfect_env.checks import check_int, check_positive, check_real
from disinfect_env.envs.interface import StepEvent
from disinfect_env.envs.kernels import geodesic_distance_field
from disinfect_env.envs.nav import DisinfectNavEnv
from disinfect_env.maps import GridMap
from disinfect_env.metrics import dose_sufficiency

__all__ = ["DisinfectRoomEnv", "candidate_stops", "reachable_faces"]

_ROOM_OPTION_KEYS = ("map", "start", "heading")
_REACH_CACHE: OrderedDict[str, tuple[np.ndarray, np.ndarray]] = OrderedDict()


#: the two entries ``guidance=True`` appends to the navigation observation
GUIDANCE_NAMES = ("room_coverage", "target_deficit")
#: the Dict observation's ``dose_map``: K x K cells of DOSE_MAP_CELL_M metres around the robot,
#: in its frame (an 8 m square: the lamp's dose falls with the squared distance, so the faces
#: that matter next are near)
DOSE_MAP_SIZE = 16
DOSE_MAP_CELL_M = 0.5
_SERVE_CACHE: OrderedDict[str, np.ndarray] = OrderedDict()
#: a viewpoint serves a face if its irradiance there is at least this share of the best
#: viewpoint's
SERVE_SHARE = 0.5


def _serving_stops(dose_model, grid: GridMap, stops: np.ndarray,
                   reach_idx: np.ndarray) -> np.ndarray:
    """(K, R) bool: viewpoint k serves reachable face j (irradiance >= SERVE_SHARE of the
    face's best over all viewpoints, and > 0). Cached per map and viewpoints."""
    key = hashlib.sha256(np.ascontiguousarray(grid.occupancy).tobytes() + stops.tobytes()
                         + reach_idx.tobytes()).hexdigest() + f":{grid.shape}:{grid.cell_size}"
    hit = _SERVE_CACHE.get(key)
    if hit is not None:
        return hit
    u = np.zeros((len(stops), len(reach_idx)))
    for k, p in enumerate(stops):
        u[k] = dose_model.irradiance(p)[reach_idx]
    best = u.max(axis=0) if len(stops) else np.zeros(len(reach_idx))
    serves = (u > 0.0) & (u >= SERVE_SHARE * best[None, :])
    _SERVE_CACHE[key] = serves
    while len(_SERVE_CACHE) > 16:
        _SERVE_CACHE.popitem(last=False)
    return serves


def candidate_stops(grid: GridMap, start: tuple[float, float], radius: float = 0.3) -> np.ndarray:
    """(K, 2) free cell centres in the start's free region, row-major (robot radius in world
    units; at radius >= 0.5 the map is inflated first)."""
    nav = grid.inflate(radius) if radius >= 0.5 else grid
    lab = nav.components()
    r, c = nav.cell_of(start)
    if lab[r, c] == 0:
        raise ValueError(f"start ({start[0]:g}, {start[1]:g}) is not in free space")
    cells = np.argwhere(lab == lab[r, c])
    return np.column_stack([cells[:, 1] + 0.5, cells[:, 0] + 0.5]).astype(float)


def reachable_faces(dose_model, grid: GridMap, start: tuple[float, float],
                    radius: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """(reachable (T,) bool, candidate stops (K, 2)): faces visible from some candidate stop."""
    stops = candidate_stops(grid, start, radius)
    key = hashlib.sha256(
        np.ascontiguousarray(grid.occupancy).tobytes() + stops.tobytes()
    ).hexdigest() + f":{grid.shape}"
    hit = _REACH_CACHE.get(key)
    if hit is not None and len(hit[0]) == dose_model.n_targets:
        return hit[0].copy(), hit[1].copy()
    reach = np.zeros(dose_model.n_targets, dtype=bool)
    for p in stops:
        reach |= dose_model.visible(p)
    _REACH_CACHE[key] = (reach, stops)
    while len(_REACH_CACHE) > 32:
        _REACH_CACHE.popitem(last=False)
    return reach.copy(), stops.copy()


class DisinfectRoomEnv(DisinfectNavEnv):
    """Bring every reachable face of a room to the target UV-C dose, then stop.

    ## Description
    The robot, lamp, lidar and physics of ``DisinfectNav-v0``, without a goal: the task is
    whole-room disinfection. The set of faces that count is fixed at reset (module
    docstring, "Reachable faces").

    ## Action Space
    As ``DisinfectNav-v0`` (continuous (v, omega) in [-1, 1]^2).

    ## Observation Space
    As ``DisinfectNav-v0``; the goal entries refer to the start pose ("home").

    With ``guidance=True`` (``DisinfectRoom-v1``) the observation says what is left to do:
    the goal entries and the geodesic entries (``geodesic_observation`` is on) refer to the
    *target*, the nearest viewpoint (8-connected geodesic distance from the robot) that still
    serves a reachable face below the target dose, and two entries follow, ``room_coverage``
    (share of the reachable faces done) and ``target_deficit`` (the mean remaining share of the
    target dose over the faces the target serves), both in [0, 1]: ``(N + 10,)``. Viewpoints
    are the candidate stops (module docstring); viewpoint k *serves* face j if its irradiance
    there is at least ``SERVE_SHARE`` (0.5) of face j's best over all viewpoints, so every
    reachable face has one. The target moves on once every face it serves is done, and is
    the start ("home") when nothing is left (``env.target`` is then None). Why this and not a
    dose raster around the robot: a face below the dose may be rooms away, beyond any local
    window, and the way there is what the navigation task taught policies to follow; the
    target is a summary of the deficit map (the faces short of the dose and where they can be
    dosed from). It is also a hint a scripted follower can use: ``bench/ppo_room.py`` scores
    one beside PPO.

    With ``observation_mode="dict"`` (guidance off) the Dict of ``DisinfectNav-v0`` (``lidar``,
    ``goal``, ``robot``) has a fourth entry, ``dose_map``: ``Box(0, 1, (16, 16))``, an
    egocentric raster of what is left to do around the robot: 16 x 16 cells of 0.5 m (an 8 m
    square centred on the robot, row index forward, column index leftward), each holding the
    largest dose deficit ``1 - min(H, H_target) / H_target`` of a reachable face whose
    midpoint lies in it (0: no face short of the dose there), for a CNN or MLP policy.

    ## Rewards
    With ``guidance=True``: the navigation reward's terms (``DisinfectNav-v0``: progress
    ``w_p (D(s) - gamma D(s'))`` with D the geodesic distance in metres to the target, on the
    field of the target the step started with; contacts, proximity, time) with the room's
    sufficiency gain ``w_c (S(s') - S(s))`` as coverage and ``w_g`` paid once, on the step
    that completes the room, as goal. DisinfectRoom-v1 sets ``w_c = 100`` and ``w_g = 50``
    (``disinfect_env.tasks.ROOM_V1_REWARD``), so a full room is worth 150 against 2 per
    contact and 0.1 per second. Without guidance (v0):
    ``r = w_c (S(s') - S(s)) - w_x [new contact] - w_k dt [touching] - w_t dt`` with ``S`` the
    dose sufficiency of the reachable faces (mean of min(H, H_target) / H_target; a full room is
    worth w_c), ``dt`` the control step in seconds and the weights ``coverage``, ``collision``,
    ``contact`` and ``time`` of :class:`RewardConfig` (penalties per event or per second, as in
    the parent). ``info`` holds ``reward_coverage`` (the sufficiency term),
    ``reward_collision``, ``reward_contact``, ``reward_time``;
    ``reward_progress``, ``reward_proximity`` and ``reward_goal`` are 0.

    ## Starting State
    The map's start (or ``reset(options={"start": ..., "heading": ...})``); a map without a
    start gets a random free cell centre from ``self.np_random``. ``options["map"]`` replaces
    the map as in the parent. The robot starts at rest with zero dose.

    ## Episode End
    Terminated when ``room_coverage >= coverage_target`` (``info["success"]``), or on a
    collision if ``terminate_on_collision``. Truncated after ``time_limit_s`` simulated
    seconds (``max_episode_steps = ceil(time_limit_s / control_dt)``).

    ``info`` adds to the parent's keys: ``room_coverage``; ``room_dose_sufficiency`` (over
    the reachable faces; ``dose_sufficiency`` is over all faces); ``n_reachable``; and
    ``faces_short``, the indices of the reachable faces still below the target dose. With
    ``minimal_info=True`` reset and every step but the last hold only ``is_success`` (the
    room's success) and ``cost``, as in the parent.

    ## Arguments
    ``coverage_target=1.0`` (share of the reachable faces, in (0, 1]); ``time_limit_s=3600.0``;
    ``guidance=False``; every other keyword of ``DisinfectNav-v0`` except ``max_episode_steps``
    (derived), ``goal_tolerance_m``, ``random_start_goal`` and ``seed_split``. ``random_maps``
    draws a new map per reset from the seeded generator (the map's start, else a random free
    cell).

    ## Version History
    * v1: ``guidance=True`` (the target viewpoint, ``room_coverage`` and ``target_deficit``
      in the observation) and the reward above (sufficiency worth 100, 50 on completion,
      progress to the target): v0's observation carried no dose state and a full room was
      worth 10 against 2 per contact, so PPO learned to stand still.
    * v0: initial version.
    """

    room_mission = True

    def __init__(self, coverage_target: float = 1.0, time_limit_s: float = 3600.0,
                 guidance: bool = False, **kwargs: Any) -> None:
        for k in ("max_episode_steps", "goal_tolerance", "goal_tolerance_m", "random_start_goal",
                  "seed_split"):
            if k in kwargs:
                raise TypeError(f"DisinfectRoomEnv does not take {k!r}")
        check_real("coverage_target", coverage_target, 0.0, 1.0, lo_open=True)
        check_positive("time_limit_s", time_limit_s)
        if not isinstance(guidance, bool):
            raise ValueError(f"guidance must be a bool, got {guidance!r}")
        if guidance:
            if kwargs.get("observation_mode", "flat") != "flat":
                raise ValueError("guidance=True has a flat observation only (observation_mode"
                                 "='flat')")
            if kwargs.get("geodesic_observation") is False:
                raise ValueError("guidance=True observes the way to the next viewpoint: it "
                                 "needs geodesic_observation (on by default with guidance)")
            kwargs["geodesic_observation"] = True
        self.guidance = guidance
        from disinfect_env.world import WorldConfig, config_from

        world = kwargs.get("world")
        if isinstance(world, dict):
            world = config_from(WorldConfig, world, "world")
        dt = float((world or WorldConfig()).control_dt)
        steps = max(1, int(math.ceil(float(time_limit_s) / dt - 1e-9)))
        super().__init__(max_episode_steps=steps, **kwargs)
        self.coverage_target = float(coverage_target)
        self.time_limit_s = float(time_limit_s)
        # the parent's goal is the start: never "reached" (on every map the room env loads)
        self.goal_tolerance_m = self.goal_tolerance = -math.inf
        self.reachable = np.zeros(0, dtype=bool)
        self.stops = np.zeros((0, 2))
        self._reach_idx = np.zeros(0, dtype=np.int64)
        self._stats: tuple[float, float, np.ndarray] | None = None
        self._serves = np.zeros((0, 0), dtype=bool)
        self._served = np.zeros(0, dtype=np.int64)
        self.target: tuple[float, float] | None = None
        if self._dict_obs:
            self.observation_space = spaces.Dict({
                **self.observation_space.spaces,
                "dose_map": spaces.Box(0.0, 1.0, (DOSE_MAP_SIZE, DOSE_MAP_SIZE), np.float32)})
        if guidance:
            n = len(self.observation_names)
            self.observation_names = [*self.observation_names, *GUIDANCE_NAMES]
            low = np.concatenate([self.observation_space.low, np.zeros(len(GUIDANCE_NAMES))])
            high = np.concatenate([self.observation_space.high, np.ones(len(GUIDANCE_NAMES))])
            self.observation_space = spaces.Box(low.astype(np.float32),
                                                high.astype(np.float32), dtype=np.float32)
            self._n_nav_obs = n

    # ----------------------------------------------------------------- reset / step
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:  # gymnasium's own check raises its Error, not a ValueError
            check_int("seed", seed, 0)
        opts = dict(options or {})
        for k in opts:
            if k not in _ROOM_OPTION_KEYS:
                known = ", ".join(_ROOM_OPTION_KEYS)
                raise ValueError(f"unknown reset option {k!r} (known: {known})")
        if opts.get("map") is not None:
            from disinfect_env.maps import get_map

            grid = get_map(opts["map"])
        elif self.random_maps is not None:  # a generated room per reset, from the seeded rng
            from disinfect_env.maps import GENERATORS

            super(DisinfectNavEnv, self).reset(seed=seed)
            seed = None
            grid = GENERATORS[self.random_maps](rng=self.np_random)
            opts["map"] = grid
        else:
            grid = self.grid
        start = opts.get("start")
        if start is None:
            start = grid.start
        if start is None:
            gym_seeded = super(DisinfectNavEnv, self)
            gym_seeded.reset(seed=seed)
            seed = None
            free = grid.free_centers()
            if not len(free):
                raise ValueError("the map has no free cell")
            start = tuple(free[int(self.np_random.integers(len(free)))])
        s = np.asarray(start, dtype=float).reshape(-1)
        xy = (float(s[0]), float(s[1]))
        heading = opts.get("heading")
        if heading is None:
            heading = float(s[2]) if s.shape == (3,) else 0.0
        popts = {"start": xy, "goal": xy, "heading": float(heading)}
        if opts.get("map") is not None:
            popts["map"] = grid
        # the previous map's faces mean nothing on this one (the parent's reset observes once
        # before the room's state is set; with guidance that observation is made again below)
        self._reach_idx = np.zeros(0, dtype=np.int64)
        self._served = np.zeros(0, dtype=np.int64)
        self._stats = None
        obs, info = super().reset(seed=seed, options=popts)
        self.reachable, self.stops = reachable_faces(self.dose_model, self.grid, self.start,
                                                     self.radius)
        self._reach_idx = np.flatnonzero(self.reachable)
        self._room_suff = 0.0
        self._stats = None
        self._room_success = self._room_coverage() >= self.coverage_target
        if self.guidance:
            self._serves = _serving_stops(self.dose_model, self.grid, self.stops,
                                          self._reach_idx)
            self._retarget()
            obs = self._observe()
        elif self._dict_obs:  # observed before the faces were known: the raster again
            obs["dose_map"] = self._dose_map()
        if self.minimal_info:
            info["is_success"] = self._room_success
            return obs, info
        return obs, self._room_info(info)

    def reward_terms(self, ev: StepEvent) -> dict[str, float]:
        """The room reward's terms (module docstring): the reachable faces' sufficiency gain as
        ``coverage``, the parent's contact and time costs; ``progress``, ``proximity`` and
        ``goal`` are 0 (not terms of the room reward)."""
        cfg = self.reward_config
        if self.guidance:
            return self._guided_terms(ev)
        return {
            "progress": 0.0,
            "coverage": cfg.coverage * (self._room_sufficiency() - self._room_suff),
            "collision": -cfg.collision if ev.new_contact else 0.0,
            "contact": -cfg.contact * ev.dt if ev.touching else 0.0,
            "proximity": 0.0,
            "time": -cfg.time * ev.dt,
            "goal": 0.0,
        }

    def is_terminated(self, ev: StepEvent) -> bool:
        """The room is done (``room_coverage >= coverage_target``), or a contact with
        ``terminate_on_collision`` (the parent's rule; its goal is never reached)."""
        return (self._room_success or self._room_coverage() >= self.coverage_target
                or super().is_terminated(ev))

    def step(self, action: Any):
        self._stats = None  # the step changes the dose: the hooks recompute the statistics once
        obs, reward, terminated, truncated, info = super().step(action)
        self._room_suff = self._room_sufficiency()
        self._room_success = self._room_success or self._room_coverage() >= self.coverage_target
        if self.minimal_info and not (terminated or truncated):
            info["is_success"] = self._room_success
        else:
            info = self._room_info(info)
        return obs, reward, terminated, truncated, info

    # ----------------------------------------------------------------- guidance
    def _guided_terms(self, ev: StepEvent) -> dict[str, float]:
        """The guided reward (``guidance=True``; class docstring), then the next viewpoint if
        the current one has nothing left to give (so the progress term of a step is always
        measured on one distance field)."""
        cfg = self.reward_config
        done_now = (not self._room_success) and self._room_coverage() >= self.coverage_target
        # the navigation terms (progress to the target, contacts, proximity, time), with the
        # room's sufficiency gain as coverage and the completion bonus as goal
        terms = DisinfectNavEnv.reward_terms(self, ev)
        terms["coverage"] = cfg.coverage * (self._room_sufficiency() - self._room_suff)
        terms["goal"] = cfg.goal if done_now else 0.0
        ht = self.dose_model.uv.target_dose
        if self.target is not None and (
                len(self._served) == 0 or bool(np.all(self.dose_model.dose[self._served] >= ht))):
            self._retarget()
        return terms

    def _retarget(self) -> None:
        """Aim at the nearest viewpoint (geodesic, from the robot) that serves a face still
        below the target dose; home (the start) when none is left."""
        ht = self.dose_model.uv.target_dose
        dose = self.dose_model.dose[self._reach_idx]
        short = dose < ht
        useful = self._serves[:, short].any(axis=1) if short.any() else np.zeros(0, bool)
        k = -1
        if useful.any():
            here = geodesic_distance_field(self._nav_grid.occupancy, (self._x, self._y))
            cand = np.flatnonzero(useful)
            cols = np.minimum(self.stops[cand, 0].astype(np.int64), here.shape[1] - 1)
            rows = np.minimum(self.stops[cand, 1].astype(np.int64), here.shape[0] - 1)
            d = here[rows, cols]
            if np.isfinite(d).any():
                k = int(cand[int(np.argmin(d))])  # the first of equals: deterministic
            else:
                e = np.hypot(self.stops[cand, 0] - self._x, self.stops[cand, 1] - self._y)
                k = int(cand[int(np.argmin(e))])
        if k < 0:
            self.target = None
            goal = self.start
            self._served = np.zeros(0, dtype=np.int64)
        else:
            goal = (float(self.stops[k, 0]), float(self.stops[k, 1]))
            self.target = goal
            self._served = self._reach_idx[self._serves[k] & short]
        self.goal = goal
        self.distance_field = self._field(goal)
        d = self._geodesic(self._x, self._y)
        self._last_geo = d

    def _observe(self, speed: float = 0.0) -> np.ndarray:
        obs = super()._observe(speed)
        if self.guidance and len(self._reach_idx):
            cov, _, _ = self._room_stats()
            obs[self._n_nav_obs] = cov
            if len(self._served):
                ht = self.dose_model.uv.target_dose
                d = np.minimum(self.dose_model.dose[self._served], ht)
                obs[self._n_nav_obs + 1] = float(np.mean(1.0 - d / ht))
            else:
                obs[self._n_nav_obs + 1] = 0.0
        elif self.guidance:
            obs[self._n_nav_obs:] = (1.0, 0.0)
        return obs

    def _as_dict(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        d = super()._as_dict(obs)
        d["dose_map"] = self._dose_map()
        return d

    def _dose_map(self) -> np.ndarray:
        """The egocentric raster of what is left to do (``observation_mode="dict"``'s
        ``dose_map``, module docstring): cell [i, j] covers forward offsets
        ``(i - K/2) c`` to ``(i - K/2 + 1) c`` and leftward offsets likewise by ``j`` (metres,
        c = DOSE_MAP_CELL_M, K = DOSE_MAP_SIZE), and holds the largest dose deficit
        ``1 - min(H, H_target) / H_target`` of a reachable face whose midpoint lies in it
        (0: none, or all done); offsets in ``[lo, hi)``, leftward is counter-clockwise of the
        heading, as the goal bearing's sign."""
        k = DOSE_MAP_SIZE
        out = np.zeros((k, k), dtype=np.float32)
        idx = self._reach_idx
        if not len(idx):
            return out
        ht = self.dose_model.uv.target_dose
        deficit = 1.0 - np.minimum(self.dose_model.dose[idx], ht) / ht
        left = deficit > 0.0
        if not left.any():
            return out
        p = self.dose_model.targets[idx[left]]
        cs = self.cell_size
        dx, dy = (p[:, 0] - self._x) * cs, (p[:, 1] - self._y) * cs
        c, s = math.cos(self._h), math.sin(self._h)
        fwd, lat = c * dx + s * dy, -s * dx + c * dy
        i = np.floor(fwd / DOSE_MAP_CELL_M + k / 2).astype(np.int64)
        j = np.floor(lat / DOSE_MAP_CELL_M + k / 2).astype(np.int64)
        inside = (i >= 0) & (i < k) & (j >= 0) & (j < k)
        np.maximum.at(out, (i[inside], j[inside]), deficit[left][inside].astype(np.float32))
        return out

    # ----------------------------------------------------------------- metrics
    def _room_stats(self) -> tuple[float, float, np.ndarray]:
        """(room coverage, room dose sufficiency, faces short), once per dose update."""
        if self._stats is None:
            idx = self._reach_idx
            if len(idx) == 0:
                self._stats = (1.0, 1.0, idx)
            else:
                ht = self.dose_model.uv.target_dose
                d = self.dose_model.dose[idx]
                short = idx[d < ht]
                self._stats = (float(len(idx) - len(short)) / len(idx),
                               dose_sufficiency(d, ht), short)
        return self._stats

    def _room_coverage(self) -> float:
        return self._room_stats()[0]

    def _room_sufficiency(self) -> float:
        return self._room_stats()[1]

    def _room_info(self, info: dict[str, Any]) -> dict[str, Any]:
        cov, suff, short = self._room_stats()
        info["success"] = self._room_success
        info["is_success"] = self._room_success
        info["room_coverage"] = cov
        info["room_dose_sufficiency"] = suff
        info["n_reachable"] = int(self.reachable.sum())
        info["faces_short"] = short.tolist()
        return info
