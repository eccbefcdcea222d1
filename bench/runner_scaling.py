"""Runner scaling: wall time of one fixed sweep with 1 and with 2 local workers, in the same
run, and the speed-up (target >= 1.8x on 2 free cores).

The sweep uses real jobs (``experiments.evaluate.run_job``: plan, execute in the env, score)
when a probe job succeeds, else a CPU-bound fake job of fixed work (pure Python, the same
for every job), and says which. Both timings include starting the worker processes. The
rows of the two runs are also compared (timing fields aside): they must be identical. The
worker CPU time over wall time ("cores used") shows how many cores the run actually got on a
shared machine.

With real jobs every planner runs under the three default executors; jobs that differ only
in the executor share one plan (planned once per process). ``--reuse`` also times the same
sweep with that sharing defeated (every job plans anew, ``no_reuse_job``), side by side, and
checks that the rows agree (timing aside).

    .venv/bin/python bench/runner_scaling.py [--quick] [--fake] [--workers 2] [--reuse]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
import time
from pathlib import Path

from experiments.config import config_from_dict, expand_jobs
from experiments.runner import TIMING_FIELDS, run

# planner jobs take 0.05-0.5 s each here, so the sweep needs many of them to outweigh the
# ~2 s (CPU) a spawned worker spends on imports and its first job (numba caches, env, the
# optimum per map), which every worker pays once
REAL_METHODS = ["csa", "prm", "rrt*", "dijkstra", "astar", "theta*", "grid-optimal", "q-learning"]


def cpu_job(job) -> dict:
    """Fixed CPU work (no sleeping, no I/O), deterministic result."""
    n = int(os.environ.get("BENCH_FAKE_ITERS", "3000000"))
    acc = 0
    x = job.seed + 1
    for i in range(n):
        x = (x * 1103515245 + 12345) & 0x7FFFFFFF
        acc ^= x >> (i & 7)
    return {"success": True, "path_length": float(acc % 1000), "turns": 0, "plan_time_s": 0.0}


def no_reuse_job(job) -> dict:
    """``run_job`` with this process's plan cache emptied first: every job plans anew."""
    from experiments import evaluate

    evaluate._PLANS.clear()
    return evaluate.run_job(job)


def _config(methods: list[str], maps: list[str], seeds: int) -> dict:
    return {"name": "scaling", "seeds": list(range(seeds)), "maps": maps, "methods": methods}


def _probe_real() -> tuple[bool, str]:
    try:
        from experiments.evaluate import run_job
    except Exception as e:  # noqa: BLE001
        return False, f"experiments.evaluate not importable ({type(e).__name__}: {e})"
    job = expand_jobs(config_from_dict(_config(["astar"], ["paper20"], 1)))[0]
    try:
        row = run_job(job)
    except Exception as e:  # noqa: BLE001
        return False, f"probe job failed ({type(e).__name__}: {e})"
    if not row.get("success"):
        return False, f"probe job unsuccessful ({row.get('error')})"
    return True, "probe job ok"


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _rows(out: Path) -> dict:
    rows = {}
    for p in (out / "rows").glob("*.json"):
        r = json.loads(p.read_text())
        rows[p.stem] = {k: v for k, v in r.items() if k not in TIMING_FIELDS}
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a shorter sweep")
    ap.add_argument("--fake", action="store_true", help="use the CPU-bound fake job")
    ap.add_argument("--workers", type=int, default=2, help="the parallel run's workers")
    ap.add_argument("--reuse", action="store_true",
                    help="also time the sweep without plan sharing (real jobs only)")
    args = ap.parse_args()

    real, why = (False, "--fake given") if args.fake else _probe_real()
    if real:
        seeds = 3 if args.quick else 20
        cfg = config_from_dict(_config(REAL_METHODS, ["paper20", "rooms30"], seeds))
        fn, kind = None, "real jobs (experiments.evaluate.run_job)"
    else:
        os.environ["BENCH_FAKE_ITERS"] = "1500000" if args.quick else "3000000"
        cfg = config_from_dict(_config(["astar", "dijkstra"], ["paper20"], 4 if args.quick
                                       else 6))
        fn, kind = cpu_job, f"CPU-bound fake jobs ({why})"
    n = len(expand_jobs(cfg))
    print(f"sweep: {n} jobs, {kind}; cpu count {os.cpu_count()}")

    times, cores = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for w in (1, args.workers):
            out = Path(tmp) / f"w{w}"
            c0, d0 = _child_cpu(), time.process_time()
            t0 = time.perf_counter()
            s = run(cfg, out, workers=w, quiet=True, job_fn=fn)
            times[w] = time.perf_counter() - t0
            cpu, driver = _child_cpu() - c0, time.process_time() - d0
            cores[w] = cpu / times[w]
            print(f"  workers={w}: {times[w]:7.2f} s wall, {cpu:7.2f} s worker CPU, "
                  f"{driver:5.2f} s driver CPU (cores used {cores[w]:.2f}; {s['ran']} jobs, "
                  f"{s['failed']} errors)")
        same = _rows(Path(tmp) / "w1") == _rows(Path(tmp) / f"w{args.workers}")
    speedup = times[1] / times[args.workers]
    print(f"speed-up {args.workers} vs 1 workers: {speedup:.2f}x (target >= 1.8x); "
          f"rows identical (timing aside): {same}")
    gained = cores[args.workers] / cores[1]
    print(f"cores obtained {cores[args.workers]:.2f} vs {cores[1]:.2f} ({gained:.2f}x): "
          f"speed-up per core obtained {speedup / gained:.0%}")
    if args.reuse and real:
        with tempfile.TemporaryDirectory() as tmp:
            walls = {}
            for name, f in (("shared plans", None), ("every job plans", no_reuse_job)):
                out = Path(tmp) / name.replace(" ", "_")
                t0 = time.perf_counter()
                run(cfg, out, workers=args.workers, quiet=True, job_fn=f)
                walls[name] = time.perf_counter() - t0
                print(f"  {name}: {walls[name]:7.2f} s wall (workers={args.workers})")
            same = _rows(Path(tmp) / "shared_plans") == _rows(Path(tmp) / "every_job_plans")
        print(f"plan sharing: {walls['every job plans'] / walls['shared plans']:.2f}x faster; "
              f"rows identical (timing aside): {same}")
    if os.getloadavg()[0] > (os.cpu_count() or 1) - 0.5:
        print(f"note: load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs: other "
              "processes compete for the cores, the speed-up is bounded by what is free")


if __name__ == "__main__":
    main()
