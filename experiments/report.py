"""One self-contained HTML page of a results directory: ``DIR/report.html``.

``disinfect report DIR`` writes it, and so does every ``disinfect run`` at its end. The
page needs no network and no other file: the figures are inline PNG data URIs, the CSS and
the JavaScript are inline, the data of the trajectory viewer is inline JSON. It holds

* the leaderboard (the records of ``leaderboard.csv``, aggregated from the rows the same
  way, :func:`experiments.leaderboard.aggregate`) as a table sorted by clicking a header
  (again: the other direction) and filtered by a text box (every word must occur in the
  row) and by a select per map, method and executor;
* the factorial heat maps and the per-map figures of ``DIR/figures`` (paths, speed, dose,
  metrics, convergence) and the learning curves;
* a trajectory viewer: a select of every run (method, executor, map, seed); the chosen
  run's executed trajectory, coloured by speed (red slow, green fast, the colours of
  :data:`experiments.plots.SPEED_CMAP`), drawn on a ``<canvas>`` over its map with every
  disinfection target (obstacle edge) coloured by the UV-C dose that run gave it (the
  ``inferno`` colours of the dose figures, 0 to twice the target dose), and the planned
  waypoints dashed. Clicking a leaderboard line shows that line's first run.

Methods have the colours of :func:`experiments.drawing.method_color`, as in the figures.

The viewer's data come from the rows themselves (``trajectory``, ``speeds``, ``dose`` and
``waypoints``, which :mod:`experiments.evaluate` stores in every navigation row), so the
report adds no file to the results directory and reads directories written by older
versions. To keep the page small the trajectories are thinned to at most
:data:`MAX_POINTS` points and packed as base64 arrays: coordinates as int16 in 1/100 cell,
speeds and doses as uint8 on their colour scales (speed between the run's slowest and
fastest, dose from 0 to twice the target dose); the figures are embedded as palette PNGs
(256 colours) when that is smaller than the file.
"""

from __future__ import annotations

import base64
import html
import io
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from experiments.drawing import method_color
from experiments.io import write_text_atomic
from experiments.plots import _num
from experiments.report_assets import CSS as _CSS
from experiments.report_assets import JS as _JS

__all__ = ["MAX_POINTS", "REPORT_NAME", "ReportError", "build_report", "write_report"]

REPORT_NAME = "report.html"
MAX_POINTS = 500
_FIGURE_KINDS = (  # (file suffix, title), in page order
    ("paths", "planned paths"),
    ("speed", "speed along the reference trajectory"),
    ("dose", "UV-C dose of the reference run"),
    ("metrics", "metrics (mean ± std over seeds)"),
    ("convergence", "convergence"),
)
_INFO_FIELDS = (
    ("success", "success"), ("path_length", "path length (m)"), ("turns", "turns"),
    ("traj_length", "trajectory length (m)"), ("travel_time_s", "travel time (s)"),
    ("coverage", "coverage"), ("dose_sufficiency", "dose sufficiency"),
    ("mean_dose", "mean dose"), ("min_clearance", "min clearance (m)"),
    ("collisions", "collisions"), ("plan_time_s", "plan time (s)"),
    ("total_time_s", "total time (s)"), ("room_coverage", "room coverage"),
)


class ReportError(ValueError):
    """The directory is not a results directory (nothing to report)."""


@dataclass
class _Data:
    out: Path
    title: str
    description: str
    rows: list[dict[str, Any]]
    board: list[dict[str, Any]]
    columns: tuple[str, ...]
    problems: list[str] = field(default_factory=list)


