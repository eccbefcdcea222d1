"""Fill numba's on-disk cache before the test workers start (see conftest.py).

Every kernel is ``@njit(cache=True)``; on a fresh clone the cache is empty, and each pytest-xdist
worker (and every subprocess a test starts) would compile the kernels it meets for itself:
about 110 s of compilation per process, most of it the same work twice. Two processes, one per
core, compile everything once instead (csa's kernels take about as long as all the rest):

    python -m tests.numba_warmup csa      # csa, csa-memetic and pso-dls (csa's kernels)
    python -m tests.numba_warmup rest     # the other planners, room planners, env, dose model

On a warm cache each part only imports and runs a few tiny plans (a few seconds).
"""

from __future__ import annotations

import sys

import numpy as np


def warm(part: str) -> None:
    from agents import make_planner, planner_names
    from disinfect_env.maps import random_blocks

    grid = random_blocks(24, 24, density=0.3, rng=np.random.default_rng(0))
    # pso-dls evaluates its particles with csa's fitness kernels: in the other part it would
    # compile them a second time (measured: about 45 s of the other part's compile time)
    heavy = ("csa", "csa-memetic", "pso-dls")
    names = heavy if part == "csa" else [n for n in planner_names() if n not in heavy]
    for name in names:
        try:
            make_planner(name, seed=0).plan(grid)
        except Exception:  # noqa: BLE001 - warming only; the tests report real failures
            pass
    if part != "rest":
        return
    import gymnasium as gym

    import disinfect_env  # noqa: F401 - registers the envs
    from agents import make_room_planner

    env = gym.make("DisinfectNav-v0").unwrapped
    env.reset(seed=0)
    for _ in range(20):
        env.step(env.action_space.sample())
    # more than 64 boxes: the lidar's culled path
    env.reset(seed=0, options={"map": random_blocks(64, 64, rng=np.random.default_rng(1))})
    for _ in range(5):
        env.step(env.action_space.sample())
    # the PPO policies' geodesic observation, and the all-pairs reference of the optimal tests
    env = gym.make("DisinfectNav-v0", geodesic_observation=True).unwrapped
    env.reset(seed=0)
    for _ in range(5):
        env.step(env.action_space.sample())
    from agents.planners.grid_optimal import optimal_path_all_pairs

    try:
        optimal_path_all_pairs(grid, grid.start, grid.goal, 0.0)
    except Exception:  # noqa: BLE001 - warming only
        pass
    small = random_blocks(10, 10, density=0.2, rng=np.random.default_rng(2))
    for name in ("conroy", "lower-bound"):
        try:
            make_room_planner(name, seed=0).plan(small, small.free_centers()[0])
        except Exception:  # noqa: BLE001 - warming only
            pass


if __name__ == "__main__":
    warm(sys.argv[1] if len(sys.argv) > 1 else "rest")
