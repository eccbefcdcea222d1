"""One job of the comparative experiment: plan (or train), execute in the env, score.

Every method is scored the same way (DESIGN.md metrics): the plan's length and turns (for
planners), the executed trajectory's length and turns (RDP rule), travel time, UV coverage
and mean dose, clearance of the executed path, collisions, the smoothed path's maximum
curvature, and the optimality gap against ``optimal`` at the env's clearance.
"""

from __future__ import annotations

import functools
import os
import sys
import time
from typing import Any

import numpy as np

from agents import NoPathError, make_planner
from agents.evaluation import Episode, rollout
from agents.grid_search import clear_visibility_cache
from agents.tracking import PathTracker, TrackerConfig
from disinfect_env.maps import GridMap, get_map
from disinfect_env.metrics import optimality_gap, path_length, trajectory_turns
from experiments.config import default_execution
from experiments.leaderboard import METRIC_COLUMNS


def resolve_map(spec: Any) -> GridMap:
    """A GridMap from a built-in name, a path, or a ``{"path": ...}`` table."""
    if isinstance(spec, dict):
        return get_map(spec["path"])
    return get_map(spec)


def make_env(grid: GridMap, env_config: dict | None = None, **extra):
    """The continuous DisinfectNav env on ``grid`` with a config table of overrides."""
    from disinfect_env.env import DisinfectNavEnv, env_kwargs_from_config

    kwargs = env_kwargs_from_config(dict(env_config or {}))
    kwargs.update(extra)
    return DisinfectNavEnv(grid=grid, **kwargs)


@functools.lru_cache(maxsize=32)
def _optimal(grid: GridMap, clearance: float) -> float:
    try:
        return make_planner("optimal", clearance=clearance).plan(grid).length
    except NoPathError:
        return float("nan")


def optimal_length(grid: GridMap, clearance: float) -> float:
    """Exact shortest path length through free cell centres at ``clearance`` (NaN if none)."""
    return _optimal(grid, float(clearance))


def execute_path(
    env, waypoints: np.ndarray, *, seed: int, smooth: bool, adaptive_speed: bool,
    tracker: dict | None = None,
) -> tuple[Episode, PathTracker]:
    """Follow ``waypoints`` in ``env`` with the shared tracker; returns the episode."""
    cfg = TrackerConfig(smooth=smooth, adaptive_speed=adaptive_speed, **(tracker or {}))
    pol = PathTracker.for_env(env, waypoints, cfg)
    grid = env.unwrapped.grid
    opts = {"start": tuple(waypoints[0]), "goal": tuple(waypoints[-1]), "map": grid}
    return rollout(env, pol, seed=seed, options=opts), pol


def _score_episode(ep: Episode) -> dict[str, Any]:
    info = ep.info
    return {
        "success": bool(info.get("success", False)),
        "traj_length": path_length(ep.trajectory) if len(ep.trajectory) > 1 else 0.0,
        "traj_turns": trajectory_turns(ep.trajectory),
        "travel_time_s": float(info["time_s"]),
        "coverage": float(info["coverage"]),
        "mean_dose": float(info["mean_dose"]),
        "min_clearance": float(info["min_clearance"]),
        "collisions": int(info["collisions"]),
    }


def run_job(job) -> dict[str, Any]:
    """Plan (or train, for ppo), execute with the shared tracker, score (DESIGN.md columns)."""
    _single_thread()
    grid = resolve_map(job.map_spec)
    env_cfg = dict(job.env or {})
    tracker_cfg = dict(env_cfg.pop("tracker", {}) or {})
    env = make_env(grid, env_cfg)
    clearance = float(env.unwrapped.clearance)
    params = dict(job.params or {})
    execution = dict(job.execution)  # complete: Job fills in default_execution
    row: dict[str, Any] = {}
    if job.method == "ppo":
        from agents.ppo import train_ppo

        t0 = time.perf_counter()
        model, curve = train_ppo(grid, env_config=env_cfg, seed=job.seed, **params)
        plan_time = time.perf_counter() - t0
        ep = rollout(env, model, seed=job.seed, options={"map": grid})
        traj = ep.trajectory
        row.update(
            plan_time_s=plan_time,
            path_length=path_length(traj) if len(traj) > 1 else 0.0,
            turns=trajectory_turns(traj),
            max_curvature=float("nan"),
            waypoints=traj.tolist(),
            learning_curve=curve,
        )
    else:
        planner = make_planner(job.method, seed=job.seed, clearance=clearance, **params)
        # every job plans from a cold line-of-sight cache, so plan_time_s includes its build
        # (whichever job a worker happened to run before)
        clear_visibility_cache()
        try:
            res = planner.plan(grid)
        except NoPathError as e:
            opt = optimal_length(grid, clearance)
            env.close()
            return {
                **{m: float("nan") for m in METRIC_COLUMNS},
                "success": False,
                "optimal_length": opt,
                "collisions": 0,
                "error": f"NoPathError: {e}",
            }
        ep, pol = execute_path(env, res.waypoints, seed=job.seed, tracker=tracker_cfg,
                               **execution)
        if execution.get("smooth"):
            kmax = pol.path.max_curvature
        else:
            kmax = float("inf") if res.turns > 0 else 0.0
        row.update(
            plan_time_s=res.plan_time_s,
            path_length=res.length,
            turns=res.turns,
            max_curvature=float(kmax),
            waypoints=np.asarray(res.waypoints).tolist(),
            smoothed=pol.path.points[::4].tolist() if execution.get("smooth") else None,
        )
        # best fitness per iteration: "convergence" (PSO family) or "best_fitness" (CSA)
        conv = res.info.get("convergence", res.info.get("best_fitness"))
        if isinstance(conv, list | tuple | np.ndarray):
            row["convergence"] = [float(v) for v in conv]
    row.update(_score_episode(ep))
    opt = optimal_length(grid, clearance)
    row["optimal_length"] = opt
    row["optimality_gap"] = optimality_gap(row["path_length"], opt)
    row["trajectory"] = ep.trajectory[::2].tolist()
    row["speeds"] = ep.speeds[::2].tolist()
    row["dose"] = env.unwrapped.dose_model.dose.tolist()
    env.close()
    return row


def _single_thread() -> None:
    """One thread per job. torch is only touched if a job already imported it (ppo does,
    and sets its own thread count): importing it for a planner job would cost a second."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def render_run(map_name: str, method: str, out: str, seed: int = 0, **params: Any) -> str:
    """Execute ``method`` on ``map_name`` and draw the run to ``out`` (.png or .gif)."""
    from disinfect_env.render import save_frames

    grid = resolve_map(map_name)
    env = make_env(grid, {}, render_mode="rgb_array")
    execution = default_execution(method)
    res = make_planner(method, seed=seed, clearance=env.unwrapped.clearance, **params).plan(grid)
    frames: list[np.ndarray] = []
    gif = str(out).lower().endswith(".gif")
    cfg = TrackerConfig(**execution)
    pol = PathTracker.for_env(env, res.waypoints, cfg)
    obs, info = env.reset(seed=seed, options={"map": grid})
    done = False
    step = 0
    while not done:
        pol.observe_info(info)
        action, _ = pol.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        done = term or trunc
        if gif and step % 10 == 0:
            frames.append(env.render())
        step += 1
    frames.append(env.render())
    save_frames(frames if gif else frames[-1:], out)
    env.close()
    return str(out)