# ----------------------------------------------------------------------------- entry points
def write_report(
    out_dir: str | os.PathLike, figures: bool = True, draw_missing: bool = False
) -> Path:
    """Write ``out_dir/report.html`` and return its path.

    Args:
        out_dir: a results directory (``disinfect run --out DIR``).
        figures: embed the PNGs of ``out_dir/figures``; False leaves the figures out (the
            run was asked for no plots), the tables and the trajectory viewer stay.
        draw_missing: when ``figures`` is on and ``out_dir/figures`` is missing or older
            than the newest row, draw the figures first (:func:`experiments.plots.plot_all`,
            which writes ``out_dir/figures`` as ``disinfect plots`` does).

    Raises:
        ReportError: ``out_dir`` does not exist or has no ``rows/`` directory.
    """
    out = Path(out_dir)
    _check_dir(out)
    notes: list[str] = []
    if figures and draw_missing and _figures_stale(out):
        try:
            from experiments.plots import plot_all

            plot_all(out)
        except Exception as e:  # noqa: BLE001 - the report goes on without fresh figures
            notes.append(f"drawing the figures failed ({type(e).__name__}: {e})")
    text = build_report(out, figures=figures, notes=notes)
    path = out / REPORT_NAME
    write_text_atomic(path, text)
    return path


def build_report(
    out_dir: str | os.PathLike, figures: bool = True, notes: Sequence[str] = ()
) -> str:
    """The HTML text of the report of ``out_dir`` (see the module docstring)."""
    out = Path(out_dir)
    _check_dir(out)
    data = _load(out)
    parts = [
        _head(data.title),
        f"<h1>{_e(data.title)}</h1>",
        _summary(data, notes),
        _leaderboard_section(data),
        _figures_section(data, figures),
        _viewer_section(data),
        f"<script>{_JS}</script>",
        "</body></html>",
    ]
    return "\n".join(p for p in parts if p)


# ----------------------------------------------------------------------------- loading
def _check_dir(out: Path) -> None:
    if not out.exists():
        raise ReportError(f"{out} does not exist (give a results directory: the --out of "
                          "`disinfect run`)")
    if not out.is_dir():
        raise ReportError(f"{out} is not a directory (give a results directory: the --out "
                          "of `disinfect run`)")
    if not (out / "rows").is_dir():
        raise ReportError(f"{out} is not a results directory (it has no rows/ directory; "
                          "`disinfect run --out DIR` makes one)")


def _load(out: Path) -> _Data:
    from experiments.leaderboard import (
        LEADERBOARD_COLUMNS,
        ROOM_LEADERBOARD_COLUMNS,
        aggregate,
        load_rows,
    )
    from experiments.schema import ROOM_AGG_METRICS

    problems: list[str] = []
    rows = load_rows(out, problems)
    room = bool(rows) and all(r.get("mission") == "room" for r in rows)
    if room:
        board = aggregate(rows, ROOM_AGG_METRICS, rank_by="total_time_s")
        columns = ROOM_LEADERBOARD_COLUMNS
    else:
        board = aggregate([r for r in rows if r.get("mission") != "room"])
        columns = LEADERBOARD_COLUMNS
    title, description = out.name, ""
    try:
        cfg = json.loads((out / "experiment.json").read_text(encoding="utf-8"))["config"]
        title = str(cfg.get("name") or title)
        description = str(cfg.get("description") or "")
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass
    return _Data(out, title, description, rows, board, tuple(columns), problems)


def _figures_stale(out: Path) -> bool:
    pngs = list((out / "figures").glob("*.png"))
    if not pngs:
        return True
    rows = list((out / "rows").glob("*.json"))
    newest_row = max((p.stat().st_mtime for p in rows), default=0.0)
    return newest_row > max(p.stat().st_mtime for p in pngs)


# ----------------------------------------------------------------------------- html pieces
def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _fmt(x: Any, digits: int = 4) -> str:
    """As the leaderboard's tables print a value, booleans as yes / no."""
    from experiments.leaderboard import format_value

    if isinstance(x, bool):
        return "yes" if x else "no"
    return format_value(x, digits)


def _head(title: str) -> str:
    return (
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
        f"<title>{_e(title)}: disinfect-nav report</title><style>{_CSS}</style></head><body>"
    )


