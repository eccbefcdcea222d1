"""experiments.stats against closed forms and brute force (always), and against rliable 1.2.0
when it is importable (the ``stats`` extra), via bench/stats_check.py."""

from __future__ import annotations

import importlib.util
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps

from experiments import stats

ROOT = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------- point estimates
def test_iqm_is_the_25_percent_trimmed_mean_of_all_runs_pooled():
    x = np.array([[1.0, 100.0], [2.0, 3.0], [4.0, -50.0], [5.0, 6.0]])  # 8 runs: drop 2 + 2
    assert stats.iqm(x) == pytest.approx(np.mean([2.0, 3.0, 4.0, 5.0]))
    assert stats.iqm(x) == pytest.approx(sps.trim_mean(x, 0.25, axis=None))
    # 6 runs: floor(1.5) = 1 cut from each end
    assert stats.iqm({"a": [1, 2, 3], "b": [10, 20, 30]}) == pytest.approx(
        np.mean([2, 3, 10, 20]))


def test_mean_weighs_tasks_equally_with_unequal_runs():
    assert stats.mean({"a": [1.0, 2.0, 3.0], "b": [10.0]}) == pytest.approx((2.0 + 10.0) / 2)
    x = np.arange(12.0).reshape(3, 4)
    assert stats.mean(x) == pytest.approx(x.mean())


def test_bad_scores_are_rejected_by_name():
    with pytest.raises(ValueError, match="finite"):
        stats.iqm({"a": [1.0, float("nan")]})
    with pytest.raises(ValueError, match="no runs"):
        stats.mean({"a": []})
    with pytest.raises(ValueError, match="2-D"):
        stats.iqm(np.zeros(3))
    with pytest.raises(ValueError, match="reps"):
        stats.interval_estimates({"a": [1.0]}, reps=0)
    with pytest.raises(ValueError, match="confidence"):
        stats.interval_estimates({"a": [1.0]}, confidence=1.0)
    with pytest.raises(ValueError, match="share no task"):
        stats.probability_of_improvement({"a": [1.0]}, {"b": [1.0]})


# ----------------------------------------------------------------------------- bootstrap
def test_bootstrap_interval_of_a_constant_is_a_point():
    e = stats.interval_estimates({"a": [0.7, 0.7, 0.7], "b": [0.7]}, reps=300, seed=5)
    for k in ("iqm", "mean"):
        assert e[k].point == e[k].lo == e[k].hi == pytest.approx(0.7)


def test_stratified_bootstrap_keeps_task_means_apart():
    # one run per task: resampling within a task cannot change anything, so the interval
    # is a point even though the tasks differ (a pooled bootstrap would not be)
    e = stats.interval_estimates({"a": [0.0], "b": [1.0], "c": [0.5]}, reps=200)
    assert e["mean"].lo == e["mean"].hi == pytest.approx(0.5)


def test_bootstrap_matches_a_brute_force_enumeration_in_distribution():
    # 2 tasks x 2 runs: the replicate mean takes 9 equally likely-weighted values; the
    # bootstrap's 2.5 / 97.5 percentiles must fall inside the support, and the mean of the
    # replicates must approach the exact bootstrap expectation (= the sample mean)
    x = {"a": [0.0, 1.0], "b": [2.0, 4.0]}
    support = sorted({(a1 + a2) / 4 + (b1 + b2) / 4
                      for a1, a2 in itertools.product(x["a"], repeat=2)
                      for b1, b2 in itertools.product(x["b"], repeat=2)})
    e = stats.interval_estimates(x, ("mean",), reps=4000, seed=1)["mean"]
    assert support[0] <= e.lo <= e.point <= e.hi <= support[-1]
    assert e.point == pytest.approx(1.75)
    # exact percentiles of the exact bootstrap distribution (16 equally likely resamples)
    vals = sorted((a1 + a2) / 4 + (b1 + b2) / 4
                  for a1, a2 in itertools.product(x["a"], repeat=2)
                  for b1, b2 in itertools.product(x["b"], repeat=2))
    assert e.lo == pytest.approx(vals[0], abs=0.26) and e.hi == pytest.approx(vals[-1], abs=0.26)


def test_bootstrap_is_deterministic_and_seed_dependent():
    rng = np.random.default_rng(0)
    x = {t: rng.random(3) for t in "abcdef"}
    a = stats.interval_estimates(x, reps=500, seed=9)
    b = stats.interval_estimates(x, reps=500, seed=9)
    c = stats.interval_estimates(x, reps=500, seed=10)
    assert a == b and a != c


def test_the_resampling_stream_is_rliables_choice_per_replicate():
    # rliable: np.random.choice(n_runs, (n_runs, n_tasks)) per replicate from the global
    # legacy state; the module's one block draw must be those integers
    rs = np.random.RandomState(4)
    per_rep = np.stack([rs.choice(3, (3, 5), replace=True) for _ in range(7)])
    block = stats._draw(np.random.RandomState(4), np.full((3, 5), 3), 7)
    assert np.array_equal(per_rep, block)


