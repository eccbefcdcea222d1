"""findings.md: what a navigation run says, each number with its 95 % interval
(``disinfect findings DIR``; docs/findings.md is this file for the suite's test split).

Every finding is computed from the rows of one results directory, with the interval code of
:mod:`experiments.stats` (stratified bootstrap over runs within tasks; a task is one value
of the ``map`` column) and the per-task scores of :mod:`experiments.scores`. A comparison is
called *distinguishable* only when its interval excludes the value of no difference (0.5
for a probability of improvement, 1 for a ratio, 0 for a difference of shares); otherwise
the text says "not distinguishable". The findings:

1. **Which factor decides disinfection**: the variance decomposition of the dose and
   coverage scores over the complete planner x executor x task grid (learners aside), with
   intervals from a bootstrap over tasks, and the executor share minus the planner share.
2. **Adaptive speed against the same time spent uniformly**: the dose score of the
   executors pooled over planners; the ratio of dose sufficiency ``constant-time /
   adaptive`` and ``dose-optimal / constant-time`` on the same plan (per planner, task and
   seed, IQM over them), and the probability that one executor's run beats the other's.
3. **Path length against the exact optimum**: per planner, the optimality gap
   (``path_length / optimal_length - 1``, ``optimal_length`` the exact continuous optimum
   at the robot's clearance) on the median task and its IQM length score; how many plans
   fall below the optimum (0 if the reference is what it says).
4. **Do the cuckoo operators help**: ``csa`` against ``random-search`` (same encoding,
   fitness and budget, no Levy flight or discovery) and ``csa-seeded`` (the Dijkstra nest of
   Algorithm 1) against ``csa``, by the probability of a shorter plan.
5. **Success**: per method (planners under ``adaptive``, learners as they drive), the
   success rate with n and its Wilson interval.

Plan-level findings (3, 4) use one row per plan (method, task, seed), the ``raw`` executor's
row when there is one: a plan does not depend on the executor. A plan that failed
(``path_length`` missing) scores 0 there.
"""

from __future__ import annotations

import math
import statistics as _st
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from experiments.factorial import complete_grid
from experiments.scores import grouped_scores
from experiments.stats import (
    Estimate,
    interval_estimates,
    poi_interval,
    variance_decomposition,
    wilson_interval,
)
from experiments.suite_board import board, format_estimate

__all__ = ["compute_findings", "findings_markdown"]

REPS = 2000
TASK_REPS = 300  # bootstrap over tasks of the variance shares (a full decomposition each)
POLICY = "policy"


def _num(x: Any) -> float | None:
    if isinstance(x, bool) or not isinstance(x, int | float):
        return None
    v = float(x)
    return v if math.isfinite(v) else None


def _fmt(e: Estimate | None, digits: int = 3, pct: bool = False) -> str:
    if e is None:
        return "n/a"
    k = 100.0 if pct else 1.0
    unit = " %" if pct else ""
    return f"{e.point * k:.{digits}f} [{e.lo * k:.{digits}f}, {e.hi * k:.{digits}f}]{unit}"


def _verdict(e: Estimate | None, null: float) -> str:
    if e is None:
        return "no data"
    if e.lo > null or e.hi < null:
        return "distinguishable"
    return "not distinguishable"


# ----------------------------------------------------------------------------- 1: factors
def _cell_means(rows: Sequence[Mapping[str, Any]], score: str,
                finished: bool = False) -> dict[tuple, float]:
    """(planner, executor, task) -> mean score over the cell's runs (learners aside);
    ``finished``: over its successful runs only (a cell without one is missing)."""
    if finished:
        rows = [r for r in rows if r.get("success") is True]
    groups = grouped_scores(rows)
    cells: dict[tuple, float] = {}
    for (method, executor), g in groups.items():
        if executor == POLICY:
            continue
        for task, runs in g["scores"][score].items():
            cells[(method, executor, task)] = float(np.mean(runs))
    return cells