def _summary(data: _Data, notes: Sequence[str]) -> str:
    rows = data.rows
    ok = sum(r.get("success") is True for r in rows)
    crashed = [r for r in rows if isinstance(r.get("error"), Mapping)]
    maps = list(dict.fromkeys(str(r.get("map")) for r in rows))
    methods = list(dict.fromkeys(str(r.get("method")) for r in rows))
    items = [
        f"{len(rows)} runs ({ok} successful, {len(crashed)} errors) of {len(methods)} "
        f"methods on {len(maps)} map{'s' if len(maps) != 1 else ''}: {_e(', '.join(maps))}",
        f"results directory: <code>{_e(data.out.resolve())}</code>",
    ]
    if data.problems:
        items.append(f"{len(data.problems)} row file(s) left out (invalid, or of a map "
                     "edited since): "
                     + "; ".join(_e(p) for p in data.problems[:5]))
    items += [_e(n) for n in notes]
    out = [f"<p class=\"desc\">{_e(data.description)}</p>" if data.description else ""]
    out.append("<ul class=\"summary\">" + "".join(f"<li>{i}</li>" for i in items) + "</ul>")
    if crashed:
        lines = []
        for r in crashed[:50]:
            e = r["error"]
            ex = f" / {r['executor']}" if r.get("executor") else ""
            msg = (str(e.get("message", "")).splitlines() or [""])[0]
            lines.append(f"<li>{_e(r.get('method'))}{_e(ex)} / {_e(r.get('map'))} / seed "
                         f"{_e(r.get('seed'))}: {_e(e.get('type', 'Error'))}: {_e(msg)}</li>")
        out.append(f"<details><summary>Errors ({len(crashed)})</summary><ul>"
                   + "".join(lines) + "</ul></details>")
    return "\n".join(out)


def _swatch(method: str) -> str:
    return (f"<span class=\"sw\" style=\"background:{method_color(method)}\" "
            "aria-hidden=\"true\"></span>")


def _leaderboard_section(data: _Data) -> str:
    board = data.board
    ident = [c for c in ("rank", "method", "executor", "map", "n", "success_rate")
             if c in data.columns]
    metrics = [c[: -len("_mean")] for c in data.columns if c.endswith("_mean")]
    # metrics no line has a value for are left out (e.g. learner-only or room-only columns)
    metrics = [m for m in metrics if any(_num(r.get(f"{m}_mean")) for r in board)]
    text_cols = ("method", "executor", "map")
    header = "".join(
        f"<th data-col=\"{_e(c)}\" data-type=\"{'text' if c in text_cols else 'num'}\""
        f" tabindex=\"0\" scope=\"col\">{_e(_LABELS.get(c, c))}</th>"
        for c in ident
    ) + "".join(
        f"<th data-col=\"{_e(m)}_mean\" data-type=\"num\" tabindex=\"0\" scope=\"col\">"
        f"{_e(_metric_label(m))}</th>"
        for m in metrics
    )
    body = []
    for r in board:
        cells = []
        for c in ident:
            v = r.get(c)
            if c == "method":
                cells.append(f"<td data-v=\"{_e(v)}\">{_swatch(str(v))}{_e(v)}</td>")
            elif c in ("executor", "map"):
                cells.append(f"<td data-v=\"{_e(v)}\">{_e(v)}</td>")
            elif c == "success_rate":
                cells.append(f"<td data-v=\"{_e(repr(float(v)))}\">{100 * v:.0f}%</td>")
            else:
                cells.append(f"<td data-v=\"{'' if v is None else _e(v)}\">{_fmt(v)}</td>")
        for m in metrics:
            mean, std = r.get(f"{m}_mean"), r.get(f"{m}_std")
            dv = repr(float(mean)) if _num(mean) else ""
            sd = f"<span class=\"sd\"> ± {_fmt(std, 2)}</span>" if _num(std) else ""
            cells.append(f"<td data-v=\"{dv}\">{_fmt(mean)}{sd}</td>")
        body.append(
            f"<tr data-method=\"{_e(r.get('method'))}\" data-executor=\"{_e(r.get('executor'))}\""
            f" data-map=\"{_e(r.get('map'))}\">" + "".join(cells) + "</tr>"
        )
    selects = "".join(
        f"<label>{what} <select id=\"lb-{what}\" data-field=\"{what}\"><option value=\"\">all"
        "</option>"
        + "".join(f"<option>{_e(v)}</option>"
                  for v in dict.fromkeys(str(r.get(what)) for r in board if r.get(what)))
        + "</select></label>"
        for what in ("map", "method", "executor") if what in data.columns
    )
    return (
        "<section id=\"leaderboard-section\"><h2>Leaderboard</h2>"
        "<p class=\"hint\">Mean ± sample std over seeds (plan time and collisions over all "
        "runs, the other metrics over the successful ones); rank per map by mean "
        f"{'total time' if 'total_time_s_mean' in data.columns else 'path length'}. Click a "
        "header to sort (again to reverse), a line to show its first run below.</p>"
        "<div class=\"filters\"><label>filter <input id=\"lb-filter\" type=\"search\" "
        "placeholder=\"words, e.g. csa adaptive\" autocomplete=\"off\"></label>"
        f"{selects}<span id=\"lb-count\"></span></div>"
        "<div class=\"scroll\"><table id=\"leaderboard\"><thead><tr>" + header
        + "</tr></thead><tbody>" + "".join(body) + "</tbody></table></div></section>"
    )


