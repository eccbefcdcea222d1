"""Every planner under every executor on generated maps: does anything break?

For each map (``--blocks`` ``random_blocks`` maps from seed ``--seed``, ``--rooms`` ``rooms``
maps from seed + 100, ``--mazes`` 21 x 21 ``maze`` maps from seed + 200; defaults 4, 3, 2
from 9000, seeds that no other bench and no tuning run uses) every planner of the nav
experiment plans once (seed 0) and the plan is driven under every executor by
``experiments.evaluate.run_job``, exactly as the runner does. Printed per planner: runs,
exceptions (a defect: the runner would record an error row), unsuccessful runs split into
the planner's own NoPathError and the rest (collision, time-out), collisions, and the maps
it failed on. Any exception is printed with its traceback and makes the exit status 1.

Usage: python bench/robustness.py [--seed S] [--blocks N] [--rooms N] [--mazes N]
"""

from __future__ import annotations

import argparse
import sys
import time
import traceback
from collections import defaultdict
from types import SimpleNamespace

import numpy as np

METHODS = ("csa", "csa-memetic", "pso", "nli-pso", "sa-pso", "pso-dls", "prm", "rrt*",
           "dijkstra", "astar", "theta*", "grid-optimal")
EXECUTORS = ("raw", "spline", "adaptive", "dose-optimal")


def _maps(seed: int, n_blocks: int, n_rooms: int, n_mazes: int) -> dict:
    from disinfect_env.maps import maze, random_blocks, rooms

    out = {}
    for i in range(n_blocks):
        out[f"blocks-{seed + i}"] = random_blocks(rng=np.random.default_rng(seed + i))
    for i in range(n_rooms):
        out[f"rooms-{seed + 100 + i}"] = rooms(rng=np.random.default_rng(seed + 100 + i))
    for i in range(n_mazes):
        out[f"maze-{seed + 200 + i}"] = maze(rng=np.random.default_rng(seed + 200 + i))
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=9000)
    ap.add_argument("--blocks", type=int, default=4)
    ap.add_argument("--rooms", type=int, default=3)
    ap.add_argument("--mazes", type=int, default=2)
    args = ap.parse_args()
    if min(args.blocks, args.rooms, args.mazes) < 0:
        ap.error("map counts must be >= 0")
    from tqdm import tqdm

    from experiments.evaluate import run_job

    maps = _maps(args.seed, args.blocks, args.rooms, args.mazes)
    stats = {m: defaultdict(int) for m in METHODS}
    failed_on = {m: set() for m in METHODS}
    t0 = time.perf_counter()
    jobs = [(n, g, m, ex) for n, g in maps.items() for m in METHODS for ex in EXECUTORS]
    for name, grid, method, ex in tqdm(jobs, desc="runs", unit="run", file=sys.stderr):
        s = stats[method]
        s["runs"] += 1
        job = SimpleNamespace(kind="planner", method=method, seed=0, params={}, env={},
                              executor=ex, tracker={}, map_spec=grid, cold_start=False,
                              plan_key=f"{name}:{method}:0")
        try:
            row = run_job(job)
        except Exception:  # a defect: report it and go on
            s["exceptions"] += 1
            failed_on[method].add(name)
            print(f"\nEXCEPTION {name} {method} {ex}:", file=sys.stderr)
            traceback.print_exc()
            continue
        s["collisions"] += int(row.get("collisions") or 0)
        if not row.get("success"):
            failed_on[method].add(name)
            if str(row.get("error") or "").startswith("NoPathError"):
                s["no_path"] += 1
            else:
                s["other_fail"] += 1
    print(f"{len(maps)} maps ({', '.join(maps)}), {len(EXECUTORS)} executors, seed 0")
    print(f"{'planner':12s} {'runs':>5s} {'exceptions':>10s} {'no path':>8s} {'other fail':>10s} "
          f"{'collisions':>10s}  failed on")
    n_exc = 0
    for m in METHODS:
        s = stats[m]
        n_exc += s["exceptions"]
        print(f"{m:12s} {s['runs']:5d} {s['exceptions']:10d} {s['no_path']:8d} "
              f"{s['other_fail']:10d} {s['collisions']:10d}  "
              f"{', '.join(sorted(failed_on[m])) or '-'}")
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    return 1 if n_exc else 0


if __name__ == "__main__":
    sys.exit(main())
