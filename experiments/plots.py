"""Figures of a run, after the paper's Section 4 (matplotlib, Agg, small PNGs).

* :func:`plot_paths`: every method's planned path on one map (paper Fig. 4 and Fig. 6a).
* :func:`plot_speed`: the CSA trajectory coloured by speed, green fast, red slow (Fig. 5, 6b).
* :func:`plot_dose`: accumulated UV-C dose per disinfection target (obstacle edge).
* :func:`plot_metrics`: bar charts of the leaderboard metrics with std error bars.
* :func:`plot_factorial`: planner x executor heat maps of one map's mean dose
  sufficiency, coverage and travel time (factorial.md has the same grid over all tasks,
  with intervals).
* :func:`plot_convergence`: best fitness per iteration, CSA vs the PSO variants.
* :func:`plot_learning_curve`: PPO success rate and mean return against timesteps.
* :func:`plot_plan`: one planner result on its map (``disinfect plan --plot``).
* :func:`plot_all`: all of the above for an output directory, into ``DIR/figures``, and
  the performance profiles of :mod:`experiments.profile_plots` (``profiles.png``).

Whatever is coloured by method takes :func:`experiments.drawing.method_color`, so a method
has one colour in every figure (and in the HTML report, :mod:`experiments.report`).

Maps are drawn with row 0 at the bottom (y up, docs/design.md "Coordinates and map files"):
``imshow(origin="lower")`` over the extent ``[0, width] x [0, height]``, so a world point
(x, y) lands where a cell's coordinates say. Figures are built on
``matplotlib.figure.Figure`` directly (no pyplot and no global backend switch), so plotting
is safe in worker processes and threads. Every plot function returns the PNG path it wrote,
or ``None`` when the rows lack its data.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.colors import LinearSegmentedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from disinfect_env.maps import GridMap
from experiments.drawing import DPI, draw_map, method_color
from experiments.drawing import map_figure as _map_figure
from experiments.drawing import save_png as _save

__all__ = [
    "DPI",
    "SPEED_CMAP",
    "draw_map",
    "plot_all",
    "plot_convergence",
    "plot_dose",
    "plot_factorial",
    "plot_learning_curve",
    "plot_metrics",
    "plot_paths",
    "plot_plan",
    "plot_speed",
    "speed_figure",
]

# dark red (slow) -> light green (fast), the paper's Fig. 5 colouring
SPEED_CMAP = LinearSegmentedColormap.from_list(
    "speed", ["#8b0000", "#e34a33", "#fdbb84", "#a6d96a", "#1a9641"]
)
_BAR_METRICS = (
    ("success_rate", "success rate"),
    ("path_length", "path length (m)"),
    ("turns", "turns"),
    ("traj_turns", "trajectory turns"),
    ("travel_time_s", "travel time (s)"),
    ("coverage", "coverage"),
    ("dose_sufficiency", "dose sufficiency"),
    ("dose_per_s", "dose per second (J/m²/s)"),
    ("min_clearance", "min clearance (m)"),
    ("plan_time_s", "plan time (s)"),
)
_FACTORIAL_PLOT = (
    ("dose_sufficiency", "dose sufficiency", "viridis"),
    ("coverage", "coverage", "viridis"),
    ("travel_time_s", "travel time (s)", "magma_r"),
)


# ----------------------------------------------------------------------------- helpers
def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name.replace("*", "star")).strip("_") or "x"


def _xy(a: Any) -> np.ndarray | None:
    if a is None:
        return None
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        return None
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 2:
        return None
    return arr


def _best(rows: Sequence[Mapping[str, Any]], need: Sequence[str]) -> Mapping[str, Any] | None:
    """The successful row with the shortest path among those holding all ``need`` keys
    (unsuccessful rows only if no successful one has them)."""
    have = [r for r in rows if all(r.get(k) is not None for k in need)]
    if not have:
        return None
    ok = [r for r in have if r.get("success") is True] or have

    def length(r: Mapping[str, Any]) -> float:
        v = r.get("path_length")
        return float(v) if isinstance(v, int | float) and math.isfinite(v) else math.inf

    return min(ok, key=lambda r: (length(r), r.get("seed", 0)))


def _by_method(rows: Sequence[Mapping[str, Any]]) -> dict[str, list[Mapping[str, Any]]]:
    out: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        out.setdefault(str(r.get("method")), []).append(r)
    return out


def _reference_rows(
    rows: Sequence[Mapping[str, Any]], method: str
) -> list[Mapping[str, Any]]:
    """Rows labelled ``method`` (or with base method ``method``) driven by the ``adaptive``
    executor (the paper's method), else by any executor."""
    same = [r for r in rows if r.get("method") == method] or [
        r for r in rows if r.get("base_method") == method]
    return [r for r in same if r.get("executor") == "adaptive"] or same


def _colored_line(ax: Any, pts: np.ndarray, values: np.ndarray, cmap: Any, norm: Normalize,
                  lw: float = 3.0) -> LineCollection:
    seg = np.stack([pts[:-1], pts[1:]], axis=1)
    mid = 0.5 * (values[:-1] + values[1:])
    lc = LineCollection(seg, cmap=cmap, norm=norm, linewidths=lw, zorder=3)
    lc.set_array(mid)
    ax.add_collection(lc)
    return lc


# ----------------------------------------------------------------------------- per map
def plot_paths(
    rows: Sequence[Mapping[str, Any]], grid: GridMap, out_png: str | os.PathLike,
    title: str | None = None,
) -> Path | None:
    """Every method's planned path (its shortest successful run) on one figure."""
    paths = []
    for method, rs in _by_method(rows).items():
        best = _best(rs, ["waypoints"])
        wp = _xy(best.get("waypoints")) if best else None
        if wp is not None:
            paths.append((method, best, wp))
    if not paths:
        return None
    fig, ax = _map_figure(grid)
    for method, best, wp in paths:
        color = method_color(method)
        length = best.get("path_length")
        turns = best.get("turns")
        extra = []
        if isinstance(length, int | float):
            extra.append(f"L={length:.2f}")
        if isinstance(turns, int | float):
            extra.append(f"T={turns:g}")
        label = method + (f" ({', '.join(extra)})" if extra else "")
        ax.plot(wp[:, 0], wp[:, 1], "-", color=color, lw=2, marker=".", ms=5, zorder=3,
                label=label)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    ax.set_title(title or f"{grid.name or 'map'}: planned paths")
    return _save(fig, out_png)


def speed_figure(
    grid: GridMap, pts: np.ndarray, speeds: np.ndarray, title: str = "",
    waypoints: np.ndarray | None = None, label: str = "speed (m/s)",
) -> tuple[Figure, Any, LineCollection]:
    """Map + a path coloured by speed (red slow, green fast) + colour bar."""
    fig, ax = _map_figure(grid)
    if waypoints is not None:
        ax.plot(waypoints[:, 0], waypoints[:, 1], "--", color="0.55", lw=1, marker=".", ms=4,
                zorder=2, label="planned")
    lo, hi = float(np.min(speeds)), float(np.max(speeds))
    norm = Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1e-9)
    lc = _colored_line(ax, pts, speeds, SPEED_CMAP, norm)
    fig.colorbar(lc, ax=ax, fraction=0.046, pad=0.04, label=label)
    if title:
        ax.set_title(title)
    return fig, ax, lc


