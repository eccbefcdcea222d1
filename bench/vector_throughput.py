"""Vector-env throughput: per-env steps/s of ``gymnasium.make_vec(num_envs=4)`` against one
``gymnasium.make`` env, measured side by side in one run (target: vector >= 0.9x single).

Both use ``minimal_info=True`` (the per-step info a learner needs; the full dict arrives on
the last step of each episode) and, for comparison, the full per-step info. Random actions are
drawn beforehand; resets (autoreset in the vector env) are included. Best of several repeats,
since the machine is shared.

    python bench/vector_throughput.py [--steps 3000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import time

import gymnasium as gym
import numpy as np

import disinfect_env  # noqa: F401  (registers the ids)


def single_rate(kw: dict, actions: np.ndarray, repeats: int) -> float:
    env = gym.make("DisinfectNav-v0", **kw)
    env.reset(seed=0)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for a in actions:
            _, _, te, tr, _ = env.step(a)
            if te or tr:
                env.reset()
        best = min(best, time.perf_counter() - t0)
    env.close()
    return len(actions) / best


def vector_rate(kw: dict, actions: np.ndarray, repeats: int, n: int) -> float:
    venv = gym.make_vec("DisinfectNav-v0", num_envs=n, vectorization_mode="sync", **kw)
    venv.reset(seed=0)
    steps = len(actions) // n
    batch = actions[: steps * n].reshape(steps, n, 2)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for a in batch:
            venv.step(a)
        best = min(best, time.perf_counter() - t0)
    venv.close()
    return steps * n / best  # env steps per second, summed over the envs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--num-envs", type=int, default=4)
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (a.steps, 2)).astype(np.float32)
    # short episodes so that resets and the full end-of-episode info are part of the cost
    base = {"map_name": "paper20", "max_episode_steps": 500}
    print(f"DisinfectNav-v0 on paper20, {a.steps} steps, episodes of 500 steps, best of "
          f"{a.repeats}; per-env steps/s")
    print(f"{'info':14s} {'single':>9s} {'vec x' + str(a.num_envs):>9s} {'ratio':>7s}")
    for label, extra in (("minimal_info", {"minimal_info": True}), ("full info", {})):
        kw = {**base, **extra}
        s = single_rate(kw, actions, a.repeats)
        v = vector_rate(kw, actions, a.repeats, a.num_envs)
        print(f"{label:14s} {s:9.0f} {v:9.0f} {v / s:7.2f}")
    print("target: vector >= 0.90x single (minimal_info)")


if __name__ == "__main__":
    main()