def _shares(rows: Sequence[Mapping[str, Any]], score: str, seed: int,
            finished: bool = False) -> dict[str, Any] | None:
    allc = _cell_means(rows, score, finished)
    planners, executors, tasks, dropped = complete_grid(
        set(allc), sorted({k[0] for k in allc}), sorted({k[1] for k in allc}),
        sorted({k[2] for k in allc}))
    if not tasks:
        return None
    cells = {(p, e, t): allc[(p, e, t)] for p in planners for e in executors for t in tasks}
    point = variance_decomposition(cells)
    if point["total"] <= 0:
        return None
    by_task = {t: [(p, e, cells[(p, e, t)]) for p in planners for e in executors]
               for t in tasks}
    rng = np.random.RandomState(seed)
    sources = list(point["share"])
    boot = {s: [] for s in (*sources, "executor - planner")}
    for _ in range(TASK_REPS):
        pick = rng.randint(0, len(tasks), len(tasks))
        res = {(p, e, (i, tasks[j])): v
               for i, j in enumerate(pick) for p, e, v in by_task[tasks[j]]}
        d = variance_decomposition(res)
        if d["total"] <= 0:
            continue
        for s in sources:
            boot[s].append(d["share"][s])
        boot["executor - planner"].append(d["share"]["executor"] - d["share"]["planner"])
    pt = dict(point["share"])
    pt["executor - planner"] = pt["executor"] - pt["planner"]
    est = {s: Estimate(pt[s], float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5)))
           for s, v in boot.items() if v}
    levels = point["levels"]
    return {"shares": est, "dropped": [f"{a} {b}" for a, b in dropped], "planners": len(levels[0]),
            "executors": len(levels[1]), "tasks": len(levels[2])}


# ----------------------------------------------------------------------------- 2: speed
def _by_plan(rows: Sequence[Mapping[str, Any]]) -> dict[tuple, dict[str, Mapping]]:
    out: dict[tuple, dict[str, Mapping]] = {}
    for r in rows:
        if r.get("executor") in (None, "", POLICY):
            continue
        out.setdefault((r["method"], r["map"], r["seed"]), {})[r["executor"]] = r
    return out


def _ratio(rows: Sequence[Mapping[str, Any]], num: str, den: str, metric: str,
           seed: int) -> tuple[Estimate | None, int]:
    per_task: dict[str, list[float]] = {}
    for (_, task, _), ex in _by_plan(rows).items():
        a, b = ex.get(num), ex.get(den)
        if not a or not b or a.get("success") is not True or b.get("success") is not True:
            continue
        x, y = _num(a.get(metric)), _num(b.get(metric))
        if x is None or y is None or y <= 0:
            continue
        per_task.setdefault(task, []).append(x / y)
    if not per_task:
        return None, 0
    est = interval_estimates(per_task, statistics=("iqm",), reps=REPS, seed=seed)["iqm"]
    return est, sum(len(v) for v in per_task.values())


def _executor_scores(rows: Sequence[Mapping[str, Any]], score: str) -> dict[str, dict]:
    """score -> {executor: {task: runs}} pooled over planners (learners aside)."""
    pooled: dict[str, dict[str, list[float]]] = {}
    for (_, executor), g in grouped_scores(rows).items():
        if executor == POLICY:
            continue
        dst = pooled.setdefault(executor, {})
        for task, runs in g["scores"][score].items():
            dst.setdefault(task, []).extend(runs)
    return pooled


# ----------------------------------------------------------------------------- 3-4: plans
def _plan_rows(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    best: dict[tuple, Mapping[str, Any]] = {}
    for r in rows:
        if r.get("executor") in (None, "", POLICY):
            continue
        k = (r["method"], r["map"], r["seed"])
        if k not in best or r.get("executor") == "raw":
            best[k] = r
    return list(best.values())


def _length_scores(plans: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, list[float]]]:
    out: dict[str, dict[str, list[float]]] = {}
    for r in sorted(plans, key=lambda r: (r["method"], r["map"], r["seed"])):
        opt, length = _num(r.get("optimal_length")), _num(r.get("path_length"))
        if opt is None:
            continue
        s = opt / length if length is not None and length > 0 else 0.0
        out.setdefault(r["method"], {}).setdefault(r["map"], []).append(s)
    return out


def _gaps(plans: Sequence[Mapping[str, Any]]) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    for r in plans:
        g = _num(r.get("optimality_gap"))
        if g is not None:
            out.setdefault(r["method"], []).append(g)
    return out


