"""The paper's CSA as published against its variants and the PSO family at EQUAL budgets.

Planners: ``csa`` (Algorithm 1 as published: random nests, Levy flights, Eq. 8, Dijkstra
local search), ``csa-memetic`` (+ Dijkstra-seeded nest + memetic step), ``pso-dls`` (PSO over
csa's encoding with csa's fitness: the fair control) and ``pso``, ``nli-pso``, ``sa-pso``
(4 ordered waypoints + collision penalty). Each runs with ``max_evaluations = --budget``
fitness evaluations and no iteration cap, so all spend the same budget (the PSO family's
restarts included; csa-memetic's candidate scorings count as evaluations).

Maps: those of bench/planner_quality.py (paper20, rooms30, 20 random 20x20 block maps) plus
20 seeded random maps (10 ``rooms`` 30x30 and 10 ``random_blocks`` 30x30 at density 0.3,
seeds 200..209). Every query is reachable, so a NoPathError is a search failure.
Printed per planner: median and mean gap to ``grid-optimal`` (length / optimum - 1, over the
successful plans of all maps and seeds), the median of the per-map median gaps, the failure
rate, median evaluations and median / max plan time.

``--large`` adds one timing line per planner in ``--large-methods`` (default csa,
csa-memetic) on 256x256 generated maps (``random_blocks(256, 256)`` and ``rooms(256, 256)``,
seed 0) at the planners' default settings.

Run: ``python bench/csa_faithful.py`` (defaults: budget 3000, seeds 0 1).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from planner_quality import bench_maps  # noqa: E402

from agents import NoPathError, make_planner  # noqa: E402
from disinfect_env.maps import GridMap, random_blocks, rooms  # noqa: E402

METHODS = ("csa", "csa-memetic", "pso-dls", "pso", "nli-pso", "sa-pso")


def faithful_maps() -> dict[str, GridMap]:
    maps = dict(bench_maps(20))
    for k in range(200, 210):
        maps[f"rooms30-{k}"] = rooms(30, 30, rng=np.random.default_rng(k))
        maps[f"blocks30-{k}"] = random_blocks(30, 30, 0.3, rng=np.random.default_rng(k))
    return maps


def warm_up() -> None:
    g = random_blocks(8, 8, density=0.2, rng=np.random.default_rng(0))
    for m in (*METHODS, "grid-optimal"):
        make_planner(m, seed=0, **({} if m == "grid-optimal" else {"max_evaluations": 60})).plan(g)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=int, default=3000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--methods", nargs="+", default=list(METHODS))
    ap.add_argument("--large", action="store_true", help="also time 256x256 maps")
    ap.add_argument("--large-methods", nargs="+", default=["csa", "csa-memetic"])
    ap.add_argument("--large-only", action="store_true", help="only the 256x256 timing")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    warm_up()
    if not args.large_only:
        equal_budgets(args)
    if args.large or args.large_only:
        large_timing(args.large_methods)
    print(f"\ntotal bench time {time.perf_counter() - t_start:.1f} s")


def equal_budgets(args: argparse.Namespace) -> None:
    """The main table: every planner at max_evaluations = args.budget."""
    maps = faithful_maps()
    res: dict[str, dict[str, list]] = {m: {"gap": [], "fail": [], "ev": [], "t": [],
                                           "map_gaps": {}} for m in args.methods}
    for name, grid in maps.items():
        opt = make_planner("grid-optimal").plan(grid).length
        for m in args.methods:
            for seed in args.seeds:
                p = make_planner(m, seed=seed, max_evaluations=args.budget,
                                 **({"max_iter": 10**6} if m.startswith("csa")
                                    else {"iterations": 10**6}))
                t0 = time.perf_counter()
                try:
                    r = p.plan(grid)
                except NoPathError:
                    res[m]["fail"].append(1)
                    res[m]["t"].append(time.perf_counter() - t0)
                    continue
                gap = r.length / opt - 1.0
                res[m]["fail"].append(0)
                res[m]["gap"].append(gap)
                res[m]["map_gaps"].setdefault(name, []).append(gap)
                res[m]["ev"].append(r.info["evaluations"])
                res[m]["t"].append(r.plan_time_s)
    print(f"equal budgets: max_evaluations = {args.budget} per plan; {len(maps)} maps "
          f"(planner_quality's 22 + 20 seeded 30x30 rooms/blocks) x {len(args.seeds)} seeds; "
          f"gaps in %")
    hdr = (f"{'method':<12} {'gap med':>8} {'gap mean':>8} {'map-med med':>11} "
           f"{'fail rate':>9} {'evals med':>9} {'t med s':>8} {'t max s':>8}")
    print(hdr)
    print("-" * len(hdr))
    for m in args.methods:
        d = res[m]
        g = d["gap"]
        mm = [statistics.median(v) for v in d["map_gaps"].values()]
        fr = sum(d["fail"]) / len(d["fail"])
        print(f"{m:<12} {100 * statistics.median(g) if g else float('nan'):8.3f} "
              f"{100 * statistics.mean(g) if g else float('nan'):8.3f} "
              f"{100 * statistics.median(mm) if mm else float('nan'):11.3f} "
              f"{fr:9.3f} {statistics.median(d['ev']) if d['ev'] else 0:9.0f} "
              f"{statistics.median(d['t']):8.3f} {max(d['t']):8.3f}")


def large_timing(methods: list[str]) -> None:
    """Plan time of each planner at its defaults on two 256x256 generated maps."""
    print("\n256x256 generated maps, default settings of each planner, seed 0")
    large = {"blocks256": random_blocks(256, 256, rng=np.random.default_rng(0)),
             "rooms256": rooms(256, 256, rng=np.random.default_rng(0))}
    for m in methods:
        for name, grid in large.items():
            t0 = time.perf_counter()
            try:
                r = make_planner(m, seed=0).plan(grid)
                print(f"{m:<12} {name:<10} plan time {r.plan_time_s:7.2f} s  length "
                      f"{r.length:8.2f}  D {r.info['n_waypoints']:4d}  evaluations "
                      f"{r.info['evaluations']}", flush=True)
            except NoPathError:
                print(f"{m:<12} {name:<10} NoPathError after "
                      f"{time.perf_counter() - t0:.2f} s", flush=True)


if __name__ == "__main__":
    main()
