"""Comparators on paper20 and rooms30: length, turns, optimality gap and plan time per method.

Prints, per map and method over the seeds: mean and std of path length, turns, optimality gap
(against ``grid-optimal`` at the same clearance) and plan time; then the paper's Tables 1 and 2 in
its own format (Minimum length, Increase of length %, Number of turns, Difference of turns %),
with the paper's convention: increase = (L_method - L_csa) / L_method, difference of turns =
(N_method - N_csa) / N_method (that is how 32.0153 vs 27.6709 gives 13.57 %). "Minimum" is the
best of the seeds, as the paper reports a single best run.

    python bench/comparators.py [--seeds 5] [--clearance 0.4] [--quick]
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from agents import NoPathError, make_planner
from disinfect_env.maps import builtin_maps

METHODS = ["csa", "csa-memetic", "pso-dls", "pso", "nli-pso", "sa-pso", "prm", "rrt*", "astar",
           "theta*", "dijkstra", "q-learning", "grid-optimal"]
PAPER = {
    "paper20": {"csa": (27.6709, 5), "sa-pso": (28.7831, 9), "nli-pso": (30.3623, 10),
                "pso": (32.0153, 13)},
    "rooms30": {"csa": (37.8997, 11), "prm": (39.4963, 13), "rrt*": (40.3049, 46),
                "q-learning": (41.3848, 12)},
}


def run(seeds: int, clearance: float) -> dict:
    out: dict = {}
    for name, grid in builtin_maps().items():
        opt = make_planner("grid-optimal", clearance=clearance).plan(grid).length
        out[name] = {"optimal_length": opt, "methods": {}}
        for m in METHODS:
            rows = []
            for seed in range(seeds):
                try:
                    r = make_planner(m, seed=seed, clearance=clearance).plan(grid)
                    rows.append((r.length, r.turns, r.length / opt - 1, r.plan_time_s))
                except NoPathError:
                    rows.append(None)
            out[name]["methods"][m] = rows
    return out


def fmt(vals: list[float], p: int = 3) -> str:
    if not vals:
        return "-"
    sd = statistics.stdev(vals) if len(vals) > 1 else 0.0
    return f"{statistics.fmean(vals):.{p}f} ± {sd:.{p}f}"


def paper_table(name: str, methods: dict, keys: list[str]) -> str:
    best = {}
    for m in keys:
        ok = [r for r in methods.get(m, []) if r is not None]
        if ok:
            i = int(np.argmin([r[0] for r in ok]))
            best[m] = (ok[i][0], ok[i][1])
    ref = best.get("csa")
    lines = [f"| Methods ({name}) | Minimum length | Increase of length (%) | Number of turns "
             f"| Difference of turns (%) | paper: length, turns |", "|---|---|---|---|---|---|"]
    for m in keys:
        if m not in best:
            lines.append(f"| {m} | no path | | | | |")
            continue
        L, n = best[m]
        pl = PAPER.get(name, {}).get(m)
        paper = f"{pl[0]}, {pl[1]}" if pl else "-"
        if m == "csa" or ref is None:
            lines.append(f"| {m} | {L:.4f} | - | {n} | - | {paper} |")
        else:
            inc = 100 * (L - ref[0]) / L
            dt = 100 * (n - ref[1]) / n if n else float("nan")
            lines.append(f"| {m} | {L:.4f} | {inc:.2f} | {n} | {dt:.2f} | {paper} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--clearance", type=float, default=0.4,
                    help="planning clearance in cells (the env's robot radius + margin)")
    ap.add_argument("--quick", action="store_true", help="2 seeds")
    a = ap.parse_args()
    seeds = 2 if a.quick else a.seeds
    res = run(seeds, a.clearance)
    for name, d in res.items():
        print(f"\n## {name}: optimal length {d['optimal_length']:.4f} "
              f"(clearance {a.clearance}, {seeds} seeds)")
        print(f"{'method':<11} {'ok':>4} {'length':>18} {'turns':>14} {'gap %':>16} "
              f"{'plan time s':>18}")
        for m, rows in d["methods"].items():
            ok = [r for r in rows if r is not None]
            print(f"{m:<11} {len(ok):>2}/{len(rows):<1} {fmt([r[0] for r in ok]):>18} "
                  f"{fmt([r[1] for r in ok], 1):>14} {fmt([100 * r[2] for r in ok], 2):>16} "
                  f"{fmt([r[3] for r in ok], 3):>18}")
    print("\n### Table 1 (paper20)\n")
    print(paper_table("paper20", res["paper20"]["methods"], ["csa", "sa-pso", "nli-pso", "pso"]))
    print("\n### Table 2 (rooms30)\n")
    print(paper_table("rooms30", res["rooms30"]["methods"], ["csa", "prm", "rrt*", "q-learning"]))


if __name__ == "__main__":
    main()