_LABELS = {"success_rate": "success", "n": "n", "rank": "rank"}


def _metric_label(m: str) -> str:
    return m[:-2].replace("_", " ") + " (s)" if m.endswith("_s") else m.replace("_", " ")


def _png_uri(path: Path) -> str:
    raw = path.read_bytes()
    try:  # a 256-colour palette PNG: a third of matplotlib's RGBA, the same to the eye
        from PIL import Image

        with Image.open(path) as im:
            rgba = im.convert("RGBA")
        flat = Image.new("RGB", rgba.size, (255, 255, 255))
        flat.paste(rgba, mask=rgba.getchannel("A"))
        buf = io.BytesIO()
        flat.quantize(256).save(buf, "PNG", optimize=True)
        if len(buf.getvalue()) < len(raw):
            raw = buf.getvalue()
    except Exception:  # noqa: BLE001 - not a PNG PIL reads: embed the file as it is
        pass
    return "data:image/png;base64," + base64.b64encode(raw).decode("ascii")


def _img(path: Path, alt: str) -> str:
    return (f"<figure><img src=\"{_png_uri(path)}\" alt=\"{_e(alt)}\" loading=\"eager\">"
            f"<figcaption>{_e(alt)}</figcaption></figure>")


def _figures_section(data: _Data, figures: bool) -> str:
    if not figures:
        return ("<section id=\"figures\"><h2>Figures</h2><p class=\"hint\">Left out: the run "
                "was asked for no plots (<code>--no-plots</code>). <code>disinfect report "
                "DIR</code> draws them and writes the report again.</p></section>")
    from experiments.plots import _safe

    fig_dir = data.out / "figures"
    pngs = {p.name: p for p in sorted(fig_dir.glob("*.png"))} if fig_dir.is_dir() else {}
    used: set[str] = set()
    maps = list(dict.fromkeys(str(r.get("map")) for r in data.rows))
    fact, per_map = [], []
    for m in maps:
        stem = _safe(m)
        name = f"{stem}_factorial.png"
        if name in pngs:
            fact.append(_img(pngs[name], f"{m}: planner x executor"))
            used.add(name)
        imgs = []
        for kind, title in _FIGURE_KINDS:
            name = f"{stem}_{kind}.png"
            if name in pngs:
                imgs.append(_img(pngs[name], f"{m}: {title}"))
                used.add(name)
        if imgs:
            per_map.append(f"<h3>{_e(m)}</h3><div class=\"figs\">" + "".join(imgs) + "</div>")
    rest = [_img(p, n[: -len(".png")].replace("_", " ")) for n, p in pngs.items()
            if n not in used]
    if not pngs:
        return ("<section id=\"figures\"><h2>Figures</h2><p class=\"hint\">No figures in "
                f"{_e(fig_dir)} (<code>disinfect plots DIR</code> draws them).</p></section>")
    out = ["<section id=\"figures\"><h2>Factorial heat maps</h2>"]
    out.append("<div class=\"figs\">" + "".join(fact) + "</div>" if fact else
               "<p class=\"hint\">No factorial (it needs two executors or more).</p>")
    out.append("<h2>Figures per map</h2>" + "".join(per_map))
    if rest:
        out.append("<h2>Other figures</h2><div class=\"figs\">" + "".join(rest) + "</div>")
    out.append("</section>")
    return "\n".join(out)


