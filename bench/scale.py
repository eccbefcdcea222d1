"""Scale benchmark: every planner and the env on generated maps of 64 to 512 cells a side.

For each map (``blocks``: ``random_blocks(n, n, density=0.25, max_block=max(4, n // 16))``,
``rooms``: ``rooms(n, n, room=max(10, n // 6), door=max(2, n // 40))``, seed 0, the
generator's own far-apart start/goal pair, clearance 0):

* every registered planner (``agents.planner_names()``) with its default parameters, seed 0,
  each in a forked child process (the parent has loaded the compiled kernels, so the child
  pays no compilation) with a wall-clock cap: time of ``plan()`` as the planner reports it,
  the child's peak resident memory (``ru_maxrss``) minus its resident memory when it starts
  (the memory the planner adds to a warmed-up process), and the
  outcome (ok / NoPathError / timeout / error). A planner that hit the cap on a map kind is
  not run on the larger maps of that kind (``skip``);
* the reference for grid search: scipy ``csgraph.dijkstra`` from the start cell on the same
  8-connected graph (no corner cutting), graph build from the occupancy included, against
  the ``dijkstra`` and ``astar`` planners (graph build with segment tests, search and path
  extraction included); the ratio is printed and the lengths are checked to agree;
* the env (``DisinfectNav-v0``, default config, no render): the first reset on the map
  (inflation, distance field, lidar index, dose geometry) and steps/s of random actions
  (resets included), with the exact dose model (``uv.range_m`` = inf, the default) and with
  the documented 10 m cut-off; paper20 (default config) is the reference row.

A summary table gives ``csa`` and ``csa-memetic`` on each map: plan time, length / the
``grid-optimal`` length of the same run, D, the graph the search ranked nests by (complete or
radius R, agents/planners/csa/ "At scale"), evaluations, and the best nest's search fitness /
optimal.

Run: ``python bench/scale.py`` (about 10 min on 2 shared cores; ``--quick``: 64 and 128
only, shorter caps; ``--sizes 64 256``; ``--cap 30``).

Buildings: ``python bench/scale.py --buildings`` (about 15 min) runs the generated floor plan
``floor_plan(40, 40, cell_size)`` (a 40 m x 40 m office building, 0.8-1.0 m doors, start and
goal two far-apart offices; disinfect_env.maps.floor_plan) at 0.1, 0.05 and 0.03 m
(``--cells 0.1 0.05``), with the paper robot's clearance (0.4 m, in cells), instead of the
maps above. Per map and planner: time, peak memory, length in metres and the ratio to the
exact optimum (``optimal``'s ``exact_length``), with a 30 s cap (``--cap``; 60 s, or the cap
if larger, for ``grid-optimal``: issue 24's targets); a planner that timed out is skipped on
the finer maps. Then the same office query with a 0.55 m clearance, which closes every door:
each planner's time to its NoPathError (no budget may be spent). Then the env on each floor
plan: the first reset and steps/s against paper20's, exact dose model and 10 m cut-off, the
median ratio of three rounds, each stepping paper20 and the floor in one process in ten
alternating bursts (``--buildings --env-only``: only these rows). None of these maps is in
the leaderboard.
"""

from __future__ import annotations

import argparse
import math
import os
import pickle
import resource
import select
import signal
import time

import gymnasium as gym
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra as cs_dijkstra

import disinfect_env  # noqa: F401  (registers the env ids)
from agents import NoPathError, make_planner, planner_names
from disinfect_env.maps import GridMap, floor_plan, random_blocks, rooms

SQRT2 = math.sqrt(2.0)


