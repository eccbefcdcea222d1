"""Env throughput: DisinfectNav-v0 against CartPole-v1, and the fast lidar against pymunk.

Measured side by side in one run (best of several repeats, since the machine is shared):

* steps/s of ``gymnasium.make("DisinfectNav-v0")`` (32 rays, UV dose on, no render; random
  actions drawn beforehand, resets included) and of ``gymnasium.make("CartPole-v1")``, and
  their ratio (target >= 0.10);
* a per-step cost breakdown of DisinfectNav (physics, dose model, lidar, the rest);
* the numba lidar against a per-ray ``Space.segment_query_first`` loop (target >= 3x).

Run: ``.venv/bin/python bench/env_throughput.py [--quick]``.
"""

from __future__ import annotations

import argparse
import math
import time

import gymnasium as gym
import numpy as np

import disinfect_env  # noqa: F401  (registers the ids)
from disinfect_env.lidar import pymunk_ranges


def steps_per_second(env: gym.Env, actions, repeats: int) -> float:
    env.reset(seed=0)
    n = len(actions)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(n):
            _, _, te, tr, _ = env.step(actions[k])
            if te or tr:
                env.reset()
        best = min(best, time.perf_counter() - t0)
    return n / best


def best_time(fn, n: int, repeats: int, setup=None) -> float:
    """Best mean seconds per call of fn() over `repeats` runs of n calls (setup() before each)."""
    best = math.inf
    for _ in range(repeats):
        if setup is not None:
            setup()
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short run")
    args = ap.parse_args()
    n = 3_000 if args.quick else 20_000
    repeats = 3 if args.quick else 5
    rng = np.random.default_rng(0)

    env = gym.make("DisinfectNav-v0")
    acts = rng.uniform(-1, 1, size=(n, 2)).astype(np.float32)
    steps_per_second(env, acts[:500], 1)  # warm-up (numba dispatch, caches)
    cart = gym.make("CartPole-v1")
    cart_acts = rng.integers(0, 2, size=n)
    steps_per_second(cart, cart_acts[:500], 1)

    # interleave the two measurements so that machine load affects both alike
    sps_nav = sps_cart = 0.0
    for _ in range(repeats):
        sps_nav = max(sps_nav, steps_per_second(env, acts, 1))
        sps_cart = max(sps_cart, steps_per_second(cart, cart_acts, 1))
    ratio = sps_nav / sps_cart
    print(f"DisinfectNav-v0 (32 rays, dose on, no render): {sps_nav:10.0f} steps/s "
          f"({1e6 / sps_nav:6.1f} us/step)")
    print(f"CartPole-v1                                  : {sps_cart:10.0f} steps/s "
          f"({1e6 / sps_cart:6.1f} us/step)")
    print(f"ratio DisinfectNav / CartPole                : {ratio:10.3f}  (target >= 0.10)"
          f"  {'OK' if ratio >= 0.10 else 'BELOW TARGET'}")

    # ---- breakdown of one control step of the unwrapped env
    u = env.unwrapped
    u.reset(seed=0)
    world, dose, lidar = u.world, u.dose_model, u.lidar
    pos = np.zeros((world.substeps, 2))
    m = max(n // 4, 1000)
    # keep the robot moving in a circle in free space so physics is representative
    t_world = best_time(lambda: world.step(0.3, 0.4, pos), m, repeats)
    t_dose = best_time(lambda: dose.accumulate(pos, world.physics_dt), m, repeats)
    out = np.empty(lidar.n_rays, dtype=np.float32)
    p = world.position
    h = world.heading
    t_lidar = best_time(lambda: lidar.scan(p, h, None, out), m, repeats)
    a = np.array([0.3, 0.4], dtype=np.float32)
    t_env = best_time(lambda: u.step(a), 1000, repeats, setup=lambda: u.reset(seed=0))
    rest = t_env - t_world - t_dose - t_lidar
    print(f"per control step ({world.substeps} physics steps), unwrapped env {t_env * 1e6:.1f} us:")
    print(f"  physics (pymunk, {world.substeps} substeps) {t_world * 1e6:7.1f} us "
          f"({100 * t_world / t_env:4.1f}%)")
    print(f"  dose model accumulate ({dose.n_targets} targets, K={world.substeps}) "
          f"{t_dose * 1e6:7.1f} us ({100 * t_dose / t_env:4.1f}%)")
    print(f"  lidar scan ({lidar.n_rays} rays, {len(lidar.boxes)} boxes) {t_lidar * 1e6:7.1f} us "
          f"({100 * t_lidar / t_env:4.1f}%)")
    print(f"  rest (action check, reward, metrics, obs, info) {rest * 1e6:7.1f} us "
          f"({100 * rest / t_env:4.1f}%)")

    # ---- fast lidar against pymunk's per-ray segment_query_first
    grid = u.grid
    centres = grid.free_centers()
    poses = [(tuple(centres[rng.integers(len(centres))] + rng.uniform(-0.4, 0.4, 2)),
              float(rng.uniform(-math.pi, math.pi))) for _ in range(200)]
    space, filt = world.space, world.obstacle_query_filter
    it = iter(range(10**12))

    def fast():
        p, h = poses[next(it) % len(poses)]
        lidar.scan(p, h, None, out)

    def slow():
        p, h = poses[next(it) % len(poses)]
        pymunk_ranges(space, p, h, lidar.offsets, lidar.max_range, filt)

    k = 2000 if args.quick else 10000
    t_fast = best_time(fast, k, repeats)
    t_slow = best_time(slow, max(k // 10, 200), repeats)
    worst = max(
        float(np.abs(lidar.ranges(p, h)
                     - pymunk_ranges(space, p, h, lidar.offsets, lidar.max_range, filt)).max())
        for p, h in poses
    )
    print(f"lidar numba slab kernel   : {t_fast * 1e6:8.2f} us/scan")
    print(f"lidar pymunk per-ray query: {t_slow * 1e6:8.2f} us/scan")
    print(f"speed-up                  : {t_slow / t_fast:8.1f}x  (target >= 3x)  "
          f"max |diff| {worst:.2e}")


if __name__ == "__main__":
    main()
