"""factorial.md: the planner x executor factorial of a navigation run over its tasks.

Learners (executor ``policy``) drive themselves and are not part of it. The values are the
per-task normalised scores of :mod:`experiments.scores` (a failed run scores 0) for
:data:`FACTORIAL_SCORES`.

1. **Variance decomposition.** Cells (planner, executor, task), the runs of a cell
   averaged; the shares of the total sum of squares from planner, executor, their
   interaction, task, and the rest (task x planner, task x executor and the three-way
   interaction), classic crossed-design sums of squares
   (:func:`experiments.stats.variance_decomposition`) on the complete part of the grid:
   while a cell is missing, the planner, executor or task with the largest fraction of
   missing cells is dropped (ties: a task first, then an executor, then a planner; the
   last in order first), and factorial.md names what was dropped.
2. **Tables.** Per score, a planner x executor table whose every cell shows the mean over
   the grid's tasks (the mean of the per-task means, the quantity the decomposition splits)
   with its 95 % stratified bootstrap interval, the number of runs n and of failed runs.
3. **Flags.** Per planner, the executors whose interval overlaps the best executor's, and
   per executor the planners whose interval overlaps the best planner's: "not
   distinguishable" (overlapping 95 % intervals: the data do not separate them; disjoint
   intervals do).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from experiments.scores import SCORE_LABELS, grouped_scores
from experiments.stats import (
    DEFAULT_REPS,
    VARIANCE_SOURCES,
    Estimate,
    interval_estimates,
    variance_decomposition,
)

__all__ = ["FACTORIAL_SCORES", "complete_grid", "factorial", "factorial_markdown"]

FACTORIAL_SCORES = ("dose", "coverage", "time", "length")


def complete_grid(
    present: set[tuple[str, str, str]],
    planners: Sequence[str],
    executors: Sequence[str],
    tasks: Sequence[str],
) -> tuple[list[str], list[str], list[str], list[tuple[str, str]]]:
    """The complete sub-grid of the cells ``present`` (module docstring, rule 1):
    ``(planners, executors, tasks, dropped)``, ``dropped`` the ``(factor, level)`` pairs
    left out, in the order they were dropped; empty lists when nothing complete is left."""
    levels = {"planner": list(planners), "executor": list(executors), "task": list(tasks)}
    dropped: list[tuple[str, str]] = []
    axis = {"planner": 0, "executor": 1, "task": 2}
    while all(levels.values()):
        cells = [(p, e, t) for p in levels["planner"] for e in levels["executor"]
                 for t in levels["task"]]
        missing = [c for c in cells if c not in present]
        if not missing:
            break
        worst: tuple[float, int, int] | None = None
        choice: tuple[str, str] | None = None
        for rank, factor in enumerate(("planner", "executor", "task")):
            n_cells = len(cells) // len(levels[factor])
            for pos, lv in enumerate(levels[factor]):
                frac = sum(1 for c in missing if c[axis[factor]] == lv) / n_cells
                key = (frac, rank, pos)
                if worst is None or key > worst:
                    worst, choice = key, (factor, lv)
        assert choice is not None
        levels[choice[0]].remove(choice[1])
        dropped.append(choice)
    if not all(levels.values()):
        return [], [], [], dropped
    return levels["planner"], levels["executor"], levels["task"], dropped


def factorial(
    rows: Sequence[Mapping[str, Any]],
    scores: Sequence[str] = FACTORIAL_SCORES,
    reps: int = DEFAULT_REPS,
    seed: int = 0,
    confidence: float = 0.95,
) -> dict[str, dict[str, Any]]:
    """Per score: ``planners``, ``executors``, ``tasks`` (the complete grid), ``dropped``,
    ``decomposition`` (:func:`~experiments.stats.variance_decomposition`, None without a
    grid), and ``cells[(planner, executor)]`` = ``{"estimate": Estimate of the mean,
    "n": runs, "failed": failed runs}`` on the grid's tasks. ``time`` is relative to the
    best run of all ``rows`` (learners included), as on the board."""
    groups = grouped_scores(rows)
    fact = {k: g for k, g in groups.items() if k[1] and k[1] != "policy"}
    planners = list(dict.fromkeys(k[0] for k in fact))
    executors = list(dict.fromkeys(k[1] for k in fact))
    out: dict[str, dict[str, Any]] = {}
    for s in scores:
        per = {k: g["scores"][s] for k, g in fact.items()}
        tasks = sorted({t for v in per.values() for t in v})
        present = {(p, e, t) for (p, e), v in per.items() for t in v}
        ps, es, ts, dropped = complete_grid(present, planners, executors, tasks)
        res: dict[str, Any] = {"planners": ps, "executors": es, "tasks": ts,
                               "dropped": dropped, "decomposition": None, "cells": {}}
        if ps:
            means = {(p, e, t): sum(per[(p, e)][t]) / len(per[(p, e)][t])
                     for p in ps for e in es for t in ts}
            res["decomposition"] = variance_decomposition(means)
            keep = set(ts)
            for p in ps:
                for e in es:
                    sub = {t: per[(p, e)][t] for t in ts}
                    est = interval_estimates(sub, ("mean",), reps=reps,
                                             confidence=confidence, seed=seed)["mean"]
                    grp = [r for r in fact[(p, e)]["rows"] if str(r.get("map")) in keep]
                    res["cells"][(p, e)] = {
                        "estimate": est, "n": len(grp),
                        "failed": sum(1 for r in grp if r.get("success") is not True)}
        out[s] = res
    return out


def _cell_text(c: Mapping[str, Any]) -> str:
    e: Estimate = c["estimate"]
    failed = f", {c['failed']} failed" if c["failed"] else ", 0 failed"
    return f"{e.point:.3f} [{e.lo:.3f}, {e.hi:.3f}] n={c['n']}{failed}"


def _flags(levels_outer: Sequence[str], levels_inner: Sequence[str],
           est: Mapping[tuple[str, str], Estimate], outer: str, inner: str) -> list[str]:
    """For each outer level ``a``, the inner levels ``b`` whose interval ``est[(a, b)]``
    overlaps the best one's."""
    lines = []
    for a in levels_outer:
        items = [(b, est[(a, b)]) for b in levels_inner]
        if len(items) < 2:
            continue
        best_b, best = max(items, key=lambda it: it[1].point)
        same = [b for b, e in items if b != best_b and e.overlaps(best)]
        apart = [b for b, e in items if b != best_b and not e.overlaps(best)]
        text = f"- {outer} `{a}`: best {inner} `{best_b}` ({best.point:.3f})"
        if same:
            text += "; not distinguishable from it: " + ", ".join(f"`{b}`" for b in same)
        if apart:
            text += "; below it (intervals disjoint): " + ", ".join(f"`{b}`" for b in apart)
        lines.append(text)
    return lines


