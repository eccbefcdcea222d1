"""The memetic step's Dijkstra: the shared dense kernel against csa's former private loop.

Issue 13.5: csa's memetic step had its own dense Dijkstra (``_sssp``: a length matrix plus a
line-of-sight status matrix filled on demand, so only the segments Dijkstra relaxes are
tested). It now fills one weight matrix per nest (|ij| where i, j see each other, else inf;
every pair tested once, from the shared caches) and runs
:func:`agents.planners.visibility.dense_dijkstra`. This bench times both on the memetic step's own
work, side by side in one process: per nest, build the matrices, then for every waypoint
slot the two searches (from S and from T with that slot removed) that ``_best_for_slot``
runs. The former loop is reproduced below (``lazy_*``) only to be measured; the library
does not use it.

Nests: on paper20, rooms30 and the 20 random 20x20 maps of bench/planner_quality.py, the
Dijkstra-seeded nest of ``csa-memetic`` and 9 random nests of its D. Each variant starts
from a cold line-of-sight cache (a fresh problem per variant and repeat, order alternated),
best of 3. The distances of both must be equal bit for bit (printed).

Run: ``python bench/csa_kernels.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent))
from planner_quality import bench_maps  # noqa: E402

from agents.planners.csa import (  # noqa: E402
    CSAConfig,
    CSAMemeticPlanner,
    Problem,
    dijkstra_waypoints,
    kernels,
    memetic,
)
from disinfect_env.maps import builtin_maps  # noqa: E402


# ------------------------------------------------ csa's former loop (measured, not used)
@njit(cache=True)
def lazy_edge(i, j, idx, sc, stat):  # pragma: no cover - numba
    s = stat[i, j]
    if s < 0:
        s = 1 if kernels._node_los(i, j, idx, sc) else 0
        stat[i, j] = s
        stat[j, i] = s
    return s == 1


@njit(cache=True)
def lazy_weights(idx, sc, px, py, ln, stat):  # pragma: no cover - numba
    n = idx.shape[0] + 2
    px[0] = sc.sx
    py[0] = sc.sy
    px[n - 1] = sc.tx
    py[n - 1] = sc.ty
    for i in range(1, n - 1):
        px[i] = sc.cx[idx[i - 1]]
        py[i] = sc.cy[idx[i - 1]]
    for i in range(n):
        for j in range(n):
            ln[i, j] = kernels._dist(px[i], py[i], px[j], py[j])
    for i in range(n):
        for j in range(n):
            q = -1 if j == i else kernels._local_state(
                i, j, idx, sc.st, sc.los_s, sc.los_t, sc.comp, sc.known, sc.free, sc.keys,
                sc.vals, sc.row, sc.col, sc.win, sc.wknown, sc.wfree)
            stat[i, j] = q
            stat[j, i] = q


@njit(cache=True)
def lazy_sssp(src, excl, idx, sc, ln, stat, dist, done):  # pragma: no cover - numba
    n = ln.shape[0]
    sink = n - 1 if src == 0 else 0
    for i in range(n):
        dist[i] = np.inf
        done[i] = False
    if excl >= 0:
        done[excl] = True
    dist[src] = 0.0
    while True:
        u = -1
        best = np.inf
        for v in range(n):
            if not done[v] and dist[v] < best:
                best = dist[v]
                u = v
        if u == -1:
            return
        done[u] = True
        if u == sink:
            continue
        du = dist[u]
        for v in range(n):
            if not done[v]:
                x = du + ln[u, v]
                if x < dist[v] and (stat[u, v] == 1
                                    or (stat[u, v] < 0 and lazy_edge(u, v, idx, sc, stat))):
                    dist[v] = x


@njit(cache=True)
def work_lazy(nests, sc, out):  # pragma: no cover - numba
    n = nests.shape[1] + 2
    px = np.empty(n)
    py = np.empty(n)
    ln = np.empty((n, n))
    stat = np.empty((n, n), dtype=np.int8)
    ds = np.empty(n)
    dt = np.empty(n)
    done = np.empty(n, dtype=np.bool_)
    for k in range(nests.shape[0]):
        idx = nests[k]
        lazy_weights(idx, sc, px, py, ln, stat)
        for s in range(1, n - 1):
            lazy_sssp(0, s, idx, sc, ln, stat, ds, done)
            lazy_sssp(n - 1, s, idx, sc, ln, stat, dt, done)
            out[k, s, 0] = ds[n - 1]
            out[k, s, 1] = dt[0]
            out[k, s, 2] = ds[(s % (n - 2)) + 1]


@njit(cache=True)
def work_shared(nests, sc, out):  # pragma: no cover - numba
    n = nests.shape[1] + 2
    px = np.empty(n)
    py = np.empty(n)
    w = np.empty((n, n))
    ds = np.empty(n)
    dt = np.empty(n)
    parent = np.empty(n, dtype=np.int64)
    done = np.empty(n, dtype=np.bool_)
    for k in range(nests.shape[0]):
        idx = nests[k]
        memetic._weights(idx, sc, px, py, w, np.inf)
        for s in range(1, n - 1):
            memetic._sssp(0, s, w, ds, parent, done)
            memetic._sssp(n - 1, s, w, dt, parent, done)
            out[k, s, 0] = ds[n - 1]
            out[k, s, 1] = dt[0]
            out[k, s, 2] = ds[(s % (n - 2)) + 1]


def nests_for(grid, rng) -> tuple[np.ndarray, Problem]:
    prob = Problem(grid, grid.start, grid.goal, 0.0)
    cfg = CSAConfig(**CSAMemeticPlanner._DEFAULTS)
    d = cfg.waypoints_for(len(prob.comp_idx))
    seed = dijkstra_waypoints(prob, grid, 0.0, d)
    d = max(d, len(seed))
    nests = prob.comp_idx[rng.integers(len(prob.comp_idx), size=(10, d))]
    nests[0, :len(seed)] = seed
    return np.ascontiguousarray(nests), prob


def main() -> None:
    maps = {**{k: v for k, v in builtin_maps().items() if k != "ward200"},
            **dict(bench_maps(20))}
    rng = np.random.default_rng(0)
    work = {name: nests_for(g, rng)[0] for name, g in maps.items()}
    small = next(iter(work.values()))
    for fn in (work_lazy, work_shared):  # compile
        fn(small[:1], nests_for(maps["paper20"], rng)[1].sc, np.zeros((1, small.shape[1] + 2, 3)))
    t = {"lazy": [], "shared": []}
    equal = True
    for rep in range(3):
        tot = {"lazy": 0.0, "shared": 0.0}
        order = ("lazy", "shared") if rep % 2 == 0 else ("shared", "lazy")
        for name, grid in maps.items():
            nests = work[name]
            outs = {}
            for variant in order:
                prob = Problem(grid, grid.start, grid.goal, 0.0)  # cold caches
                out = np.zeros((len(nests), nests.shape[1] + 2, 3))
                fn = work_lazy if variant == "lazy" else work_shared
                t0 = time.perf_counter()
                fn(nests, prob.sc, out)
                tot[variant] += time.perf_counter() - t0
                outs[variant] = out
            equal &= bool(np.array_equal(outs["lazy"], outs["shared"]))
        for k in tot:
            t[k].append(tot[k])
    lazy, shared = min(t["lazy"]), min(t["shared"])
    n_nests = sum(len(v) for v in work.values())
    print(f"{len(maps)} maps, {n_nests} nests (D {min(v.shape[1] for v in work.values())}-"
          f"{max(v.shape[1] for v in work.values())}), 2 searches per slot, cold caches, "
          f"best of 3")
    print(f"{'kernel':<36}{'time_s':>9}{'ratio':>8}")
    print(f"{'former csa loop (lazy status matrix)':<36}{lazy:>9.4f}{1.0:>8.2f}")
    print(f"{'visibility.dense_dijkstra (weights)':<36}{shared:>9.4f}{shared / lazy:>8.2f}")
    print(f"distances equal bit for bit: {equal}")


if __name__ == "__main__":
    main()
