"""Session set-up shared by every test module."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NUMBA_CACHES = ROOT / ".numba-cache"


def _source_key() -> str:
    """A hash of every module of the two packages that hold compiled kernels."""
    h = hashlib.sha256()
    for pkg in ("agents", "disinfect_env"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            h.update(str(path.relative_to(ROOT)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


# numba's ``cache=True`` re-compiles a kernel when its own file changes, not when a kernel it
# calls in another file does (csa's fitness calls kernels.py, optimal calls grid_search's
# heap, the dose model and the planners call disinfect_env.geometry). So the tests keep
# numba's cache in a folder keyed by the source of both packages: any edit starts a fresh
# cache, and no test runs a stale kernel. Set before anything imports numba (it reads the
# variable once); xdist workers and the subprocesses of the tests inherit it. An explicit
# NUMBA_CACHE_DIR is left alone.
if "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = str(NUMBA_CACHES / _source_key())


def pytest_configure(config) -> None:
    """In the main pytest process (not in an xdist worker), fill numba's cache first, in two
    processes at once (tests/numba_warmup.py says why). Best effort: a failure here only
    costs time, and the tests themselves report real faults. DISINFECT_NO_WARMUP=1 skips it."""
    if hasattr(config, "workerinput"):
        return
    current = Path(os.environ["NUMBA_CACHE_DIR"])
    if current.parent == NUMBA_CACHES and NUMBA_CACHES.is_dir():
        for old in NUMBA_CACHES.iterdir():  # caches of sources that are gone
            if old != current:
                shutil.rmtree(old, ignore_errors=True)
    if os.environ.get("DISINFECT_NO_WARMUP"):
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
