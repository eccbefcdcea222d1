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

from disinfect_env.checks import check_int, check_positive, check_real
from disinfect_env.envs.interface import StepEvent
from disinfect_env.envs.nav import DisinfectNavEnv
from disinfect_env.maps import GridMap
from disinfect_env.metrics import dose_sufficiency

__all__ = ["DisinfectRoomEnv", "candidate_stops", "reachable_faces"]

_ROOM_OPTION_KEYS = ("map", "start", "heading")
_REACH_CACHE: OrderedDict[str, tuple[np.ndarray, np.ndarray]] = OrderedDict()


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

    ## Rewards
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
    every other keyword of ``DisinfectNav-v0`` except ``max_episode_steps`` (derived),
    ``goal_tolerance``, ``random_start_goal`` and ``seed_split``.

    ## Version History
    * v0: initial version.
    """

    room_mission = True

    def __init__(self, coverage_target: float = 1.0, time_limit_s: float = 3600.0,
                 **kwargs: Any) -> None:
        for k in ("max_episode_steps", "goal_tolerance", "random_start_goal", "seed_split"):
            if k in kwargs:
                raise TypeError(f"DisinfectRoomEnv does not take {k!r}")
        check_real("coverage_target", coverage_target, 0.0, 1.0, lo_open=True)
        check_positive("time_limit_s", time_limit_s)
        from disinfect_env.world import WorldConfig, config_from

        world = kwargs.get("world")
        if isinstance(world, dict):
            world = config_from(WorldConfig, world, "world")
        dt = float((world or WorldConfig()).control_dt)
        steps = max(1, int(math.ceil(float(time_limit_s) / dt - 1e-9)))
        super().__init__(max_episode_steps=steps, **kwargs)
        self.coverage_target = float(coverage_target)
        self.time_limit_s = float(time_limit_s)
        self.goal_tolerance = -math.inf  # the parent's goal is the start: never "reached"
        self.reachable = np.zeros(0, dtype=bool)
        self.stops = np.zeros((0, 2))
        self._reach_idx = np.zeros(0, dtype=np.int64)
        self._stats: tuple[float, float, np.ndarray] | None = None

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
        obs, info = super().reset(seed=seed, options=popts)
        self.reachable, self.stops = reachable_faces(self.dose_model, self.grid, self.start,
                                                     self.radius)
        self._reach_idx = np.flatnonzero(self.reachable)
        self._room_suff = 0.0
        self._stats = None
        self._room_success = self._room_coverage() >= self.coverage_target
        if self.minimal_info:
            info["is_success"] = self._room_success
            return obs, info
        return obs, self._room_info(info)

    def reward_terms(self, ev: StepEvent) -> dict[str, float]:
        """The room reward's terms (module docstring): the reachable faces' sufficiency gain as
        ``coverage``, the parent's contact and time costs; ``progress``, ``proximity`` and
        ``goal`` are 0 (not terms of the room reward)."""
        cfg = self.reward_config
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
