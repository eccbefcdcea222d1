"""Whole-room mission: time to 100% coverage of the reachable faces, measured in physics,
and the bracket of the optimum [certified lower bound, best plan].

conroy, sweep and csa-room are planned and then driven in DisinfectRoom-v0 (pymunk, the
env's dose model, coverage target 1.0) by ``experiments.room.execute_room``, closed-loop
top-up included (faces still short after the tour get extra dwell stops; its seconds count);
the measured time is the simulated time at which every reachable face reached the target
dose. ``lb`` is the ``lower-bound`` planner, the certified bound (no collision-free
trajectory is faster): the largest of its parts, printed beside it: ``dwell`` (the
dwell-only LP, travel ignored; the planner ``dwell-bound``), ``radial`` (the dwell LP with
the time far from the start capped by the time needed to get there), ``B0`` (the
must-visit tour bound) and ``B1`` (dwell plus the must-visit travel priced by what the dwell
LP's dual leaves uncovered); ``lb s`` is the wall time of the bound (plus the shared set-up).
Ratios: csa-room and conroy over the bound, csa-room over conroy, per map and median; the
summary counts executed runs below the bound (there must be none).

Sweep drives its boustrophedon route (every reachable cell centre) at one constant speed and
then dwells for the faces the pass leaves short; its route is long, so it is the slowest to
simulate: it is simulated for at most ``--sim-cap`` simulated seconds (default 1500; a plan
that predicts more is not simulated at all) and is reported as ``>cap`` with its own
prediction ``p``. ``--methods`` leaves it out.

Maps: paper20, rooms30 and ``--maps`` seeded maps per generator (``--kind``, comma-separated:
rooms, blocks, maze) and size (``--size``, comma-separated; default 10 rooms maps of 16 x 16,
seeds 3000.., ``--seed`` for others, ``--no-builtin`` for the generated maps alone; the
planners' defaults were tuned on other seeds); ward200 only with ``--ward``. Targets (issue
26): csa-room <= 3.0x the bound on the median map and <= 3.5x on every map, <= 0.70x conroy
on every map.

Usage: python bench/room.py [--workers N] [--maps K] [--size N[,N..]] [--seed S]
                           [--kind K[,K..]] [--methods M,..] [--no-builtin] [--sim-cap S]
                           [--ward]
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


def _maps(k: int, sizes, ward: bool, seed0: int = 3000, kinds=("rooms",),
          builtin: bool = True):
    from disinfect_env.maps import builtin_maps, maze, random_blocks, rooms

    gens = {"rooms": rooms, "blocks": random_blocks, "maze": maze}
    out = {}
    if builtin:
        out = {n: g for n, g in builtin_maps().items() if ward or n != "ward200"}
    for kind in kinds:
        for size in sizes:
            for i in range(k):
                out[f"{kind}{size}-{seed0 + i}"] = gens[kind](
                    size, size, rng=np.random.default_rng(seed0 + i))
    return out


def _run_map(item):
    name, grid, cap, methods = item
    from experiments.room import run_room_job

    res = {}
    t_map = time.perf_counter()
    for m in methods:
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
            "centre": row.get("centre_lp_s"), "parts": row.get("bound_parts") or {},
            "bound_s": row.get("plan_time_s") if m == "lower-bound" else None,
        }
    res["wall_s"] = time.perf_counter() - t_map
    return name, res


def _cell(r: dict, cap: float) -> str:
    if r["skipped"]:
        return f">{cap:.0f} (p {r['pred']:.0f})"
    if not math.isfinite(r["time"]):
        return f"nan ({r['cov']:.3f})"
    return f"{r['time']:.1f} ({r['cov']:.3f}, +{r['topup_s']:.0f}, {r['coll']})"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--maps", type=int, default=10, help="maps per kind and size")
    ap.add_argument("--size", default="16", help="map size(s), comma-separated")
    ap.add_argument("--seed", type=int, default=3000, help="seed of the first generated map")
    ap.add_argument("--kind", default="rooms",
                    help="generator(s) of the seeded maps, comma-separated: rooms, blocks, "
                         "maze (a maze wants an odd --size, an even one gets a double outer "
                         "wall)")
    ap.add_argument("--methods", default=",".join(METHODS),
                    help="room planners (lower-bound, conroy and csa-room are needed for "
                         "the ratios)")
    ap.add_argument("--no-builtin", action="store_true",
                    help="only the generated maps (paper20 and rooms30 left out)")
    ap.add_argument("--sim-cap", type=float, default=1500.0)
    ap.add_argument("--ward", action="store_true")
    args = ap.parse_args()
    kinds = tuple(args.kind.split(","))
    sizes = tuple(int(x) for x in args.size.split(","))
    methods = tuple(args.methods.split(","))
    if args.maps < 0 or min(sizes) < 8:
        ap.error("--maps must be >= 0 and --size >= 8")
    if set(kinds) - {"rooms", "blocks", "maze"}:
        ap.error(f"--kind must be among rooms, blocks, maze, got {args.kind!r}")
    need = {"lower-bound", "conroy", "csa-room"}
    if not need <= set(methods):
        ap.error(f"--methods needs {', '.join(sorted(need))}")
    maps = _maps(args.maps, sizes, args.ward, args.seed, kinds, not args.no_builtin)
    if not maps:
        ap.error("no maps: --no-builtin needs --maps >= 1")
    t_all = time.perf_counter()
    print("time to 100% coverage of the reachable faces, simulated s; per method: time "
          "(room coverage reached, +s of closed-loop top-up, collisions); lb = the certified "
          "lower bound, the largest of its parts dwell / radial / B0 (must-visit tour) / B1 "
          "(dwell plus weighted travel)")
    others = [m for m in methods if m != "lower-bound"]
    head = (f"{'map':14s} {'lb':>6s} {'dwell':>6s} {'radial':>6s} {'B0':>6s} {'B1':>6s} "
            f"{'lb s':>5s} "
            + " ".join(f"{m:>22s}" for m in others)
            + f" {'csa/lb':>7s} {'conroy/lb':>9s} {'csa/conroy':>10s}")
    print(head)
    rows: dict = {}
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as ex:
        futures = [ex.submit(_run_map, (n, g, args.sim_cap, methods)) for n, g in maps.items()]
        for fut in as_completed(futures):
            name, res = fut.result()
            rows[name] = res
            b = res["lower-bound"]
            lb, pt = b["time"], b["parts"]
            c, cs = res["conroy"]["time"], res["csa-room"]["time"]
            print(f"{name:14s} {lb:6.1f} {pt.get('dwell', math.nan):6.1f} "
                  f"{pt.get('radial', math.nan):6.1f} {pt.get('must_visit', math.nan):6.1f} "
                  f"{pt.get('weighted_travel', math.nan):6.1f} {b['bound_s']:5.1f} "
                  + " ".join(f"{_cell(res[m], args.sim_cap):>22s}" for m in others)
                  + f" {cs / lb:7.2f} {c / lb:9.2f} {cs / c:10.2f}   [{res['wall_s']:.0f} s wall]",
                  flush=True)
    _summary(rows, args.sim_cap, others)
    print(f"bench wall time {time.perf_counter() - t_all:.0f} s")
    return 0


def _summary(rows: dict, cap: float, others) -> None:
    names = sorted(rows)
    col = {m: np.array([rows[k][m]["time"] for k in names]) for m in ("lower-bound", *others)}
    r_c = col["csa-room"] / col["conroy"]
    r_lb = col["csa-room"] / col["lower-bound"]
    parts = {p: np.array([rows[k]["lower-bound"]["parts"].get(p, math.nan) for k in names])
             for p in ("dwell", "radial", "must_visit", "weighted_travel")}

    def med(a):
        a = a[np.isfinite(a)]
        return float(np.median(a)) if len(a) else math.nan

    print(f"{'median':14s} {med(col['lower-bound']):6.1f} {med(parts['dwell']):6.1f} "
          f"{med(parts['radial']):6.1f} {med(parts['must_visit']):6.1f} "
          f"{med(parts['weighted_travel']):6.1f} {'':5s} "
          + " ".join(f"{med(col[m]):>22.1f}" for m in others)
          + f" {med(r_lb):7.2f} {med(col['conroy'] / col['lower-bound']):9.2f} "
            f"{med(r_c):10.2f}")
    for m in others:
        ok = np.isfinite(col[m])
        n_skip = sum(rows[k][m]["skipped"] for k in names)
        print(f"  {m:9s} reached 100% of the reachable faces on {int(ok.sum())}/{len(names)} "
              f"maps{f' ({n_skip} not simulated, predicted > {cap:.0f} s)' if n_skip else ''}; "
              f"collisions {sum(rows[k][m]['coll'] for k in names)}; median plan time "
              f"{med(np.array([rows[k][m]['plan_s'] for k in names])):.1f} s")
    below = [(k, m) for k in names for m in others
             if math.isfinite(rows[k][m]["time"])
             and rows[k][m]["time"] < rows[k]["lower-bound"]["time"]]
    print(f"  executed runs below the certified bound: {len(below)} {below if below else ''}")
    bt = np.array([rows[k]["lower-bound"]["bound_s"] for k in names])
    print(f"  the bound's computation: median {med(bt):.1f} s, max {np.nanmax(bt):.1f} s; "
          f"lb / dwell median {med(col['lower-bound'] / parts['dwell']):.3f}, range "
          f"{np.nanmin(col['lower-bound'] / parts['dwell']):.3f}.."
          f"{np.nanmax(col['lower-bound'] / parts['dwell']):.3f}")
    print(f"  csa-room / conroy: median {med(r_c):.2f}, range {np.nanmin(r_c):.2f}.."
          f"{np.nanmax(r_c):.2f}; target <= 0.70 on every map: "
          f"{'holds' if np.nanmax(r_c) <= 0.70 else 'MISSED'}")
    print(f"  csa-room / lower-bound: median {med(r_lb):.2f}, range {np.nanmin(r_lb):.2f}.."
          f"{np.nanmax(r_lb):.2f}; target <= 3.0 median and <= 3.5 every map: "
          f"{'holds' if med(r_lb) <= 3.0 and np.nanmax(r_lb) <= 3.5 else 'MISSED'}",
          flush=True)


if __name__ == "__main__":
    sys.exit(main())
