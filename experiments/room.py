"""Whole-room mission jobs: plan with a room planner, drive the plan in DisinfectRoom-v0, score.

``execute_room(env, plan, seed=...)`` follows a :class:`agents.room.RoomPlan` with the
:class:`agents.execution.tracking.ProfileTracker` (the tour as a polyline; the plan's driving
time on each tour segment; its dwell stops) until the env ends the episode (every reachable face at
the target share) or the tour is driven to its end. ``run_room_job(job)`` returns one results
row (ROOM_COLUMNS). ``plan_room(map_spec, method, seed=0, plot=None)`` serves
``disinfect plan --mission room``.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.execution.tracking import ProfileTracker, TrackerConfig, polyline_samples
from agents.room import RoomPlan, make_room_planner
from disinfect_env.maps import GridMap
from disinfect_env.metrics import path_length, trajectory_turns
from experiments.suite import resolve_map

__all__ = [
    "ROOM_COLUMNS",
    "make_room_env",
    "execute_room",
    "run_room_job",
    "make_room_figures",
    "plan_room",
    "room_tracker",
]

#: Must equal experiments.schema.ROOM_COLUMNS (the lead unifies the two at merge).
ROOM_COLUMNS = [
    "method", "map", "seed", "success", "plan_time_s", "time_to_full_coverage_s",
    "total_time_s", "room_coverage", "dose_sufficiency", "predicted_coverage", "path_length",
    "turns", "collisions", "n_dwell", "dwell_time_s", "lower_bound_s", "time_over_bound", "key",
]


def _resolve_map(spec: Any) -> GridMap:
    return resolve_map(spec)


def make_room_env(grid: GridMap, env_config: dict | None = None, **extra):
    """DisinfectRoom-v0 on ``grid`` with an ``[env]`` table of overrides (plus the room keys
    ``coverage_target`` and ``time_limit_s``; :func:`run_room_job` sets the time limit to
    max(1 h, twice the plan's time) when the table has none)."""
    from disinfect_env.envs import DisinfectRoomEnv, env_kwargs_from_config

    cfg = dict(env_config or {})
    room = {k: cfg.pop(k) for k in ("coverage_target", "time_limit_s") if k in cfg}
    cfg.pop("tracker", None)
    kwargs = env_kwargs_from_config(cfg)
    kwargs.update(room)
    kwargs.update(extra)
    return DisinfectRoomEnv(grid=grid, **kwargs)


def room_tracker(env, plan: RoomPlan, tracker: dict | None = None) -> ProfileTracker:
    """The ProfileTracker that drives ``plan`` in ``env``."""
    if not isinstance(plan, RoomPlan):
        raise TypeError(f"plan must be an agents.room.RoomPlan, got {type(plan).__name__}")
    tour = np.asarray(plan.tour, dtype=float)
    if len(tour) < 2:
        raise ValueError(f"plan {plan.method!r} has no tour to drive (it is not executable)")
    seg_len = np.hypot(*np.diff(tour, axis=0).T)
    keep = seg_len > 1e-12
    times = np.asarray(plan.segment_times_s, dtype=float)
    if times.shape != seg_len.shape:
        raise ValueError(f"segment_times_s has shape {times.shape}, the tour needs {seg_len.shape}")
    s_knots = np.concatenate([[0.0], np.cumsum(seg_len[keep])])
    pts = np.vstack([tour[:1], tour[1:][keep]])
    v = seg_len[keep] / np.maximum(times[keep], 1e-12)
    cell = float(env.unwrapped.grid.cell_size)
    defaults = {"smooth": False, "adaptive_speed": False,
                "a_max": float(env.unwrapped.robot_config.a_max)}
    cfg = TrackerConfig(**{**defaults, **(tracker or {})})
    path = polyline_samples(pts, step=0.05)
    # the tracker's arc length is the polyline's own: map the knots onto it
    v = np.minimum(v, float(env.unwrapped.robot_config.v_max) / cell)
    stops = list(zip(np.asarray(plan.dwell.s, float).tolist(),
                     np.asarray(plan.dwell.seconds, float).tolist(), strict=True))
    return ProfileTracker.for_env(env, path, s_knots * (path.length / max(s_knots[-1], 1e-12)),
                                  v, stops, cfg)


def _drive(env, pol, obs, info, curve: list, curve_every: int, n: int):
    """Step ``env`` with ``pol`` until the episode ends or the policy is done."""
    term = trunc = False
    pol.reset()
    while not (term or trunc or pol.done):
        pol.observe_info(info)
        action, _ = pol.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        n += 1
        if n % curve_every == 0 or term:
            curve.append((float(info["time_s"]), float(info["room_coverage"])))
    return obs, info, term, trunc, n


def _hold(env, seconds: float, obs, info, curve: list, curve_every: int, n: int):
    """Stand still for ``seconds`` of simulated time (or until the episode ends)."""
    u = env.unwrapped
    term = trunc = False
    t_end = float(info["time_s"]) + seconds
    still = np.asarray(u.command_to_action(0.0, 0.0), dtype=np.float32)
    while not (term or trunc) and float(info["time_s"]) < t_end - 1e-9:
        obs, _, term, trunc, info = env.step(still)
        n += 1
        if n % curve_every == 0 or term:
            curve.append((float(info["time_s"]), float(info["room_coverage"])))
    return obs, info, term, trunc, n


def execute_room(env, plan: RoomPlan, *, seed: int, tracker: dict | None = None,
                 curve_every: int = 10, top_up: int = 3,
                 top_up_margin: float = 0.05) -> dict[str, Any]:
    """Drive ``plan`` in a DisinfectRoom-v0 env (wrapped or not) and measure it.

    Closed-loop top-up: when the tour has been driven to its end and some reachable faces are
    still short of the target (the robot never tracks the plan exactly: a face seen at a
    grazing angle, or only from a short stretch of the tour, can miss by a few per cent), up to
    ``top_up`` rounds of :func:`agents.room.top_up_plan` follow: a dwell LP over the candidate
    stops for the measured deficits (times ``1 + top_up_margin``), a TSP over its stops and
    shortest grid legs, driven by the same tracker from where the robot is. The deficits are
    what the robot itself can compute from its lamp model and its logged poses (the env's
    dose). Every second of it counts in the measured time. ``top_up=0`` disables it.

    Returns a dict: ``success`` (room coverage reached the env's target share),
    ``time_to_full_coverage_s`` (NaN if not reached), ``total_time_s`` (simulated),
    ``room_coverage``, ``dose_sufficiency`` (all faces), ``room_dose_sufficiency``,
    ``collisions``, ``path_length``, ``turns``, ``trajectory``, ``curve`` ((time, room
    coverage) every ``curve_every`` steps), ``dose`` (per face), ``faces_short``,
    ``tour_done``, ``top_ups`` (rounds driven), ``top_up_time_s`` (simulated seconds in them)
    and ``coverage_after_tour``.
    """
    from agents.room import top_up_plan

    u = env.unwrapped
    if not getattr(u, "room_mission", False):
        raise TypeError("execute_room needs a DisinfectRoom-v0 env")
    if isinstance(top_up, bool) or not isinstance(top_up, int) or top_up < 0:
        raise ValueError(f"top_up must be an int >= 0, got {top_up!r}")
    if not (isinstance(top_up_margin, int | float) and 0 <= top_up_margin < 1):
        raise ValueError(f"top_up_margin must be a number in [0, 1), got {top_up_margin!r}")
    pol = room_tracker(env, plan, tracker)
    tour = np.asarray(plan.tour, dtype=float)
    d0 = tour[1] - tour[0]
    heading = math.atan2(d0[1], d0[0])
    obs, info = env.reset(seed=seed, options={"start": tuple(tour[0]), "heading": heading})
    curve = [(0.0, float(info["room_coverage"]))]
    obs, info, term, trunc, n = _drive(env, pol, obs, info, curve, curve_every, 0)
    tour_done = bool(pol.done)
    cov_tour = float(info["room_coverage"])
    t_tour = float(info["time_s"])
    rounds = 0
    cell = float(u.grid.cell_size)
    while tour_done and not (term or trunc) and rounds < top_up and info["faces_short"]:
        rounds += 1
        short = np.asarray(info["faces_short"], dtype=np.int64)
        ht = float(u.dose_model.uv.target_dose)
        deficit = ht * (1.0 + top_up_margin) - u.dose_model.dose[short]
        tp = top_up_plan(u.grid, np.asarray(info["pose"])[:2], u.dose_model, short, deficit,
                         u.stops, v_max=float(u.robot_config.v_max) / cell,
                         clearance=float(u.clearance))
        if len(tp.tour) < 2:  # the robot is at the one stop already: dwell there
            obs, info, term, trunc, n = _hold(env, tp.dwell.total_s, obs, info, curve,
                                              curve_every, n)
            continue
        pol = room_tracker(env, tp, tracker)
        obs, info, term, trunc, n = _drive(env, pol, obs, info, curve, curve_every, n)
        if not pol.done:
            break
    if curve[-1][0] != float(info["time_s"]):
        curve.append((float(info["time_s"]), float(info["room_coverage"])))
    traj = np.asarray(u.trajectory, dtype=float).copy()
    success = bool(info["success"])
    return {
        "success": success,
        "time_to_full_coverage_s": float(info["time_s"]) if success else float("nan"),
        "total_time_s": float(info["time_s"]),
        "room_coverage": float(info["room_coverage"]),
        "dose_sufficiency": float(info["dose_sufficiency"]),
        "room_dose_sufficiency": float(info["room_dose_sufficiency"]),
        "collisions": int(info["collisions"]),
        "path_length": (path_length(traj) if len(traj) > 1 else 0.0) * cell,  # metres
        "turns": trajectory_turns(traj, cell_size=cell) if len(traj) > 2 else 0,
        "trajectory": traj,
        "curve": curve,
        "dose": u.dose_model.dose.copy(),
        "faces_short": list(info["faces_short"]),
        "tour_done": tour_done,
        "top_ups": rounds,
        "top_up_time_s": float(info["time_s"]) - t_tour if rounds else 0.0,
        "coverage_after_tour": cov_tour,
    }


def _planner_kwargs(env, params: dict | None) -> dict[str, Any]:
    u = env.unwrapped
    rc = u.robot_config
    kw = {"clearance": float(u.clearance), "v_max": float(rc.v_max),
          "robot_radius": float(rc.radius_m), "uv": u.uv_config,
          "a_max": 0.5 * float(rc.a_max),  # half the physical limit: room to track
          "dose_step_s": float(u.world_config.physics_dt)}
    kw.update(dict(params or {}))
    return kw


#: the learner of the room mission: a saved room policy driven in DisinfectRoom-v1
ROOM_LEARNERS = ("ppo",)
#: its parameter: a shipped policy's name or a saved policy's directory
ROOM_PPO_DEFAULT = "room-generalist"


def _certified_bound(grid: GridMap, env) -> tuple[float, dict]:
    """(the certified lower bound, its parts) of ``grid`` for ``env``'s robot and lamp (the
    ``lower-bound`` planner, cached per map with the room planners' cache)."""
    lb = make_room_planner("lower-bound", **_planner_kwargs(env, None)).plan(grid)
    return float(lb.lower_bound_s), dict(lb.info.get("bound_parts") or {})


def run_room_policy(job) -> dict[str, Any]:
    """The room mission's ``ppo`` row: the saved policy (``[params.ppo] pretrained``, default
    the shipped ``room-generalist``) driven in its env id (DisinfectRoom-v1) from the map's
    start, deterministic, for the env's time limit; scored like an executed plan (no plan:
    ``plan_time_s`` 0, predictions NaN) with the same certified bound."""
    import gymnasium as gym

    import disinfect_env  # noqa: F401  (registers the ids)
    from agents.learners.ppo import load_policy_ref

    params = dict(job.params or {})
    ref = params.pop("pretrained", ROOM_PPO_DEFAULT)
    if params:
        raise ValueError(f"the room mission's ppo takes only 'pretrained', got "
                         f"{', '.join(map(repr, params))}")
    policy = load_policy_ref(ref)
    grid = _resolve_map(job.map_spec)
    env_cfg = dict(job.env or {})
    env_cfg.pop("tracker", None)
    from disinfect_env.envs import env_kwargs_from_config

    room = {k: env_cfg.pop(k) for k in ("coverage_target", "time_limit_s") if k in env_cfg}
    kwargs = {**env_kwargs_from_config(env_cfg), **policy.env_kwargs, **room}
    env_id = getattr(policy, "env_id", "DisinfectNav-v0")
    if not env_id.startswith("DisinfectRoom"):
        env_id = "DisinfectRoom-v1"  # a policy directory without a card: the learner's id
    env = gym.make(env_id, grid=grid, **kwargs)
    want = getattr(policy.model, "observation_space", None)
    if want is not None and want.shape != env.observation_space.shape:
        env.close()
        raise ValueError(f"policy {ref!r} observes {want.shape}, {env_id} gives "
                         f"{env.observation_space.shape}: it is not a room policy")
    lb, parts = _certified_bound(grid, env)
    obs, info = env.reset(seed=job.seed)
    policy.reset()
    curve = [(0.0, float(info["room_coverage"]))]
    t_full = math.nan
    t0 = time.perf_counter()
    done, n = False, 0
    while not done:
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, term, trunc, info = env.step(action)
        n += 1
        done = term or trunc
        if math.isnan(t_full) and info["room_coverage"] >= env.unwrapped.coverage_target:
            t_full = float(info["time_s"])
        if n % 10 == 0 or done:
            curve.append((float(info["time_s"]), float(info["room_coverage"])))
    u = env.unwrapped
    traj = np.asarray(u.trajectory)
    row = {
        "plan_time_s": 0.0, "predicted_coverage": math.nan, "n_dwell": 0,
        "dwell_time_s": 0.0, "lower_bound_s": lb, "bound_parts": parts,
        "centre_lp_s": None, "predicted_time_s": math.nan, "tour": [],
        "success": bool(info["success"]), "time_to_full_coverage_s": t_full,
        "total_time_s": float(info["time_s"]), "room_coverage": float(info["room_coverage"]),
        "dose_sufficiency": float(info["dose_sufficiency"]),
        "path_length": float(info["path_length"]),
        "turns": (int(trajectory_turns(np.asarray(traj), cell_size=float(grid.cell_size)))
                  if len(traj) > 2 else 0),
        "collisions": int(info["collisions"]), "top_ups": 0, "top_up_time_s": 0.0,
        "coverage_after_tour": float(info["room_coverage"]), "executed": True,
        "sim_wall_s": time.perf_counter() - t0, "curve": [list(c) for c in curve],
        "dose": np.asarray(u.dose_model.dose).tolist(),
        "trajectory": np.asarray(traj)[::4].tolist(),
    }
    env.close()
    return _with_ratio(row)


def run_room_job(job, max_predicted_s: float | None = None) -> dict[str, Any]:
    """Plan ``job.method`` (a room planner) on ``job.map_spec``, execute it, score it.

    Returns a row with ROOM_COLUMNS minus method/map/seed/key (plus ``curve``, ``dose``,
    ``tour`` and ``trajectory`` for the figures, and ``bound_parts``, the parts of the
    certified bound). ``time_over_bound`` is the time to full coverage over ``lower_bound_s``
    (the certified bound of :class:`agents.room.LowerBound` on that map; NaN unless the run
    succeeded). ``lower-bound`` is not executable: its
    measured columns are its own prediction (success True, time = the bound), flagged by
    ``executed = False``. With ``max_predicted_s``, a plan whose own predicted time is above
    it is not simulated (a cap on simulation cost: the predictions ignore turning in place
    and have been below the measured times): its row has ``success = False``, NaN times and
    ``skipped = "predicted time above max_predicted_s"``.
    """
    if job.method in ROOM_LEARNERS:
        return run_room_policy(job)
    grid = _resolve_map(job.map_spec)
    env_cfg = dict(job.env or {})
    tracker = dict(env_cfg.get("tracker", {}) or {})
    env = make_room_env(grid, env_cfg)
    planner = make_room_planner(job.method, seed=job.seed, **_planner_kwargs(env, job.params))
    plan = planner.plan(grid, grid.start if grid.start is not None else None)
    if "time_limit_s" not in env_cfg:
        # the default limit must not cut a planned mission short: twice the plan, >= 1 h
        env.close()
        limit = max(3600.0, 2.0 * float(plan.total_time_s))
        env = make_room_env(grid, {**env_cfg, "time_limit_s": limit})
    row: dict[str, Any] = {
        "plan_time_s": plan.plan_time_s,
        "predicted_coverage": plan.coverage,
        "n_dwell": len(plan.dwell),
        "dwell_time_s": plan.dwell.total_s,
        "lower_bound_s": plan.lower_bound_s,
        "bound_parts": dict(plan.info.get("bound_parts") or {}),
        "centre_lp_s": plan.info.get("centre_lp_s"),
        "predicted_time_s": plan.total_time_s,
        "tour": np.asarray(plan.tour).tolist(),
    }
    if max_predicted_s is not None and plan.total_time_s > float(max_predicted_s):
        row.update(
            success=False, time_to_full_coverage_s=float("nan"), total_time_s=float("nan"),
            room_coverage=float("nan"), dose_sufficiency=float("nan"),
            path_length=plan.path_length * float(grid.cell_size), turns=0, collisions=0,
            executed=False,
            skipped="predicted time above max_predicted_s",
        )
        env.close()
        return _with_ratio(row)
    if len(plan.tour) < 2:
        row.update(
            success=True, time_to_full_coverage_s=plan.total_time_s,
            total_time_s=plan.total_time_s, room_coverage=plan.coverage,
            dose_sufficiency=float("nan"), path_length=0.0, turns=0, collisions=0,
            executed=False,
        )
        env.close()
        return _with_ratio(row)
    t0 = time.perf_counter()
    m = execute_room(env, plan, seed=job.seed, tracker=tracker)
    row.update({k: m[k] for k in ("success", "time_to_full_coverage_s", "total_time_s",
                                  "room_coverage", "dose_sufficiency", "path_length",
                                  "turns", "collisions", "top_ups", "top_up_time_s",
                                  "coverage_after_tour")})
    row.update(executed=True, sim_wall_s=time.perf_counter() - t0,
               curve=[list(c) for c in m["curve"]], dose=m["dose"].tolist(),
               trajectory=m["trajectory"][::4].tolist())
    env.close()
    return _with_ratio(row)


def _with_ratio(row: dict[str, Any]) -> dict[str, Any]:
    """Add ``time_over_bound``: the time to full coverage over the certified bound (NaN
    when the run did not reach it)."""
    t, lb = row.get("time_to_full_coverage_s"), row.get("lower_bound_s")
    ok = t is not None and lb is not None and math.isfinite(t) and lb > 0
    row["time_over_bound"] = float(t) / float(lb) if ok else float("nan")
    return row


def plan_room(map_spec: Any, method: str, seed: int = 0, plot: str | None = None,
              **params: Any) -> dict[str, Any]:
    """Plan one room mission (``disinfect plan --mission room``): the plan's summary as a
    JSON-able dict; with ``plot`` also draw the tour coloured by speed to that file."""
    grid = _resolve_map(map_spec)
    env = make_room_env(grid)
    plan = make_room_planner(method, seed=seed, **_planner_kwargs(env, params)).plan(grid)
    env.close()
    out = {
        "method": method,
        "map": grid.name or str(map_spec),
        "seed": seed,
        "plan_time_s": plan.plan_time_s,
        "total_time_s": plan.total_time_s,
        "lower_bound_s": plan.lower_bound_s,
        "predicted_coverage": plan.coverage,
        "path_length": plan.path_length * float(grid.cell_size),  # metres
        "n_dwell": len(plan.dwell),
        "dwell_time_s": plan.dwell.total_s,
        "tour": np.asarray(plan.tour).tolist(),
        "info": {k: v for k, v in plan.info.items() if not isinstance(v, np.ndarray)},
    }
    if plot:
        from experiments.room_plots import plot_tour_speed

        plot_tour_speed(grid, plan, plot)
        out["plot"] = str(plot)
    return out


def make_room_figures(map_spec: Any, out_dir: str | os.PathLike,
                      methods: Sequence[str] = ("conroy", "sweep", "csa-room", "lower-bound"),
                      seed: int = 0, sweep_cap_s: float = 3600.0) -> dict[str, Any]:
    """Run every method on one map and write the room figures (module docstring) to
    ``out_dir``. Sweep is simulated for at most ``sweep_cap_s`` simulated seconds. Returns
    {"files": [...], "rows": {method: row}} (rows without their per-face arrays)."""
    from experiments.room_plots import plot_coverage_curves, plot_face_dose, plot_tour_speed

    grid = _resolve_map(map_spec)
    name = grid.name or "map"
    out = Path(out_dir)
    files: list[Path] = []
    curves: dict[str, Any] = {}
    rows: dict[str, Any] = {}
    for m in methods:
        env = make_room_env(grid)
        plan = make_room_planner(m, seed=seed, **_planner_kwargs(env, {})).plan(grid)
        env.close()
        row: dict[str, Any] = {"predicted_time_s": plan.total_time_s, "executed": False,
                               "lower_bound_s": plan.lower_bound_s}
        if plan.executable and len(plan.tour) >= 2:
            limit = (float(sweep_cap_s) if m == "sweep"
                     else max(3600.0, 2.0 * float(plan.total_time_s)))
            env = make_room_env(grid, {"time_limit_s": limit})
            res = execute_room(env, plan, seed=seed)
            env.close()
            row.update({k: res[k] for k in ("success", "time_to_full_coverage_s",
                                            "total_time_s", "room_coverage", "collisions",
                                            "top_ups", "top_up_time_s")}, executed=True)
            curves[m] = res["curve"]
            files.append(plot_face_dose(
                grid, res["dose"], out / f"{name}_dose_{m}.png",
                trajectory=res["trajectory"],
                title=f"{m} on {name}: dose after {res['total_time_s']:.0f} s "
                      f"(coverage {res['room_coverage']:.3f})"))
            files.append(plot_tour_speed(grid, plan, out / f"{name}_tour_{m}.png"))
        else:
            row.update(success=True, time_to_full_coverage_s=plan.total_time_s,
                       total_time_s=plan.total_time_s, room_coverage=1.0)
            curves[m] = [(plan.total_time_s, 1.0)]
        rows[m] = row
    files.append(plot_coverage_curves(curves, out / f"{name}_coverage.png",
                                      title=f"{name}: reachable faces at the target dose"))
    return {"files": [str(f) for f in files], "rows": rows}


def _main(argv: Sequence[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m experiments.room",
                                 description="figures of the whole-room mission on one map")
    ap.add_argument("--map", default="paper20")
    ap.add_argument("--out", default="results/room_figs")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--methods", default="conroy,sweep,csa-room,lower-bound")
    args = ap.parse_args(argv)
    res = make_room_figures(args.map, args.out, tuple(args.methods.split(",")), args.seed)
    for m, r in res["rows"].items():
        print(f"{m:12s} time to full coverage {r['time_to_full_coverage_s']:.1f} s, "
              f"coverage {r['room_coverage']:.3f}, predicted {r['predicted_time_s']:.1f} s")
    print("\n".join(res["files"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
