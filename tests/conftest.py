"""Session set-up shared by every test module."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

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


@pytest.fixture(scope="session")
def local_ray():
    """One local Ray for this test process, started as the runner starts its own
    (``experiments.runner.ray_init``: loopback only, 2 CPUs) and shared by the Ray tests,
    which are all in the xdist group "ray": one start-up (several seconds) instead of one per
    test. The runner leaves a Ray it did not start running."""
    import ray

    from experiments.runner import ray_init

    ray_init(2)
    yield ray
    ray.shutdown()
