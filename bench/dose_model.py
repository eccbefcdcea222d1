"""Benchmark DoseModel.accumulate: numba kernel (candidate lists, column sweep) vs numpy reference.

One call = 4 lamp positions (the physics steps of one control step); the env's whole step
budget is ~66 us, so the kernel should stay well under 20 us. Two position streams:

* ``walk``: a robot-like random walk at 0.5 cells per control step (what the env does);
* ``random``: 4 unrelated free-space positions per call (defeats the branch predictor: worst
  case).

Each row also checks that the three implementations give the same dose.

    .venv/bin/python bench/dose_model.py [--quick]
"""

from __future__ import annotations

import argparse
import time
from collections import OrderedDict

import numpy as np

import disinfect_env.disinfection.occlusion as occlusion
from disinfect_env.disinfection import DoseModel, SprayConfig, UVConfig
from disinfect_env.maps import GridMap, builtin_maps, rooms


def time_calls(model: DoseModel, batches: np.ndarray, dt: float, min_time: float) -> float:
    """Median over 5 repeats of the mean CPU time per accumulate call, seconds.

    Process CPU time, not wall time: the machine may be shared, and time slices lost to other
    processes should not count.
    """
    for b in batches:  # warm-up: compile / load the cache, visit every cell once
        model.accumulate(b, dt)
    n = 1
    while True:  # calibrate the number of calls per repeat
        t0 = time.process_time()
        for i in range(n):
            model.accumulate(batches[i % len(batches)], dt)
        if time.process_time() - t0 >= min_time / 5 or n >= 1 << 20:
            break
        n *= 2
    per_call = []
    for _ in range(5):
        t0 = time.process_time()
        for i in range(n):
            model.accumulate(batches[i % len(batches)], dt)
        per_call.append((time.process_time() - t0) / n)
    return float(np.median(per_call))


def walk(grid: GridMap, rng: np.random.Generator, n_calls: int) -> np.ndarray:
    """(n_calls, 4, 2) positions of a random walk through free space, 0.125 cell per step."""
    free = grid.occupancy == 0
    p = grid.free_centers()[rng.integers(len(grid.free_centers()))]
    heading = rng.uniform(0, 2 * np.pi)
    out = np.empty((n_calls * 4, 2))
    for i in range(len(out)):
        for _ in range(20):
            q = p + 0.125 * np.array([np.cos(heading), np.sin(heading)])
            r, c = int(np.floor(q[1])), int(np.floor(q[0]))
            inside = 0.3 < q[0] < grid.width - 0.3 and 0.3 < q[1] < grid.height - 0.3
            if inside and free[r, c]:
                break
            heading = rng.uniform(0, 2 * np.pi)
        else:
            q = p
        heading += rng.normal(0, 0.2)
        p = q
        out[i] = p
    return out.reshape(n_calls, 4, 2)


def own_model(grid: GridMap, uv: UVConfig, spray: SprayConfig, **geometry) -> DoseModel:
    """A model with its own (uncached) geometry, its attributes set from ``geometry``:
    ``lists=False`` for the column sweep only, ``shadow_cull=False`` for lists without it."""
    saved = occlusion._GEOMETRY_CACHE
    occlusion._GEOMETRY_CACHE = OrderedDict()
    try:
        model = DoseModel(grid, uv, spray)
    finally:
        occlusion._GEOMETRY_CACHE = saved
    for name, value in geometry.items():
        setattr(model._geo, name, value)
    return model


