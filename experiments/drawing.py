"""Drawing primitives the figure modules share: a map on an axes, a map figure, PNG saving,
and the one method -> colour mapping (:func:`method_color`) every figure and the HTML report
use, so a method has the same colour everywhere.

Kept apart from :mod:`experiments.plots` (which re-runs plans through
:mod:`experiments.evaluate`) so that a module the evaluation imports, such as the room
mission's figures, can draw a map without importing the evaluation back (an import circle).
Figures are built on ``matplotlib.figure.Figure`` directly (no pyplot state).
"""

from __future__ import annotations

import colorsys
import hashlib
import os
from pathlib import Path
from typing import Any

from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from disinfect_env.maps import GridMap

__all__ = ["DPI", "METHOD_COLORS", "draw_map", "map_figure", "method_color", "save_png"]

DPI = 120
_MAP_CMAP = ListedColormap(["#ffffff", "#404040"])

# Every planner of agents.base._MODULES, the learners (experiments.config.LEARNERS and the
# DQN baseline) and the room planners (agents.room): one colour each, no two alike (pairwise
# CIE76 distance >= 24 in Lab), none too pale to see on a white map. The nav methods, which
# share figures, take the most distinct ones.
METHOD_COLORS: dict[str, str] = {
    "csa": "#e6194b",  # red: the paper's method
    "csa-memetic": "#800000",  # maroon
    "csa-seeded": "#602050",  # plum
    "random-search": "#2a00ff",  # ultramarine
    "pso": "#3cb44b",  # green
    "nli-pso": "#808000",  # olive
    "sa-pso": "#469990",  # teal
    "pso-dls": "#f58231",  # orange
    "prm": "#911eb4",  # purple
    "rrt*": "#42d4f4",  # cyan
    "dijkstra": "#4363d8",  # blue
    "astar": "#9a6324",  # brown
    "theta*": "#f032e6",  # magenta
    "optimal": "#000000",  # black
    "grid-optimal": "#006400",  # dark green
    "q-learning": "#000075",  # navy
    "ppo": "#e377c2",  # pink
    "dqn": "#a9a9a9",  # grey
    "conroy": "#b8860b",  # dark goldenrod
    "sweep": "#bfef45",  # lime
    "csa-room": "#fabed4",  # light pink
    "lower-bound": "#2f4f4f",  # dark slate
    "dwell-bound": "#ff1493",  # deep pink
}


def method_color(name: str) -> str:
    """The colour (``#rrggbb``) of method ``name`` (a row's ``method``, i.e. the job's
    label): :data:`METHOD_COLORS` for a known method, else a colour derived from a hash of
    the name (a mid-light, saturated hue), the same in every process and run."""
    key = str(name)
    if key in METHOD_COLORS:
        return METHOD_COLORS[key]
    h = int.from_bytes(hashlib.sha256(key.encode("utf-8")).digest()[:4], "big")
    hue = (h % 3600) / 3600.0
    light = 0.38 + 0.14 * ((h >> 12) % 4) / 3.0
    sat = 0.65 + 0.25 * ((h >> 16) % 3) / 2.0
    r, g, b = colorsys.hls_to_rgb(hue, light, sat)
    return f"#{round(255 * r):02x}{round(255 * g):02x}{round(255 * b):02x}"


def save_png(fig: Figure, path: str | os.PathLike) -> Path:
    """Write ``fig`` to ``path`` (parent folders created) at :data:`DPI`, tight; the path."""
    import io

    from disinfect_env.files import write_bytes_atomic

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    fig.savefig(buf, dpi=DPI, bbox_inches="tight", format="png")
    write_bytes_atomic(p, buf.getvalue())  # atomic, never through a symbolic link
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
