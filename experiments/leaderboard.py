"""Results tables rebuilt from a run's rows: results.csv, leaderboard.csv/.md, the
planner x executor factorial (factorial.md) and the paper's Tables 1-2 (tables.md).
Standard library only (csv, json, math): no pandas.

results.csv (docs/design.md "Results"): one line per row, exactly the columns of
:data:`experiments.schema.NAV_COLUMNS` in order (:data:`~experiments.schema.ROOM_COLUMNS`
for a whole-room mission); ``method`` is the job's label. Booleans are ``True``/``False``,
missing values empty, floats at full precision. Rows are validated on load
(:func:`experiments.schema.validate_row`); an invalid row file is left out and reported.

leaderboard.csv: one line per (method, executor, map): ``method, executor, map, n,
success_rate``, then ``<metric>_mean, <metric>_std`` for every metric of
:data:`AGG_METRICS`, then ``rank``. Aggregation rule:

* ``n`` counts every row (successful, unsuccessful and crashed); ``success_rate`` is the
  fraction of them with ``success`` true.
* ``plan_time_s`` and ``collisions`` average over every row that has a value (time spent and
  collisions caused count whether or not the run succeeded); every other metric averages
  over the *successful* rows only (a failed run's partial path or coverage says nothing
  about the method's paths). Missing values (None, NaN) are skipped.
* ``std`` is the sample standard deviation (ddof = 1), empty with fewer than 2 values.
* ``rank``: per map, among (method, executor) pairs with ``success_rate > 0``, by ascending
  ``path_length_mean`` (``total_time_s_mean`` for a room mission; competition ranking
  "1, 2, 2, 4"; means within 1e-9 relative are a tie); pairs that never succeeded have no
  rank.

board.csv / board.md (navigation): the suite leaderboard over all tasks (maps), per
(method, executor), with interval estimates (:mod:`experiments.suite_board`).

factorial.md (navigation): the planner x executor factorial over the tasks: a variance
decomposition, tables with intervals, n and failures, and "not distinguishable" flags
(:mod:`experiments.factorial`). Learners (executor ``policy``) are left out of it.

Paper tables (Section 4, Tables 1 and 2): per map, each method's shortest successful path
("Minimum length") with that run's number of turns, and relative to the reference method
(the proposed CSA)::

    Increase of length (%)   = (L_m - L_ref) / L_m * 100
    Difference of turns (%)  = (T_m - T_ref) / T_m * 100

i.e. relative to the *compared* method m, not to the reference: that is the convention that
reproduces the paper's numbers (Table 1: (32.0153 - 27.6709) / 32.0153 = 13.57 %,
(13 - 5) / 13 = 61.53 %). The paper rounds the length percentages but truncates the turn
percentages ((13 - 5) / 13 = 61.538 is printed 61.53, (46 - 11) / 46 = 76.087 as 76.08);
``rounding="paper"`` replicates that exactly, the default ``"round"`` rounds both.
A second table gives the same comparison on means over seeds.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import statistics
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from decimal import ROUND_DOWN, ROUND_HALF_UP, Decimal
from pathlib import Path
from typing import Any

from experiments.factorial import factorial_markdown
from experiments.io import write_text_atomic
from experiments.schema import (
    AGG_METRICS,
    METRIC_COLUMNS,
    NAV_COLUMNS,
    RESULT_COLUMNS,
    ROOM_AGG_METRICS,
    ROOM_COLUMNS,
    validate_row,
)
from experiments.stats import DEFAULT_REPS
from experiments.suite_board import DEFAULT_REFERENCE, board_csv, board_markdown
from experiments.suite_board import board as suite_board

__all__ = [
    "AGG_METRICS",
    "LEADERBOARD_COLUMNS",
    "METRIC_COLUMNS",
    "RESULT_COLUMNS",
    "Rebuilt",
    "aggregate",
    "factorial_markdown",
    "leaderboard_markdown",
    "load_rows",
    "paper_table",
    "paper_tables",
    "rebuild",
    "results_table",
]

ALL_ROW_METRICS = ("plan_time_s", "collisions")
LEADERBOARD_COLUMNS = (
    "method",
    "executor",
    "map",
    "n",
    "success_rate",
    *(f"{m}_{s}" for m in AGG_METRICS for s in ("mean", "std")),
    "rank",
)
ROOM_LEADERBOARD_COLUMNS = (
    "method",
    "map",
    "n",
    "success_rate",
    *(f"{m}_{s}" for m in ROOM_AGG_METRICS for s in ("mean", "std")),
    "rank",
)
TIE_RTOL = 1e-9
ROUNDING_MODES = ("round", "paper")

# markdown leaderboard columns: (metric, header)
_MD_COLUMNS = (
    ("path_length", "path length (m)"),
    ("turns", "turns"),
    ("optimality_gap", "opt. gap"),
    ("traj_length", "traj. length (m)"),
    ("traj_turns", "traj. turns"),
    ("travel_time_s", "travel time (s)"),
    ("coverage", "coverage"),
    ("mean_dose", "mean dose"),
    ("dose_sufficiency", "dose suff."),
    ("dose_per_s", "dose/s"),
    ("min_clearance", "min clearance (m)"),
    ("collisions", "collisions"),
    ("max_curvature", "max curvature (1/m)"),
    ("evaluations", "evaluations"),
    ("plan_time_s", "plan time (s)"),
)
_ROOM_MD_COLUMNS = tuple((m, m.replace("_", " ")) for m in ROOM_AGG_METRICS)


# ----------------------------------------------------------------------------- loading
def load_rows(
    out_dir: str | os.PathLike, problems: list[str] | None = None
) -> list[dict[str, Any]]:
    """Every valid row of ``out_dir/rows`` (full rows, extras included), in the order of
    ``experiment.json`` (config order); rows it does not list follow, by (map, method,
    seed). A row file that is not a valid row of its key (:func:`validate_row`; unreadable,
    empty, not JSON, wrong fields or types, another job's key, fields that do not recompute
    the key, :func:`experiments.provenance.key_problem`) or whose map changed since it was
    written (:class:`experiments.provenance.MapCheck`) is left out and described in
    ``problems`` (``"<path>: <why>"``) when a list is given."""
    out = Path(out_dir)
    rows_dir = out / "rows"
    if not rows_dir.is_dir():
        raise FileNotFoundError(f"no rows directory in {out}")
    from experiments.provenance import MapCheck, key_problem

    maps = MapCheck()
    rows = {}
    for p in sorted(rows_dir.glob("*.json")):
        if p.name.startswith("."):
            continue
        try:
            if p.is_symlink():
                raise OSError("a symbolic link, not followed")
            row = json.loads(p.read_text(encoding="utf-8"))
            why = "; ".join(validate_row(row, p.stem))
            if not why:
                why = key_problem(row) or maps.stale(row) or ""
        except (OSError, ValueError) as e:
            why = f"unreadable or not JSON ({type(e).__name__}: {e})"
        if why:
            if problems is not None:
                problems.append(f"{p}: {why}")
            continue
        rows[row["key"]] = row
    order: list[str] = []
    exp = out / "experiment.json"
    if exp.exists():
        try:
            order = [k for k in json.loads(exp.read_text()).get("jobs", []) if k in rows]
        except (ValueError, AttributeError, TypeError, OSError):
            order = []
    order = list(dict.fromkeys(order))
    listed = set(order)
    rest = sorted(
        (k for k in rows if k not in listed),
        key=lambda k: (str(rows[k].get("map")), str(rows[k].get("method")),
                       str(rows[k].get("executor")), _seed(rows[k])),
    )
    return [rows[k] for k in [*order, *rest]]


def _seed(row: Mapping[str, Any]) -> int:
    s = row.get("seed")
    return s if isinstance(s, int) else -1


# ----------------------------------------------------------------------------- results
def _is_room(rows: Sequence[Mapping[str, Any]]) -> bool:
    return bool(rows) and all(r.get("mission") == "room" for r in rows)


def results_table(
    rows: Iterable[Mapping[str, Any]], columns: Sequence[str] = RESULT_COLUMNS
) -> list[dict[str, Any]]:
    """The results.csv records: exactly ``columns`` (NAV_COLUMNS by default) per row."""
    return [{c: row.get(c) for c in columns} for row in rows]


def _cell(x: Any) -> str:
    if x is None:
        return ""
    if isinstance(x, bool):
        return "True" if x else "False"
    if isinstance(x, float):
        return repr(x)
    return str(x)


def _csv_text(columns: Sequence[str], records: Iterable[Mapping[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in records:
        w.writerow([_cell(r.get(c)) for c in columns])
    return buf.getvalue()


# ----------------------------------------------------------------------------- aggregation
def _values(rows: Iterable[Mapping[str, Any]], metric: str) -> list[float]:
    out = []
    for r in rows:
        v = r.get(metric)
        if isinstance(v, bool):
            v = float(v)
        if isinstance(v, int | float) and not math.isnan(v):
            out.append(float(v))
    return out


def _mean_std(values: Sequence[float]) -> tuple[float | None, float | None]:
    n = len(values)
    if n == 0:
        return None, None
    if any(math.isinf(v) for v in values):
        m = math.fsum(values)  # inf, or nan for +inf and -inf
        return m, None
    if n < 2:
        return float(values[0]), None
    # statistics works in exact rationals: identical values give exactly their value and 0
    return statistics.fmean(values), statistics.stdev(values)


def _tie(a: float, b: float) -> bool:
    return abs(a - b) <= TIE_RTOL * max(1.0, abs(a), abs(b))


def aggregate(
    rows: Iterable[Mapping[str, Any]],
    metrics: Sequence[str] = AGG_METRICS,
    rank_by: str = "path_length",
) -> list[dict[str, Any]]:
    """Leaderboard records (LEADERBOARD_COLUMNS), one per (method, executor, map), maps in
    order of first appearance, and within a map by rank (unranked last, in order of
    appearance)."""
    groups: dict[tuple[str, str, str], list[Mapping[str, Any]]] = {}
    for r in rows:
        ex = r.get("executor")
        key = (str(r.get("method")), "" if ex is None else str(ex), str(r.get("map")))
        groups.setdefault(key, []).append(r)
    board = []
    for (method, executor, map_name), grp in groups.items():
        ok = [r for r in grp if r.get("success") is True]
        rec: dict[str, Any] = {
            "method": method,
            "executor": executor,
            "map": map_name,
            "n": len(grp),
            "success_rate": len(ok) / len(grp),
        }
        for m in metrics:
            mean, std = _mean_std(_values(grp if m in ALL_ROW_METRICS else ok, m))
            rec[f"{m}_mean"], rec[f"{m}_std"] = mean, std
        rec["rank"] = None
        board.append(rec)
    maps = list(dict.fromkeys(r["map"] for r in board))
    out = []
    for map_name in maps:
        recs = [r for r in board if r["map"] == map_name]
        col = f"{rank_by}_mean"
        ranked = sorted(
            (r for r in recs if r["success_rate"] > 0 and _finite_or_inf(r.get(col))),
            key=lambda r: r[col],
        )
        prev = None
        for i, r in enumerate(ranked):
            if prev is not None and _tie(r[col], prev[col]):
                r["rank"] = prev["rank"]
            else:
                r["rank"] = i + 1
            prev = r
        out += ranked + [r for r in recs if r["rank"] is None]
    return out


def _finite_or_inf(x: Any) -> bool:
    return isinstance(x, float) and not math.isnan(x)


# ----------------------------------------------------------------------------- markdown
def format_value(x: Any, digits: int = 4) -> str:
    """A metric value as the tables print it: ``digits`` significant digits, "–" for none."""
    if x is None:
        return "–"
    if isinstance(x, float):
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return f"{x:.{digits}g}"
    return str(x)


def _pm(mean: Any, std: Any) -> str:
    if mean is None:
        return "–"
    return format_value(mean) if std is None else f"{format_value(mean)} ± {format_value(std, 2)}"


def _md_table(header: Sequence[str], align: Sequence[str], body: Iterable[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(align) + "|"]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in body]
    return "\n".join(lines)


def leaderboard_markdown(
    board: Sequence[Mapping[str, Any]],
    rows: Sequence[Mapping[str, Any]] = (),
    title: str = "Leaderboard",
    room: bool = False,
    invalid: Sequence[str] = (),
) -> str:
    """A readable markdown table per map (ranked), the aggregation rule and the errors."""
    parts = [f"# {title}", ""]
    md_columns = _ROOM_MD_COLUMNS if room else _MD_COLUMNS
    ident = ["method"] if room else ["method", "executor"]
    for map_name in dict.fromkeys(r["map"] for r in board):
        recs = [r for r in board if r["map"] == map_name]
        header = ["rank", *ident, "n", "success", *(h for _, h in md_columns)]
        align = ["---:", *("---" for _ in ident), "---:", "---:",
                 *("---:" for _ in md_columns)]
        body = [
            [
                "–" if r["rank"] is None else str(r["rank"]),
                *(str(r[c]) for c in ident),
                str(r["n"]),
                f"{100 * r['success_rate']:.0f}%",
                *(_pm(r.get(f"{m}_mean"), r.get(f"{m}_std")) for m, _ in md_columns),
            ]
            for r in recs
        ]
        parts += [f"## {map_name}", "", _md_table(header, align, body), ""]
        if room:
            parts += [_room_bracket([r for r in rows if r.get("map") == map_name]), ""]
    parts += [
        "Mean ± sample std over seeds: plan time and collisions over all runs, the other "
        "metrics over successful runs. "
        + ("Rank by mean total time among methods with at least one success."
           if room else
           "One line per (method, executor); rank by mean path length among the pairs with "
           "at least one success. The executor says how the plan was driven: raw (polyline, "
           "constant speed), spline (smoothed, constant speed), adaptive (smoothed, adaptive "
           "speed); `policy` for a learner, which drives itself."),
        "",
    ]
    if invalid:
        parts += [f"### Row files left out of these tables: {len(invalid)}", "",
                  "A run recomputes the invalid row files of its own jobs "
                  "(`rows/<key>.json`); it never reads or replaces any other file, such as "
                  "a copy under another name or a row of a map edited since (delete those). "
                  "Why each was left out: `disinfect leaderboard DIR`.", ""]
        parts += [f"- {p}" for p in invalid]
        parts.append("")
    crashed = [r for r in rows if isinstance(r.get("error"), Mapping)]
    reported = [r for r in rows if r.get("error") and not isinstance(r.get("error"), Mapping)]
    for title_, group in (("Errors (the job raised)", crashed),
                          ("Failures reported by the job", reported)):
        if not group:
            continue
        parts += [f"### {title_}: {len(group)}", ""]
        for r in group:
            e = r["error"]
            if isinstance(e, Mapping):
                e = f"{e.get('type', 'Error')}: {e.get('message', '')}"
            msg = str(e).splitlines()[0] if str(e) else ""
            ex = f" / {r['executor']}" if r.get("executor") else ""
            parts.append(f"- {r.get('method')}{ex} / {r.get('map')} / seed {r.get('seed')}: "
                         f"{msg}")
        parts.append("")
    return "\n".join(parts)


def _room_bracket(rows: Sequence[Mapping[str, Any]]) -> str:
    """The line under a room map's table: the optimum's bracket [certified lower bound, best
    executed time to full coverage] and which method found that time."""
    lbs = [float(r["lower_bound_s"]) for r in rows
           if isinstance(r.get("lower_bound_s"), int | float) and math.isfinite(r["lower_bound_s"])]
    done = [(float(r["time_to_full_coverage_s"]), str(r.get("method"))) for r in rows
            if r.get("executed") is not False and r.get("success") is True
            and isinstance(r.get("time_to_full_coverage_s"), int | float)
            and math.isfinite(r["time_to_full_coverage_s"])]
    lb = format_value(max(lbs)) if lbs else "–"
    if not done:
        return f"Bracket of the optimum: [{lb} s (lower-bound), – (no run reached 100 %)]"
    t, m = min(done)
    ratio = f", {t / max(lbs):.2f}x the bound" if lbs and max(lbs) > 0 else ""
    return (f"Bracket of the optimum: [{lb} s (lower-bound), {format_value(t)} s "
            f"({m}{ratio})]: no trajectory is faster than the bound; the best plan found "
            "reaches 100 % of the reachable faces in the second time.")


# ----------------------------------------------------------------------------- paper tables
def _pct(value: float | None, mode: str) -> str:
    """Two decimals, rounded half up ("round") or truncated toward zero ("truncate")."""
    if value is None or not math.isfinite(value):
        return "–"
    q = Decimal(repr(value)).quantize(
        Decimal("0.01"), rounding=ROUND_DOWN if mode == "truncate" else ROUND_HALF_UP
    )
    return f"{q:.2f}"


def _rel(other: float, ref: float) -> float | None:
    return None if other == 0 else (other - ref) / other * 100.0


def paper_table(
    entries: Sequence[tuple[str, float, float]],
    reference: str = "csa",
    rounding: str = "round",
    length_digits: int = 4,
) -> list[dict[str, str]]:
    """The paper's comparison table from ``(method, length, turns)`` entries: the reference
    first, then the others by ascending length; percentages per the module docstring.

    Returns records with keys ``Methods``, ``Minimum length``, ``Increase of length (%)``,
    ``Number of turns``, ``Difference of turns (%)`` (strings; blank percentages on the
    reference row).
    """
    if rounding not in ROUNDING_MODES:
        raise ValueError(f"rounding must be one of {ROUNDING_MODES}, got {rounding!r}")
    ref = [e for e in entries if e[0] == reference]
    if not ref:
        raise ValueError(f"reference method {reference!r} not among {[e[0] for e in entries]}")
    _, l_ref, t_ref = ref[0]
    others = sorted((e for e in entries if e[0] != reference), key=lambda e: e[1])
    turn_mode = "truncate" if rounding == "paper" else "round"
    out = []
    for method, length, turns in [ref[0], *others]:
        is_ref = method == reference
        out.append(
            {
                "Methods": method,
                "Minimum length": f"{length:.{length_digits}f}",
                "Increase of length (%)": "" if is_ref else _pct(_rel(length, l_ref), "round"),
                "Number of turns": _turns_str(turns),
                "Difference of turns (%)": "" if is_ref else _pct(_rel(turns, t_ref), turn_mode),
            }
        )
    return out


def _turns_str(t: float) -> str:
    return str(int(t)) if float(t).is_integer() else f"{t:.2f}"


def _entries(
    rows: Sequence[Mapping[str, Any]], map_name: str, how: str
) -> list[tuple[str, float, float]]:
    by_method: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        if r.get("map") != map_name or r.get("success") is not True:
            continue
        if not isinstance(r.get("path_length"), int | float) or r.get("turns") is None:
            continue
        by_method.setdefault(str(r.get("method")), []).append(r)
    out = []
    for method, rs in by_method.items():
        if how == "best":
            best = min(rs, key=lambda r: (r["path_length"], r["turns"]))
            out.append((method, float(best["path_length"]), float(best["turns"])))
        else:
            out.append(
                (
                    method,
                    math.fsum(r["path_length"] for r in rs) / len(rs),
                    math.fsum(r["turns"] for r in rs) / len(rs),
                )
            )
    return out


def paper_tables(
    source: str | os.PathLike | Sequence[Mapping[str, Any]],
    reference: str = "csa",
    rounding: str = "round",
) -> str:
    """Markdown of the paper's Table 1/2 format for every map that has successful rows of
    ``reference``: the best run of each method, then the means over seeds."""
    rows = load_rows(source) if isinstance(source, str | os.PathLike) else list(source)
    maps = list(dict.fromkeys(str(r.get("map")) for r in rows))
    cols = [
        "Methods",
        "Minimum length",
        "Increase of length (%)",
        "Number of turns",
        "Difference of turns (%)",
    ]
    align = ["---", "---:", "---:", "---:", "---:"]
    parts = ["# Comparison of trajectory length and number of turns (paper Tables 1-2)", ""]
    done = 0
    for map_name in maps:
        best = _entries(rows, map_name, "best")
        if not any(e[0] == reference for e in best):
            continue
        n = max(
            len({r.get("seed") for r in rows
                 if r.get("map") == map_name and r.get("method") == m})
            for m, _, _ in best
        )
        mean = _entries(rows, map_name, "mean")
        t_best = paper_table(best, reference, rounding)
        t_mean = paper_table(mean, reference, rounding, length_digits=4)
        mean_cols = ["Methods", "Mean length", "Increase of length (%)", "Mean turns",
                     "Difference of turns (%)"]
        parts += [
            f"## {map_name}",
            "",
            f"Shortest successful path of each method over up to {n} seeds, with its turns:",
            "",
            _md_table(cols, align, ([r[c] for c in cols] for r in t_best)),
            "",
            "Means over the successful seeds:",
            "",
            _md_table(mean_cols, align, ([r[c] for c in cols] for r in t_mean)),
            "",
        ]
        done += 1
    if not done:
        parts += [f"No map has successful rows of the reference method {reference!r}.", ""]
    parts += [
        f"Increase of length = (L_m - L_{reference}) / L_m x 100 and difference of turns = "
        f"(T_m - T_{reference}) / T_m x 100, relative to the compared method m as in the "
        "paper (Table 1: (32.0153 - 27.6709) / 32.0153 = 13.57%). Planned paths (waypoint "
        "polylines), as in the paper's tables."
        + (" Turn percentages truncated as the paper prints them." if rounding == "paper"
           else ""),
        "",
    ]
    return "\n".join(parts)


# ----------------------------------------------------------------------------- rebuild
@dataclass
class Rebuilt:
    """What :func:`rebuild` wrote: the records and the file paths; ``warnings`` describe
    the row files left out as invalid."""

    results: list[dict[str, Any]]
    leaderboard: list[dict[str, Any]]
    markdown: str
    paths: dict[str, Path] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def _title(out: Path) -> str:
    exp = out / "experiment.json"
    try:
        name = json.loads(exp.read_text())["config"]["name"]
    except (OSError, ValueError, KeyError, TypeError):
        name = out.name
    return str(name)


def rebuild(
    out_dir: str | os.PathLike,
    reference: str = "csa",
    board_reference: tuple[str, str] | None = DEFAULT_REFERENCE,
    reps: int = DEFAULT_REPS,
) -> Rebuilt:
    """Rewrite results.csv, leaderboard.csv, leaderboard.md, and for navigation rows
    board.csv, board.md, factorial.md and tables.md, from the valid rows (invalid row
    files are reported).

    Args:
        out_dir: the results directory.
        reference: the method the paper tables (tables.md) compare against.
        board_reference: ``(method, executor)`` the suite board's probability of
            improvement is over (None: no such columns).
        reps: bootstrap replicates of the board's and the factorial's intervals.
    """
    out = Path(out_dir)
    problems: list[str] = []
    rows = load_rows(out, problems)
    room = _is_room(rows)
    title = _title(out)
    if room:
        results = results_table(rows, ROOM_COLUMNS)
        board = aggregate(rows, ROOM_AGG_METRICS, rank_by="total_time_s")
        columns, lb_columns = ROOM_COLUMNS, ROOM_LEADERBOARD_COLUMNS
    else:
        results = results_table([r for r in rows if r.get("mission") != "room"], NAV_COLUMNS)
        board = aggregate([r for r in rows if r.get("mission") != "room"])
        columns, lb_columns = NAV_COLUMNS, LEADERBOARD_COLUMNS
    md = leaderboard_markdown(board, rows, f"Leaderboard: {title}", room=room,
                              invalid=[p.split(": ", 1)[0] for p in problems])
    paths = {
        "results_csv": out / "results.csv",
        "leaderboard_csv": out / "leaderboard.csv",
        "leaderboard_md": out / "leaderboard.md",
    }
    write_text_atomic(paths["results_csv"], _csv_text(columns, results))
    write_text_atomic(paths["leaderboard_csv"], _csv_text(lb_columns, board))
    write_text_atomic(paths["leaderboard_md"], md)
    if not room:
        nav_rows = [r for r in rows if r.get("mission") != "room"]
        paths["factorial_md"] = out / "factorial.md"
        paths["tables_md"] = out / "tables.md"
        write_text_atomic(paths["factorial_md"], factorial_markdown(nav_rows, title, reps=reps))
        if nav_rows:
            recs = suite_board(nav_rows, board_reference, reps=reps)
            paths["board_csv"] = out / "board.csv"
            paths["board_md"] = out / "board.md"
            write_text_atomic(paths["board_csv"], board_csv(recs))
            write_text_atomic(paths["board_md"], board_markdown(
                recs, f"Suite leaderboard: {title}", board_reference, reps))
        write_text_atomic(paths["tables_md"], paper_tables(nav_rows, reference))
        room_rows = [r for r in rows if r.get("mission") == "room"]
        if room_rows:  # a directory that holds both missions: the room rows on their own
            paths["results_room_csv"] = out / "results_room.csv"
            write_text_atomic(paths["results_room_csv"],
                              _csv_text(ROOM_COLUMNS, results_table(room_rows, ROOM_COLUMNS)))
    return Rebuilt(results, board, md, paths, problems)