def plot_speed(
    rows: Sequence[Mapping[str, Any]], grid: GridMap, out_png: str | os.PathLike,
    method: str = "csa",
) -> Path | None:
    """The reference method's executed trajectory coloured by speed (paper Fig. 5 / 6b),
    from a row's ``trajectory`` + ``speeds`` (or ``smoothed`` + ``speeds``)."""
    cand = _reference_rows(rows, method)
    best = None
    for key in ("trajectory", "smoothed"):
        best = _best([r for r in cand if _matching(r.get(key), r.get("speeds"))], [key])
        if best is not None:
            pts = _xy(best[key])
            break
    if best is None:
        return None
    v = np.asarray(best["speeds"], dtype=float)
    fig, _, _ = speed_figure(
        grid, pts, v, f"{grid.name or 'map'}: {best.get('method')} speed (seed {best.get('seed')})",
        _xy(best.get("waypoints")),
    )
    return _save(fig, out_png)


def _matching(points: Any, speeds: Any) -> bool:
    pts = _xy(points)
    if pts is None or speeds is None:
        return False
    try:
        v = np.asarray(speeds, dtype=float)
    except (TypeError, ValueError):
        return False
    return v.shape == (len(pts),) and bool(np.all(np.isfinite(v)))


def _dose_targets(grid: GridMap) -> tuple[np.ndarray | None, float | None]:
    """Targets of ``disinfect_env.disinfection.DoseModel(grid)`` as (T, 2, 2) unit edge
    segments (midpoint +- half the edge along the face, from ``targets`` and ``normals``;
    (T, 2) midpoints if the model has no normals), in the model's order, and its default
    target dose."""
    if importlib.util.find_spec("disinfect_env.disinfection") is None:
        return None, None
    try:
        from disinfect_env.disinfection import DoseModel

        model = DoseModel(grid)
        mid = np.asarray(model.targets, dtype=float).reshape(-1, 2)
        normals = getattr(model, "normals", None)
        target = getattr(getattr(model, "uv", None), "target_dose", None)
    except Exception as e:  # noqa: BLE001 - a plot must not take the run down
        warnings.warn(f"dose plot skipped: DoseModel failed ({e})", stacklevel=3)
        return None, None
    if normals is not None and np.shape(normals) == mid.shape:
        n = np.asarray(normals, dtype=float)
        half = 0.5 * np.column_stack([-n[:, 1], n[:, 0]])  # along the edge
        mid = np.stack([mid - half, mid + half], axis=1)
    return mid, float(target) if _num(target) else None


