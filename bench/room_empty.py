"""How loose is the certified room bound on the simplest room: an empty one?

An empty square room (walls only, ``--sizes`` metres inside, 1 m cells, the start in the
middle) is the case where a good tour is easy to see: drive round the walls. Per room:

* ``lb``: the certified bound (``lower-bound``) and its parts (dwell, radial, B0, B1).
* ``dwell LP``: how many squares the dwell LP (travel ignored) dwells in, and the length of
  an open tour from the start through them (OR-Tools, straight legs: the room is empty) over
  v_max: the driving a robot would need to carry out that LP's own plan. Not a bound; it
  shows where the LP puts its time (all round the walls).
* ``loop d``: the wall-following loop at d metres from the walls (start, out to the loop,
  once round) with the dose-optimal speed profile: ``sharp``, its corners as they are and no
  dose margin (an idealised robot that turns on the spot for free), and ``smooth``, driven
  as csa-room drives its tours (corners smoothed under csa-room's curvature bound, ``kmax``
  1, and csa-room's 5 % dose margin). Planned time, the seconds of it spent slowing or
  dwelling, and the coverage of the reachable faces.
* ``csa-room`` and ``conroy``: their planned times (default parameters, seed 0).

Ratios are to ``lb``. Nothing here is simulated (bench/room.py drives the plans in physics):
every figure is a plan or an LP of the same dose model.

Usage: python bench/room_empty.py [--sizes 8,10,14]
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np


def empty_room(inner: int):
    from disinfect_env.maps import GridMap

    n = inner + 2
    occ = np.zeros((n, n), dtype=np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 1
    c = n / 2.0
    return GridMap(occ, start=(c, c), name=f"empty{inner}")


def loop(grid, d: float) -> np.ndarray:
    """Start -> the loop d from the walls (the west side) -> once round (counter-clockwise)."""
    n = grid.shape[0]
    a, b = 1.0 + d, n - 1.0 - d
    sx, sy = grid.start
    return np.array([[sx, sy], [a, sy], [a, a], [b, a], [b, b], [a, b], [a, sy + 1e-3]])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="8,10,14", help="inner sizes, metres, comma-separated")
    ap.add_argument("--offsets", default="0.45,0.5,0.75", help="loop offsets, metres")
    args = ap.parse_args()
    from agents import make_room_planner
    from agents.execution.dose_speed import dose_optimal_profile
    from agents.execution.smoothing import SmoothingConfig, smooth_path
    from agents.room.tour import open_tsp

    sizes = [int(x) for x in args.sizes.split(",")]
    offsets = [float(x) for x in args.offsets.split(",")]
    print("empty rooms, 1 m cells, start in the middle; planned times in s (no physics); "
          "x = ratio to the certified bound lb")
    for inner in sizes:
        grid = empty_room(inner)
        lbp = make_room_planner("lower-bound").plan(grid)
        lb, parts = lbp.total_time_s, lbp.info["bound_parts"]
        dw = make_room_planner("dwell-bound").plan(grid)
        pts = np.vstack([[grid.start], dw.dwell.points])
        D = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
        order = open_tsp(D, 0)
        tour_len = float(sum(D[i, j] for i, j in zip(order[:-1], order[1:])))
        planner = make_room_planner("csa-room")
        p = planner._setup(grid, None)  # the dose model, speed limits and reachable faces
        prm = planner.params
        sc = SmoothingConfig(kmax=float(prm["kmax"]), c=float(prm["c"]),
                             clearance=float(prm["clearance"]) + 0.01)
        print(f"\n{grid.name}: lb {lb:.1f} (dwell {parts['dwell']:.1f}, radial "
              f"{parts['radial']:.1f}, B0 {parts['must_visit']:.1f}, B1 "
              f"{parts['weighted_travel']:.1f})")
        print(f"  dwell LP: {len(dw.dwell)} squares, {dw.dwell.total_s:.1f} s of dwell; a tour "
              f"through them {tour_len:.1f} m = {tour_len / p['v']:.1f} s at v_max "
              f"({tour_len / p['v'] / lb:.2f}x)")
        for d in offsets:
            for label in ("sharp", "smooth"):
                path = loop(grid, d)
                kw = {"margin": 0.0}
                if label == "smooth":
                    path = smooth_path(path, sc, boxes=grid.boxes)
                    kw = {"margin": float(prm["margin"]), "dwell_ratio": float(prm["dwell_ratio"])}
                sp = dose_optimal_profile(path, p["dm"], v_max=p["v"], a_max=p["a"],
                                          mode="min-time",
                                          segment_length=float(prm["segment_length"]), **kw)
                cov = float(np.mean(sp.dose[p["reachable"]] >= p["target"] * (1 - 1e-9)))
                length = float(sp.s[-1])
                slow = sp.total_time_s - length / p["v"]
                print(f"  loop {d:4.2f} m {label:6s}: {sp.total_time_s:7.1f} s "
                      f"({sp.total_time_s / lb:.2f}x), {length:.1f} m, {slow:6.1f} s over its "
                      f"v_max time, coverage {cov:.3f}")
        for name in ("csa-room", "conroy"):
            pl = make_room_planner(name, seed=0).plan(grid)
            print(f"  {name:18s}: {pl.total_time_s:7.1f} s ({pl.total_time_s / lb:.2f}x), "
                  f"predicted coverage {pl.coverage:.3f}")
        if not math.isfinite(lb):
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
