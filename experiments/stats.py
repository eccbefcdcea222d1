"""Interval estimates over tasks and runs, in the sense of rliable (Agarwal et al., "Deep
Reinforcement Learning at the Edge of the Statistical Precipice", NeurIPS 2021). numpy only.

Scores come as a *runs x tasks* collection: either a 2-D array ``(n_runs, n_tasks)`` (the
layout of rliable) or a mapping ``task -> sequence of run scores``, which may hold a
different number of runs per task (a deterministic planner has one seed per task, a
stochastic one three). Every score must be finite.

* :func:`iqm`: the interquartile mean, rliable's ``aggregate_iqm``: the 25 % trimmed mean
  (``scipy.stats.trim_mean(x, 0.25)``: the lowest and the highest ``floor(0.25 n)`` values
  dropped) of all runs of all tasks pooled, so every run weighs the same.
* :func:`mean`: rliable's ``aggregate_mean``: the mean over tasks of each task's mean over
  its runs, so every task weighs the same. On a rectangular array both equal rliable's.
* :func:`interval_estimates`: IQM and mean with stratified bootstrap confidence intervals:
  each replicate resamples the runs of every task with replacement *within* that task
  (independently per task, as many as the task has), the statistic is recomputed, and the
  interval is the percentile interval of the replicates (``np.percentile``, linear
  interpolation, at ``(1 - confidence) / 2`` and ``(1 + confidence) / 2``).
* :func:`probability_of_improvement`: P(X > Y): per task the Mann-Whitney statistic
  ``P(x > y) + 0.5 P(x = y)`` over all pairs of a run of X and a run of Y on that task,
  averaged over the tasks both have; :func:`poi_interval` adds its stratified bootstrap
  interval (X and Y resampled independently, each within each task).
* :func:`performance_profile`: the score distribution, the fraction of all runs with a score
  ``> tau`` for every ``tau`` of a grid, with a bootstrap band per ``tau``.
* :func:`wilson_interval`: the Wilson score interval of a success rate k / n.
* :func:`variance_decomposition`: the shares of the total sum of squares of a complete
  crossed planner x executor x task design (one value per cell).

Randomness and rliable: every bootstrap draws from a fresh ``numpy.random.RandomState(seed)``
(the legacy generator, whose stream numpy keeps fixed across versions). rliable 1.2.0
resamples with ``np.random.choice(n_runs, (n_runs, n_tasks))`` per replicate from numpy's
global legacy state; this module draws the same integers in the same order (one
``randint(0, n_runs_of_task)`` per run slot, replicate after replicate, X's block before Y's
for P(X > Y)), so on a rectangular array, after ``np.random.seed(seed)``, rliable's
``get_interval_estimates(..., method="percentile")`` gives the same intervals as this
module with ``seed`` (``bench/stats_check.py`` shows it to 1e-12). With unequal runs per
task the same rule draws ``randint(0, n_t)`` for the ``n_t`` run slots of task ``t``.
Each call starts its own stream, so a method's interval does not depend on which other
methods are in the results.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from itertools import product
from statistics import NormalDist
from typing import Any

import numpy as np

__all__ = [
    "DEFAULT_REPS",
    "Estimate",
    "RaggedScores",
    "interval_estimates",
    "iqm",
    "mean",
    "performance_profile",
    "poi_interval",
    "probability_of_improvement",
    "ragged",
    "variance_decomposition",
    "wilson_interval",
]

DEFAULT_REPS = 2000
STATISTICS = ("iqm", "mean")


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its confidence interval ``[lo, hi]``."""

    point: float
    lo: float
    hi: float

    def overlaps(self, other: Estimate) -> bool:
        """True when the two intervals share a point (the difference is not resolved)."""
        return self.lo <= other.hi and other.lo <= self.hi


