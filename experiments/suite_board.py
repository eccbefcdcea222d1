"""The suite leaderboard: one line per (method, executor) over every task of a navigation
run, with interval estimates a reader can trust (``board.csv``, ``board.md``).

Tasks are the distinct values of the ``map`` column, so the board serves the default run
(a few maps) and a task suite (many) alike. Scores are the per-task normalised scores of
:mod:`experiments.scores` (a failed run scores 0). Per (method, executor):

* ``n_runs`` (rows), ``n_tasks``, ``n_failed`` (rows without success), ``success_rate`` with
  its 95 % Wilson interval ``success_lo``/``success_hi``;
* for each score ``s`` of :data:`~experiments.scores.SCORES`: ``s_iqm`` and ``s_mean``
  (:mod:`experiments.stats`: the IQM of all runs pooled, the mean of the task means) with
  95 % stratified bootstrap percentile intervals (``_lo``, ``_hi``; :data:`REPS`
  replicates from ``RandomState(seed)``), and ``s_poi``, ``s_poi_lo``, ``s_poi_hi``: the
  probability that a run of this method beats a run of the reference on the same task
  (P(X > Y), ties half), averaged over the tasks both have, with its interval; empty
  when the reference (default ``csa`` with ``adaptive``) is not in the results or shares
  no task;
* ``reference``: ``method/executor`` of the reference, empty when absent.

Learners (executor ``policy``) are on the board like any method. ``board.md`` sorts by
success rate (descending), then IQM of ``length`` (descending), then method and
executor; it shows the IQM table, the mean table and the probability of improvement.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from typing import Any

from experiments.scores import SCORE_LABELS, SCORES, grouped_scores
from experiments.stats import (
    DEFAULT_REPS,
    interval_estimates,
    poi_interval,
    wilson_interval,
)

__all__ = [
    "BOARD_COLUMNS",
    "DEFAULT_REFERENCE",
    "REPS",
    "board",
    "board_csv",
    "board_markdown",
    "format_estimate",
]

REPS = DEFAULT_REPS
DEFAULT_REFERENCE = ("csa", "adaptive")
BOARD_COLUMNS = (
    "method", "executor", "n_runs", "n_tasks", "n_failed",
    "success_rate", "success_lo", "success_hi",
    *(f"{s}_{k}" for s in SCORES
      for k in ("iqm", "iqm_lo", "iqm_hi", "mean", "mean_lo", "mean_hi",
                "poi", "poi_lo", "poi_hi")),
    "reference",
)


def _ref_name(reference: tuple[str, str] | None) -> str:
    return "" if reference is None else f"{reference[0]}/{reference[1]}"


def board(
    rows: Sequence[Mapping[str, Any]],
    reference: tuple[str, str] | None = DEFAULT_REFERENCE,
    reps: int = REPS,
    seed: int = 0,
    confidence: float = 0.95,
) -> list[dict[str, Any]]:
    """Board records (:data:`BOARD_COLUMNS`) of navigation ``rows``, sorted as board.md
    (module docstring). ``reference`` is ``(method, executor)`` or None (no P(X > Y))."""
    if reference is not None and (len(reference) != 2
                                  or not all(isinstance(x, str) for x in reference)):
        raise ValueError(f"reference must be (method, executor) or None, got {reference!r}")
    groups = grouped_scores(rows)
    ref = groups.get(tuple(reference)) if reference is not None else None
    out = []
    for (method, executor), g in groups.items():
        grp = g["rows"]
        k = sum(1 for r in grp if r.get("success") is True)
        lo, hi = wilson_interval(k, len(grp), confidence)
        rec: dict[str, Any] = {
            "method": method, "executor": executor, "n_runs": len(grp),
            "n_tasks": len({str(r.get("map")) for r in grp}), "n_failed": len(grp) - k,
            "success_rate": k / len(grp), "success_lo": lo, "success_hi": hi,
            "reference": _ref_name(reference) if ref is not None else "",
        }
        for s in SCORES:
            per = g["scores"][s]
            est = (interval_estimates(per, reps=reps, confidence=confidence, seed=seed)
                   if per else {})
            for stat in ("iqm", "mean"):
                e = est.get(stat)
                rec[f"{s}_{stat}"] = e.point if e else None
                rec[f"{s}_{stat}_lo"] = e.lo if e else None
                rec[f"{s}_{stat}_hi"] = e.hi if e else None
            p = None
            if ref is not None and per and set(per) & set(ref["scores"][s]):
                p = poi_interval(per, ref["scores"][s], reps=reps, confidence=confidence,
                                 seed=seed)
            rec[f"{s}_poi"] = p.point if p else None
            rec[f"{s}_poi_lo"] = p.lo if p else None
            rec[f"{s}_poi_hi"] = p.hi if p else None
        out.append(rec)
    return sorted(out, key=_sort_key)


def _sort_key(r: Mapping[str, Any]) -> tuple[float, float, str, str]:
    length = r.get("length_iqm")
    return (-r["success_rate"], -(length if length is not None else -math.inf),
            r["method"], r["executor"])


def _cell(x: Any) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return repr(x)
    return str(x)


def board_csv(records: Sequence[Mapping[str, Any]]) -> str:
    """board.csv: :data:`BOARD_COLUMNS`, full-precision floats, empty for none."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(BOARD_COLUMNS)
    for r in records:
        w.writerow([_cell(r.get(c)) for c in BOARD_COLUMNS])
    return buf.getvalue()