def _row_target_dose(row: Mapping[str, Any]) -> float | None:
    env = row.get("env")
    uv = env.get("uv") if isinstance(env, Mapping) else None
    v = uv.get("target_dose") if isinstance(uv, Mapping) else None
    return float(v) if _num(v) and v > 0 else None


def plot_dose(
    rows: Sequence[Mapping[str, Any]], grid: GridMap, out_png: str | os.PathLike,
    method: str = "csa",
) -> Path | None:
    """Accumulated dose of every disinfection target (obstacle edge facing free space) for
    the reference method's best run; edges coloured by dose, the trajectory faint."""
    cand = _reference_rows(rows, method)
    best = _best(cand, ["dose"])
    if best is None:
        return None
    targets, target_dose = _dose_targets(grid)
    if targets is None:
        return None
    target_dose = _row_target_dose(best) or target_dose
    dose = np.asarray(best["dose"], dtype=float).reshape(-1)
    if len(dose) != len(targets):
        warnings.warn(
            f"dose plot skipped: {len(dose)} doses for {len(targets)} targets", stacklevel=2
        )
        return None
    fig, ax = _map_figure(grid)
    traj = _xy(best.get("trajectory"))
    if traj is not None:
        ax.plot(traj[:, 0], traj[:, 1], "-", color="#1f77b4", lw=1, alpha=0.6, zorder=2)
    # linear up to twice the target dose (brighter = more), so covered edges saturate
    hi = 2.0 * target_dose if target_dose else (float(np.nanmax(dose)) if len(dose) else 1.0)
    norm = Normalize(vmin=0.0, vmax=max(hi, 1e-12))
    cmap = "inferno"
    if targets.ndim == 3:
        lc = LineCollection(targets, cmap=cmap, norm=norm, linewidths=3.5, zorder=4)
        lc.set_array(dose)
        ax.add_collection(lc)
        mappable = lc
    else:
        mappable = ax.scatter(targets[:, 0], targets[:, 1], c=dose, cmap=cmap, norm=norm, s=18,
                              zorder=4, edgecolors="none")
    cb = fig.colorbar(mappable, ax=ax, fraction=0.046, pad=0.04, label="UV-C dose (J/m²)",
                      extend="max")
    title = f"{grid.name or 'map'}: {best.get('method')} UV-C dose"
    if target_dose is not None:
        cb.ax.axhline(target_dose, color="c", lw=2)
        covered = float(np.mean(dose >= target_dose)) if len(dose) else 0.0
        title += f" (coverage {covered:.0%})"
    ax.set_title(title)
    return _save(fig, out_png)


