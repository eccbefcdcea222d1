"""The controls of issue 23 side by side, on generated maps only.

Two tables from one run, on ``--maps`` generated maps (``random_blocks``, ``rooms``,
``maze`` and ``ward`` (0.2 m cells) maps of 24-48 cells a side, in that rotation, map seeds
from ``--seed``, default 9100: no tuning run and no other bench uses them; the built-in
paper20, rooms30 and ward200 are never used here), every plan at the env's clearance (robot
radius + safety margin):

1. Planners. ``csa`` (Algorithm 1 without the Dijkstra-seeded nest), ``csa-seeded`` (with
   it), ``random-search`` (csa's encoding, fitness and budget, no Levy flight, no discovery)
   and ``csa-memetic``, ``--seeds`` seeds each (default 3), at their registered defaults:
   the path length relative to ``theta*`` and to 8-connected ``dijkstra`` (length / reference
   - 1, in %), median and range over maps x seeds, with the fitness evaluations spent
   (median) and the plan time (median). Failures (NoPathError) are counted, not scored.
2. Executors. The ``theta*`` plan of every map driven in the env under ``adaptive``,
   ``constant-time``, ``dose-optimal`` and ``spline`` by ``experiments.evaluate.run_job``
   (exactly as the runner scores a job: dose sufficiency from the env's dose model at the
   end of the episode, in physics): travel times, dose sufficiency, and the ratios
   adaptive / constant-time (where the time is spent, at equal time) and dose-optimal /
   constant-time.

Usage: python bench/controls.py [--maps N] [--seed S] [--seeds K]
"""

from __future__ import annotations

import argparse
import sys
import time
from types import SimpleNamespace

import numpy as np

PLANNERS = ("csa", "csa-seeded", "random-search", "csa-memetic")
REFERENCES = ("theta*", "dijkstra")
EXECUTORS = ("adaptive", "constant-time", "dose-optimal", "spline")
FAMILIES = ("blocks", "rooms", "maze", "ward")


def _usable(grid, clearance: float) -> bool:
    from agents import NoPathError, make_planner

    try:
        make_planner("theta*", clearance=clearance).plan(grid)
    except (NoPathError, ValueError):
        return False
    return True


def make_maps(n: int, seed: int) -> dict:
    """``n`` generated maps, families in rotation, sides drawn from 24-48 cells (mazes
    24-31: their corridors make paths of hundreds of cells, driven at the adaptive crawl).
    A map whose own query has no path at the robot's clearance gets a query drawn by
    ``random_query`` from the same generator (up to 100 draws; the map is skipped if none
    works)."""
    from disinfect_env.maps import maze, random_blocks, random_query, rooms, ward
    from experiments.evaluate import make_env

    out = {}
    for i in range(n):
        fam = FAMILIES[i % len(FAMILIES)]
        rng = np.random.default_rng(seed + i)
        side = int(rng.integers(24, 49))
        if fam == "blocks":
            g = random_blocks(side, side, density=0.25, rng=rng)
        elif fam == "rooms":
            g = rooms(side, side, rng=rng)
        elif fam == "maze":
            side = 24 + side % 8
            side |= 1  # odd: the maze generator's walls sit on even rows and columns
            g = maze(side, side, rng=rng)
        else:
            # 0.2 m cells (an 8-9.6 m ward): its 1 m doors then hold a cell-centre path at
            # the robot's clearance (0.4 m); at 0.25 m or coarser they do not
            side = max(side, 40)
            g = ward(side, side, rng=rng, cell_size=0.2)
        env = make_env(g)
        clearance = float(env.unwrapped.clearance)
        env.close()
        for _ in range(100):
            if _usable(g, clearance):
                out[f"{fam}{side}-{seed + i}"] = g
                break
            s, t = random_query(g, rng)
            g = g.replace(start=s, goal=t)
    return out


