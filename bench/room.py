"""Whole-room mission: time to 100% coverage of the reachable faces, measured in physics.

conroy, sweep and csa-room are planned and then driven in DisinfectRoom-v0 (pymunk, the
env's dose model, coverage target 1.0) by ``experiments.room.execute_room``; the measured time
is the simulated time at which every reachable face reached the target dose (NaN if the tour
ended first). lower-bound is the dwell-only LP over all candidate stops (not executable: its
time is the bound itself). Maps: paper20, rooms30 and 10 seeded ``rooms`` maps (seeds
3000..3009; the defaults were tuned on other seeds). Targets: csa-room <= 0.8x conroy's time
on the median map and within 1.5x of lower-bound.

Usage: python bench/room.py [--workers N] [--maps K]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from types import SimpleNamespace

import numpy as np

METHODS = ("lower-bound", "conroy", "sweep", "csa-room")


def _maps(k: int):
    from disinfect_env.maps import builtin_maps, rooms

    out = dict(builtin_maps())
    for i in range(k):
        out[f"rooms-{3000 + i}"] = rooms(rng=np.random.default_rng(3000 + i))
    return out


def _run_map(item):
    name, grid = item
    from experiments.room import run_room_job

    res = {}
    for m in METHODS:
        t0 = time.perf_counter()
        row = run_room_job(SimpleNamespace(method=m, map_spec=grid, seed=0, params={}, env={}))
        res[m] = {
            "time": row["time_to_full_coverage_s"], "pred": row["predicted_time_s"],
            "cov": row["room_coverage"], "coll": row["collisions"],
            "plan_s": row["plan_time_s"], "wall_s": time.perf_counter() - t0,
            "len": row["path_length"], "dwell": row["n_dwell"],
        }
    return name, res


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--maps", type=int, default=10)
    args = ap.parse_args()
    maps = _maps(args.maps)
    print("time to 100% coverage of the reachable faces (s, simulated); pred = planner's own "
          "prediction; cov = room coverage reached")
    print(f"{'map':12s} " + " ".join(f"{m:>22s}" for m in METHODS) + f" {'csa/conroy':>10s} "
          f"{'csa/lb':>7s}")
    rows: dict = {}
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as ex:
        futures = [ex.submit(_run_map, item) for item in maps.items()]
        for fut in as_completed(futures):
            name, res = fut.result()
            rows[name] = res
            cells = []
            for m in METHODS:
                r = res[m]
                cells.append(f"{r['time']:8.1f} (p {r['pred']:6.0f}, {r['cov']:.2f})"
                             if m != "lower-bound" else f"{r['time']:22.1f}")
            c, lb, cs = res["conroy"]["time"], res["lower-bound"]["time"], res["csa-room"]["time"]
            print(f"{name:12s} " + " ".join(f"{x:>22s}" for x in cells)
                  + f" {cs / c:10.2f} {cs / lb:7.2f}", flush=True)
            _summary(rows)
    return 0


def _summary(rows: dict) -> None:
    """Summary over the maps finished so far (printed after every map)."""
    print(f"  -- summary over {len(rows)} map(s) --")
    print("  plan time (s) per method, median: " + ", ".join(
        f"{m} {np.median([rows[k][m]['plan_s'] for k in rows]):.1f}" for m in METHODS))
    print("  collisions, total: " + ", ".join(
        f"{m} {sum(rows[k][m]['coll'] for k in rows)}" for m in METHODS))
    for m in METHODS:
        t = np.array([rows[k][m]["time"] for k in rows])
        ok = np.isfinite(t)
        print(f"  {m:12s} reached 100% on {int(ok.sum())}/{len(t)} maps; median time "
              f"{np.median(t[ok]) if ok.any() else math.nan:.1f} s")
    r_c = np.array([rows[k]["csa-room"]["time"] / rows[k]["conroy"]["time"] for k in rows])
    r_lb = np.array([rows[k]["csa-room"]["time"] / rows[k]["lower-bound"]["time"] for k in rows])
    r_s = np.array([rows[k]["sweep"]["time"] / rows[k]["conroy"]["time"] for k in rows])
    print(f"  csa-room / conroy: median {np.nanmedian(r_c):.2f} (target <= 0.8), "
          f"range {np.nanmin(r_c):.2f}..{np.nanmax(r_c):.2f}")
    print(f"  csa-room / lower-bound: median {np.nanmedian(r_lb):.2f} (target <= 1.5), "
          f"range {np.nanmin(r_lb):.2f}..{np.nanmax(r_lb):.2f}")
    print(f"  sweep / conroy: median {np.nanmedian(r_s):.2f}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
