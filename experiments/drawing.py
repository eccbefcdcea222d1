"""Drawing primitives the figure modules share: a map on an axes, a map figure, PNG saving.

Kept apart from :mod:`experiments.plots` (which re-runs plans through
:mod:`experiments.evaluate`) so that a module the evaluation imports, such as the room
mission's figures, can draw a map without importing the evaluation back (an import circle).
Figures are built on ``matplotlib.figure.Figure`` directly (no pyplot state).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from disinfect_env.maps import GridMap

__all__ = ["DPI", "draw_map", "map_figure", "save_png"]

DPI = 120
_MAP_CMAP = ListedColormap(["#ffffff", "#404040"])


def save_png(fig: Figure, path: str | os.PathLike) -> Path:
    """Write ``fig`` to ``path`` (parent folders created) at :data:`DPI`, tight; the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=DPI, bbox_inches="tight")
    return p


def map_figure(grid: GridMap, width_in: float = 5.5) -> tuple[Figure, Any]:
    """A one-axes figure sized to the map's aspect, with the map drawn (start and goal too)."""
    aspect = grid.height / grid.width
    fig = Figure(figsize=(width_in + 1.2, width_in * aspect + 0.6))
    ax = fig.add_subplot(1, 1, 1)
    draw_map(ax, grid)
    return fig, ax


def draw_map(ax: Any, grid: GridMap, start_goal: bool = True) -> None:
    """Occupancy (obstacles dark) with row 0 at the bottom, start and goal markers."""
    ax.imshow(
        grid.occupancy,
        origin="lower",
        extent=(0, grid.width, 0, grid.height),
        cmap=_MAP_CMAP,
        vmin=0,
        vmax=1,
        interpolation="nearest",
        zorder=0,
    )
    ax.set_xlim(0, grid.width)
    ax.set_ylim(0, grid.height)
    ax.set_aspect("equal")
    ax.set_xlabel("x (cells)")
    ax.set_ylabel("y (cells)")
    if start_goal:
        if grid.start is not None:
            ax.plot(*grid.start, "o", color="#1f77b4", ms=8, mec="k", zorder=5, label="start")
        if grid.goal is not None:
            ax.plot(*grid.goal, "*", color="#d62728", ms=13, mec="k", zorder=5, label="goal")
