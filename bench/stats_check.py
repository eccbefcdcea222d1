"""The project's interval code (experiments.stats) against rliable 1.2.0 on shared data.

A synthetic scores array (runs x tasks, fixed seed) and a second method's; for each
estimate the two values side by side with the absolute difference: IQM and mean with their
95 % stratified bootstrap percentile intervals, the probability of improvement with its
interval, and the score distribution (performance profile) with its band. rliable draws
its resamples from numpy's global legacy random state (``np.random.choice`` per replicate);
``experiments.stats`` draws the same integers from ``RandomState(seed)``, so after
``np.random.seed(seed)`` the two must agree to rounding (the check fails above 1e-6).

Run: ``PYTHONPATH=. python bench/stats_check.py`` (needs the ``stats`` extra: rliable,
arch < 8). Exits 1 when a difference exceeds the tolerance, 2 when rliable is missing.

rliable 1.2.0 pins arch < 8 (arch 8 dropped the ``random_state`` argument rliable passes),
and arch 7.x does not import under pandas >= 3 (``arch.univariate`` decorates with
``pandas.util._decorators.deprecate_kwarg``, whose first argument became the warning
class). :func:`load_rliable` therefore imports rliable with that decorator accepting the
pre-3 call for the duration of the import; only ``arch.univariate`` (unused here) is
affected, the bootstrap code is arch's own.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from typing import Any

import numpy as np

from experiments import stats

TOL = 1e-6


def load_rliable() -> tuple[Any, Any]:
    """``(rliable.library, rliable.metrics)``; ImportError when rliable or arch is missing."""
    import pandas.util._decorators as dec

    original = dec.deprecate_kwarg

    def compat(*args: Any, **kwargs: Any) -> Any:
        if args and isinstance(args[0], str):  # the pandas < 3 signature
            return original(FutureWarning, *args, **kwargs)
        return original(*args, **kwargs)

    dec.deprecate_kwarg = compat
    try:
        from rliable import library, metrics
    finally:
        dec.deprecate_kwarg = original
    return library, metrics


def _seed_rliable(seed: int) -> None:
    """Seed numpy's global legacy state, the one rliable's resampling draws from."""
    np.random.seed(seed)  # noqa: NPY002 - rliable reads the global state


def shared_data(seed: int = 2021, runs: int = 5, tasks: int = 12) -> dict[str, np.ndarray]:
    """Two methods' scores, runs x tasks, in [0, 1], with ties (0 = failed runs)."""
    rng = np.random.default_rng(seed)
    x = rng.beta(5, 2, size=(runs, tasks))
    y = rng.beta(4, 3, size=(runs - 1, tasks))
    x[rng.random(x.shape) < 0.1] = 0.0
    y[rng.random(y.shape) < 0.1] = 0.0
    y[:, 0] = x[: runs - 1, 0]  # one task where Y equals X run for run (ties)
    return {"x": x, "y": y}


def compare(seed: int = 3, reps: int = 2000) -> list[tuple[str, float, float]]:
    """``(name, ours, rliable's)`` for every estimate (module docstring)."""
    library, metrics = load_rliable()
    data = shared_data()
    x, y = data["x"], data["y"]
    out: list[tuple[str, float, float]] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, arr in data.items():
            _seed_rliable(seed)
            pe, ie = library.get_interval_estimates(
                {name: arr},
                lambda s: np.array([metrics.aggregate_iqm(s), metrics.aggregate_mean(s)]),
                method="percentile", reps=reps)
            ours = stats.interval_estimates(arr, reps=reps, seed=seed)
            for i, s in enumerate(("iqm", "mean")):
                e = ours[s]
                out += [(f"{name} {s}", e.point, float(pe[name][i])),
                        (f"{name} {s} lo", e.lo, float(ie[name][0, i])),
                        (f"{name} {s} hi", e.hi, float(ie[name][1, i]))]
        _seed_rliable(seed)
        pe, ie = library.get_interval_estimates(
            {"x>y": [x, y]}, metrics.probability_of_improvement, method="percentile",
            reps=reps)
        p = stats.poi_interval(x, y, reps=reps, seed=seed)
        out += [("P(x>y)", p.point, float(np.ravel(pe["x>y"])[0])),
                ("P(x>y) lo", p.lo, float(np.ravel(ie["x>y"])[0])),
                ("P(x>y) hi", p.hi, float(np.ravel(ie["x>y"])[1]))]
        taus = np.linspace(0.0, 1.0, 21)
        _seed_rliable(seed)
        prof, band = library.create_performance_profile({"x": x}, taus, reps=reps)
        mp, lo, hi = stats.performance_profile(x, taus, reps=reps, seed=seed)
        for what, a, b in (("profile", mp, prof["x"]), ("profile lo", lo, band["x"][0]),
                           ("profile hi", hi, band["x"][1])):
            k = int(np.argmax(np.abs(a - b)))
            out.append((f"x {what} (worst tau {taus[k]:.2f})", float(a[k]), float(b[k])))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--reps", type=int, default=2000)
    args = ap.parse_args(argv)
    try:
        rows = compare(args.seed, args.reps)
    except ImportError as e:
        print(f"rliable is not importable ({e}); install the 'stats' extra", file=sys.stderr)
        return 2
    print(f"shared data: x {shared_data()['x'].shape}, y {shared_data()['y'].shape} "
          f"(runs x tasks); seed {args.seed}, {args.reps} bootstrap replicates")
    print(f"{'estimate':34s} {'experiments.stats':>18s} {'rliable':>18s} {'|diff|':>10s}")
    worst = 0.0
    for name, ours, theirs in rows:
        d = abs(ours - theirs)
        worst = max(worst, d)
        print(f"{name:34s} {ours:18.12f} {theirs:18.12f} {d:10.2e}")
    ok = worst <= TOL
    print(f"largest difference {worst:.2e}: {'agree' if ok else 'DISAGREE'} "
          f"(tolerance {TOL:g})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
