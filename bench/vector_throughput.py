"""Vector-env throughput: per-env steps/s of ``gymnasium.make_vec(num_envs=4)`` against one
``gymnasium.make`` env, measured side by side in one run (target: vector >= 0.9x single).

Both use ``minimal_info=True`` (the per-step info a learner needs; the full dict arrives on
the last step of each episode) and, for comparison, the full per-step info. Random actions are
drawn beforehand; resets (autoreset in the vector env) are included. Best of several repeats,
alternating single and vector passes, since the machine is shared.

    python bench/vector_throughput.py [--steps 2000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import math
import time

import gymnasium as gym
import numpy as np

import disinfect_env  # noqa: F401  (registers the ids)


def _single_pass(env, actions) -> float:
    t0 = time.perf_counter()
    for a in actions:
        _, _, te, tr, _ = env.step(a)
        if te or tr:
            env.reset()
    return time.perf_counter() - t0


def _vector_pass(venv, batch) -> float:
    t0 = time.perf_counter()
    for a in batch:
        venv.step(a)
    return time.perf_counter() - t0


def rates(kw: dict, actions: np.ndarray, repeats: int, n: int) -> tuple[float, float]:
    """(single, vector per-env) steps/s; the passes alternate so both see the same load."""
    env = gym.make("DisinfectNav-v0", **kw)
    env.reset(seed=0)
    venv = gym.make_vec("DisinfectNav-v0", num_envs=n, vectorization_mode="sync", **kw)
    venv.reset(seed=0)
    steps = len(actions) // n
    batch = actions[: steps * n].reshape(steps, n, 2)
    best_s = best_v = math.inf
    for _ in range(repeats):
        best_s = min(best_s, _single_pass(env, actions[: steps * n]))
        best_v = min(best_v, _vector_pass(venv, batch))
    env.close()
    venv.close()
    return steps * n / best_s, steps * n / best_v


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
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
        s, v = rates(kw, actions, a.repeats, a.num_envs)
        print(f"{label:14s} {s:9.0f} {v:9.0f} {v / s:7.2f}")
    print("target: vector >= 0.90x single (minimal_info)")


if __name__ == "__main__":
    main()
