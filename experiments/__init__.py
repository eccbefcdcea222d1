"""Experiments for disinfect-nav: TOML configs, a resumable sweep runner (local processes or
Ray), the leaderboard, the paper's Tables 1-2, plots and the ``disinfect`` command line.

Typical use::

    from experiments.config import load_config
    from experiments.runner import run

    summary = run(load_config("experiments/configs/paper.toml"), "results/paper", workers=2)

Layers, each importing only those below it: ``schema`` (results columns, row validation)
and ``io`` (atomic writes, directory lock); ``config``; ``evaluate`` (one job);
``leaderboard``; ``runner``; ``plots``; ``cli``.

The submodules are imported lazily so ``import experiments`` stays light (no matplotlib,
torch or ray until a function needs them).
"""

from __future__ import annotations

__all__ = ["cli", "config", "evaluate", "io", "leaderboard", "plots", "runner", "schema"]