@dataclass(frozen=True)
class RaggedScores:
    """Runs x tasks scores with a possibly different number of runs per task.

    ``values`` is ``(max_runs, n_tasks)``, NaN below each task's runs; ``counts[t]`` is the
    number of runs of task ``tasks[t]`` (>= 1).
    """

    tasks: tuple[Any, ...]
    values: np.ndarray
    counts: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        """``(max_runs, n_tasks)`` booleans: True where a run is."""
        return np.arange(self.values.shape[0])[:, None] < self.counts[None, :]

    @property
    def n_runs(self) -> int:
        return int(self.counts.sum())

    def pooled(self) -> np.ndarray:
        """Every run's score, task by task (column-major over the mask)."""
        return self.values.T[self.mask.T]

    def subset(self, tasks: Sequence[Any]) -> RaggedScores:
        """The same scores restricted to ``tasks`` (in that order)."""
        idx = [self.tasks.index(t) for t in tasks]
        counts = self.counts[idx]
        rows = int(counts.max()) if len(idx) else 0
        return RaggedScores(tuple(tasks), self.values[:rows, idx], counts)


def ragged(scores: Any) -> RaggedScores:
    """``scores`` (a 2-D runs x tasks array, a mapping task -> run scores, or a
    :class:`RaggedScores`) as :class:`RaggedScores`.

    Raises:
        ValueError: no task, a task without runs, a non-finite score, or an array that is
            not 2-D.
    """
    if isinstance(scores, RaggedScores):
        return scores
    if isinstance(scores, Mapping):
        tasks = tuple(scores)
        cols = [np.asarray(scores[t], dtype=float).ravel() for t in tasks]
        for t, c in zip(tasks, cols, strict=True):
            if c.size == 0:
                raise ValueError(f"scores: task {t!r} has no runs")
        if not cols:
            raise ValueError("scores: no task")
        counts = np.array([c.size for c in cols], dtype=np.int64)
        values = np.full((int(counts.max()), len(cols)), np.nan)
        for j, c in enumerate(cols):
            values[: c.size, j] = c
    else:
        arr = np.asarray(scores, dtype=float)
        if arr.ndim != 2:
            raise ValueError(f"scores must be a 2-D runs x tasks array or a mapping task -> "
                             f"runs, got an array of shape {arr.shape}")
        if arr.shape[0] == 0 or arr.shape[1] == 0:
            raise ValueError(f"scores: no runs or no task (shape {arr.shape})")
        tasks = tuple(range(arr.shape[1]))
        values = arr.copy()
        counts = np.full(arr.shape[1], arr.shape[0], dtype=np.int64)
    r = RaggedScores(tasks, values, counts)
    if not np.all(np.isfinite(r.pooled())):
        raise ValueError("scores must be finite (NaN or inf found)")
    return r


# ----------------------------------------------------------------------------- point estimates
def _trim_mean(x: np.ndarray) -> np.ndarray:
    """scipy.stats.trim_mean(x, 0.25) along the last axis: the lowest and the highest
    ``int(0.25 n)`` values dropped (found by partition, as scipy does)."""
    n = x.shape[-1]
    cut = int(0.25 * n)
    if cut == 0:
        return x.mean(axis=-1)
    part = np.partition(x, (cut, n - cut - 1), axis=-1)
    return part[..., cut: n - cut].mean(axis=-1)


def iqm(scores: Any) -> float:
    """Interquartile mean of all runs of all tasks pooled (module docstring)."""
    return float(_trim_mean(ragged(scores).pooled()))


def mean(scores: Any) -> float:
    """Mean over tasks of the per-task mean over runs (module docstring)."""
    r = ragged(scores)
    return float(np.mean(np.nansum(r.values, axis=0) / r.counts))


# ----------------------------------------------------------------------------- bootstrap
def _draw(rs: np.random.RandomState, highs: np.ndarray, reps: int) -> np.ndarray:
    """``reps`` replicates of run indices: ``randint(0, highs)`` per slot, replicate after
    replicate in C order (the stream rliable's ``np.random.choice`` per replicate draws).
    One high for every slot takes numpy's scalar path (the same integers, faster)."""
    highs = np.asarray(highs)
    if highs.size and np.all(highs == highs.flat[0]):
        return rs.randint(0, int(highs.flat[0]), size=(reps, *highs.shape))
    return rs.randint(0, np.broadcast_to(highs, (reps, *highs.shape)))


