"""Whole-room mission: time to 100% coverage of the reachable faces, measured in physics.

conroy, sweep and csa-room are planned and then driven in DisinfectRoom-v0 (pymunk, the
env's dose model, coverage target 1.0) by ``experiments.room.execute_room``, closed-loop
top-up included (faces still short after the tour get extra dwell stops; its seconds count);
the measured time is the simulated time at which every reachable face reached the target
dose. ``lb`` is the lower-bound planner: the true bound (dwell-only LP over squares of free
space with the irradiance bounded from above, travel ignored; no collision-free trajectory
is faster). ``centre`` is the same LP over the cell centres only, the first version's bound,
which is not a bound for a lamp that passes closer to the faces than a cell centre; it is
printed for comparison.

Sweep drives its boustrophedon route (every reachable cell centre) at one constant speed and
then dwells for the faces the pass leaves short; its route is long, so it is the slowest to
simulate. To keep the bench within minutes sweep is simulated for at most ``--sim-cap``
simulated seconds (default 1500; a plan that predicts more is not simulated at all) and is
reported as ``>cap`` with its own prediction ``p`` (predictions ignore turning in place and
were below the measured time on every map simulated). The targets do not involve sweep.

Maps: paper20, rooms30 and ``--maps`` seeded ``rooms`` maps of ``--size`` x ``--size``
cells (default 10 maps of 16 x 16, seeds 3000.., ``--seed`` for others, ``--kind blocks`` or
``maze`` for the other generators, ``--no-builtin`` for the generated maps alone; the
planners' defaults were tuned on other seeds);
ward200 (200 x 200 cells) only with ``--ward`` (its bound's region LP and its simulation
take far longer than the rest of the bench). Targets:
csa-room <= 0.8x conroy's time on the median map and within 1.5x of lower-bound
(``bench/room_bound.py`` measures how much time that leaves a tour).

Usage: python bench/room.py [--workers N] [--maps K] [--size N] [--seed S] [--kind K]
                           [--no-builtin] [--sim-cap S] [--ward]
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


def _maps(k: int, size: int, ward: bool, seed0: int = 3000, kind: str = "rooms",
          builtin: bool = True):
    from disinfect_env.maps import builtin_maps, maze, random_blocks, rooms

    gen = {"rooms": rooms, "blocks": random_blocks, "maze": maze}[kind]
    out = {}
    if builtin:
        out = {n: g for n, g in builtin_maps().items() if ward or n != "ward200"}
    for i in range(k):
        out[f"{kind}{size}-{seed0 + i}"] = gen(size, size, rng=np.random.default_rng(seed0 + i))
    return out


def _run_map(item):
    name, grid, cap = item
    from experiments.room import run_room_job

    res = {}
    t_map = time.perf_counter()
    for m in METHODS:
        t0 = time.perf_counter()
        env = {"time_limit_s": cap} if m == "sweep" else {}
        job = SimpleNamespace(method=m, map_spec=grid, seed=0, params={}, env=env)
        row = run_room_job(job, max_predicted_s=cap if m == "sweep" else None)
        res[m] = {
            "time": row["time_to_full_coverage_s"], "pred": row["predicted_time_s"],
            "cov": row["room_coverage"], "coll": row["collisions"],
            "plan_s": row["plan_time_s"], "wall_s": time.perf_counter() - t0,
            "topup_s": row.get("top_up_time_s", 0.0) or 0.0,
            "skipped": m == "sweep" and not row["success"],
            "centre": row.get("centre_lp_s"),
        }
    res["wall_s"] = time.perf_counter() - t_map
    return name, res


def _cell(r: dict, cap: float) -> str:
    if r["skipped"]:
        return f">{cap:.0f} (p {r['pred']:.0f})"
    if not math.isfinite(r["time"]):
        return f"nan ({r['cov']:.3f})"
    return f"{r['time']:.1f} ({r['cov']:.3f}, +{r['topup_s']:.0f})"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--maps", type=int, default=10)
    ap.add_argument("--size", type=int, default=16)
    ap.add_argument("--seed", type=int, default=3000, help="seed of the first generated map")
    ap.add_argument("--kind", choices=("rooms", "blocks", "maze"), default="rooms",
                    help="generator of the seeded maps (default rooms; a maze wants an odd "
                         "--size, an even one gets a double outer wall)")
    ap.add_argument("--no-builtin", action="store_true",
                    help="only the generated maps (paper20 and rooms30 left out)")
    ap.add_argument("--sim-cap", type=float, default=1500.0)
    ap.add_argument("--ward", action="store_true")
    args = ap.parse_args()
    if args.maps < 0 or args.size < 8:
        ap.error("--maps must be >= 0 and --size >= 8")
    maps = _maps(args.maps, args.size, args.ward, args.seed, args.kind, not args.no_builtin)
    if not maps:
        ap.error("no maps: --no-builtin needs --maps >= 1")
    t_all = time.perf_counter()
    print("time to 100% coverage of the reachable faces, simulated s; per method: time "
          "(room coverage reached, +s of closed-loop top-up); lb = true lower bound, centre = "
          "the cell-centre dwell LP")
    head = (f"{'map':14s} {'lb':>6s} {'centre':>7s} {'conroy':>20s} {'sweep':>20s} "
            f"{'csa-room':>20s} {'csa/conroy':>10s} {'csa/lb':>7s} {'csa/centre':>10s}")
    print(head)
    rows: dict = {}
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as ex:
        futures = [ex.submit(_run_map, (n, g, args.sim_cap)) for n, g in maps.items()]
        for fut in as_completed(futures):
            name, res = fut.result()
            rows[name] = res
            lb, cen = res["lower-bound"]["time"], res["lower-bound"]["centre"]
            c, cs = res["conroy"]["time"], res["csa-room"]["time"]
            print(f"{name:14s} {lb:6.1f} {cen:7.1f} {_cell(res['conroy'], args.sim_cap):>20s} "
                  f"{_cell(res['sweep'], args.sim_cap):>20s} "
                  f"{_cell(res['csa-room'], args.sim_cap):>20s} {cs / c:10.2f} {cs / lb:7.2f} "
                  f"{cs / cen:10.2f}   [{res['wall_s']:.0f} s wall]", flush=True)
    _summary(rows, args.sim_cap)
    print(f"bench wall time {time.perf_counter() - t_all:.0f} s")
    return 0


def _summary(rows: dict, cap: float) -> None:
    names = sorted(rows)
    col = {m: np.array([rows[k][m]["time"] for k in names]) for m in METHODS}
    cen = np.array([rows[k]["lower-bound"]["centre"] for k in names])
    r_c = col["csa-room"] / col["conroy"]
    r_lb = col["csa-room"] / col["lower-bound"]
    r_cen = col["csa-room"] / cen

    def med(a):
        a = a[np.isfinite(a)]
        return float(np.median(a)) if len(a) else math.nan

    sw = col["sweep"]
    n_skip = sum(rows[k]["sweep"]["skipped"] for k in names)
    sw_txt = (f"{med(sw):.1f} over {int(np.isfinite(sw).sum())} simulated"
              + (f", {n_skip} >{cap:.0f}" if n_skip else ""))
    print(f"{'median':14s} {med(col['lower-bound']):6.1f} {med(cen):7.1f} "
          f"{med(col['conroy']):>20.1f} {sw_txt:>20s} {med(col['csa-room']):>20.1f} "
          f"{med(r_c):10.2f} {med(r_lb):7.2f} {med(r_cen):10.2f}")
    for m in ("conroy", "sweep", "csa-room"):
        ok = np.isfinite(col[m])
        print(f"  {m:9s} reached 100% of the reachable faces on {int(ok.sum())}/{len(names)} "
              f"maps; collisions {sum(rows[k][m]['coll'] for k in names)}; median plan time "
              f"{med(np.array([rows[k][m]['plan_s'] for k in names])):.1f} s")
    # the median map: the map whose csa/conroy ratio is the median (lower middle if even)
    order = np.argsort(np.where(np.isfinite(r_c), r_c, np.inf), kind="stable")
    mid = names[int(order[(int(np.isfinite(r_c).sum()) - 1) // 2])]
    print(f"  csa-room / conroy: median {med(r_c):.2f} (median map {mid}), range "
          f"{np.nanmin(r_c):.2f}..{np.nanmax(r_c):.2f}; target <= 0.8: "
          f"{'holds' if med(r_c) <= 0.8 else 'MISSED'}")
    print(f"  csa-room / lower-bound: median {med(r_lb):.2f}, range "
          f"{np.nanmin(r_lb):.2f}..{np.nanmax(r_lb):.2f}; target <= 1.5: "
          f"{'holds' if med(r_lb) <= 1.5 else 'MISSED'}")
    print(f"  (against the cell-centre LP, not a true bound: median {med(r_cen):.2f}, range "
          f"{np.nanmin(r_cen):.2f}..{np.nanmax(r_cen):.2f})", flush=True)


if __name__ == "__main__":
    sys.exit(main())
