"""Session set-up shared by every test module."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def pytest_configure(config) -> None:
    """In the main pytest process (not in an xdist worker), fill numba's cache first, in two
    processes at once (tests/numba_warmup.py says why). Best effort: a failure here only
    costs time, and the tests themselves report real faults. DISINFECT_NO_WARMUP=1 skips it."""
    if hasattr(config, "workerinput") or os.environ.get("DISINFECT_NO_WARMUP"):
        return
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    procs = [subprocess.Popen([sys.executable, "-m", "tests.numba_warmup", part], cwd=ROOT,
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
             for part in ("csa", "rest")]
    for p in procs:
        p.wait()
