"""Figures of the whole-room mission: the dose on every face, coverage against time for every
method, and a tour coloured by speed with its dwell points sized by time (matplotlib, no
pyplot state).

``python -m experiments.room --map paper20 --out results/room_figs`` (``experiments.room.
make_room_figures``) plans and drives every room planner on one map and writes the three
figures: ``<map>_coverage.png`` (coverage against time, every method, the lower bound as a
vertical line), ``<map>_dose_<method>.png`` (the dose on every face after the executed run,
with the trajectory) and ``<map>_tour_<method>.png`` (the planned tour coloured by speed,
dwell points sized by seconds).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from disinfect_env.disinfection import edge_targets
from disinfect_env.maps import GridMap
from experiments.drawing import draw_map, method_color
from experiments.drawing import save_png as _save

__all__ = ["plot_face_dose", "plot_coverage_curves", "plot_tour_speed"]


def _map_fig(grid: GridMap) -> tuple[Figure, Any]:
    fig = Figure(figsize=(6.7, 5.5 * grid.height / grid.width + 0.6))
    ax = fig.add_subplot(1, 1, 1)
    draw_map(ax, grid, start_goal=False)
    return fig, ax


def plot_face_dose(grid: GridMap, dose: Sequence[float], out: str | os.PathLike,
                   target_dose: float = 100.0, trajectory: Any = None,
                   title: str = "") -> Path:
    """Every face drawn as its unit edge, coloured by dose / target (capped at 1; red = 0)."""
    mid, nrm, _ = edge_targets(grid.occupancy)
    d = np.asarray(dose, dtype=float)
    if d.shape != (len(mid),):
        raise ValueError(f"dose must have one entry per face ({len(mid)}), got {d.shape}")
    tangent = nrm[:, ::-1] * np.array([1.0, -1.0])
    segs = np.stack([mid - 0.5 * tangent, mid + 0.5 * tangent], axis=1)
    fig, ax = _map_fig(grid)
    if trajectory is not None and len(trajectory):
        t = np.asarray(trajectory, dtype=float)
        ax.plot(t[:, 0], t[:, 1], "-", color="0.6", lw=0.7, zorder=1)
    lc = LineCollection(segs, cmap="RdYlGn", norm=Normalize(0.0, 1.0), linewidths=3, zorder=3)
    lc.set_array(np.minimum(d / target_dose, 1.0))
    ax.add_collection(lc)
    fig.colorbar(lc, ax=ax, label="dose / target (capped at 1)")
    ax.set_title(title or "UV-C dose on every face")
    return _save(fig, out)


def plot_coverage_curves(curves: Mapping[str, Sequence[Sequence[float]]],
                         out: str | os.PathLike, title: str = "") -> Path:
    """Room coverage (share of reachable faces at the target) against time, one line per
    method; ``curves[name]`` is a list of (time_s, coverage). A method with a single time
    (the lower bound) is drawn as a vertical line."""
    fig = Figure(figsize=(6.5, 4.0))
    ax = fig.add_subplot(1, 1, 1)
    for name, c in curves.items():
        c = np.asarray(c, dtype=float).reshape(-1, 2)
        if len(c) == 1:
            ax.axvline(c[0, 0], ls="--", color=method_color(name), lw=1, label=name)
        else:
            ax.plot(c[:, 0], c[:, 1], color=method_color(name), label=name)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("room coverage")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title or "coverage of the reachable faces against time")
    return _save(fig, out)


def plot_tour_speed(grid: GridMap, plan, out: str | os.PathLike, title: str = "") -> Path:
    """The plan's tour coloured by its planned speed (m/s), dwell points as circles whose
    area grows with their seconds."""
    fig, ax = _map_fig(grid)
    tour = np.asarray(plan.tour, dtype=float)
    if len(tour) >= 2:
        seg = np.hypot(*np.diff(tour, axis=0).T)
        t = np.asarray(plan.segment_times_s, dtype=float)
        v = np.where(t > 0, seg / np.maximum(t, 1e-12), 0.0) * grid.cell_size
        lc = LineCollection(np.stack([tour[:-1], tour[1:]], axis=1), cmap="viridis",
                            norm=Normalize(0.0, max(float(v.max()), 1e-9)), linewidths=2,
                            zorder=3)
        lc.set_array(v)
        ax.add_collection(lc)
        fig.colorbar(lc, ax=ax, label="planned speed (m/s)")
    dw = plan.dwell
    if len(dw):
        sec = np.asarray(dw.seconds, dtype=float)
        ax.scatter(dw.points[:, 0], dw.points[:, 1], s=8 + 120 * sec / max(sec.max(), 1e-9),
                   facecolors="none", edgecolors="#d62728", zorder=4, label="dwell (size = s)")
        ax.legend(loc="upper right", fontsize=8)
    ax.plot(*tour[0], "o", color="#1f77b4", ms=8, mec="k", zorder=5)
    ax.set_title(title or f"{plan.method}: {plan.total_time_s:.0f} s planned")
    return _save(fig, out)
