"""How much room the whole-room target "within 1.5x of lower-bound" leaves for travel.

``lower-bound`` (:class:`agents.room.LowerBound`) is a dwell-only LP with travel ignored: the
robot may spend its time anywhere in free space, in any split, as if it could jump between
places for free. This script brackets the optimum of that dwell-only problem and sets a real
tour beside it, per map:

* ``lb4`` / ``lb8``: the true bound over squares of a quarter / an eighth of a cell (the
  irradiance bounded from above on each square; ``lb4`` is the shipped default). Both are
  lower bounds of the dwell-only optimum (and of every trajectory's time).
* ``lat10`` / ``lat05``: the same LP over lattice points 0.1 / 0.05 cell apart (every point
  of the start's region at least the robot's radius + 0.01 from every obstacle, exact point
  irradiance), plus the free cell centres (the candidate stops that define which faces are
  reachable, so every reachable face is seen); ``stops`` is the number of points that the
  0.05 LP solution dwells at. Each is a dwell plan a robot with free travel could carry out, so the
  dwell-only optimum lies in [lb8, lat05].
* ``room``: how many seconds more than the dwell-only optimum (a robot that jumps between
  places for free) the target allows a tour in all: between ``1.5 * lb4 - lat05`` and
  ``1.5 * lb4 - lb8`` (the optimum's bracket). (This is not a cap on driving: a tour doses
  while it drives, and its time is measured against the same optimum.)
* csa-room's plan (default parameters, seed 0): predicted time, tour length, its length at
  v_max, the share of its arc length that the dose-optimal speed profile drives within 1 %
  of v_max (there the robot's top speed, not the lamp, sets the time) and the seconds it
  spends over the v_max time of its tour (slowing and dwelling).

Maps: paper20 and ``--maps`` seeded 16 x 16 ``rooms`` maps (seeds ``--seed``..; 4000 by
default, not a seed used in tuning); rooms30 with ``--rooms30`` (its 0.05 lattice LP takes
several minutes). Nothing here is simulated: every figure is a plan or an LP.

Usage: python bench/room_bound.py [--maps K] [--seed S] [--rooms30]
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np


def lattice_points(grid, start, robot_radius: float, spacing: float) -> np.ndarray:
    """(K, 2) points ``spacing`` apart (offset half a spacing from the cell edges) in the
    start's region, each at least ``robot_radius + 0.01`` from every obstacle box."""
    from agents.room.bound import bound_regions
    from disinfect_env.geometry import points_distance

    cells = bound_regions(grid, start, robot_radius, 1)
    off = np.arange(spacing / 2.0, 1.0, spacing)
    ox, oy = np.meshgrid(off, off)
    pts = np.column_stack([(cells[:, 0][:, None] + ox.ravel()[None]).ravel(),
                           (cells[:, 1][:, None] + oy.ravel()[None]).ravel()])
    return pts[points_distance(pts, grid.boxes) >= robot_radius + 0.01]


