"""One job of the comparative experiment: plan (or train), execute in the env, score.

Every job says how it runs (:class:`experiments.config.Job`): its ``kind`` picks the path
below, nothing else is special-cased.

* ``planner``: plan the map's start-goal query with the job's method at the env's
  clearance (from a cold line-of-sight cache when ``job.cold_start``), then drive the plan
  in the env under ``job.executor`` (:mod:`agents.execution.executors`) with the ``job.tracker``
  settings. Jobs that share ``job.plan_key`` (same method, params, map, seed and env; the
  executor differs) plan once per process: the plan is kept and reused, and every row
  reports that plan's measured ``plan_time_s``. Plans are deterministic given the seed, so
  reuse changes no number.
* ``learner`` (``ppo``): ``agents.learners.ppo.policy_for_job`` when it exists (one trained policy,
  cached under ``job.artifacts_dir``), else ``agents.learners.ppo.train_ppo`` on the job's map; the
  policy drives the robot itself; ``plan_time_s`` is its training time.
* ``room``: ``experiments.room.run_room_job(job)`` (the whole-room mission).

Every method is scored the same way (docs/design.md "Metrics"): the plan's length and turns (for
planners), the executed trajectory's length and turns (the stretch rule of
``disinfect_env.metrics.trajectory_turns``), travel time, UV coverage, mean dose, dose
sufficiency and dose per second, clearance of the executed path, collisions, the followed
reference's maximum curvature, the planner's fitness evaluations, the optimality gap against
the exact continuous optimum (``optimal``'s ``info["exact_length"]``) at the env's clearance,
and ``grid_gap``, the gap to the centre optimum (``grid-optimal``) at that clearance.
Lengths and clearances are in metres and curvature in 1/m on every map (planners and the
env's trajectory work in cells; a row converts with the map's ``cell_size``).
"""

from __future__ import annotations

import functools
import os
import sys
import time
from collections import OrderedDict
from typing import Any

import numpy as np

from agents import NoPathError, make_planner
from agents.execution.executors import EXECUTOR_MODES, max_curvature
from agents.execution.executors import execute_path as _execute_path
from agents.execution.rollout import Episode, rollout
from agents.planners.visibility import clear_visibility_cache
from disinfect_env.maps import GridMap
from disinfect_env.metrics import (
    dose_per_s,
    dose_sufficiency,
    optimality_gap,
    path_length,
    trajectory_turns,
)
from experiments.schema import METRIC_COLUMNS
from experiments.suite import resolve_map as _resolve

__all__ = [
    "execute_path",
    "execute_room",
    "grid_optimal_length",
    "make_env",
    "optimal_length",
    "render_policy",
    "render_run",
    "resolve_map",
    "run_job",
]

PLAN_CACHE_SIZE = 8
_PLANS: OrderedDict[str, tuple[Any, str | None]] = OrderedDict()


def resolve_map(spec: Any) -> GridMap:
    """A GridMap from a built-in name, a suite task name, a path, or a ``{"path": ...}``
    table (:func:`experiments.suite.resolve_map`)."""
    return _resolve(spec)


def make_env(grid: GridMap, env_config: dict | None = None, **extra):
    """The continuous DisinfectNav env on ``grid`` with a config table of overrides."""
    from disinfect_env.envs import DisinfectNavEnv, env_kwargs_from_config

    kwargs = env_kwargs_from_config(dict(env_config or {}))
    kwargs.update(extra)
    return DisinfectNavEnv(grid=grid, **kwargs)


@functools.lru_cache(maxsize=32)
def _reference(method: str, grid: GridMap, clearance: float) -> float:
    try:
        res = make_planner(method, clearance=clearance).plan(grid)
    except NoPathError:
        return float("nan")
    return float(res.info["exact_length"]) if method == "optimal" else res.length


def optimal_length(grid: GridMap, clearance: float) -> float:
    """The exact continuous shortest path length at ``clearance`` (``optimal``'s
    ``info["exact_length"]``; NaN if none), computed once per (map, clearance) per process."""
    return _reference("optimal", grid, float(clearance))


def grid_optimal_length(grid: GridMap, clearance: float) -> float:
    """The shortest path length through free cell centres at ``clearance`` (``grid-optimal``;
    NaN if none), cached like :func:`optimal_length`."""
    return _reference("grid-optimal", grid, float(clearance))


def execute_path(
    env, waypoints: np.ndarray, *, seed: int, executor: str | None = None,
    tracker: dict | None = None, max_steps: int | None = None,
    smooth: bool | None = None, adaptive_speed: bool | None = None,
) -> tuple[Episode, Any]:
    """:func:`agents.execution.executors.execute_path`, kept here for scripts of the first version:
    ``smooth``/``adaptive_speed`` (instead of ``executor``) name the executor they meant."""
    if executor is None:
        if smooth is None or adaptive_speed is None:
            raise TypeError("execute_path needs executor= (raw, spline, adaptive, ...)")
        mode = {"smooth": bool(smooth), "adaptive_speed": bool(adaptive_speed)}
        names = [k for k, v in EXECUTOR_MODES.items() if v == mode]
        if not names:
            raise ValueError("no executor smooths nothing but adapts its speed; use "
                             "executor='raw', 'spline' or 'adaptive'")
        executor = names[0]
    elif smooth is not None or adaptive_speed is not None:
        raise TypeError("give executor= or smooth=/adaptive_speed=, not both")
    return _execute_path(env, waypoints, seed=seed, executor=executor, tracker=tracker,
                         max_steps=max_steps)


