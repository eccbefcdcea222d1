"""Per-task normalised scores of navigation rows: every score in [0, 1], higher is better,
comparable across tasks of different size (docs/design.md "Metrics").

A task is one value of the ``map`` column (one map of the default run, one suite task).
A run that did not succeed (``success`` not true: failed, timed out, crashed) did not finish
the mission and scores **0 on every score**. For a successful run:

* ``length`` = ``optimal_length / path_length``: the reference optimum over the planned
  path's length (1 = as short as the optimum);
* ``time`` = ``t_best / travel_time_s``, ``t_best`` the shortest ``travel_time_s`` of any
  successful row on that task *in the same results directory* (every method and executor,
  learners included): relative to the run's best, so it changes when a faster method is
  added;
* ``dose`` = ``dose_sufficiency``; ``coverage`` = ``coverage``;
* ``turns`` = ``1 / (1 + traj_turns)`` (turns of the executed trajectory);
* ``success`` = 1 (0 for an unsuccessful run).

A successful run without the columns a score needs (missing, NaN, a length or time <= 0)
has no value for that score and is left out of it (never counted as 0 or 1). ``length``
exceeds 1 only if ``optimal_length`` is not a true lower bound of ``path_length``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

__all__ = ["SCORES", "SCORE_LABELS", "grouped_scores", "row_scores"]

SCORES = ("length", "time", "dose", "coverage", "turns", "success")
SCORE_LABELS = {
    "length": "length (optimum / path)",
    "time": "time (best / travel time)",
    "dose": "dose sufficiency",
    "coverage": "coverage",
    "turns": "turns (1 / (1 + turns))",
    "success": "success",
}


def _num(x: Any) -> float | None:
    if isinstance(x, bool) or not isinstance(x, int | float):
        return None
    v = float(x)
    return v if math.isfinite(v) else None


def _best_times(rows: Iterable[Mapping[str, Any]]) -> dict[str, float]:
    best: dict[str, float] = {}
    for r in rows:
        t = _num(r.get("travel_time_s"))
        if r.get("success") is True and t is not None and t > 0:
            m = str(r.get("map"))
            best[m] = min(best.get(m, math.inf), t)
    return best


def row_scores(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, float | None]]:
    """The scores of every row (module docstring), in the order of ``rows``; ``time`` is
    relative to the best successful travel time of the row's task among ``rows``."""
    best = _best_times(rows)
    out = []
    for r in rows:
        if r.get("success") is not True:
            out.append(dict.fromkeys(SCORES, 0.0))
            continue
        s: dict[str, float | None] = dict.fromkeys(SCORES)
        s["success"] = 1.0
        opt, length = _num(r.get("optimal_length")), _num(r.get("path_length"))
        if opt is not None and length is not None and length > 0 and opt > 0:
            s["length"] = opt / length
        t = _num(r.get("travel_time_s"))
        tb = best.get(str(r.get("map")))
        if t is not None and t > 0 and tb is not None:
            s["time"] = tb / t
        s["dose"] = _num(r.get("dose_sufficiency"))
        s["coverage"] = _num(r.get("coverage"))
        turns = _num(r.get("traj_turns"))
        if turns is not None and turns >= 0:
            s["turns"] = 1.0 / (1.0 + turns)
        out.append(s)
    return out


def _group_key(r: Mapping[str, Any]) -> tuple[str, str]:
    ex = r.get("executor")
    return str(r.get("method")), "" if ex is None else str(ex)


def _order(r: Mapping[str, Any]) -> tuple[int, str]:
    seed = r.get("seed")
    return (seed if isinstance(seed, int) else -1, str(r.get("key")))


def grouped_scores(
    rows: Sequence[Mapping[str, Any]],
) -> dict[tuple[str, str], dict[str, Any]]:
    """Per (method, executor), in order of first appearance: ``{"rows": the group's rows,
    "scores": {score: {task: [run scores]}}}``; tasks sorted by name and runs by (seed,
    key) within a task, so the bootstrap does not depend on the config's order; a task
    where no run has a value for a score is absent from that score."""
    scored = list(zip(rows, row_scores(rows), strict=True))
    groups: dict[tuple[str, str], list[tuple[Mapping[str, Any], dict[str, Any]]]] = {}
    for r, s in scored:
        groups.setdefault(_group_key(r), []).append((r, s))
    out: dict[tuple[str, str], dict[str, Any]] = {}
    for key, items in groups.items():
        items = sorted(items, key=lambda it: (str(it[0].get("map")), _order(it[0])))
        per: dict[str, dict[str, list[float]]] = {name: {} for name in SCORES}
        for r, s in items:
            for name in SCORES:
                if s[name] is not None:
                    per[name].setdefault(str(r.get("map")), []).append(float(s[name]))
        out[key] = {"rows": [r for r, _ in items], "scores": per}
    return out