def _table(header: Sequence[str], body: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join(["---", *("---:" for _ in header[1:])]) + "|"]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in body]
    return lines


def factorial_markdown(
    rows: Sequence[Mapping[str, Any]],
    title: str = "Factorial",
    reps: int = DEFAULT_REPS,
    seed: int = 0,
) -> str:
    """factorial.md of navigation ``rows`` (module docstring)."""
    f = factorial(rows, reps=reps, seed=seed)
    parts = [f"# {title}: planner x executor", ""]
    parts += ["Scores per task in [0, 1], higher is better, a failed run scores 0 "
              "(docs/design.md \"Metrics\"). Learners (executor `policy`) are not part of "
              "the factorial. Intervals: seed-to-seed variation on these tasks (a cell with "
              "one run per task has a point interval).", ""]
    done = {s: r for s, r in f.items() if r["decomposition"] is not None}
    if not done:
        parts += ["No complete planner x executor x task grid (no planner run under an "
                  "executor): no factorial.", ""]
        return "\n".join(parts)
    parts += ["## Variance decomposition", "",
              "Share of the total sum of squares of the cell means (planner, executor, "
              "task; the runs of a cell averaged), classic crossed-design sums of squares; "
              "residual = the task interactions (task x planner, task x executor, three-way). "
              "A share is of the variation in this grid, not a significance test.", ""]
    body = [[src, *(_share(done[s]["decomposition"]["share"][src]) for s in done)]
            for src in VARIANCE_SOURCES]
    body.append(["total SS", *(f"{done[s]['decomposition']['total']:.4g}" for s in done)])
    parts += _table(["source", *(SCORE_LABELS[s] for s in done)], body) + [""]
    for s, r in done.items():
        ps, es, ts = r["planners"], r["executors"], r["tasks"]
        grid = f"{len(ps)} planner(s) x {len(es)} executor(s) x {len(ts)} task(s)"
        parts.append(f"- {SCORE_LABELS[s]}: {grid}" + (
            "; dropped to complete the grid: " + ", ".join(f"{a} `{b}`" for a, b in r["dropped"])
            if r["dropped"] else "; complete"))
    parts.append("")
    for s, r in done.items():
        ps, es = r["planners"], r["executors"]
        cells = r["cells"]
        parts += [f"## {SCORE_LABELS[s]}", "",
                  "Mean over the grid's tasks [95 % stratified bootstrap interval], n runs, "
                  "failed runs (scored 0).", ""]
        body = [[p, *(_cell_text(cells[(p, e)]) for e in es)] for p in ps]
        parts += _table(["planner", *es], body) + [""]
        by_pe = {k: c["estimate"] for k, c in cells.items()}
        by_ep = {(e, p): c["estimate"] for (p, e), c in cells.items()}
        flags = _flags(ps, es, by_pe, "planner", "executor")
        flags += _flags(es, ps, by_ep, "executor", "planner")
        if flags:
            parts += ["Overlapping 95 % intervals are \"not distinguishable\" (the data do "
                      "not separate them); disjoint ones are.", "", *flags, ""]
    return "\n".join(parts)


def _share(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f} %"
