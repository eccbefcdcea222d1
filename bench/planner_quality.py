"""Planning quality of the cuckoo search (``csa-memetic``, or ``--method csa``) against the
exact optimum.

Maps: the built-ins (paper20, rooms30) and 20 seeded random 20x20 block maps
(``random_blocks(20, 20, density=0.25, rng=np.random.default_rng(k))``, k = 0..19).
For each map: the exact optimum (``grid-optimal``, visibility graph over free centres), then
``csa`` with 5 seeds: optimality gap (length / optimum - 1; median, max over seeds) and plan
time (median, max). The first csa plan on each map starts from an empty line-of-sight cache,
so its time includes the visibility-matrix build (numba is compiled once beforehand on a tiny
map and excluded). Also printed: the grid baselines' gaps (dijkstra, astar, theta*), and one
ablation per open choice of agents/planners/csa/ (each changes one parameter from the default) with
its worst-map median gap on these maps and on 12 harder 30x30 maps (rooms with furniture,
blocks at density 0.3), and its time, side by side with the default.

Run: ``.venv/bin/python bench/planner_quality.py`` (``--quick``: 6 + 4 maps, 3 seeds, 5
ablations; ``--no-ablations``: the main table only).

Extending (coverage / travel time): :func:`plan_rows` yields one dict per (map, method
variant, seed) with the map, the GridMap and the PlanResult; pass ``extra=callback`` (called
as ``callback(grid, result) -> dict``) to add columns, e.g. from the env tracker, and
:func:`summarise` to aggregate any numeric column. ``--extra module:function`` does the same
from the command line.
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import time
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from agents import make_planner
from agents.planners.visibility import clear_visibility_cache
from disinfect_env.maps import GridMap, builtin_maps, random_blocks, rooms

SEEDS = (0, 1, 2, 3, 4)

# one ablation per open choice (name, csa keyword overrides)
ABLATIONS: list[tuple[str, dict[str, Any]]] = [
    ("default", {}),
    ("no memetic step", {"memetic": False}),
    ("paper CSA (= csa's settings aside)", {"memetic": False, "seed_nest": False}),
    ("memetic scope best", {"memetic_scope": "best"}),
    ("memetic scope best, alpha0 = 1", {"memetic_scope": "best", "alpha0": 1.0}),
    ("memetic radius 1", {"memetic_radius": 1}),
    ("memetic radius 2", {"memetic_radius": 2}),
    ("memetic with insert moves", {"memetic_insert": True}),
    ("init random (no Dijkstra nest)", {"seed_nest": False}),
    ("feedback none (Baldwinian)", {"feedback": "none"}),
    ("abandon greedy (Yang & Deb code)", {"abandon": "greedy"}),
    ("no discovery (pa = 0)", {"pa": 0.0}),
    ("no Levy flight (alpha0 = 0)", {"alpha0": 0.0}),
    ("alpha0 = 1", {"alpha0": 1.0}),
    ("D = 16", {"n_waypoints": 16}),
    ("D = 24", {"n_waypoints": 24}),
    ("D = 32", {"n_waypoints": 32}),
    ("N = 10", {"n_nests": 10}),
    ("T_max = 10", {"max_iter": 10}),
    ("T_max = 200", {"max_iter": 200}),
]
QUICK_ABLATIONS = ("default", "no memetic step", "memetic scope best",
                   "init random (no Dijkstra nest)", "D = 24")


def bench_maps(n_random: int = 20) -> dict[str, GridMap]:
    """The built-ins and ``n_random`` seeded 20x20 block maps (density 0.25)."""
    maps = {k: builtin_maps()[k] for k in ("paper20", "rooms30")}
    for k in range(n_random):
        maps[f"blocks20-{k}"] = random_blocks(20, 20, density=0.25, rng=np.random.default_rng(k))
    return maps


def hard_maps(n: int = 6) -> dict[str, GridMap]:
    """Harder maps for the ablations (the main set is solved exactly by most variants):
    30x30 rooms with furniture and 30x30 block maps at density 0.3, seeds 0..n-1."""
    maps = {}
    for k in range(n):
        maps[f"rooms30-{k}"] = rooms(30, 30, rng=np.random.default_rng(k))
        maps[f"blocks30-{k}"] = random_blocks(30, 30, density=0.3, rng=np.random.default_rng(k))
    return maps


def warm_up() -> None:
    """Compile / load the numba kernels on a tiny map so no timing includes the JIT."""
    g = random_blocks(6, 6, density=0.2, rng=np.random.default_rng(0))
    for m in ("grid-optimal", "dijkstra", "astar", "theta*", "csa", "csa-memetic"):
        make_planner(m, seed=0, **({"max_iter": 2} if m.startswith("csa") else {})).plan(g)
    clear_visibility_cache()


def plan_rows(
    maps: dict[str, GridMap],
    variants: Iterable[tuple[str, str, dict[str, Any]]],
    seeds: Iterable[int] = SEEDS,
    extra: Callable[[GridMap, Any], dict[str, Any]] | None = None,
    cold_first: str | None = None,
) -> list[dict[str, Any]]:
    """One row per (map, variant, seed): variant = (label, method, params).

    Row keys: map, variant, method, seed, length, optimal, gap, turns, plan_time_s, result,
    grid, plus whatever ``extra(grid, result)`` returns. The variant labelled ``cold_first``
    plans first on each map with an empty visibility cache (its seed-0 time includes the
    line-of-sight build).
    """
    seeds = list(seeds)
    variants = list(variants)
    rows: list[dict[str, Any]] = []
    for mname, grid in maps.items():
        clear_visibility_cache()
        ordered = sorted(variants, key=lambda v: v[0] != cold_first)
        results = {}
        for label, method, params in ordered:
            deterministic = method in ("grid-optimal", "dijkstra", "astar", "theta*")
            for seed in [0] if deterministic else seeds:
                res = make_planner(method, seed=seed, **params).plan(grid)
                results[(label, seed)] = (method, res)
        opt = make_planner("grid-optimal").plan(grid).length
        for (label, seed), (method, res) in results.items():
            row = {
                "map": mname, "variant": label, "method": method, "seed": seed,
                "length": res.length, "grid-optimal": opt, "gap": res.length / opt - 1.0,
                "turns": res.turns, "plan_time_s": res.plan_time_s, "result": res, "grid": grid,
            }
            if extra is not None:
                row.update(extra(grid, res))
            rows.append(row)
    return rows


def summarise(rows: list[dict[str, Any]], variant: str, column: str) -> dict[str, list[float]]:
    """map -> the column's values over seeds, for one variant."""
    out: dict[str, list[float]] = {}
    for r in rows:
        if r["variant"] == variant:
            out.setdefault(r["map"], []).append(float(r[column]))
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer maps, seeds and ablations")
    ap.add_argument("--method", default="csa-memetic", choices=["csa", "csa-memetic"],
                    help="the cuckoo search of the main table and the ablations")
    ap.add_argument("--no-ablations", action="store_true")
    ap.add_argument("--extra", default=None, help="module:function adding columns per plan")
    ap.add_argument("--no-execution", action="store_true",
                    help="skip the executed-path coverage / travel time table")
    args = ap.parse_args(argv)

    n_random = 4 if args.quick else 20
    seeds = SEEDS[:3] if args.quick else SEEDS
    maps = bench_maps(n_random)
    extra = None
    if args.extra:
        mod, fn = args.extra.split(":")
        extra = getattr(importlib.import_module(mod), fn)
    t0 = time.perf_counter()
    warm_up()

    cs = args.method
    variants = [("csa", cs, {})] + [(m, m, {}) for m in ("dijkstra", "astar", "theta*")]
    rows = plan_rows(maps, variants, seeds, extra=extra, cold_first="csa")
    gaps = summarise(rows, "csa", "gap")
    times = summarise(rows, "csa", "plan_time_s")
    base = {m: summarise(rows, m, "gap") for m in ("dijkstra", "theta*")}

    print(f"{cs} vs optimal, {len(seeds)} seeds per map (gap = length / optimum - 1, in %)")
    hdr = (f"{'map':<12} {'optimum':>8} {'gap med':>8} {'gap max':>8} {'t med s':>8} "
           f"{'t max s':>8} {'dijkstra':>9} {'theta*':>8}")
    print(hdr)
    print("-" * len(hdr))
    for m in maps:
        opt = next(r["grid-optimal"] for r in rows if r["map"] == m)
        g, t = gaps[m], times[m]
        print(f"{m:<12} {opt:8.3f} {100 * statistics.median(g):8.3f} {100 * max(g):8.3f} "
              f"{statistics.median(t):8.3f} {max(t):8.3f} {100 * base['dijkstra'][m][0]:9.3f} "
              f"{100 * base['theta*'][m][0]:8.3f}")
    med = {m: statistics.median(v) for m, v in gaps.items()}
    worst = max(med, key=med.get)
    t20 = [t for m, v in times.items() if maps[m].shape == (20, 20) for t in v]
    t30 = [t for m, v in times.items() if maps[m].shape == (30, 30) for t in v]
    print(f"\nworst-map median gap: {100 * med[worst]:.3f}% ({worst}); "
          f"mean of median gaps {100 * statistics.mean(med.values()):.3f}%")
    print(f"plan time 20x20: median {statistics.median(t20):.3f} s, max {max(t20):.3f} s; "
          f"30x30: median {statistics.median(t30):.3f} s, max {max(t30):.3f} s "
          f"(cold first plan included)")

    if not args.no_ablations:
        abl = [a for a in ABLATIONS if not args.quick or a[0] in QUICK_ABLATIONS]
        hard = hard_maps(2 if args.quick else 6)
        aseeds = seeds[:3]
        labelled = [(lab, cs, kw) for lab, kw in abl]
        rows_main = plan_rows(maps, labelled, aseeds)
        rows_hard = plan_rows(hard, labelled, aseeds)
        print(f"\nablations: one open choice changed from the default, {len(aseeds)} seeds; "
              f"main = the {len(maps)} maps above, hard = {len(hard)} 30x30 rooms/blocks maps")
        print("gaps in % (worst-map median; mean of map medians), times in s")
        hdr = (f"{'variant':<34} {'main worst':>10} {'hard worst':>10} {'hard mean':>9} "
               f"{'t med':>6} {'t max':>6} {'evals med':>9}")
        print(hdr)
        print("-" * len(hdr))
        for lab, _ in abl:
            meds = {}
            for name, rows_ in (("main", rows_main), ("hard", rows_hard)):
                meds[name] = [statistics.median(v) for v in summarise(rows_, lab, "gap").values()]
            t = [r["plan_time_s"] for r in rows_main + rows_hard if r["variant"] == lab]
            ev = [r["result"].info["n_evals"] for r in rows_main + rows_hard
                  if r["variant"] == lab]
            print(f"{lab:<34} {100 * max(meds['main']):10.3f} {100 * max(meds['hard']):10.3f} "
                  f"{100 * statistics.mean(meds['hard']):9.3f} {statistics.median(t):6.3f} "
                  f"{max(t):6.3f} {statistics.median(ev):9.0f}")
    if not args.no_execution:
        execution_table(maps, seeds[:3] if not args.quick else seeds[:1])
    print(f"\ntotal bench time {time.perf_counter() - t0:.1f} s")