def format_estimate(point: Any, lo: Any, hi: Any, digits: int = 2) -> str:
    """``0.81 [0.78, 0.84]``, "–" without a value."""
    if point is None:
        return "–"
    return f"{point:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _md_table(header: Sequence[str], body: Sequence[Sequence[str]]) -> list[str]:
    align = ["---", "---", *("---:" for _ in header[2:])]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(align) + "|"]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in body]
    return lines


def board_markdown(
    records: Sequence[Mapping[str, Any]],
    title: str = "Suite leaderboard",
    reference: tuple[str, str] | None = DEFAULT_REFERENCE,
    reps: int = REPS,
) -> str:
    """board.md: the IQM table (with success and n), the mean table, P(X > reference)."""
    n_tasks = max((r["n_tasks"] for r in records), default=0)
    parts = [f"# {title}", "",
             f"{len(records)} (method, executor) pairs over {n_tasks} task(s). Every score "
             "is per task in [0, 1], higher is better, and a failed run scores 0 on all of "
             "them (docs/design.md \"Metrics\"). Brackets: 95 % stratified bootstrap "
             f"interval ({reps} replicates, runs resampled within each task); success: "
             "95 % Wilson interval. The intervals measure seed-to-seed variation on these "
             "tasks (one run per task, as for a deterministic planner, gives a point "
             "interval); overlapping intervals are not distinguishable. Sorted by success "
             "rate, then IQM of length.", ""]
    ident = lambda r: [r["method"], r["executor"] or "–"]  # noqa: E731
    success = lambda r: (f"{r['n_runs'] - r['n_failed']}/{r['n_runs']} "  # noqa: E731
                         f"[{r['success_lo']:.2f}, {r['success_hi']:.2f}]")
    shown = [s for s in SCORES if s != "success"]
    header = ["method", "executor", "runs", "tasks", "success (k/n [Wilson])",
              *(SCORE_LABELS[s] for s in shown)]
    for stat, what in (("iqm", "Interquartile mean (IQM: 25 % trimmed mean of all runs; "
                               "robust to outliers, so up to a quarter of failed runs can "
                               "be trimmed away: read it with the success column)"),
                       ("mean", "Mean (of the per-task means; failures count as 0)")):
        body = [[*ident(r), str(r["n_runs"]), str(r["n_tasks"]), success(r),
                 *(format_estimate(r[f"{s}_{stat}"], r[f"{s}_{stat}_lo"],
                                   r[f"{s}_{stat}_hi"]) for s in shown)]
                for r in records]
        parts += [f"## {what}", "", *_md_table(header, body), ""]
    ref = _ref_name(reference)
    if reference is None:
        parts += ["No reference named: no probability of improvement.", ""]
    elif not any(r.get("reference") for r in records):
        parts += [f"The reference {ref} is not in these results: no probability of "
                  "improvement.", ""]
    else:
        body = [[*ident(r), str(r["n_runs"]), str(r["n_tasks"]),
                 *(format_estimate(r[f"{s}_poi"], r[f"{s}_poi_lo"], r[f"{s}_poi_hi"])
                   for s in SCORES)]
                for r in records]
        parts += [f"## Probability of improvement over {ref}", "",
                  f"P(X > Y): the chance that a run of the row's method scores higher than "
                  f"a run of {ref} on the same task (ties count half), averaged over the "
                  "tasks both have; 0.5 = no difference; an interval that contains 0.5 is "
                  "not distinguishable from the reference.", "",
                  *_md_table(["method", "executor", "runs", "tasks",
                              *(SCORE_LABELS[s] for s in SCORES)], body), ""]
    return "\n".join(parts)

