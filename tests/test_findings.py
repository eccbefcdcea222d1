"""findings.md from rows whose answer is known by construction."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.findings import compute_findings, findings_markdown

PLANNERS = ("csa", "random-search", "csa-seeded", "astar")
EXECUTORS = ("raw", "spline", "adaptive", "constant-time", "dose-optimal")
EXEC_DOSE = {"raw": 0.2, "spline": 0.25, "adaptive": 0.5, "constant-time": 0.5,
             "dose-optimal": 0.7}


def _rows(n_tasks: int = 12, seeds=(0, 1, 2), fail=None):
    """Dose set by the executor (plus small noise), length by the planner; constant-time
    equals adaptive's dose exactly on the same plan."""
    rng = np.random.default_rng(0)
    rows = []
    for t in range(n_tasks):
        task = f"task{t}"
        opt = 10.0 + t
        for p_i, p in enumerate(PLANNERS):
            for seed in seeds if p != "astar" else (0,):
                noise = float(rng.uniform(-0.01, 0.01))
                length = opt * (1.0 + 0.01 * p_i + 0.001 * seed)
                for e in EXECUTORS:
                    ok = not (fail and (p, task, seed) in fail)
                    rows.append({
                        "method": p, "executor": e, "map": task, "seed": seed,
                        "success": ok, "key": f"{p}{e}{task}{seed}",
                        "path_length": length if ok else None, "optimal_length": opt,
                        "optimality_gap": length / opt - 1 if ok else None,
                        "travel_time_s": length / (1.0 if e != "adaptive" else 0.6),
                        "dose_sufficiency": EXEC_DOSE[e] + noise, "coverage": EXEC_DOSE[e],
                        "traj_turns": 2,
                    })
    return rows


def test_known_answers():
    f = compute_findings(_rows(fail={("csa", "task3", 1)}))
    dose = f["factors"][("dose", False)]
    assert dose["shares"]["executor"].point > 0.9
    assert dose["shares"]["planner"].point < 0.01
    assert dose["shares"]["executor - planner"].lo > 0  # distinguishable
    ratio, n = f["ratios"][("constant-time", "adaptive")]
    assert ratio.point == pytest.approx(1.0) and ratio.lo == pytest.approx(1.0)
    assert n == 3 * 3 * 12 + 12 - 1  # every successful pair of plans
    r2, _ = f["ratios"][("dose-optimal", "constant-time")]
    assert r2.lo > 1.3
    gap = f["plans"]["astar"]["median_gap"]
    assert gap == pytest.approx(0.03)
    assert all(d["below_optimum"] == 0 for d in f["plans"].values())
    assert f["plans"]["csa"]["n_failed"] == 1 and f["plans"]["csa"]["n_plans"] == 36
    # csa (index 0) is shorter than random-search (index 1) on every run
    p = f["cuckoo"][("csa", "random-search")]
    assert p.point > 0.95 and p.lo > 0.5
    k, n, (lo, hi) = f["success"][("csa", "adaptive")]
    assert (k, n) == (35, 36) and lo < 35 / 36 < hi


def test_markdown_says_what_is_not_distinguishable():
    text = findings_markdown(_rows(n_tasks=6), source="synthetic")
    line = next(ln for ln in text.splitlines() if ln.startswith("| constant-time / adaptive"))
    assert "not distinguishable" in line
    line = next(ln for ln in text.splitlines() if ln.startswith("| dose-optimal / constant"))
    assert "| distinguishable |" in line
    assert "`synthetic`" in text
