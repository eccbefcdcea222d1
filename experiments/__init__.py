"""Experiments for disinfect-nav: TOML configs, a resumable sweep runner (local processes or
Ray), the leaderboard, the paper's Tables 1-2, plots and the ``disinfect`` command line.

Typical use::

    from experiments.config import load_config
    from experiments.runner import run

    summary = run(load_config("experiments/configs/paper.toml"), "results/paper", workers=2)

Layers, each importing only those below it: ``schema`` (results columns, row validation)
and ``io`` (atomic writes, directory lock); ``config`` (with ``config_jobs``: jobs and their
keys, and ``config_params``: the per-method and env tables); ``evaluate`` (one job; ``room``
for the whole-room mission); ``stats`` (interval estimates, numpy only) and ``scores``
(per-task normalised scores) under ``suite_board`` (board.csv/.md) and ``factorial``
(factorial.md), all under ``leaderboard``; ``worker`` (what runs inside a worker: thread
limits, the job timeout, the row) and ``runner``; ``drawing``, ``plots``, ``profile_plots`` and
``room_plots`` (figures); ``report`` (the self-contained ``report.html``, its CSS and JS in
``report_assets``); ``cli``.

The submodules are imported lazily so ``import experiments`` stays light (no matplotlib,
torch or ray until a function needs them).
"""

from __future__ import annotations

__all__ = ["cli", "config", "config_jobs", "config_params", "drawing", "evaluate", "factorial",
           "io", "leaderboard", "plots", "profile_plots", "report", "report_assets", "room",
           "room_plots", "runner", "schema", "scores", "stats", "suite_board", "worker"]