def execution_table(maps: dict[str, GridMap], seeds: Iterable[int]) -> None:
    """Coverage and travel time of the executed CSA path: adaptive speed against the same
    smoothed path at constant v_max (and the raw polyline at constant v_max), in the env."""
    from experiments.evaluate import execute_path, make_env

    modes = [("raw, constant v_max", False, False), ("spline, constant v_max", True, False),
             ("spline, adaptive speed", True, True)]
    print("\nexecuted CSA path in DisinfectNav-v0 (clearance = robot radius + margin): "
          "coverage = share of obstacle faces at 10 mJ/cm^2")
    hdr = (f"{'map':<12} {'mode':<24} {'success':>7} {'coll':>4} {'coverage':>8} "
           f"{'mean dose':>9} {'time s':>7}")
    print(hdr)
    print("-" * len(hdr))
    gains, costs = [], []
    for name, grid in maps.items():
        env = make_env(grid)
        clearance = env.unwrapped.clearance
        acc = {m[0]: [] for m in modes}
        for seed in seeds:
            res = make_planner("csa", seed=seed, clearance=clearance).plan(grid)
            for label, smooth, adaptive in modes:
                ep, _ = execute_path(env, res.waypoints, seed=seed, smooth=smooth,
                                     adaptive_speed=adaptive)
                i = ep.info
                acc[label].append((i["success"], i["collisions"], i["coverage"],
                                   i["mean_dose"], i["time_s"]))
        for label, _, _ in modes:
            a = np.array(acc[label], dtype=float)
            print(f"{name:<12} {label:<24} {a[:, 0].mean():7.2f} {a[:, 1].sum():4.0f} "
                  f"{a[:, 2].mean():8.4f} {a[:, 3].mean():9.2f} {a[:, 4].mean():7.1f}")
        c = np.array(acc["spline, constant v_max"], dtype=float)
        d = np.array(acc["spline, adaptive speed"], dtype=float)
        gains.append(d[:, 2].mean() - c[:, 2].mean())
        costs.append(d[:, 4].mean() / c[:, 4].mean())
        env.close()
    g = np.array(gains)
    print(f"\nadaptive vs constant speed on the same smoothed path, over {len(gains)} maps: "
          f"coverage +{100 * g.mean():.2f} points on average (min {100 * g.min():+.2f}, "
          f"max {100 * g.max():+.2f}; raised on {(g > 0).sum()} of {len(g)} maps), "
          f"travel time x{np.mean(costs):.2f} (min x{min(costs):.2f}, max x{max(costs):.2f})")


if __name__ == "__main__":
    main()