def make_map(kind: str, n: int) -> GridMap:
    rng = np.random.default_rng(0)
    if kind == "blocks":
        return random_blocks(n, n, density=0.25, rng=rng, max_block=max(4, n // 16))
    return rooms(n, n, rng=rng, room=max(10, n // 6), door=max(2, n // 40))


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def current_rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def run_capped(fn, cap: float) -> dict:
    """fn() in a forked child with a wall-clock cap; its dict result plus peak RSS."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # child
        os.close(r)
        base = current_rss_mb()
        try:
            out = fn()
        except NoPathError as e:
            out = {"status": "NoPath", "note": str(e)[:60]}
        except Exception as e:  # noqa: BLE001 - reported, not hidden
            out = {"status": "error", "note": f"{type(e).__name__}: {str(e)[:50]}"}
        out["peak_mb"] = rss_mb() - base
        with os.fdopen(w, "wb") as f:
            pickle.dump(out, f)
        os._exit(0)
    os.close(w)
    t0 = time.perf_counter()
    chunks = []
    while True:
        left = cap - (time.perf_counter() - t0)
        ready, _, _ = select.select([r], [], [], max(left, 0.0))
        if not ready:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            os.close(r)
            return {"status": "timeout", "time_s": cap, "peak_mb": math.nan}
        data = os.read(r, 1 << 16)
        if not data:
            break
        chunks.append(data)
    os.close(r)
    os.waitpid(pid, 0)
    return pickle.loads(b"".join(chunks))


CSA_INFO = ("n_waypoints", "graph", "graph_radius", "evaluations", "search_fitness")


def plan_job(name: str, grid: GridMap, clearance: float = 0.0):
    def fn():
        t0 = time.perf_counter()
        try:
            res = make_planner(name, seed=0, clearance=clearance).plan(grid)
        except NoPathError as e:
            return {"status": "NoPath", "time_s": time.perf_counter() - t0,
                    "note": str(e)[:60]}
        out = {"status": "ok", "time_s": res.plan_time_s, "length": res.length,
               "exact": res.info.get("exact_length", math.nan)}
        if name.startswith("csa"):
            out["csa"] = {k: res.info[k] for k in CSA_INFO}
        return out

    return fn


def scipy_grid_dijkstra(grid: GridMap) -> tuple[float, float]:
    """(seconds, start->goal length) of csgraph.dijkstra on the 8-connected free-cell graph
    without corner cutting, build from the occupancy included (clearance 0: every such move
    is collision-free, so this is the planners' graph)."""
    t0 = time.perf_counter()
    free = grid.occupancy == 0
    h, w = grid.shape
    idx = np.full(grid.shape, -1, dtype=np.int64)
    rc = np.argwhere(free)
    idx[rc[:, 0], rc[:, 1]] = np.arange(len(rc))
    us, vs, ws = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r2, c2 = rc[:, 0] + dr, rc[:, 1] + dc
        ok = (r2 >= 0) & (r2 < h) & (c2 >= 0) & (c2 < w)
        ok[ok] &= free[r2[ok], c2[ok]]
        if dr and dc:
            ok[ok] &= free[r2[ok], rc[ok, 1]] & free[rc[ok, 0], c2[ok]]
        us.append(idx[rc[ok, 0], rc[ok, 1]])
        vs.append(idx[r2[ok], c2[ok]])
        ws.append(np.full(int(ok.sum()), SQRT2 if dr and dc else 1.0))
    u, v, wt = np.concatenate(us), np.concatenate(vs), np.concatenate(ws)
    g = csr_matrix((wt, (u, v)), shape=(len(rc), len(rc)))
    s = idx[grid.cell_of(grid.start)]
    t = idx[grid.cell_of(grid.goal)]
    dist = cs_dijkstra(g, directed=False, indices=int(s))
    return time.perf_counter() - t0, float(dist[t])


def best_of(fn, repeats: int = 3) -> tuple[float, object]:
    best, out = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


_ACTS = np.random.default_rng(0).uniform(-1.0, 1.0, (4096, 2)).astype(np.float32)


def _env_on(grid: GridMap | str, uv: dict | None):
    """An env on ``grid`` (or paper20) and the time of its first reset there."""
    env = gym.make("DisinfectNav-v0", **({} if uv is None else {"uv": uv})).unwrapped
    env.reset(seed=0)  # paper20 (already warm in the parent)
    t0 = time.perf_counter()
    env.reset(seed=0, options={"map": grid} if isinstance(grid, GridMap) else None)
    t_reset = time.perf_counter() - t0
    _steps(env, 0, 0.0, count=200)  # warm-up: first visits of cells build dose lists
    return env, t_reset


def _steps(env, n: int, seconds: float, count: int | None = None) -> int:
    """Step random actions from action n on for ``seconds`` (or ``count`` steps), resetting
    at episode ends; returns the next action index."""
    t0 = time.perf_counter()
    stop = n + count if count is not None else None
    while (n < stop) if stop is not None else (time.perf_counter() - t0 < seconds):
        _, _, te, tr, _ = env.step(_ACTS[n % len(_ACTS)])
        n += 1
        if te or tr:
            env.reset()
    return n


def env_job(grid: GridMap | str, uv: dict | None, seconds: float):
    def fn():
        env, t_reset = _env_on(grid, uv)
        t0 = time.perf_counter()
        n = _steps(env, 0, seconds)
        return {"status": "ok", "time_s": t_reset, "steps_s": n / (time.perf_counter() - t0)}

    return fn


def env_pair_job(grid: GridMap, uv: dict | None, seconds: float, bursts: int = 10):
    """paper20 and ``grid`` in one process, stepped in alternating bursts (``bursts`` of
    each, ``seconds`` per env in all), so both see the same machine speed: a drift within a
    round moves both rates, not their ratio. Returns the floor's first reset time and both
    rates."""
    def fn():
        ref, _ = _env_on("paper20", uv)
        env, t_reset = _env_on(grid, uv)
        done = {"ref": [0, 0.0], "floor": [0, 0.0]}
        for _ in range(bursts):
            for key, e in (("ref", ref), ("floor", env)):
                n, used = done[key]
                t0 = time.perf_counter()
                n2 = _steps(e, n, seconds / bursts)
                done[key] = [n2, used + time.perf_counter() - t0]
        (n0, t_0), (n1, t_1) = done["ref"], done["floor"]
        return {"status": "ok", "time_s": t_reset, "steps_s": n1 / t_1, "ref_steps_s": n0 / t_0}

    return fn


def warm_up() -> None:
    g = make_map("blocks", 64)  # more than 64 boxes: the culled lidar path compiles too
    # and a small floor plan at a clearance, as the --buildings runs plan (there the first
    # map otherwise paid the compilation of kernels the blocks map does not reach: 4.4 s
    # instead of 1.2 s for grid-optimal at 0.1 m)
    floor = floor_plan(12.0, 12.0, cell_size=0.2)
    for name in planner_names():
        for grid, clr in ((g, 0.0), (floor, 0.4 / 0.2)):
            try:
                make_planner(name, seed=0, clearance=clr).plan(grid)
            except Exception:  # noqa: BLE001 - warm-up only
                pass
    env = gym.make("DisinfectNav-v0").unwrapped
    env.reset(seed=0)
    for _ in range(50):
        env.step(np.zeros(2, dtype=np.float32))
    env.reset(seed=0, options={"map": g})
    for _ in range(20):
        env.step(np.zeros(2, dtype=np.float32))


def building_env(cells: list[float], env_seconds: float, repeats: int = 3) -> None:
    """The env rows of --buildings: the first reset and steps/s on each floor plan against
    paper20's, exact dose model and 10 m cut-off. Each ratio is the median over ``repeats``
    rounds, each stepping paper20 and the floor in one process in alternating bursts
    (:func:`env_pair_job`; the machine's speed drifts by up to 2x over minutes: a reference
    measured once at the end, or in the round before, moved the ratios that much)."""
    print("\nenv DisinfectNav-v0 on the floor plans: first reset and steps/s (random actions); "
          f"ratios to paper20 with the same dose model, median of {repeats} rounds of "
          "interleaved bursts")
    print(f"{'map':<14}{'free':>8}{'reset_s':>9}{'steps/s':>9}{'ratio':>7}{'range':>11}"
          f"{'reset_s(10m)':>13}{'steps/s(10m)':>13}{'ratio':>7}{'range':>11}")
    for cs in cells:
        grid = floor_plan(40.0, 40.0, cell_size=cs)
        free = int((grid.occupancy == 0).sum())
        cols = []
        for uv in (None, {"range_m": 10.0}):
            ratios, resets, steps = [], [], []
            for _ in range(repeats):
                out = run_capped(env_pair_job(grid, uv, env_seconds), 180.0)
                if out.get("status") != "ok":
                    continue
                ratios.append(out["steps_s"] / out["ref_steps_s"])
                resets.append(out["time_s"])
                steps.append(out["steps_s"])
            if not ratios:
                cols.append((math.nan, math.nan, math.nan, "failed"))
                continue
            rng_txt = f"{min(ratios):.2f}-{max(ratios):.2f}"
            cols.append((float(np.median(resets)), float(np.median(steps)),
                         float(np.median(ratios)), rng_txt))
        (r0, s0, q0, g0), (r1, s1, q1, g1) = cols
        print(f"{f'floor@{cs:g}m':<14}{free:>8}{r0:>9.3f}{s0:>9.0f}{q0:>7.2f}{g0:>11}"
              f"{r1:>13.3f}{s1:>13.0f}{q1:>7.2f}{g1:>11}", flush=True)


def buildings(cells: list[float], cap: float, env_seconds: float,
              env_only: bool = False) -> None:
    """The --buildings run (module docstring)."""
    t_all = time.perf_counter()
    warm_up()
    if env_only:
        building_env(cells, env_seconds)
        print(f"\ntotal {time.perf_counter() - t_all:.0f} s")
        return
    names = planner_names()
    print(f"warmed-up process: {current_rss_mb():.0f} MB resident")
    # issue 24's targets: 30 s for every planner, 60 s for the centre-constrained optimum
    caps = {"grid-optimal": max(cap, 60.0)}
    print(f"planners: {', '.join(names)}; cap {cap:g} s per run ({caps['grid-optimal']:g} s "
          "for grid-optimal); clearance 0.4 m; seed 0\n")
    skip: set[str] = set()
    print(f"{'map':<14}{'free':>8}  {'planner':<14}{'status':<9}{'time_s':>8}{'peak_MB':>9}"
          f"{'length_m':>10}{'vs_opt':>8}")
    closed_rows = []
    fails: dict[str, int] = {}
    for cs in cells:
        grid = floor_plan(40.0, 40.0, cell_size=cs)
        label = f"floor@{cs:g}m"
        free = int((grid.occupancy == 0).sum())
        clr = 0.4 / cs
        outs = {}
        for name in ["optimal", *[n for n in names if n != "optimal"]]:
            if name in skip:
                print(f"{label:<14}{free:>8}  {name:<14}{'skip':<9}")
                fails[name] = fails.get(name, 0) + 1
                continue
            out = run_capped(plan_job(name, grid, clr), caps.get(name, cap))
            outs[name] = out
            if out["status"] == "timeout":
                skip.add(name)
            if out["status"] != "ok":
                fails[name] = fails.get(name, 0) + 1
            ref = outs["optimal"].get("exact", math.nan) if "optimal" in outs else math.nan
            ln = out.get("length", math.nan)
            print(f"{label:<14}{free:>8}  {name:<14}{out['status']:<9}"
                  f"{out.get('time_s', math.nan):>8.2f}{out.get('peak_mb', math.nan):>9.0f}"
                  f"{ln * cs:>10.2f}{ln / ref:>8.4f}"
                  + (f"  {out['note']}" if "note" in out else ""), flush=True)
        closed = []
        for name in names:  # 0.55 m: every 0.8-1.0 m door is closed
            out = run_capped(plan_job(name, grid, 0.55 / cs), cap)
            closed.append((name, out))
        closed_rows.append((label, closed))
    print(f"\nfailures (NoPath, timeout or skip) out of {len(cells)} maps (why: "
          "docs/benchmarks.md, \"Buildings\"): "
          + ", ".join(f"{k} {v}" for k, v in sorted(fails.items())))
    print("\nclearance 0.55 m (every door closed): time to NoPathError, s")
    for label, closed in closed_rows:
        worst = max(o.get("time_s", math.inf) for _, o in closed)
        bad = [n for n, o in closed if o["status"] != "NoPath"]
        print(f"{label:<14} all NoPath: {not bad}; slowest {worst:.3f} s"
              + (f"; not NoPath: {', '.join(bad)}" if bad else ""))
    building_env(cells, env_seconds)
    print(f"\ntotal {time.perf_counter() - t_all:.0f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--buildings", action="store_true",
                    help="generated floor plans at --cells metres per cell (module docstring)")
    ap.add_argument("--cells", type=float, nargs="*", default=[0.1, 0.05, 0.03])
    ap.add_argument("--sizes", type=int, nargs="*", default=None)
    ap.add_argument("--cap", type=float, default=None, help="per-planner cap, s")
    ap.add_argument("--env-only", action="store_true",
                    help="only the env rows (first reset and steps/s), no planners")
    args = ap.parse_args()
    if args.buildings:
        buildings(args.cells, args.cap or 30.0, 1.0 if args.quick else 3.0, args.env_only)
        return
    sizes = args.sizes or ([64, 128] if args.quick else [64, 128, 256, 512])
    cap = args.cap or (8.0 if args.quick else 15.0)
    env_seconds = 1.0 if args.quick else 2.0
    t_all = time.perf_counter()
    warm_up()
    names = planner_names()
    print(f"warmed-up process: {current_rss_mb():.0f} MB resident")
    print(f"planners: {', '.join(names)}; cap {cap:g} s per run; clearance 0; seed 0\n")
    timed_out: dict[str, set] = {"blocks": set(), "rooms": set()}
    print(f"{'map':<12}{'free':>7}  {'planner':<12}{'status':<9}{'time_s':>9}{'peak_MB':>9}"
          f"{'length':>10}")
    ref_rows = []
    env_rows = []
    csa_rows = []
    for n in sizes:
        for kind in ("blocks", "rooms"):
            grid = make_map(kind, n)
            label = f"{kind}{n}"
            free = int((grid.occupancy == 0).sum())
            outs = {}
            if args.env_only:
                env_rows.append((label, run_capped(env_job(grid, None, env_seconds), 60.0),
                                 run_capped(env_job(grid, {"range_m": 10.0}, env_seconds),
                                            60.0)))
                continue
            for name in names:
                if name in timed_out[kind]:
                    print(f"{label:<12}{free:>7}  {name:<12}{'skip':<9}{'':>9}{'':>9}{'':>10}")
                    continue
                out = run_capped(plan_job(name, grid), cap)
                outs[name] = out
                if out["status"] == "timeout":
                    timed_out[kind].add(name)
                ln = out.get("length", math.nan)
                print(f"{label:<12}{free:>7}  {name:<12}{out['status']:<9}"
                      f"{out.get('time_s', math.nan):>9.3f}{out.get('peak_mb', math.nan):>9.1f}"
                      f"{ln:>10.2f}" + (f"  {out['note']}" if "note" in out else ""))
            opt = outs.get("grid-optimal", {})
            for name in ("csa", "csa-memetic"):
                if name in outs:
                    csa_rows.append((label, name, outs[name], opt.get("length", math.nan)
                                     if opt.get("status") == "ok" else math.nan))
            t_sp, len_sp = best_of(lambda g=grid: scipy_grid_dijkstra(g))
            len_sp = len_sp[1]
            t_d, rd = best_of(lambda g=grid: make_planner("dijkstra").plan(g))
            t_a, ra = best_of(lambda g=grid: make_planner("astar").plan(g))
            link = math.hypot(0.0, 0.0)  # start and goal are cell centres here
            ref_rows.append((label, t_sp, t_d, t_a, len_sp + link, rd.info["graph_length"],
                             ra.info["graph_length"]))
            env_rows.append((label, run_capped(env_job(grid, None, env_seconds), 60.0),
                             run_capped(env_job(grid, {"range_m": 10.0}, env_seconds), 60.0)))
    print("\ngrid search against scipy csgraph.dijkstra (same graph, build included, best of 3)")
    print(f"{'map':<12}{'scipy_s':>9}{'dijkstra_s':>11}{'ratio':>7}{'astar_s':>9}{'ratio':>7}"
          f"  lengths agree")
    for label, t_sp, t_d, t_a, l_sp, l_d, l_a in ref_rows:
        agree = abs(l_sp - l_d) < 1e-9 * max(1.0, l_sp) and abs(l_sp - l_a) < 1e-9 * max(1, l_sp)
        print(f"{label:<12}{t_sp:>9.4f}{t_d:>11.4f}{t_d / t_sp:>7.2f}{t_a:>9.4f}{t_a / t_sp:>7.2f}"
              f"  {agree}")
    print("\ncsa and csa-memetic: plan time and length / optimal (same map, same run); D "
          "waypoints, the graph the search ranks nests by (radius R in cells) and the "
          "evaluations")
    print(f"{'map':<12}{'planner':<13}{'status':<9}{'time_s':>8}{'vs_opt':>8}{'D':>6}"
          f"{'graph':>10}{'R':>7}{'evals':>7}{'search/opt':>11}")
    for label, name, out, opt_len in csa_rows:
        c = out.get("csa")
        if c is None:
            print(f"{label:<12}{name:<13}{out['status']:<9}{out.get('time_s', math.nan):>8.2f}")
            continue
        r = c["graph_radius"]
        print(f"{label:<12}{name:<13}{out['status']:<9}{out['time_s']:>8.2f}"
              f"{out['length'] / opt_len:>8.4f}{c['n_waypoints']:>6}{c['graph']:>10}"
              f"{'-' if r is None else f'{r:.1f}':>7}{c['evaluations']:>7}"
              f"{c['search_fitness'] / opt_len:>11.4f}")
    ref = run_capped(env_job("paper20", None, env_seconds), 60.0)
    print("\nenv DisinfectNav-v0: first reset on the map and steps/s (random actions)")
    print(f"{'map':<12}{'reset_s':>9}{'steps/s':>10}{'vs paper20':>11}"
          f"{'reset_s(10m)':>13}{'steps/s(10m)':>13}{'vs paper20':>11}")
    print(f"{'paper20':<12}{ref['time_s']:>9.3f}{ref['steps_s']:>10.0f}{1.0:>11.2f}")
    for label, exact, cut in env_rows:
        def col(o):
            if o.get("status") != "ok":
                return f"{o.get('status'):>9}{'':>10}{'':>11}"
            return f"{o['time_s']:>9.3f}{o['steps_s']:>10.0f}{o['steps_s'] / ref['steps_s']:>11.2f}"
        c2 = col(cut)
        print(f"{label:<12}{col(exact)}{c2[:9]:>13}{c2[9:19]:>13}{c2[19:]:>11}")
    print(f"\ntotal {time.perf_counter() - t_all:.0f} s")


if __name__ == "__main__":
    main()
