"""The results schema (docs/design.md "Results"): columns, their types, row validation.

One module that every other part of :mod:`experiments` imports (the runner to check rows
on load, the leaderboard to write results.csv, evaluate for the metric names), so there is
no import circle between them.

* :data:`NAV_COLUMNS`: results.csv of a navigation experiment (``mission = "nav"``).
* :data:`ROOM_COLUMNS`: results.csv of a whole-room mission (``mission = "room"``).
* :func:`validate_row`: the problems of a row read from ``rows/<key>.json`` (empty = valid).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

__all__ = [
    "AGG_METRICS",
    "COLUMN_TYPES",
    "IDENTITY_COLUMNS",
    "METRIC_COLUMNS",
    "NAV_COLUMNS",
    "RESULT_COLUMNS",
    "ROOM_AGG_METRICS",
    "ROOM_COLUMNS",
    "ROOM_METRIC_COLUMNS",
    "columns_for",
    "validate_row",
]

NAV_COLUMNS = (
    "method", "executor", "map", "seed", "success", "plan_time_s", "path_length", "turns",
    "optimal_length", "optimality_gap", "grid_gap", "traj_length", "traj_turns", "travel_time_s",
    "coverage", "mean_dose", "evaluations", "dose_sufficiency", "dose_per_s", "min_clearance",
    "collisions", "max_curvature", "key",
)
ROOM_COLUMNS = (
    "method", "map", "seed", "success", "plan_time_s", "time_to_full_coverage_s",
    "total_time_s", "room_coverage", "dose_sufficiency", "predicted_coverage", "path_length",
    "turns", "collisions", "n_dwell", "dwell_time_s", "lower_bound_s", "time_over_bound", "key",
)
IDENTITY_COLUMNS = ("method", "executor", "map", "seed", "key")
#: the columns a navigation job function returns (everything but the identity)
METRIC_COLUMNS = tuple(c for c in NAV_COLUMNS if c not in IDENTITY_COLUMNS)
ROOM_METRIC_COLUMNS = tuple(c for c in ROOM_COLUMNS if c not in IDENTITY_COLUMNS)
#: the leaderboard's aggregated metrics (mean and std per group)
AGG_METRICS = tuple(c for c in METRIC_COLUMNS if c != "success")
ROOM_AGG_METRICS = tuple(c for c in ROOM_METRIC_COLUMNS if c != "success")
RESULT_COLUMNS = NAV_COLUMNS  # the name the first version used

# column -> type: "str", "int" (seed: a non-negative int), "bool", "number" (int or float,
# NaN/inf allowed, None = missing), "count" (an int, or None/NaN when the run has none)
COLUMN_TYPES: dict[str, str] = {
    "method": "str", "executor": "str", "map": "str", "seed": "seed", "key": "str",
    "success": "bool",
    "turns": "count", "traj_turns": "count", "collisions": "count", "evaluations": "count",
    "n_dwell": "count",
}
for _c in (*NAV_COLUMNS, *ROOM_COLUMNS):
    COLUMN_TYPES.setdefault(_c, "number")


def columns_for(mission: str) -> tuple[str, ...]:
    """results.csv columns of a mission (``"nav"`` or ``"room"``)."""
    if mission == "room":
        return ROOM_COLUMNS
    if mission == "nav":
        return NAV_COLUMNS
    raise ValueError(f"unknown mission {mission!r}; valid: nav, room")


def _type_problem(name: str, value: Any, kind: str) -> str | None:
    if kind == "str":
        ok = isinstance(value, str) and value != ""
        want = "a non-empty string"
    elif kind == "seed":
        ok = isinstance(value, int) and not isinstance(value, bool) and value >= 0
        want = "a non-negative integer"
    elif kind == "bool":
        ok = isinstance(value, bool)
        want = "true or false"
    elif kind == "count":
        ok = value is None or (
            not isinstance(value, bool)
            and (
                (isinstance(value, int) and value >= 0)
                or (isinstance(value, float) and (math.isnan(value) or value.is_integer()))
            )
        )
        want = "a non-negative integer or null"
    else:
        ok = value is None or (isinstance(value, int | float) and not isinstance(value, bool))
        want = "a number or null"
    return None if ok else f"{name} must be {want}, got {value!r}"


def validate_row(row: Any, key: str, columns: tuple[str, ...] | None = None) -> list[str]:
    """The problems of ``row`` as the row of the job with ``key`` (empty list = valid).

    Checks: a JSON object; every column of the schema present with its type (``columns``
    defaults to :data:`ROOM_COLUMNS` for a row with ``mission == "room"``, else
    :data:`NAV_COLUMNS`); the key inside equals ``key`` (the file name's); ``error`` is
    null, a string (the job's own report) or an object with a ``type`` string.
    """
    if not isinstance(row, Mapping):
        return [f"not a JSON object but {type(row).__name__}"]
    if columns is None:
        columns = ROOM_COLUMNS if row.get("mission") == "room" else NAV_COLUMNS
    problems = []
    missing = [c for c in columns if c not in row]
    if missing:
        problems.append(f"missing field(s) {', '.join(missing)}")
    for c in columns:
        if c in row:
            p = _type_problem(c, row[c], COLUMN_TYPES[c])
            if p:
                problems.append(p)
    if "key" in row and row.get("key") != key:
        problems.append(f"key {row.get('key')!r} is not the file's key {key!r}")
    err = row.get("error")
    if not (err is None or isinstance(err, str)
            or (isinstance(err, Mapping) and isinstance(err.get("type"), str))):
        problems.append(f"error must be null, a string or {{type, message}}, got {err!r}")
    return problems