def _pct(x: np.ndarray) -> str:
    if len(x) == 0:
        return "-"
    return f"{100 * np.median(x):+.2f} [{100 * x.min():+.2f}, {100 * x.max():+.2f}]"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--maps", type=int, default=8)
    ap.add_argument("--seed", type=int, default=9100)
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    if args.maps < 1 or args.seeds < 1:
        ap.error("--maps and --seeds must be >= 1")

    from agents import NoPathError, make_planner
    from experiments.evaluate import make_env, run_job

    maps = make_maps(args.maps, args.seed)
    t0 = time.perf_counter()
    ref: dict[str, dict[str, float]] = {}
    rows: dict[str, list[tuple[str, int, float, int, float]]] = {m: [] for m in PLANNERS}
    fails = {m: 0 for m in PLANNERS}
    for name, grid in maps.items():
        env = make_env(grid)
        clearance = float(env.unwrapped.clearance)
        env.close()
        ref[name] = {r: make_planner(r, clearance=clearance).plan(grid).length
                     for r in REFERENCES}
        for m in PLANNERS:
            for seed in range(args.seeds):
                try:
                    res = make_planner(m, seed=seed, clearance=clearance).plan(grid)
                except NoPathError:
                    fails[m] += 1
                    continue
                rows[m].append((name, seed, res.length, int(res.info["evaluations"]),
                                res.plan_time_s))
        print(f"  planned {name} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)

    print(f"{len(maps)} generated maps: {', '.join(maps)}; {args.seeds} seeds per planner; "
          "at the env's clearance")
    print()
    print("| planner | runs | failed | vs theta* % median [range] | vs dijkstra % median "
          "[range] | evaluations (median) | plan time s (median) |")
    print("|---|---|---|---|---|---|---|")
    for m in PLANNERS:
        r = rows[m]
        gt = np.array([x[2] / ref[x[0]]["theta*"] - 1 for x in r])
        gd = np.array([x[2] / ref[x[0]]["dijkstra"] - 1 for x in r])
        ev = np.median([x[3] for x in r]) if r else float("nan")
        pt = np.median([x[4] for x in r]) if r else float("nan")
        print(f"| {m} | {len(r)} | {fails[m]} | {_pct(gt)} | {_pct(gd)} | {ev:.0f} | "
              f"{pt:.2f} |")
    # per map: the seed-median gap to theta*, to see where the methods differ
    print()
    print("| map | theta* | dijkstra | " + " | ".join(f"{m} (median %)" for m in PLANNERS)
          + " |")
    print("|---|---|---|" + "---|" * len(PLANNERS))
    for name in maps:
        cells = []
        for m in PLANNERS:
            g = [x[2] / ref[name]["theta*"] - 1 for x in rows[m] if x[0] == name]
            cells.append(f"{100 * np.median(g):+.2f}" if g else "-")
        print(f"| {name} | {ref[name]['theta*']:.3f} | {ref[name]['dijkstra']:.3f} | "
              + " | ".join(cells) + " |")

    # ---- executors on the theta* plan, scored by the runner's own job function
    print()
    print("| map | t adaptive s | t constant-time s | t ratio | DS spline | DS adaptive | "
          "DS constant-time | DS dose-optimal | adaptive / constant | dose-opt / constant |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    ratios_a, ratios_d = [], []
    for name, grid in maps.items():
        out = {}
        for ex in EXECUTORS:
            job = SimpleNamespace(kind="planner", method="theta*", seed=0, params={}, env={},
                                  executor=ex, tracker={}, map_spec=grid, cold_start=False,
                                  plan_key=f"controls:{name}:theta*:0")
            out[ex] = run_job(job)
        ok = all(out[e]["success"] for e in EXECUTORS)
        ds = {e: out[e]["dose_sufficiency"] for e in EXECUTORS}
        ta, tc = out["adaptive"]["travel_time_s"], out["constant-time"]["travel_time_s"]
        ra = ds["adaptive"] / ds["constant-time"]
        rd = ds["dose-optimal"] / ds["constant-time"]
        ratios_a.append(ra)
        ratios_d.append(rd)
        print(f"| {name}{'' if ok else ' (a run failed)'} | {ta:.1f} | {tc:.1f} | "
              f"{tc / ta:.4f} | {ds['spline']:.4f} | {ds['adaptive']:.4f} | "
              f"{ds['constant-time']:.4f} | {ds['dose-optimal']:.4f} | {ra:.3f} | {rd:.3f} |")
        print(f"  executed {name} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    ra, rd = np.array(ratios_a), np.array(ratios_d)
    print()
    print(f"adaptive / constant-time dose sufficiency: median {np.median(ra):.3f}, range "
          f"{ra.min():.3f}-{ra.max():.3f}, adaptive higher on {int((ra > 1).sum())} of "
          f"{len(ra)} maps")
    print(f"dose-optimal / constant-time: median {np.median(rd):.3f}, range "
          f"{rd.min():.3f}-{rd.max():.3f}")
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