# ----------------------------------------------------------------------------- all
def compute_findings(rows: Sequence[Mapping[str, Any]], seed: int = 0) -> dict[str, Any]:
    """Every finding of the module docstring as numbers (``Estimate``s and counts)."""
    rows = [r for r in rows if r.get("mission", "nav") != "room"]
    out: dict[str, Any] = {"n_rows": len(rows), "n_tasks": len({r["map"] for r in rows}),
                           "methods": sorted({r["method"] for r in rows})}
    out["factors"] = {
        (s, fin): _shares(rows, s, seed, fin) for s in ("dose", "coverage") for fin in (False, True)
    }
    ex_dose = _executor_scores(rows, "dose")
    out["executor_dose"] = {
        e: interval_estimates(t, reps=REPS, seed=seed) for e, t in sorted(ex_dose.items()) if t
    }
    pairs = [("constant-time", "adaptive"), ("dose-optimal", "constant-time"),
             ("adaptive", "spline"), ("dose-optimal", "adaptive")]
    out["ratios"] = {}
    out["poi"] = {}
    for a, b in pairs:
        if a in ex_dose and b in ex_dose:
            out["ratios"][(a, b)] = _ratio(rows, a, b, "dose_sufficiency", seed)
            out["poi"][(a, b)] = poi_interval(ex_dose[a], ex_dose[b], reps=REPS, seed=seed)
    plans = _plan_rows(rows)
    lengths = _length_scores(plans)
    gaps = _gaps(plans)
    out["plans"] = {}
    for m, per in sorted(lengths.items()):
        g = gaps.get(m, [])
        n_plans = sum(len(v) for v in per.values())
        out["plans"][m] = {
            "length": interval_estimates(per, reps=REPS, seed=seed),
            "median_gap": _st.median(g) if g else None,
            "max_gap": max(g) if g else None,
            "below_optimum": sum(1 for x in g if x < -1e-9),
            "n_plans": n_plans, "n_failed": n_plans - len(g),
        }
    out["cuckoo"] = {}
    for a, b in (("csa", "random-search"), ("csa-seeded", "csa"), ("csa-memetic", "csa")):
        if a in lengths and b in lengths:
            out["cuckoo"][(a, b)] = poi_interval(lengths[a], lengths[b], reps=REPS, seed=seed)
    out["success"] = {}
    by_method: dict[str, dict[str, list]] = {}
    for (method, executor), g in grouped_scores(rows).items():
        by_method.setdefault(method, {})[executor] = g["rows"]
    for method, ex in by_method.items():
        # planners under adaptive (the paper's executor), learners as they drive, else all
        pick = next((e for e in ("adaptive", POLICY) if e in ex), None)
        grp = ex[pick] if pick else [r for rs in ex.values() for r in rs]
        k = sum(1 for r in grp if r.get("success") is True)
        out["success"][(method, pick or "all")] = (k, len(grp), wilson_interval(k, len(grp)))
    return out


def _headline(rows: Sequence[Mapping[str, Any]], seed: int) -> list[str]:
    """The board's IQM rows of every method under ``adaptive`` (learners as they drive)."""
    recs = [r for r in board(rows, reference=None, seed=seed)
            if r["executor"] in ("adaptive", POLICY)]
    if not recs:
        return []
    out = ["## Headline: every method under `adaptive` (learners as they drive)", "",
           "Interquartile mean of the per-task scores (each in [0, 1], higher better, a failed "
           "run 0) with 95 % stratified bootstrap intervals; success with its Wilson interval. "
           "Every executor and the means are in `board.md`.", "",
           "| method | runs | tasks | success | length | time | dose | coverage |",
           "|---|---|---|---|---|---|---|---|"]
    for r in sorted(recs, key=lambda r: (-(r["length_iqm"] or 0), r["method"])):
        ok = r["n_runs"] - r["n_failed"]
        cells = [format_estimate(r[f"{s}_iqm"], r[f"{s}_iqm_lo"], r[f"{s}_iqm_hi"], 3)
                 for s in ("length", "time", "dose", "coverage")]
        out.append(f"| {r['method']} | {r['n_runs']} | {r['n_tasks']} | {ok}/{r['n_runs']} "
                   f"[{r['success_lo']:.2f}, {r['success_hi']:.2f}] | " + " | ".join(cells)
                   + " |")
    return [*out, ""]