def plot_metrics(
    board: Sequence[Mapping[str, Any]], map_name: str, out_png: str | os.PathLike
) -> Path | None:
    """Bar charts of the leaderboard metrics of one map, std error bars."""
    recs = [r for r in board if r.get("map") == map_name]
    if not recs:
        return None
    metrics = [
        (m, label)
        for m, label in _BAR_METRICS
        if any(_num(r.get(m if m == "success_rate" else f"{m}_mean")) for r in recs)
    ]
    if not metrics:
        return None
    ncols = 4
    nrows = math.ceil(len(metrics) / ncols)
    fig = Figure(figsize=(max(3.0, 0.12 * len(recs) + 1.2) * ncols, 2.8 * nrows + 0.6))
    names = [str(r["method"]) + (f" / {r['executor']}" if r.get("executor") else "")
             for r in recs]
    x = np.arange(len(recs))
    for i, (m, label) in enumerate(metrics):
        ax = fig.add_subplot(nrows, ncols, i + 1)
        if m == "success_rate":
            vals = [r.get(m) for r in recs]
            errs = [0.0] * len(recs)
        else:
            vals = [r.get(f"{m}_mean") for r in recs]
            errs = [r.get(f"{m}_std") for r in recs]
        v = np.array([float(a) if _num(a) else np.nan for a in vals])
        e = np.array([float(a) if _num(a) else 0.0 for a in errs])
        ax.bar(x, np.nan_to_num(v), yerr=e, capsize=3,
               color=[method_color(str(r["method"])) for r in recs])
        ax.set_xticks(x, names, rotation=60, ha="right", fontsize=7)
        ax.set_title(label, fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
    fig.suptitle(f"{map_name}: mean ± std over seeds", fontsize=10)
    fig.tight_layout()
    return _save(fig, out_png)


def plot_factorial(
    board: Sequence[Mapping[str, Any]], map_name: str, out_png: str | os.PathLike
) -> Path | None:
    """Planner x executor heat maps of one map (means over seeds, annotated): dose
    sufficiency, coverage and travel time; learners (executor ``policy``) left out."""
    recs = [r for r in board if r.get("map") == map_name and r.get("executor")
            and r["executor"] != "policy"]
    planners = list(dict.fromkeys(str(r["method"]) for r in recs))
    executors = list(dict.fromkeys(str(r["executor"]) for r in recs))
    if len(planners) < 1 or len(executors) < 2:
        return None
    cell = {(str(r["method"]), str(r["executor"])): r for r in recs}
    fig = Figure(figsize=(3.2 * len(_FACTORIAL_PLOT) + 1.0, 0.32 * len(planners) + 1.6))
    for i, (m, label, cmap) in enumerate(_FACTORIAL_PLOT):
        ax = fig.add_subplot(1, len(_FACTORIAL_PLOT), i + 1)
        z = np.full((len(planners), len(executors)), np.nan)
        for a, p in enumerate(planners):
            for b, e in enumerate(executors):
                v = cell.get((p, e), {}).get(f"{m}_mean")
                if _num(v):
                    z[a, b] = float(v)
        im = ax.imshow(np.ma.masked_invalid(z), cmap=cmap, aspect="auto")
        for a in range(len(planners)):
            for b in range(len(executors)):
                if np.isfinite(z[a, b]):
                    r, g, bl, _ = im.cmap(im.norm(z[a, b]))
                    dark = 0.299 * r + 0.587 * g + 0.114 * bl < 0.5
                    ax.text(b, a, f"{z[a, b]:.3g}", ha="center", va="center", fontsize=6,
                            color="w" if dark else "k")
        ax.set_xticks(range(len(executors)), executors, fontsize=7)
        ax.set_yticks(range(len(planners)), planners if i == 0 else [""] * len(planners),
                      fontsize=7)
        ax.set_title(label, fontsize=9)
    fig.suptitle(f"{map_name}: planner x executor (means over seeds)", fontsize=10)
    fig.tight_layout()
    return _save(fig, out_png)


def _num(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def plot_convergence(
    rows: Sequence[Mapping[str, Any]], out_png: str | os.PathLike, title: str = ""
) -> Path | None:
    """Best fitness per iteration of every method with a ``convergence`` list (CSA and the
    PSO variants): the mean over seeds (shorter runs padded with their last value) and the
    range between seeds shaded."""
    curves = {}
    for method, rs in _by_method(rows).items():
        cs = []
        for r in rs:
            c = r.get("convergence")
            if isinstance(c, list) and c and all(_num(v) for v in c):
                cs.append(np.asarray(c, dtype=float))
        if cs:
            n = max(len(c) for c in cs)
            curves[method] = np.stack([np.pad(c, (0, n - len(c)), mode="edge") for c in cs])
    if not curves:
        return None
    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.add_subplot(1, 1, 1)
    for method, c in curves.items():
        it = np.arange(1, c.shape[1] + 1)
        color = method_color(method)
        ax.plot(it, c.mean(axis=0), color=color, lw=2, label=f"{method} (n={len(c)})")
        if len(c) > 1:
            ax.fill_between(it, c.min(axis=0), c.max(axis=0), color=color, alpha=0.15)
    ax.set_xlabel("iteration")
    ax.set_ylabel("best fitness (path length)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(title or "convergence")
    return _save(fig, out_png)


def learning_curve_groups(
    rows: Sequence[Mapping[str, Any]],
) -> list[tuple[Mapping[str, Any], list[str]]]:
    """The distinct learning curves of ``rows`` (first seen first), each with the maps of the
    rows that carry it."""
    groups: dict[str, tuple[Mapping[str, Any], list[str]]] = {}
    for r in rows:
        lc = r.get("learning_curve")
        if not isinstance(lc, Mapping):
            continue
        t = lc.get("timesteps")
        if not isinstance(t, list) or not t:
            continue
        key = json.dumps({k: lc.get(k) for k in ("timesteps", "success_rate", "mean_return")},
                         sort_keys=True, default=str)
        lc_maps = groups.setdefault(key, (lc, []))[1]
        if str(r.get("map")) not in lc_maps:
            lc_maps.append(str(r.get("map")))
    return list(groups.values())


def plot_learning_curve(
    rows: Sequence[Mapping[str, Any]], out_png: str | os.PathLike
) -> Path | None:
    """PPO success rate and mean return (on the training's validation tasks) against
    timesteps. Rows that carry the same curve (one generalist policy scored on several maps
    and seeds) are drawn once, labelled with every map it was scored on."""
    groups = learning_curve_groups(rows)
    if not groups:
        return None
    fig = Figure(figsize=(10, 3.8))
    axes = [fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)]
    for i, (lc, lc_maps) in enumerate(groups):
        t = np.asarray(lc["timesteps"], dtype=float)
        label = "scored on " + ", ".join(lc_maps)
        for ax, key in zip(axes, ("success_rate", "mean_return"), strict=True):
            y = lc.get(key)
            if isinstance(y, list) and len(y) == len(t):
                ax.plot(t, np.asarray(y, dtype=float), color=f"C{i % 10}", marker="o",
                        ms=3, lw=1.5, label=label if ax is axes[0] else None)
    for ax, label in zip(axes, ("validation success rate", "validation mean return"),
                         strict=True):
        ax.set_xlabel("timesteps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.xaxis.set_major_formatter(
            FuncFormatter(lambda v, _: f"{v / 1e6:g}M" if v >= 1e6 else f"{v / 1e3:g}k"))
    axes[0].legend(fontsize=8)
    fig.suptitle(f"PPO learning curves ({len(groups)} trained "
                 f"{'policy' if len(groups) == 1 else 'policies'}; validation tasks of the "
                 "training)", fontsize=10)
    fig.tight_layout()
    return _save(fig, out_png)


# ----------------------------------------------------------------------------- single plan
def plot_plan(
    grid: GridMap, result: Any, path_png: str | os.PathLike, seed: int = 0,
    env_config: Mapping[str, Any] | None = None,
) -> Path:
    """A planner result in the spirit of the paper's Fig. 5 / 6b: the map, the raw path
    (dashed), the path executed in DisinfectNav-v0 after segmented B-spline smoothing with
    adaptive speed, coloured by the robot's actual speed (red slow, green fast), and the
    obstacle faces coloured by the UV-C dose they received during that run."""
    from experiments.evaluate import execute_path, make_env

    wp = np.asarray(result.waypoints, dtype=float).reshape(-1, 2)
    env = make_env(grid, dict(env_config or {}))
    ep, _ = execute_path(env, wp, seed=seed, executor="adaptive")
    model = env.unwrapped.dose_model
    dose = np.asarray(model.dose, dtype=float)
    target = float(model.uv.target_dose)
    env.close()
    info = ep.info
    title = (f"{getattr(result, 'method', '') or 'plan'}: length {result.length:.2f}, "
             f"turns {result.turns}; coverage {info['coverage']:.1%}, "
             f"{info['time_s']:.0f} s")
    fig, ax, _ = speed_figure(grid, ep.trajectory, ep.speeds, title, wp,
                              label="speed (m/s)")
    targets, _ = _dose_targets(grid)
    if targets is not None and targets.ndim == 3 and len(targets) == len(dose):
        norm = Normalize(vmin=0.0, vmax=2.0 * target)
        lc = LineCollection(targets, cmap="inferno", norm=norm, linewidths=3.5, zorder=4)
        lc.set_array(dose)
        ax.add_collection(lc)
        cb = fig.colorbar(lc, ax=ax, orientation="horizontal", fraction=0.05, pad=0.10,
                          label="UV-C dose on the obstacle faces (J/m²)", extend="max")
        cb.ax.axvline(target, color="c", lw=2)
    ax.legend(loc="upper left", fontsize=8)
    return _save(fig, path_png)


# ----------------------------------------------------------------------------- everything
def _grid_of(rows: Sequence[Mapping[str, Any]]) -> GridMap | None:
    from experiments.suite import resolve_map

    for r in rows:
        spec = r.get("map_spec")
        try:
            grid = resolve_map(spec if isinstance(spec, Mapping) else str(spec))
        except (ValueError, OSError, KeyError, TypeError):
            continue
        if r.get("map_hash") and grid.content_hash() != r["map_hash"]:
            continue
        return grid.replace(name=str(r.get("map"))) if grid.name != r.get("map") else grid
    return None


def plot_all(out_dir: str | os.PathLike, reference: str = "csa") -> list[Path]:
    """Every figure for the rows of ``out_dir``, written to ``out_dir/figures``."""
    from experiments.leaderboard import aggregate, load_rows
    from experiments.profile_plots import plot_profiles

    out = Path(out_dir)
    fig_dir = out / "figures"
    rows = load_rows(out)
    board = aggregate(rows)
    written: list[Path | None] = []
    for map_name in dict.fromkeys(str(r.get("map")) for r in rows):
        mrows = [r for r in rows if str(r.get("map")) == map_name]
        stem = fig_dir / _safe(map_name)
        grid = _grid_of(mrows)
        if grid is not None:
            written.append(plot_paths(mrows, grid, f"{stem}_paths.png"))
            written.append(plot_speed(mrows, grid, f"{stem}_speed.png", reference))
            written.append(plot_dose(mrows, grid, f"{stem}_dose.png", reference))
        written.append(plot_metrics(board, map_name, f"{stem}_metrics.png"))
        written.append(plot_factorial(board, map_name, f"{stem}_factorial.png"))
        written.append(plot_convergence(mrows, f"{stem}_convergence.png",
                                        f"{map_name}: convergence"))
    written.append(plot_learning_curve(rows, fig_dir / "ppo_learning_curve.png"))
    written.append(plot_profiles(rows, fig_dir / "profiles.png"))
    return [p for p in written if p is not None]