# ----------------------------------------------------------------------------- improvement
def test_probability_of_improvement_closed_forms():
    assert stats.probability_of_improvement({"a": [2, 3]}, {"a": [0, 1]}) == 1.0
    assert stats.probability_of_improvement({"a": [0, 1]}, {"a": [2, 3]}) == 0.0
    assert stats.probability_of_improvement({"a": [1, 1]}, {"a": [1]}) == 0.5
    # hand count: x = [1, 3], y = [2, 3]: pairs (1,2) 0, (1,3) 0, (3,2) 1, (3,3) 0.5 -> 1.5/4
    # second task only in x: ignored
    p = stats.probability_of_improvement({"a": [1, 3], "z": [9]}, {"a": [2, 3], "b": [0]})
    assert p == pytest.approx(1.5 / 4)
    # equals the Mann-Whitney U of scipy / (nx ny), averaged over tasks
    rng = np.random.default_rng(3)
    x, y = rng.integers(0, 4, (5, 3)).astype(float), rng.integers(0, 4, (4, 3)).astype(float)
    u = [sps.mannwhitneyu(x[:, t], y[:, t], alternative="greater").statistic / 20
         for t in range(3)]
    assert stats.probability_of_improvement(x, y) == pytest.approx(np.mean(u))


def test_poi_interval_of_a_dominating_method_is_one():
    e = stats.poi_interval({"a": [5, 6, 7], "b": [9]}, {"a": [1, 2], "b": [3, 4]}, reps=200)
    assert e.point == e.lo == e.hi == 1.0


# ----------------------------------------------------------------------------- profiles
def test_performance_profile_counts_runs_above_tau():
    x = {"a": [0.0, 0.5, 1.0], "b": [0.25]}
    taus = [-0.1, 0.0, 0.3, 0.99, 1.0]
    prof, lo, hi = stats.performance_profile(x, taus, reps=300)
    assert prof.tolist() == pytest.approx([1.0, 0.75, 0.5, 0.25, 0.0])
    assert np.all(lo <= prof + 1e-12) and np.all(prof <= hi + 1e-12)
    assert lo[0] == hi[0] == 1.0 and lo[-1] == hi[-1] == 0.0


# ----------------------------------------------------------------------------- Wilson
def test_wilson_interval_against_its_formula():
    z = 1.959963984540054
    for k, n in ((0, 1), (1, 3), (7, 10), (10, 10), (50, 200)):
        p = k / n
        c = (p + z * z / (2 * n)) / (1 + z * z / n)
        h = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        lo, hi = stats.wilson_interval(k, n)
        assert lo == pytest.approx(max(0.0, c - h), abs=1e-12)
        assert hi == pytest.approx(min(1.0, c + h), abs=1e-12)
    assert stats.wilson_interval(0, 10)[0] == 0.0 and stats.wilson_interval(10, 10)[1] == 1.0
    with pytest.raises(ValueError):
        stats.wilson_interval(4, 3)


# ----------------------------------------------------------------------------- variance
def test_variance_decomposition_on_a_2x2x2_design_by_hand():
    # y = planner effect (+-1) + executor effect (+-2) + interaction (+-0.5) + task (+-3)
    # + a task x planner term (+-0.25): every source orthogonal, so SS_source = 8 * effect^2
    cells = {}
    for (a, p), (b, e), (c, t) in itertools.product(
            enumerate("PQ"), enumerate("EF"), enumerate("TU")):
        sp, se, st = (1 if a else -1), (1 if b else -1), (1 if c else -1)
        cells[(p, e, t)] = 10 + 1.0 * sp + 2.0 * se + 0.5 * sp * se + 3.0 * st + 0.25 * sp * st
    d = stats.variance_decomposition(cells)
    assert d["ss"]["planner"] == pytest.approx(8 * 1.0)
    assert d["ss"]["executor"] == pytest.approx(8 * 4.0)
    assert d["ss"]["planner x executor"] == pytest.approx(8 * 0.25)
    assert d["ss"]["task"] == pytest.approx(8 * 9.0)
    assert d["ss"]["residual"] == pytest.approx(8 * 0.0625)
    total = 8 * (1 + 4 + 0.25 + 9 + 0.0625)
    assert d["total"] == pytest.approx(total)
    assert sum(d["share"].values()) == pytest.approx(1.0)
    assert d["share"]["task"] == pytest.approx(72 / total)


def test_variance_decomposition_needs_a_complete_design():
    with pytest.raises(ValueError, match="incomplete"):
        stats.variance_decomposition({("p", "e", "t"): 1.0, ("q", "f", "t"): 2.0})
    d = stats.variance_decomposition({("p", "e", "t"): 1.0, ("q", "e", "t"): 1.0})
    assert d["total"] == 0 and d["share"]["planner"] is None


# ----------------------------------------------------------------------------- rliable
def _stats_check():
    spec = importlib.util.spec_from_file_location("stats_check", ROOT / "bench" / "stats_check.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_same_intervals_as_rliable_with_the_same_seed():
    check = _stats_check()
    try:
        check.load_rliable()
    except ImportError:
        pytest.skip("rliable (the 'stats' extra) is not installed")
    rows = check.compare(seed=11, reps=150)
    assert len(rows) == 18
    for name, ours, theirs in rows:
        assert ours == pytest.approx(theirs, abs=1e-9), name