def findings_markdown(rows: Sequence[Mapping[str, Any]], source: str = "",
                      seed: int = 0, profiles: str | None = None) -> str:
    """findings.md of ``rows`` (see the module docstring); ``profiles``, when given, is the
    link (relative to the file) of the run's performance-profile figure, shown after the
    headline table."""
    f = compute_findings(rows, seed=seed)
    src = f" of `{source}`" if source else ""
    lines = [
        "# Findings", "",
        f"Generated by `disinfect findings` from the {f['n_rows']} rows{src} "
        f"({f['n_tasks']} tasks, {len(f['methods'])} methods). Every number comes with its "
        "95 % interval (stratified bootstrap over runs within tasks, "
        f"{REPS} replicates; variance shares: bootstrap over tasks, {TASK_REPS} replicates). "
        "A comparison is *distinguishable* when its interval excludes no difference "
        "(0.5 for P(X > Y), 1 for a ratio, 0 for a difference of shares).", "",
    ]
    lines += _headline(rows, seed)
    if profiles:
        lines += ["Performance profiles: the share of runs whose score exceeds tau, per method "
                  "under each executor, with 95 % stratified bootstrap bands "
                  "(`figures/profiles.png` of the run).", "",
                  f"![Performance profiles of the run]({profiles})", ""]
    lines += ["## 1. Which factor decides disinfection", ""]
    lines += ["Two readings: every run (a failed run scores 0, so a planner that fails often "
              "gains variance share), and finished runs only (the grid of cells where every "
              "planner finished, which drops the planners or tasks with failures).", ""]
    for (score, fin), d in f["factors"].items():
        what = f"**{score}** score, " + ("finished runs only" if fin else "every run")
        if d is None:
            lines += [f"- {what}: no complete planner x executor x task grid.", ""]
            continue
        sh = d["shares"]
        lines.append(f"Share of the variance of the {what}, over {d['planners']} "
                     f"planners x {d['executors']} executors x {d['tasks']} tasks:")
        lines.append("")
        lines.append("| source | share |")
        lines.append("|---|---|")
        for s, e in sh.items():
            lines.append(f"| {s} | {_fmt(e)} |")
        diff = sh.get("executor - planner")
        verdict = _verdict(diff, 0.0)
        lines += ["", f"Executor share minus planner share: {_fmt(diff)}: {verdict}."
                  + (f" Left out to complete the grid: {', '.join(d['dropped'])}."
                     if d["dropped"] else ""), ""]
    lines += ["## 2. Adaptive speed against the same time spent uniformly", "",
              "Dose score (dose sufficiency, a failed run 0) of each executor, pooled over "
              "planners:", "", "| executor | IQM | mean |", "|---|---|---|"]
    for e, est in f["executor_dose"].items():
        lines.append(f"| {e} | {_fmt(est['iqm'])} | {_fmt(est['mean'])} |")
    lines += ["", "Same plan, two executors (per planner, task and seed where both succeeded):",
              "", "| comparison | dose sufficiency ratio (IQM) | P(first > second) | verdict |",
              "|---|---|---|---|"]
    for (a, b), (ratio, n) in f["ratios"].items():
        p = f["poi"][(a, b)]
        lines.append(f"| {a} / {b} (n={n}) | {_fmt(ratio)} | {_fmt(p)} | "
                     f"{_verdict(ratio, 1.0)} |")
    lines += ["", "## 3. Path length against the exact optimum", "",
              "One plan per (method, task, seed). Gap = path length / exact optimum - 1 at the "
              "robot's clearance; length score = optimum / length (a failed plan 0).", "",
              "Gaps are over the plans found; the length score counts failures.", "",
              "| method | plans (failed) | median gap | max gap | below optimum | "
              "length score IQM |", "|---|---|---|---|---|---|"]
    order = sorted(f["plans"].items(), key=lambda kv: -kv[1]["length"]["iqm"].point)
    for m, d in order:
        mg = "n/a" if d["median_gap"] is None else f"{100 * d['median_gap']:.2f} %"
        xg = "n/a" if d["max_gap"] is None else f"{100 * d['max_gap']:.2f} %"
        lines.append(f"| {m} | {d['n_plans']} ({d['n_failed']}) | {mg} | {xg} | "
                     f"{d['below_optimum']} | {_fmt(d['length']['iqm'], 4)} |")
    lines += ["", "## 4. Do the cuckoo operators help", "",
              "| comparison | P(first plan shorter-or-equal scored) | verdict |", "|---|---|---|"]
    for (a, b), p in f["cuckoo"].items():
        lines.append(f"| {a} vs {b} | {_fmt(p)} | {_verdict(p, 0.5)} |")
    lines += ["", "## 5. Success", "",
              "| method | executor | success | rate [95 % Wilson] |", "|---|---|---|---|"]
    for (m, e), (k, n, (lo, hi)) in sorted(f["success"].items(),
                                             key=lambda kv: (-kv[1][0] / kv[1][1], kv[0])):
        lines.append(f"| {m} | {e} | {k}/{n} | {k / n:.3f} [{lo:.3f}, {hi:.3f}] |")
    return "\n".join(lines) + "\n"