@lru_cache(maxsize=16)
def _indices(counts: tuple[int, ...], reps: int, seed: int) -> np.ndarray:
    """The run indices of a one-sample bootstrap: (reps, max(counts), len(counts)) from a
    fresh ``RandomState(seed)`` (cached: every score of one method draws the same)."""
    c = np.asarray(counts, dtype=np.int64)
    highs = np.broadcast_to(c[None, :], (int(c.max()), c.size))
    idx = _draw(np.random.RandomState(seed), highs, reps)
    idx.setflags(write=False)
    return idx


@lru_cache(maxsize=16)
def _pair_indices(cx: tuple[int, ...], cy: tuple[int, ...], reps: int, seed: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The run indices of a two-sample bootstrap (X's block, then Y's, per replicate)."""
    rs = np.random.RandomState(seed)
    ax, ay = np.asarray(cx, dtype=np.int64), np.asarray(cy, dtype=np.int64)
    hx = np.broadcast_to(ax[None, :], (int(ax.max()), ax.size))
    hy = np.broadcast_to(ay[None, :], (int(ay.max()), ay.size))
    if np.all(ax == ax[0]) and np.all(ay == ay[0]):  # scalar draws, replicate by replicate
        ix = np.empty((reps, *hx.shape), dtype=np.int64)
        iy = np.empty((reps, *hy.shape), dtype=np.int64)
        for b in range(reps):
            ix[b] = rs.randint(0, int(ax[0]), size=hx.shape)
            iy[b] = rs.randint(0, int(ay[0]), size=hy.shape)
    else:
        idx = _draw(rs, np.concatenate([hx.ravel(), hy.ravel()]), reps)
        ix = idx[:, : hx.size].reshape(reps, *hx.shape)
        iy = idx[:, hx.size:].reshape(reps, *hy.shape)
    ix.setflags(write=False)
    iy.setflags(write=False)
    return ix, iy


def _resampled(r: RaggedScores, idx: np.ndarray) -> np.ndarray:
    """(reps, max_runs, n_tasks) resampled scores (NaN in the padding) from run indices."""
    m = r.values.shape[1]
    out = np.take(r.values.ravel(), idx * m + np.arange(m))
    return np.where(r.mask[None], out, np.nan)


def _stat_values(res: np.ndarray, mask: np.ndarray, counts: np.ndarray, stat: str
                 ) -> np.ndarray:
    """A statistic of every replicate of (reps, max_runs, n_tasks) resampled scores."""
    if stat == "mean":
        return (np.nansum(res, axis=1) / counts[None, :]).mean(axis=1)
    if stat == "iqm":
        flat = res.transpose(0, 2, 1)[:, mask.T]  # (reps, n_runs) in pooled order
        return _trim_mean(flat)
    raise ValueError(f"statistic must be one of {STATISTICS}, got {stat!r}")


def _percentiles(values: np.ndarray, confidence: float) -> tuple[float, float]:
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.percentile(values, [100 * alpha, 100 * (1.0 - alpha)], axis=0)
    return float(lo), float(hi)


def _check(reps: int, confidence: float) -> None:
    if not isinstance(reps, int) or isinstance(reps, bool) or reps < 1:
        raise ValueError(f"reps must be a positive integer, got {reps!r}")
    if not (isinstance(confidence, int | float) and 0.0 < confidence < 1.0):
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")


def interval_estimates(
    scores: Any,
    statistics: Sequence[str] = STATISTICS,
    reps: int = DEFAULT_REPS,
    confidence: float = 0.95,
    seed: int = 0,
) -> dict[str, Estimate]:
    """Point estimates and stratified bootstrap percentile intervals of ``statistics``
    (``"iqm"``, ``"mean"``) of ``scores``; every statistic is computed on the same
    ``reps`` replicates drawn from ``RandomState(seed)`` (module docstring)."""
    _check(reps, confidence)
    r = ragged(scores)
    for s in statistics:
        if s not in STATISTICS:
            raise ValueError(f"statistics must be among {STATISTICS}, got {s!r}")
    res = _resampled(r, _indices(tuple(int(c) for c in r.counts), reps, seed))
    point = {"iqm": iqm, "mean": mean}
    out = {}
    for s in statistics:
        lo, hi = _percentiles(_stat_values(res, r.mask, r.counts, s), confidence)
        out[s] = Estimate(point[s](r), lo, hi)
    return out


def _common(x: RaggedScores, y: RaggedScores) -> tuple[RaggedScores, RaggedScores]:
    common = [t for t in x.tasks if t in set(y.tasks)]
    if not common:
        raise ValueError("probability of improvement: X and Y share no task")
    return x.subset(common), y.subset(common)


def _poi_values(xv: np.ndarray, xm: np.ndarray, yv: np.ndarray, ym: np.ndarray,
                xc: np.ndarray, yc: np.ndarray) -> np.ndarray:
    """P(X > Y) of (..., runs, tasks) score arrays with run masks, averaged over tasks."""
    # sign(x - y) is +1, 0, -1 exactly when x > y, x = y, x < y (finite floats), so
    # P(x > y) + 0.5 P(x = y) = 0.5 + 0.5 mean(sign(x - y)) over the pairs of runs
    d = np.sign(xv[..., :, None, :] - yv[..., None, :, :])
    if not (xm.all() and ym.all()):
        d = d * (xm[:, None, :] & ym[None, :, :])
    return (0.5 + 0.5 * d.sum(axis=(-3, -2)) / (xc * yc)).mean(axis=-1)


def probability_of_improvement(x: Any, y: Any) -> float:
    """P(X > Y): per task P(x > y) + 0.5 P(x = y) over all pairs of runs, averaged over the
    tasks X and Y share (module docstring). Raises ValueError if they share none."""
    rx, ry = _common(ragged(x), ragged(y))
    return float(_poi_values(np.nan_to_num(rx.values), rx.mask, np.nan_to_num(ry.values),
                             ry.mask, rx.counts, ry.counts))


def poi_interval(
    x: Any, y: Any, reps: int = DEFAULT_REPS, confidence: float = 0.95, seed: int = 0
) -> Estimate:
    """:func:`probability_of_improvement` with its stratified bootstrap percentile interval:
    per replicate X's runs are resampled within each shared task, then Y's (one stream from
    ``RandomState(seed)``, X's block first, as rliable's StratifiedIndependentBootstrap)."""
    _check(reps, confidence)
    rx, ry = _common(ragged(x), ragged(y))
    ix, iy = _pair_indices(tuple(int(c) for c in rx.counts),
                           tuple(int(c) for c in ry.counts), reps, seed)
    xs = np.nan_to_num(_resampled(rx, ix))
    ys = np.nan_to_num(_resampled(ry, iy))
    vals = np.empty(reps)
    step = max(1, 2_000_000 // max(1, rx.values.size * ry.values.shape[0]))
    for a in range(0, reps, step):  # chunks bound the (reps, nx, ny, tasks) comparison
        vals[a: a + step] = _poi_values(xs[a: a + step], rx.mask, ys[a: a + step], ry.mask,
                                        rx.counts, ry.counts)
    lo, hi = _percentiles(vals, confidence)
    return Estimate(probability_of_improvement(rx, ry), lo, hi)


def performance_profile(
    scores: Any,
    taus: Sequence[float] | np.ndarray,
    reps: int = DEFAULT_REPS,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The score distribution of ``scores`` on ``taus``: ``(profile, lo, hi)``, each of
    ``len(taus)``; ``profile[i]`` is the fraction of all runs (pooled) with a score
    ``> taus[i]`` (rliable's ``score_distributions``), ``lo``/``hi`` its stratified
    bootstrap percentile band."""
    _check(reps, confidence)
    r = ragged(scores)
    t = np.asarray(taus, dtype=float).ravel()
    if t.size == 0 or not np.all(np.isfinite(t)):
        raise ValueError("taus must be a non-empty sequence of finite numbers")
    pooled = r.pooled()
    profile = (pooled[:, None] > t[None, :]).mean(axis=0)
    res = _resampled(r, _indices(tuple(int(c) for c in r.counts), reps, seed))
    flat = res.transpose(0, 2, 1)[:, r.mask.T]  # (reps, n_runs)
    boot = (flat[:, :, None] > t[None, None, :]).mean(axis=1)  # (reps, n_taus)
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.percentile(boot, [100 * alpha, 100 * (1.0 - alpha)], axis=0)
    return profile, lo, hi


# ----------------------------------------------------------------------------- success rate
def _z(confidence: float) -> float:
    """The standard normal quantile at (1 + confidence) / 2."""
    return NormalDist().inv_cdf((1.0 + confidence) / 2.0)


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a success rate ``k / n``:
    ``(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)``, z the normal quantile at
    ``(1 + confidence) / 2``. Raises ValueError unless ``0 <= k <= n`` and ``n >= 1``."""
    if not (isinstance(n, int) and isinstance(k, int)) or n < 1 or not 0 <= k <= n:
        raise ValueError(f"need integers 0 <= k <= n and n >= 1, got k={k!r}, n={n!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    z = _z(confidence)
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n))
    lo = 0.0 if k == 0 else max(0.0, centre - half)  # exact ends (no rounding residue)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


# ----------------------------------------------------------------------------- variance
VARIANCE_SOURCES = ("planner", "executor", "planner x executor", "task", "residual")


def variance_decomposition(cells: Mapping[tuple[Any, Any, Any], float]) -> dict[str, Any]:
    """Sums of squares of a complete crossed planner x executor x task design with one value
    per cell (``cells[(planner, executor, task)]``, e.g. the mean over a cell's runs).

    Classic main-effect and two-way sums of squares around the grand mean ``m``::

        SS_planner  = E T sum_p (m_p - m)^2      SS_executor = P T sum_e (m_e - m)^2
        SS_task     = P E sum_t (m_t - m)^2
        SS_pxe      = T sum_pe (m_pe - m_p - m_e + m)^2
        SS_residual = SS_total - the four above  (= task x planner, task x executor and
                                                 the three-way interaction)

    Returns ``{"ss": {source: SS}, "share": {source: SS / SS_total} (None when SS_total is
    0), "total": SS_total, "levels": (planners, executors, tasks)}`` with sources
    :data:`VARIANCE_SOURCES`.

    Raises:
        ValueError: a missing cell (the design must be complete) or a non-finite value.
    """
    planners = list(dict.fromkeys(k[0] for k in cells))
    executors = list(dict.fromkeys(k[1] for k in cells))
    tasks = list(dict.fromkeys(k[2] for k in cells))
    if not cells:
        raise ValueError("variance_decomposition: no cell")
    y = np.empty((len(planners), len(executors), len(tasks)))
    for (a, p), (b, e), (c, t) in product(enumerate(planners), enumerate(executors),
                                          enumerate(tasks)):
        if (p, e, t) not in cells:
            raise ValueError(f"variance_decomposition: the design is incomplete, no cell "
                             f"({p!r}, {e!r}, {t!r})")
        y[a, b, c] = float(cells[(p, e, t)])
    if not np.all(np.isfinite(y)):
        raise ValueError("variance_decomposition: values must be finite")
    n_p, n_e, n_t = y.shape
    m = y.mean()
    mp, me, mt = y.mean(axis=(1, 2)), y.mean(axis=(0, 2)), y.mean(axis=(0, 1))
    mpe = y.mean(axis=2)
    ss = {
        "planner": n_e * n_t * float(((mp - m) ** 2).sum()),
        "executor": n_p * n_t * float(((me - m) ** 2).sum()),
        "planner x executor": n_t * float(((mpe - mp[:, None] - me[None, :] + m) ** 2).sum()),
        "task": n_p * n_e * float(((mt - m) ** 2).sum()),
    }
    total = float(((y - m) ** 2).sum())
    ss["residual"] = max(0.0, total - sum(ss.values()))
    share = {k: (v / total if total > 0 else None) for k, v in ss.items()}
    return {"ss": ss, "share": share, "total": total,
            "levels": (planners, executors, tasks)}