def shadow_cull_rows(rng: np.random.Generator, min_time: float, large: bool) -> None:
    """Candidate lists with the shadow cull (targets that one box hides from a whole cell
    leave its list) against the same lists without it and against the column sweep (no
    lists, every target every call): the first walk through the map, cell builds included,
    then the CPU time per call once every cell is built, and the number of active targets
    per cell. The doses of the three must be equal bit for bit."""
    dt = 1.0 / 60.0
    print("\nshadow cull (walk stream of 512 calls, UV only, exact dose model): first pass "
          "with cell builds, s; then us per call")
    print(f"{'map':10s} {'T':>6s} {'B':>5s} {'active/cell':>11s} {'culled':>7s}  "
          f"{'1st cull':>8s} {'no cull':>8s} {'sweep':>8s}  {'us cull':>8s} {'no cull':>8s} "
          f"{'sweep':>9s}  {'no cull/cull':>12s} {'sweep/cull':>10s}  equal")
    grids = {n: builtin_maps()[n] for n in ("paper20", "rooms30")}
    if large:
        grids["ward200"] = builtin_maps()["ward200"]
        grids["rooms256"] = rooms(256, 256, rng=np.random.default_rng(7))
    for name, grid in grids.items():
        batches = walk(grid, rng, 512)
        uv, spray = UVConfig(), SprayConfig()
        models = {"cull": own_model(grid, uv, spray),
                  "no cull": own_model(grid, uv, spray, shadow_cull=False),
                  "sweep": own_model(grid, uv, spray, lists=False)}
        first = {}
        for k, m in models.items():
            t0 = time.process_time()
            for b in batches:
                m.accumulate(b, dt)
            first[k] = time.process_time() - t0
        equal = all(np.array_equal(models["cull"].dose, m.dose) for m in models.values())
        act = {k: models[k]._geo.n_act / max(models[k]._geo.n_slots - 1, 1)
               for k in ("cull", "no cull")}
        sub = batches if name in ("paper20", "rooms30") else batches[:64]
        t = {k: time_calls(m, sub, dt, min_time) for k, m in models.items()}
        print(f"{name:10s} {models['cull'].n_targets:6d} {len(grid.boxes):5d} "
              f"{act['cull']:11.0f} {1 - act['cull'] / act['no cull']:6.0%}  "
              f"{first['cull']:8.2f} {first['no cull']:8.2f} {first['sweep']:8.2f}  "
              f"{t['cull'] * 1e6:8.1f} {t['no cull'] * 1e6:8.1f} {t['sweep'] * 1e6:9.1f}  "
              f"{t['no cull'] / t['cull']:11.2f}x {t['sweep'] / t['cull']:9.1f}x  {equal}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short run")
    args = ap.parse_args()
    min_time = 0.1 if args.quick else 1.0
    rng = np.random.default_rng(0)
    dt = 1.0 / 60.0
    uv = UVConfig()
    print("accumulate(4 positions), CPU microseconds per call (median of 5)")
    print(f"{'map':8s} {'stream':6s} {'spray':5s} {'T':>4s} {'B':>3s}  {'lists':>7s} "
          f"{'sweep':>7s} {'numpy':>9s}  {'sweep/lists':>11s} {'numpy/lists':>11s}  max|diff|")
    for name in ("paper20", "rooms30"):
        grid = builtin_maps()[name]
        free = grid.free_centers()
        streams = {
            "walk": walk(grid, rng, 256),
            "random": free[rng.integers(len(free), size=(256, 4))]
            + rng.uniform(-0.3, 0.3, (256, 4, 2)),
        }
        for stream, batches in streams.items():
            for spray_on in (False, True):
                spray = SprayConfig(enabled=spray_on)
                fast = DoseModel(grid, uv, spray)
                sweep = own_model(grid, uv, spray, lists=False)
                ref = DoseModel(grid, uv, spray, backend="numpy")
                for b in batches[:6]:
                    for m in (fast, sweep, ref):
                        m.accumulate(b, dt)
                diff = max(float(np.abs(fast.dose - ref.dose).max()),
                           float(np.abs(sweep.dose - ref.dose).max()),
                           float(np.abs(fast.deposit - ref.deposit).max()))
                t_fast = time_calls(fast, batches, dt, min_time)
                t_sweep = time_calls(sweep, batches, dt, min_time)
                t_ref = time_calls(ref, batches[:3], dt, min_time / 4)
                print(f"{name:8s} {stream:6s} {str(spray_on):5s} {fast.n_targets:4d} "
                      f"{len(grid.boxes):3d}  {t_fast * 1e6:7.2f} {t_sweep * 1e6:7.2f} "
                      f"{t_ref * 1e6:9.0f}  {t_sweep / t_fast:10.1f}x {t_ref / t_fast:10.0f}x"
                      f"  {diff:.1e}")
    shadow_cull_rows(rng, min_time, large=not args.quick)


if __name__ == "__main__":
    main()
