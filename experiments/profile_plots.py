"""Performance profiles (score distributions) of a navigation run: ``figures/profiles.png``.

One panel per score (default ``length`` and ``dose``, :mod:`experiments.scores`): for every
(method, executor) the fraction of its runs, over all tasks, whose score exceeds ``tau``
(:func:`experiments.stats.performance_profile`), as a step line over ``tau`` from just below
the lowest score of the panel to 1, with the 95 % stratified bootstrap band shaded. A
curve above another everywhere dominates it. The method's colour is
:func:`experiments.drawing.method_color`, the executor its line style.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from experiments.drawing import method_color, save_png
from experiments.scores import SCORE_LABELS, grouped_scores
from experiments.stats import performance_profile

__all__ = ["PROFILE_SCORES", "plot_profiles"]

PROFILE_SCORES = ("length", "dose")
_STYLES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1)), (0, (1, 2)))


def plot_profiles(
    rows: Sequence[Mapping[str, Any]],
    out_png: str | os.PathLike,
    scores: Sequence[str] = PROFILE_SCORES,
    reps: int = 1000,
    seed: int = 0,
) -> Path | None:
    """Write the profile figure of navigation ``rows`` to ``out_png``; None when no row has
    any of ``scores``."""
    groups = grouped_scores([r for r in rows if r.get("mission") != "room"])
    panels = [s for s in scores if any(g["scores"][s] for g in groups.values())]
    if not panels:
        return None
    executors = list(dict.fromkeys(k[1] for k in groups))
    fig = Figure(figsize=(5.2 * len(panels) + 1.8, 4.2))
    handles: dict[str, Any] = {}
    for i, s in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), i + 1)
        low = min(min(min(v) for v in g["scores"][s].values())
                  for g in groups.values() if g["scores"][s])
        low = max(0.0, min(0.9, np.floor(20.0 * low - 1e-9) / 20.0))  # 0.05 below the lowest
        taus = np.linspace(low, 1.0, 201)
        for (method, executor), g in groups.items():
            per = g["scores"][s]
            if not per:
                continue
            prof, lo, hi = performance_profile(per, taus, reps=reps, seed=seed)
            color = method_color(method)
            style = _STYLES[executors.index(executor) % len(_STYLES)]
            label = f"{method} / {executor or '–'}"
            (line,) = ax.plot(taus, prof, color=color, linestyle=style, linewidth=1.2,
                              drawstyle="steps-post")
            ax.fill_between(taus, lo, hi, color=color, alpha=0.15, linewidth=0, step="post")
            handles.setdefault(label, line)
        ax.set_xlim(low, 1.0)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel(f"tau ({SCORE_LABELS[s]})", fontsize=8)
        ax.set_ylabel("fraction of runs with score > tau", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        ax.set_title(SCORE_LABELS[s], fontsize=9)
    fig.legend(list(handles.values()), list(handles), loc="center right", fontsize=6,
               frameon=False)
    fig.suptitle("Performance profiles over all tasks (95 % stratified bootstrap bands)",
                 fontsize=10)
    fig.tight_layout(rect=(0.0, 0.0, 1.0 - 1.7 / (5.2 * len(panels) + 1.8), 1.0))
    return save_png(fig, out_png)