def execute_room(env, plan, *, seed: int):
    """``experiments.room.execute_room`` (the whole-room mission), imported when called."""
    from experiments.room import execute_room as _execute_room

    return _execute_room(env, plan, seed=seed)


def _dose_columns(env, info: dict[str, Any]) -> dict[str, Any]:
    model = env.unwrapped.dose_model
    dose = np.asarray(model.dose, dtype=float)
    t = float(info["time_s"])
    return {
        "dose_sufficiency": dose_sufficiency(dose, float(model.uv.target_dose)),
        "dose_per_s": dose_per_s(dose, t),
    }


def _score_episode(ep: Episode, env) -> dict[str, Any]:
    info = ep.info
    return {
        "success": bool(info.get("success", False)),
        "traj_length": path_length(ep.trajectory) if len(ep.trajectory) > 1 else 0.0,
        "traj_turns": trajectory_turns(ep.trajectory,
                                       cell_size=float(env.unwrapped.grid.cell_size)),
        "travel_time_s": float(info["time_s"]),
        "coverage": float(info["coverage"]),
        "mean_dose": float(info["mean_dose"]),
        **_dose_columns(env, info),
        "min_clearance": float(info["min_clearance"]),
        "collisions": int(info["collisions"]),
    }


def _finish(row: dict[str, Any], ep: Episode, env, grid: GridMap, clearance: float) -> dict:
    row.update(_score_episode(ep, env))
    opt = optimal_length(grid, clearance)
    row["optimality_gap"] = optimality_gap(row["path_length"], opt)
    row["grid_gap"] = optimality_gap(row["path_length"], grid_optimal_length(grid, clearance))
    # lengths in metres, curvature per metre, on every map (the gaps are ratios)
    cs = float(grid.cell_size)
    row["optimal_length"] = opt * cs
    row["path_length"] = row["path_length"] * cs
    row["traj_length"] = row["traj_length"] * cs
    row["max_curvature"] = row["max_curvature"] / cs
    row["trajectory"] = ep.trajectory[::2].tolist()
    row["speeds"] = ep.speeds[::2].tolist()
    row["dose"] = env.unwrapped.dose_model.dose.tolist()
    return row


def plan_for_job(job, grid: GridMap, clearance: float):
    """The job's plan (a PlanResult), from this process's plan cache when a job with the
    same ``plan_key`` planned it already; raises NoPathError as the planner did."""
    key = f"{job.plan_key}:{float(clearance)!r}"
    if key in _PLANS:
        _PLANS.move_to_end(key)
        res, err = _PLANS[key]
    else:
        # the env's clearance unless the job's params set the planner's own
        params = {"clearance": clearance, **job.params}
        planner = make_planner(job.method, seed=job.seed, **params)
        if job.cold_start:
            # plan_time_s then includes the line-of-sight build, whichever job this
            # worker happened to run before
            clear_visibility_cache()
        try:
            res, err = planner.plan(grid), None
        except NoPathError as e:
            res, err = None, str(e)
        _PLANS[key] = (res, err)
        while len(_PLANS) > PLAN_CACHE_SIZE:
            _PLANS.popitem(last=False)
    if err is not None:
        raise NoPathError(err)
    return res


def _no_path_row(grid: GridMap, clearance: float, e: NoPathError) -> dict[str, Any]:
    return {
        **{m: float("nan") for m in METRIC_COLUMNS},
        "success": False,
        "optimal_length": optimal_length(grid, clearance) * float(grid.cell_size),
        "collisions": 0,
        "evaluations": None,
        "error": f"NoPathError: {e}",
    }


def _run_planner(job) -> dict[str, Any]:
    grid = resolve_map(job.map_spec)
    env = make_env(grid, job.env)
    try:
        clearance = float(env.unwrapped.clearance)
        try:
            res = plan_for_job(job, grid, clearance)
        except NoPathError as e:
            return _no_path_row(grid, clearance, e)
        ep, pol = _execute_path(env, res.waypoints, seed=job.seed, executor=job.executor,
                                tracker=job.tracker)
        smoothed = job.executor != "raw"
        evals = res.info.get("evaluations")
        row: dict[str, Any] = {
            "plan_time_s": res.plan_time_s,
            "path_length": res.length,
            "turns": res.turns,
            "evaluations": int(evals) if isinstance(evals, int | np.integer) else None,
            "max_curvature": max_curvature(pol, job.executor, res.turns),
            "waypoints": np.asarray(res.waypoints).tolist(),
            "smoothed": pol.path.points[::4].tolist() if smoothed else None,
        }
        # best fitness per iteration: "convergence" (PSO family) or "best_fitness" (CSA)
        conv = res.info.get("convergence", res.info.get("best_fitness"))
        if isinstance(conv, list | tuple | np.ndarray):
            row["convergence"] = [float(v) for v in conv]
        return _finish(row, ep, env, grid, clearance)
    finally:
        env.close()


