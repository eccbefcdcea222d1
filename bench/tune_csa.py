"""Tune the defaults of ``csa`` and ``csa-memetic`` on generated maps at a fixed budget.

Maps: seeded generated maps only (never the built-in paper20 / rooms30): ``random_blocks``
20x20 (density 0.25) and 30x30 (0.3), and ``rooms`` 30x30, seeds 100.. (disjoint from the
seeds of bench/planner_quality.py and bench/csa_faithful.py). Every configuration runs at
the same budget of fitness evaluations (``max_evaluations``, ``max_iter`` unbounded), so
the grid compares how each (n_nests, n_waypoints, pa) spends one budget. Printed per
configuration: the mean over maps of the median gap to ``grid-optimal`` over seeds, the worst
map's median gap, the failure count (NoPathError on a reachable query) and the median plan
time. The row ranked first (fewest failures, then mean gap) is the planner's default.

Run: ``python bench/tune_csa.py`` (``--quick``: fewer maps and configurations).
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time

import numpy as np

from agents import NoPathError, make_planner
from disinfect_env.maps import GridMap, random_blocks, rooms

BUDGET = 3000


def tune_maps(n: int) -> dict[str, GridMap]:
    maps = {}
    for k in range(n):
        s = 100 + k
        maps[f"blocks20-{s}"] = random_blocks(20, 20, 0.25, rng=np.random.default_rng(s))
        maps[f"blocks30-{s}"] = random_blocks(30, 30, 0.3, rng=np.random.default_rng(s))
        maps[f"rooms30-{s}"] = rooms(30, 30, rng=np.random.default_rng(s))
    return maps


def run_grid(method: str, grid_points: list[dict], maps: dict[str, GridMap],
             seeds: list[int], budget: int) -> list[tuple[dict, float, float, int, float]]:
    optimum = {m: make_planner("grid-optimal").plan(g).length for m, g in maps.items()}
    rows = []
    for params in grid_points:
        meds, fails, times = [], 0, []
        for name, g in maps.items():
            gaps = []
            for s in seeds:
                p = make_planner(method, seed=s, max_iter=10**6, max_evaluations=budget,
                                 **params)
                t0 = time.perf_counter()
                try:
                    gaps.append(p.plan(g).length / optimum[name] - 1.0)
                except NoPathError:
                    fails += 1
                    gaps.append(float("inf"))
                times.append(time.perf_counter() - t0)
            meds.append(statistics.median(gaps))
        finite = [m for m in meds if np.isfinite(m)]
        rows.append((params, statistics.mean(finite) if finite else float("inf"),
                     max(meds), fails, statistics.median(times)))
    rows.sort(key=lambda r: (r[3], r[1]))
    return rows


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--budget", type=int, default=BUDGET)
    args = ap.parse_args(argv)
    maps = tune_maps(2 if args.quick else 4)
    seeds = [0, 1] if args.quick else [0, 1, 2]
    make_planner("csa", seed=0, max_iter=2).plan(random_blocks(8, 8, rng=np.random.default_rng(0)))
    grids = {
        "csa": [dict(n_nests=n, n_waypoints=d, pa=pa) for n, d, pa in itertools.product(
            (10, 15, 25), (24, 32, 48), (0.25,) if args.quick else (0.1, 0.25, 0.5))],
        "csa-memetic": [dict(n_nests=n, n_waypoints=d) for n, d in itertools.product(
            (10, 20), (32, 48))],
    }
    t0 = time.perf_counter()
    print(f"budget {args.budget} evaluations per plan; {len(maps)} generated maps x "
          f"{len(seeds)} seeds; gaps in % (mean of map medians, worst map median)")
    for method, pts in grids.items():
        print(f"\n{method}")
        hdr = f"{'n_nests':>7} {'D':>4} {'pa':>5} {'gap mean':>9} {'gap worst':>9} " \
              f"{'fails':>5} {'t med s':>7}"
        print(hdr)
        print("-" * len(hdr))
        for params, mean, worst, fails, tmed in run_grid(method, pts, maps, seeds, args.budget):
            print(f"{params['n_nests']:7d} {params['n_waypoints']:4d} "
                  f"{params.get('pa', 0.25):5.2f} {100 * mean:9.3f} {100 * worst:9.3f} "
                  f"{fails:5d} {tmed:7.3f}", flush=True)
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