def _one(name, grid) -> dict:
    from agents import make_room_planner
    from agents.execution.dose_speed import min_time_lp, point_irradiance_matrix
    from disinfect_env.disinfection import DoseModel, SprayConfig, UVConfig
    from disinfect_env.envs import candidate_stops

    t0 = time.perf_counter()
    lb4 = make_room_planner("lower-bound").plan(grid, grid.start)
    lb8 = make_room_planner("lower-bound", bound_split=8).plan(grid, grid.start)
    params = make_room_planner("csa-room").params
    radius = float(params["robot_radius"]) / grid.cell_size
    v = float(params["v_max"]) / grid.cell_size
    dm = DoseModel(grid, UVConfig(), SprayConfig())
    req = np.where(lb4.reachable, dm.uv.target_dose, 0.0)
    centres = candidate_stops(grid, grid.start, radius)
    lat = {}
    for h in (0.1, 0.05):
        pts = np.vstack([lattice_points(grid, grid.start, radius, h), centres])
        G = point_irradiance_matrix(dm, pts).tocsr()
        t, _ = min_time_lp(G, np.zeros(G.shape[1]), req)
        lat[h] = (float(t.sum()), int((t > 1e-6).sum()))
    cs = make_room_planner("csa-room", seed=0).plan(grid, grid.start)
    # share of the tour's arc length driven within 1 % of v_max by the dose-optimal profile
    seg = np.asarray(cs.segment_times_s)
    d = np.hypot(*np.diff(cs.tour, axis=0).T)
    at_vmax = float(d[d >= 0.99 * v * seg].sum() / max(d.sum(), 1e-12))
    return {"lb4": lb4.total_time_s, "lb8": lb8.total_time_s, "lat10": lat[0.1][0],
            "lat05": lat[0.05][0], "stops05": lat[0.05][1], "csa": cs.total_time_s,
            "len": cs.path_length, "len_t": cs.path_length / v, "vmax_share": at_vmax,
            "slow": cs.total_time_s - cs.path_length / v,
            "v": v, "wall": time.perf_counter() - t0}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--maps", type=int, default=4)
    ap.add_argument("--seed", type=int, default=4000)
    ap.add_argument("--rooms30", action="store_true")
    args = ap.parse_args()
    if args.maps < 0:
        ap.error("--maps must be >= 0")
    from disinfect_env.maps import builtin_maps, rooms

    b = builtin_maps()
    maps = {"paper20": b["paper20"]}
    if args.rooms30:
        maps["rooms30"] = b["rooms30"]
    for i in range(args.maps):
        maps[f"rooms16-{args.seed + i}"] = rooms(16, 16, rng=np.random.default_rng(args.seed + i))
    print("dwell-only optimum bracketed by [lb8, lat05]; room = 1.5 lb4 - [lat05, lb8] (s that "
          "the target allows a tour beyond that optimum); csa-room = its plan (no physics)")
    print(f"{'map':14s} {'lb4':>6s} {'lb8':>6s} {'lat10':>6s} {'lat05':>6s} {'stops':>5s} "
          f"{'1.5lb4':>7s} {'room':>11s} {'csa':>6s} {'tour':>6s} {'tour/v':>6s} "
          f"{'@vmax':>6s} {'slow':>5s} {'csa/lat05':>9s}")
    rows = {}
    for name, grid in maps.items():
        r = _one(name, grid)
        rows[name] = r
        lo, hi = 1.5 * r["lb4"] - r["lat05"], 1.5 * r["lb4"] - r["lb8"]
        print(f"{name:14s} {r['lb4']:6.1f} {r['lb8']:6.1f} {r['lat10']:6.1f} {r['lat05']:6.1f} "
              f"{r['stops05']:5d} {1.5 * r['lb4']:7.1f} {f'{lo:.1f}..{hi:.1f}':>11s} "
              f"{r['csa']:6.1f} {r['len']:6.1f} {r['len_t']:6.1f} {r['vmax_share']:6.2f} "
              f"{r['slow']:5.1f} "
              f"{r['csa'] / r['lat05']:9.2f}   [{r['wall']:.0f} s]", flush=True)
    a = {k: np.array([rows[n][k] for n in rows]) for k in next(iter(rows.values()))}
    lo, hi = 1.5 * a["lb4"] - a["lat05"], 1.5 * a["lb4"] - a["lb8"]
    print(f"median: lat05 / lb4 {np.median(a['lat05'] / a['lb4']):.2f}, lb8 / lb4 "
          f"{np.median(a['lb8'] / a['lb4']):.2f}; the target allows a tour {np.median(lo):.1f}.."
          f"{np.median(hi):.1f} s in all over the dwell-only optimum; csa-room takes "
          f"{np.median(a['csa'] - a['lat05']):.1f} s over lat05 "
          f"with a tour of "
          f"{np.median(a['len']):.1f} units ({np.median(a['len_t']):.1f} s at v_max); csa-room "
          f"drives {np.median(a['vmax_share']) * 100:.0f} % of its tour within 1 % of v_max")
    if not math.isfinite(float(np.median(hi))):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