def _run_learner(job) -> dict[str, Any]:
    import agents.learners.ppo as ppo

    grid = resolve_map(job.map_spec)
    env_cfg = dict(job.env)
    params = dict(job.params)
    if hasattr(ppo, "policy_for_job"):
        policy, meta = ppo.policy_for_job(grid=grid, env_config=env_cfg, seed=job.seed,
                                          params=params,
                                          artifacts_dir=job.artifacts_dir or None)
        env = make_env(grid, env_cfg, **dict(meta.get("env_kwargs") or {}))
        train_time = float(meta.get("train_time_s", float("nan")))
        curve = meta.get("learning_curve")
    else:
        t0 = time.perf_counter()
        policy, curve = ppo.train_ppo(grid, env_config=env_cfg, seed=job.seed, **params)
        train_time = time.perf_counter() - t0
        env = make_env(grid, env_cfg)
    try:
        clearance = float(env.unwrapped.clearance)
        ep = rollout(env, policy, seed=job.seed, options={"map": grid})
        traj = ep.trajectory
        row: dict[str, Any] = {
            "plan_time_s": train_time,
            "path_length": path_length(traj) if len(traj) > 1 else 0.0,
            "turns": trajectory_turns(traj, cell_size=float(grid.cell_size)),
            "evaluations": None,
            "max_curvature": float("nan"),
            "waypoints": traj.tolist(),
            "learning_curve": curve,
        }
        return _finish(row, ep, env, grid, clearance)
    finally:
        env.close()


def run_job(job) -> dict[str, Any]:
    """One job by its kind (see the module docstring); the metric columns of docs/design.md
    "Results"."""
    _single_thread()
    if job.kind == "room":
        from experiments.room import run_room_job

        return run_room_job(job)
    if job.kind == "learner":
        return _run_learner(job)
    return _run_planner(job)


def _single_thread() -> None:
    """One thread per job. torch is only touched if a job already imported it (ppo does,
    and sets its own thread count): importing it for a planner job would cost a second."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def render_policy(map_name: str, policy_ref: str, out: str, seed: int = 0,
                  every: int = 6, px_per_cell: int | None = None) -> str:
    """Drive a saved or shipped policy (``agents.learners.ppo.load_pretrained`` names such as
    ``"nav-generalist"``, or a policy directory) from the map's own start to its goal and draw
    the run to ``out`` (.png: the last frame; .gif: every ``every``-th step). The env is built
    with the policy's ``env_kwargs``, as it was trained. Returns the path written."""
    import gymnasium as gym
    import torch

    import disinfect_env  # noqa: F401  (registers the ids)
    from agents.execution.rollout import rollout
    from agents.learners.ppo import load_policy_ref
    from disinfect_env.render import save_frames

    # one thread: a small network needs no more, and a process forked from one whose torch
    # already ran a parallel region (OpenMP is not fork-safe) would hang in the next one
    torch.set_num_threads(1)
    grid = resolve_map(map_name)
    policy = load_policy_ref(policy_ref)
    kw = dict(policy.env_kwargs)
    if px_per_cell is not None:
        kw["render_px_per_cell"] = int(px_per_cell)
    env = gym.make("DisinfectNav-v0", grid=grid, render_mode="rgb_array", **kw)
    gif = str(out).lower().endswith(".gif")
    frames: list[np.ndarray] = []

    class _Recorder:
        def __init__(self) -> None:
            self.step = 0

        def reset(self) -> None:
            policy.reset()

        def predict(self, obs, **k):
            if gif and self.step % every == 0:
                frames.append(env.render())
            self.step += 1
            return policy.predict(obs, **k)

    rollout(env, _Recorder(), seed=seed)
    frames.append(env.render())
    save_frames(frames if gif else frames[-1:], out)
    env.close()
    return str(out)


def render_run(map_name: str, method: str, out: str, seed: int = 0,
               executor: str = "adaptive", **params: Any) -> str:
    """Plan with ``method`` on ``map_name``, drive the plan under ``executor`` and draw the
    run to ``out`` (.png or .gif). Planners only (a learner has no plan to draw)."""
    from agents.execution.executors import make_executor
    from disinfect_env.render import save_frames

    grid = resolve_map(map_name)
    env = make_env(grid, {}, render_mode="rgb_array")
    res = make_planner(method, seed=seed, clearance=env.unwrapped.clearance, **params).plan(grid)
    frames: list[np.ndarray] = []
    gif = str(out).lower().endswith(".gif")
    pol = make_executor(env, res.waypoints, executor)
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
