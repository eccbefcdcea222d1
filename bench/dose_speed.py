"""Dose-optimal speed against the adaptive-speed heuristic and constant speed, on csa paths.

For each map (the built-in maps and 20 seeded random maps: 10 ``blocks``, 10 ``rooms``) the
csa path (``agents.make_planner(PLANNER)``, seed 0, at the env's clearance) is smoothed as the
tracker smooths it, and three speed profiles are scored with the env's dose model along that
same smoothed path (polyline model, no physics: the dose is A @ t, A the exact irradiance of
:func:`agents.execution.dose_speed.irradiance_matrix`):

* adaptive: the paper's adaptive profile (``agents.execution.speed.speed_profile`` as PathTracker
  builds it, without the live lidar term), its travel time T_adapt;
* dose-optimal at T_adapt: ``mode="max-dose"`` with ``time_budget_s = T_adapt`` (on a path
  that the heuristic drives at v_max throughout, T_adapt can be a little below the LP's least
  time, which ramps from rest; it then gets its least time, marked ``*``);
* constant speed: the slowest constant speed that brings every visible face to the target
  (time L / v) against the dose-optimal ``mode="min-time"`` time, same faces, same margin 0.

Printed per map and as medians: coverage (share of all faces at 100 J/m^2) of adaptive and
dose-optimal at the same time, their ratio (target >= 1.5 on the median map; a map where
neither covers any face, 0 / 0, is left out of the median, and the number left out and the
median with them counted as ratio 1 are printed too), and the two times to cover every
visible face. The route is the ``csa`` planner's (PLANNER below).

Maps: the built-in three (not with ``--no-builtin``) and ``--maps`` of each generator
(default 10), blocks seeds ``--seed``.. (default 1000) and rooms seeds ``--seed`` + 1000..
(default 2000..); a generated map is named by its seed.

Usage: python bench/dose_speed.py [--seed S] [--maps K] [--no-builtin]
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from agents import make_planner
from agents.execution.dose_speed import dose_optimal_profile, irradiance_matrix, segment_boundaries
from agents.execution.speed import time_stamps
from agents.execution.tracking import PathTracker, TrackerConfig
from disinfect_env.maps import builtin_maps, random_blocks, rooms
from experiments.evaluate import make_env

PLANNER = "csa"
SEG = 0.1


def _maps(seed: int = 1000, k: int = 10, builtin: bool = True):
    out = dict(builtin_maps()) if builtin else {}
    for i in range(k):
        out[f"blocks-{seed + i}"] = random_blocks(rng=np.random.default_rng(seed + i))
        out[f"rooms-{seed + 1000 + i}"] = rooms(rng=np.random.default_rng(seed + 1000 + i))
    return out


def _one(name, grid):
    env = make_env(grid)
    u = env.unwrapped
    env.reset(seed=0)
    res = make_planner(PLANNER, seed=0, clearance=u.clearance).plan(grid)
    pol = PathTracker.for_env(env, res.waypoints, TrackerConfig(smooth=True, adaptive_speed=True))
    path = pol.path
    t_stamp = time_stamps(path.s, pol.speeds)
    t_adapt = float(t_stamp[-1])
    dm = u.dose_model
    target = dm.uv.target_dose
    # adaptive dose on the same segments: time per segment from the profile's time stamps
    sb, pts = segment_boundaries(path.points, path.s, SEG)
    A = irradiance_matrix(dm, pts).tocsr()
    t_seg = np.diff(np.interp(sb, path.s, t_stamp))
    cov_adapt = float(np.mean(A @ t_seg >= target))
    cell = grid.cell_size
    v = u.robot_config.v_max / cell
    a = 0.5 * u.robot_config.a_max / cell
    t0 = time.perf_counter()
    opt = dose_optimal_profile(path, dm, v_max=v, a_max=a, mode="max-dose",
                               time_budget_s=t_adapt, segment_length=SEG, raise_budget=True)
    solve = time.perf_counter() - t0
    mt = dose_optimal_profile(path, dm, v_max=v, a_max=a, mode="min-time",
                              segment_length=SEG, margin=0.0)
    vis = mt.visible
    h_vmax = A @ (np.diff(sb) / v)
    ratio = float(np.min(h_vmax[vis] / target)) if vis.any() else 1.0
    v_const = v * min(1.0, ratio)
    t_const = path.length / v_const
    env.close()
    return {
        "map": name, "t_adapt": t_adapt, "cov_adapt": cov_adapt, "cov_opt": opt.coverage,
        "t_opt": opt.total_time_s, "t_cover_opt": mt.total_time_s, "t_cover_const": t_const,
        "visible": float(np.mean(vis)), "solve_s": solve,
        "raised_s": opt.total_time_s - t_adapt if "budget_raised_from_s" in opt.info else 0.0,
    }


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=1000,
                    help="seed of the first blocks map (rooms maps: seed + 1000..)")
    ap.add_argument("--maps", type=int, default=10, help="maps of each generator")
    ap.add_argument("--no-builtin", action="store_true",
                    help="only the generated maps (paper20, rooms30, ward200 left out)")
    args = ap.parse_args()
    if args.maps < 0:
        ap.error("--maps must be >= 0")
    if args.no_builtin and args.maps == 0:
        ap.error("no maps: --no-builtin needs --maps >= 1")
    rows = []
    print(f"route: {PLANNER} (seed 0), segment {SEG} units; coverage = share of all faces "
          "at the target dose")
    hdr = (f"{'map':12s} {'T_adapt':>8s} {'cov_adapt':>9s} {'cov_opt':>8s} {'ratio':>6s} "
           f"{'T_opt':>7s} {'visible':>7s} {'cover_opt_s':>11s} {'cover_const_s':>13s} "
           f"{'const/opt':>9s} {'lp_s':>5s}")
    print(hdr)
    for name, grid in _maps(args.seed, args.maps, not args.no_builtin).items():
        r = _one(name, grid)
        # 0 / 0 (neither profile covers a face) says nothing either way: left out
        r["ratio"] = (r["cov_opt"] / r["cov_adapt"] if r["cov_adapt"] > 0
                      else math.inf if r["cov_opt"] > 0 else math.nan)
        r["const_over_opt"] = r["t_cover_const"] / r["t_cover_opt"]
        rows.append(r)
        print(f"{name:12s} {r['t_adapt']:8.1f} {r['cov_adapt']:9.4f} {r['cov_opt']:8.4f} "
              f"{r['ratio']:6.2f} {r['t_opt']:6.1f}{'*' if r['raised_s'] else ' '} "
              f"{r['visible']:7.3f} {r['t_cover_opt']:11.1f} "
              f"{r['t_cover_const']:13.1f} {r['const_over_opt']:9.2f} {r['solve_s']:5.2f}",
              flush=True)
    med = {k: float(np.median([r[k] for r in rows])) for k in
           ("cov_adapt", "cov_opt", "t_cover_opt", "t_cover_const", "const_over_opt")}
    all_ratios = np.array([r["ratio"] for r in rows])
    ratios = all_ratios[~np.isnan(all_ratios)]
    med["ratio"] = float(np.median(ratios)) if len(ratios) else math.nan
    n_out = len(rows) - len(ratios)
    # the same median with every 0 / 0 map counted as a tie (ratio 1)
    med_tie = float(np.median(np.where(np.isnan(all_ratios), 1.0, all_ratios)))
    print(f"median: coverage adaptive {med['cov_adapt']:.4f}, dose-optimal at the same time "
          f"{med['cov_opt']:.4f}, ratio of medians "
          f"{med['cov_opt'] / max(med['cov_adapt'], 1e-12):.2f}, median per-map ratio "
          f"{med['ratio']:.3f} over {len(ratios)} maps (target >= 1.5"
          + (f"; {n_out} map(s) where neither covers a face left out" if n_out else "")
          + f"), {int(np.sum(ratios < 1.5))} of them below 1.5"
          + (f"; {med_tie:.3f} with the left-out map(s) counted as ratio 1" if n_out else ""))
    print(f"median time to cover every visible face: dose-optimal {med['t_cover_opt']:.1f} s, "
          f"constant speed {med['t_cover_const']:.1f} s, median ratio const/opt "
          f"{med['const_over_opt']:.2f}")
    raised = [r for r in rows if r["raised_s"]]
    if raised:
        print(f"* {len(raised)} map(s) where the heuristic (ramps from and to a crawl) drives the "
              "path faster than the LP's least time (v_max throughout, ramps from and to rest): "
              "the LP was given its least time, at most "
              f"{max(r['raised_s'] for r in raised):.2f} s more")
    return 0


if __name__ == "__main__":
    sys.exit(main())
