"""Caps on every count and duration that sizes memory or time, checked when a value is
given (:func:`disinfect_env.checks.check_int` and :func:`~disinfect_env.checks.check_real`
apply the cap of a parameter's name when the call gives no upper bound of its own), so an
absurd size is a clear error naming the parameter and the cap, never a MemoryError or an
OverflowError deep inside a run.

The caps are far above any sensible use (a million-step episode is 28 hours of robot time
at the default 0.1 s control step) and below what a machine can hold or a run can finish.
``CAPS`` maps a parameter's name (the last part of a dotted name such as
``PPOConfig.total_timesteps``) to its cap; ``MAX_MAP_CELLS`` and ``MAX_MAP_FILE_BYTES``
bound maps. docs/design.md "Limits" lists them.
"""

from __future__ import annotations

__all__ = ["CAPS", "DURATION_CAP_S", "MAX_MAP_CELLS", "MAX_MAP_FILE_BYTES", "cap_for"]

#: 30 days: the cap of every wall-clock duration (timeouts, time limits, budgets)
DURATION_CAP_S = 30 * 24 * 3600.0
#: cells of a map (width x height): 25 million, e.g. 5000 x 5000
MAX_MAP_CELLS = 25_000_000
#: bytes of a map file (text, MovingAI, ROS YAML or image)
MAX_MAP_FILE_BYTES = 256 * 1024 * 1024

CAPS: dict[str, float] = {
    # env
    "max_episode_steps": 10_000_000,
    "n_rays": 10_000,
    "iterations": 10_000_000,  # pso iterations; WorldConfig.iterations (solver passes)
    "samples_per_unit": 10_000,
    "n_sub": 10_000,
    # planners
    "n_nests": 100_000,
    "n_particles": 100_000,
    "n_waypoints": 10_000,
    "max_iter": 10_000_000,
    "max_evaluations": 10_000_000_000,
    "patience": 10_000_000_000,
    "memetic_radius": 10_000,
    "memetic_max_moves": 10_000_000,
    "complete_max": 100_000,
    "restarts": 10_000,
    "episodes": 100_000_000,
    "max_steps": 10_000_000,
    "max_rounds": 1_000_000,
    "n_samples": 10_000_000,
    "k": 10_000,
    "max_extensions": 10_000_000,
    # learners
    "total_timesteps": 10_000_000_000,
    "n_envs": 1024,
    "n_steps": 10_000_000,
    "batch_size": 10_000_000,
    "n_epochs": 100_000,
    "eval_episodes": 100_000,
    "buffer_size": 100_000_000,
    "learning_starts": 10_000_000_000,
    "train_freq": 10_000_000,
    "target_update_interval": 10_000_000_000,
    "stuck_steps": 1_000_000,
    "recover_steps": 1_000_000,
    # durations (seconds)
    "timeout_s": DURATION_CAP_S,
    "time_limit_s": DURATION_CAP_S,
    "time_budget_s": DURATION_CAP_S,
}


def cap_for(name: str) -> float | None:
    """The cap of a parameter by its (possibly dotted or annotated) name, or None."""
    base = name.split(" (")[0].rsplit(".", 1)[-1].strip()
    return CAPS.get(base)
