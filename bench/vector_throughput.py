"""Vector-env throughput: env steps/s (all envs together) of ``gymnasium.make_vec(num_envs=4)``,
sync and async, and of ``disinfect_env.make_batched`` (the sub-envs in one group per core,
:mod:`disinfect_env.envs.batched`), against one ``gymnasium.make`` env, measured side by side
in one run (targets: sync >= 0.9x single; async or batched >= 1.7x single on 2 cores). The
``loop`` column steps the
sync vector env's own sub-envs in a plain Python loop (the same env steps and resets without
gymnasium's batching), so ``sync / loop`` is the vector wrapper's own overhead. The
``2 procs`` column is the ceiling of any multi-process vector env on this machine: two
independent processes (one per core) each stepping its own env, started together, total steps/s
(no messages at all); its ratio to ``single`` says how much a second core gives here.

Both use ``minimal_info=True`` (the per-step info a learner needs; the full dict arrives on
the last step of each episode) and, for comparison, the full per-step info. Random actions are
drawn beforehand; resets (autoreset in the vector env) are included. Best of several repeats,
alternating single and vector passes, since the machine is shared.

    python bench/vector_throughput.py [--steps 4800] [--repeats 5] [--num-envs 16]

The machine's speed varies from run to run (a shared virtual machine: one env alone ran at
10.9k-17.4k steps/s here), so compare columns within a run, and runs by their ratios.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import time

import gymnasium as gym
import numpy as np

import disinfect_env  # registers the ids

COLS = ("single", "sync", "loop", "async", "batched", "2 procs")


def _load() -> str:
    return "/".join(f"{v:.1f}" for v in os.getloadavg())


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


def _loop_pass(envs, batch) -> float:
    t0 = time.perf_counter()
    for a in batch:
        for e, ai in zip(envs, a, strict=True):
            _, _, te, tr, _ = e.step(ai)
            if te or tr:
                e.reset()
    return time.perf_counter() - t0


def _proc_pass(kw: dict, actions: np.ndarray, barrier, out) -> None:
    env = gym.make("DisinfectNav-v0", **kw)
    env.reset(seed=0)
    barrier.wait()
    out.put(_single_pass(env, actions))
    env.close()


def _two_procs_pass(kw: dict, actions: np.ndarray) -> float:
    """Seconds until both of two processes, started together, stepped ``actions`` in their
    own env (each process counts ``len(actions)`` steps)."""
    ctx = mp.get_context("fork")
    barrier, out = ctx.Barrier(2), ctx.Queue()
    procs = [ctx.Process(target=_proc_pass, args=(kw, actions, barrier, out))
             for _ in range(2)]
    for p in procs:
        p.start()
    times = [out.get() for _ in procs]
    for p in procs:
        p.join()
    return max(times)


def rates(kw: dict, actions: np.ndarray, repeats: int, n: int) -> dict[str, float]:
    """Steps/s of: one env, the sync vector env, its sub-envs in a plain loop, the async
    vector env, the batched one; the passes alternate so all see the same load (best of
    ``repeats``)."""
    env = gym.make("DisinfectNav-v0", **kw)
    env.reset(seed=0)
    sync = gym.make_vec("DisinfectNav-v0", num_envs=n, vectorization_mode="sync", **kw)
    sync.reset(seed=0)
    loop = gym.make_vec("DisinfectNav-v0", num_envs=n, vectorization_mode="sync", **kw)
    loop.reset(seed=0)
    asyn = gym.make_vec("DisinfectNav-v0", num_envs=n, vectorization_mode="async", **kw)
    asyn.reset(seed=0)
    batched = disinfect_env.make_batched("DisinfectNav-v0", num_envs=n, **kw)
    batched.reset(seed=0)
    steps = len(actions) // n
    batch = actions[: steps * n].reshape(steps, n, 2)
    best = dict.fromkeys(COLS, math.inf)
    for _ in range(repeats):
        best["single"] = min(best["single"], _single_pass(env, actions[: steps * n]))
        best["sync"] = min(best["sync"], _vector_pass(sync, batch))
        best["loop"] = min(best["loop"], _loop_pass(loop.envs, batch))
        best["async"] = min(best["async"], _vector_pass(asyn, batch))
        best["batched"] = min(best["batched"], _vector_pass(batched, batch))
        best["2 procs"] = min(best["2 procs"], _two_procs_pass(kw, actions[: steps * n]) / 2)
    for e in (env, sync, loop, asyn, batched):
        e.close()
    return {k: steps * n / t for k, t in best.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4800)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--num-envs", type=int, default=16)
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (a.steps, 2)).astype(np.float32)
    # short episodes so that resets and the full end-of-episode info are part of the cost
    base = {"map_name": "paper20", "max_episode_steps": 500}
    print(f"DisinfectNav-v0 on paper20, {a.steps} env steps per pass, episodes of 500 steps, "
          f"best of {a.repeats}")
    cols = COLS
    print(f"{'info':14s}" + "".join(f"{c:>9s}" for c in cols)
          + f"{'sync/1':>8s}{'sync/loop':>10s}{'async/1':>9s}{'batched/1':>10s}{'2procs/1':>9s}"
          f"  (x{a.num_envs} envs, {os.cpu_count()} cores, load {_load()})")
    for label, extra in (("minimal_info", {"minimal_info": True}), ("full info", {})):
        r = rates({**base, **extra}, actions, a.repeats, a.num_envs)
        print(f"{label:14s}" + "".join(f"{r[c]:9.0f}" for c in cols)
              + f"{r['sync'] / r['single']:8.2f}{r['sync'] / r['loop']:10.2f}"
              f"{r['async'] / r['single']:9.2f}{r['batched'] / r['single']:10.2f}"
              f"{r['2 procs'] / r['single']:9.2f}")
    print("each column: env steps per second, all envs together (one env: its own); targets "
          "(minimal_info): sync/1 >= 0.90, async/1 or batched/1 >= 1.7 on 2 cores (2procs/1: "
          "the most that two processes give here, messages aside); "
          f"load after: {_load()}")


if __name__ == "__main__":
    main()