# ----------------------------------------------------------------------------- viewer data
def _b64_int16(values: np.ndarray) -> str:
    a = np.clip(np.rint(np.asarray(values, dtype=float)), -32767, 32767)
    return base64.b64encode(a.astype("<i2").tobytes()).decode("ascii")


def _b64_unit8(values: np.ndarray) -> str:
    """Values in [0, 1] (clipped; NaN as 0) as base64 uint8 (0..255)."""
    a = np.nan_to_num(np.asarray(values, dtype=float), nan=0.0)
    a = np.rint(255.0 * np.clip(a, 0.0, 1.0))
    return base64.b64encode(a.astype(np.uint8).tobytes()).decode("ascii")


def _points(a: Any) -> np.ndarray | None:
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        return None
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 1 or not np.all(np.isfinite(arr)):
        return None
    return arr


def _cmap_stops(cmap: Any, n: int = 11) -> list[str]:
    out = []
    for t in np.linspace(0.0, 1.0, n):
        r, g, b, _ = cmap(float(t))
        out.append(f"#{round(255 * r):02x}{round(255 * g):02x}{round(255 * b):02x}")
    return out


def _map_data(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any] | None:
    from experiments.plots import _dose_targets, _grid_of, _row_target_dose

    try:
        grid = _grid_of(rows)
    except Exception:  # noqa: BLE001 - the viewer then draws the runs without their map
        grid = None
    if grid is None:
        return None
    d: dict[str, Any] = {
        "w": int(grid.width), "h": int(grid.height),
        "rects": np.asarray(grid.obstacle_rects).tolist(),  # merged obstacle cells
        "start": None if grid.start is None else [float(v) for v in grid.start],
        "goal": None if grid.goal is None else [float(v) for v in grid.goal],
        "targets": None, "n_targets": 0, "target_dose": None,
    }
    try:
        targets, target_dose = _dose_targets(grid)
    except Exception:  # noqa: BLE001
        targets, target_dose = None, None
    if targets is not None and targets.ndim == 3:
        d["targets"] = _b64_int16(100.0 * targets.reshape(-1))
        d["n_targets"] = int(len(targets))
    rd = next((t for t in (_row_target_dose(r) for r in rows) if t), None)
    d["target_dose"] = rd or target_dose
    return d


def _thin(n: int) -> np.ndarray:
    if n <= MAX_POINTS:
        return np.arange(n)
    return np.unique(np.rint(np.linspace(0, n - 1, MAX_POINTS)).astype(int))


