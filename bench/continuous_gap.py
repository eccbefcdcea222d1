"""Gaps to the exact continuous optimum (``optimal``'s ``exact_length``) on generated maps.

For each generated map (random blocks, rooms, maze at 24, 32 and 48 cells, ward at 40 and
48 cells with 0.25 m cells; map seeds ``--seeds``), at the env's default clearance
((0.3 m radius + 0.1 m margin) / cell size): the length of ``grid-optimal``, ``theta*``,
``csa-memetic`` with ``refine=False`` (its centre path) and ``csa-memetic`` (refined, the
default), each divided by the exact length, minus 1. Prints one line per map and the
median and maximum per planner.

Run: ``PYTHONPATH=. .venv/bin/python bench/continuous_gap.py [--seeds 101 102 103]``.
The seeds 101-103 are the ones the refinement was tuned on; report on others.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from agents import NoPathError, make_planner
from disinfect_env.maps import GridMap
from disinfect_env.maps.generators import maze, random_blocks, rooms, ward

CLEARANCE_M = 0.4  # RobotConfig: radius 0.3 m + safety margin 0.1 m


def generated_maps(seeds) -> dict[str, GridMap]:
    out = {}
    for s in seeds:
        for n in (24, 32, 48):
            out[f"blocks{n}-{s}"] = random_blocks(n, n, 0.25, rng=np.random.default_rng(s))
            out[f"rooms{n}-{s}"] = rooms(n, n, rng=np.random.default_rng(s))
            out[f"maze{n + 1}-{s}"] = maze(n + 1, n + 1, rng=np.random.default_rng(s))
        for n in (40, 48):
            out[f"ward{n}-{s}"] = ward(n, n, rng=np.random.default_rng(s), cell_size=0.25)
    return out


PLANNERS = {
    "grid-optimal": ("grid-optimal", {}),
    "theta*": ("theta*", {}),
    "csa-memetic (centres)": ("csa-memetic", {"refine": False}),
    "csa-memetic": ("csa-memetic", {}),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[201, 202, 203])
    args = ap.parse_args()
    gaps: dict[str, list[float]] = {k: [] for k in PLANNERS}
    times: dict[str, list[float]] = {k: [] for k in ["optimal", *PLANNERS]}
    for name, g in generated_maps(args.seeds).items():
        c = CLEARANCE_M / g.cell_size
        try:
            t = time.perf_counter()
            exact = make_planner("optimal", clearance=c).plan(g).info["exact_length"]
            times["optimal"].append(time.perf_counter() - t)
        except (NoPathError, ValueError) as e:  # ValueError: start/goal within the clearance
            print(f"{name:14s} skipped at clearance {c:g}: {e}")
            continue
        line = f"{name:14s} exact {exact:8.3f}"
        for label, (m, kw) in PLANNERS.items():
            try:
                t = time.perf_counter()
                r = make_planner(m, seed=0, clearance=c, **kw).plan(g)
                times[label].append(time.perf_counter() - t)
                gap = r.length / exact - 1
            except NoPathError:
                gap = float("nan")
            gaps[label].append(gap)
            line += f" | {label} {100 * gap:6.3f} %"
        print(line, flush=True)
    print(f"\n{len(gaps['theta*'])} maps, seeds {args.seeds}, gap = length / exact - 1")
    for label, v in gaps.items():
        f = [x for x in v if x == x]
        print(f"{label:22s} median {100 * statistics.median(f):6.3f} %  max {100 * max(f):6.3f} %"
              f"  min {100 * min(f):7.4f} %  failures {len(v) - len(f)}"
              f"  median time {statistics.median(times[label]):.3f} s")
    print(f"{'optimal':22s} median time {statistics.median(times['optimal']):.3f} s, "
          f"max {max(times['optimal']):.3f} s")


if __name__ == "__main__":
    main()