def _run_data(r: Mapping[str, Any], mapd: Mapping[str, Any] | None) -> dict[str, Any]:
    ex = r.get("executor")
    label = (f"{r.get('method')}{' / ' + str(ex) if ex else ''} / {r.get('map')} / seed "
             f"{r.get('seed')}")
    d: dict[str, Any] = {
        "label": label, "method": str(r.get("method")), "executor": "" if ex is None else str(ex),
        "map": str(r.get("map")), "seed": r.get("seed"), "success": r.get("success") is True,
        "xy": None, "n": 0, "v": None, "wp": None, "dose": None,
    }
    traj = _points(r.get("trajectory"))
    if traj is not None and len(traj) >= 2:
        idx = _thin(len(traj))
        d["xy"] = _b64_int16(100.0 * traj[idx].reshape(-1))
        d["n"] = int(len(idx))
        try:
            v = np.asarray(r.get("speeds"), dtype=float).reshape(-1)
        except (TypeError, ValueError):
            v = None
        if v is not None and v.shape == (len(traj),) and np.all(np.isfinite(v)):
            v = v[idx]
            lo, hi = float(v.min()), float(v.max())
            d["v"] = _b64_unit8((v - lo) / (hi - lo) if hi > lo else np.ones_like(v))
            d["vlo"], d["vhi"] = round(lo, 4), round(hi, 4)
    wp = _points(r.get("waypoints"))
    if wp is not None and (traj is None or len(wp) <= MAX_POINTS):
        d["wp"] = np.round(wp, 2).tolist()
    target = (mapd or {}).get("target_dose")
    n_t = (mapd or {}).get("n_targets", 0)
    try:
        dose = np.asarray(r.get("dose"), dtype=float).reshape(-1)
    except (TypeError, ValueError):
        dose = None
    if dose is not None and n_t and len(dose) == n_t and target:
        d["dose"] = _b64_unit8(dose / (2.0 * float(target)))
    info = []
    for k, label_ in _INFO_FIELDS:
        if k in r and r.get(k) is not None:
            v = r.get(k)
            if k in ("coverage", "dose_sufficiency", "room_coverage") and _num(v):
                text = f"{100 * v:.1f}%"
            else:
                text = _fmt(v)
            info.append([label_, text])
    err = r.get("error")
    if err:
        msg = (f"{err.get('type', 'Error')}: {err.get('message', '')}"
               if isinstance(err, Mapping) else str(err))
        info.append(["error", msg.splitlines()[0][:300] if msg else ""])
    d["info"] = info
    return d


def _viewer_data(data: _Data) -> dict[str, Any]:
    from matplotlib import colormaps

    from experiments.plots import SPEED_CMAP

    maps: dict[str, Any] = {}
    by_map: dict[str, list[Mapping[str, Any]]] = {}
    for r in data.rows:
        by_map.setdefault(str(r.get("map")), []).append(r)
    for name, rs in by_map.items():
        maps[name] = _map_data(rs)
    runs = [_run_data(r, maps.get(str(r.get("map")))) for r in data.rows]
    return {
        "maps": maps,
        "runs": runs,
        "colors": {m: method_color(m) for m in dict.fromkeys(r["method"] for r in runs)},
        "speed_cmap": _cmap_stops(SPEED_CMAP),
        "dose_cmap": _cmap_stops(colormaps["inferno"]),
    }


def _viewer_section(data: _Data) -> str:
    vd = _viewer_data(data)
    runs = vd["runs"]
    options = []
    for m in dict.fromkeys(r["map"] for r in runs):
        opts = "".join(
            f"<option value=\"{i}\">{_e(r['label'])}{'' if r['success'] else ' (failed)'}"
            f"{'' if r['xy'] else ' (no trajectory)'}</option>"
            for i, r in enumerate(runs) if r["map"] == m
        )
        options.append(f"<optgroup label=\"{_e(m)}\">{opts}</optgroup>")
    payload = json.dumps(vd, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    return (
        "<section id=\"viewer\"><h2>Trajectory viewer</h2>"
        "<p class=\"hint\">The executed trajectory of one run coloured by speed (red slow, "
        "green fast), the planned waypoints dashed, the obstacle edges coloured by the UV-C "
        "dose this run gave them (0 to twice the target dose; the cyan mark is the target)."
        "</p><div class=\"filters\"><label>run <select id=\"run-select\">"
        + "".join(options) + "</select></label></div>"
        "<div class=\"viewer\"><canvas id=\"traj-canvas\" width=\"720\" height=\"560\" "
        "role=\"img\" aria-label=\"trajectory of the selected run\"></canvas>"
        "<div class=\"side\"><div id=\"run-title\"></div>"
        "<div class=\"bar\"><span>speed (m/s)</span><div id=\"speed-bar\" class=\"grad\"></div>"
        "<div class=\"ends\"><span id=\"speed-lo\"></span><span id=\"speed-hi\"></span></div></div>"
        "<div class=\"bar\"><span>UV-C dose / target</span><div id=\"dose-bar\" class=\"grad\">"
        "<i class=\"target\"></i></div><div class=\"ends\"><span>0</span><span>2</span></div>"
        "</div><table id=\"run-info\"></table></div></div>"
        f"<script id=\"viewer-data\" type=\"application/json\">{payload}</script></section>"
    )
