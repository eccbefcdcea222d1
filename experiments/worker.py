"""What runs in a worker process (a local pool worker or a Ray task): one thread per numeric
library, a wall-clock limit per job, and the row of a job's result or error.

Split from :mod:`experiments.runner` (which schedules the jobs and writes the rows); the
runner re-exports the public names (``execute_job``, ``make_row``, ``error_info``,
``JobTimeout``, ``TIMING_FIELDS``, ``THREAD_ENV``), so ``from experiments.runner import ...``
keeps working.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import asdict, is_dataclass
from typing import Any

from experiments.config import Job
from experiments.schema import METRIC_COLUMNS, ROOM_METRIC_COLUMNS

__all__ = [
    "IDENTITY_FIELDS",
    "JobFn",
    "JobTimeout",
    "ROW_VERSION",
    "THREAD_ENV",
    "TIMING_FIELDS",
    "error_info",
    "execute_job",
    "execute_jobs",
    "make_row",
]

ROW_VERSION = 1
TIMING_FIELDS = ("plan_time_s", "wall_time_s", "finished_at")
THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
}
IDENTITY_FIELDS = (
    "key", "method", "base_method", "executor", "kind", "mission", "map", "map_hash",
    "map_spec", "seed", "params", "tracker", "env", "cold_start", "timeout_s",
)
TRACEBACK_LINES = 30

JobFn = Callable[[Job], Mapping[str, Any]]


class JobTimeout(Exception):
    """A job ran longer than its ``timeout_s``."""


# ----------------------------------------------------------------------------- threads
def _limit_threads() -> None:
    for k, v in THREAD_ENV.items():
        os.environ[k] = v
    torch = sys.modules.get("torch")
    if torch is not None:
        with contextlib.suppress(Exception):
            if torch.get_num_threads() != 1:
                torch.set_num_threads(1)


@contextlib.contextmanager
def _thread_env() -> Any:
    """THREAD_ENV in os.environ while worker processes are started, so a spawned worker has
    it from exec on, before numpy loads OpenBLAS (which reads it once, at load time)."""
    saved = {k: os.environ.get(k) for k in THREAD_ENV}
    os.environ.update(THREAD_ENV)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _watch_parent(parent_pid: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != parent_pid:
            os._exit(3)


def _init_worker(parent_pid: int) -> None:
    """Process-pool initializer: one thread per library, exit when the driver dies."""
    _limit_threads()
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()


# ----------------------------------------------------------------------------- rows
def _jsonable(x: Any, warnings_: list[str], where: str = "result") -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v, warnings_, f"{where}.{k}") for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v, warnings_, where) for v in x]
    if x is None or isinstance(x, bool | str):
        return x
    if isinstance(x, int):
        return int(x)
    if isinstance(x, float):
        return float(x)
    if hasattr(x, "tolist") and callable(x.tolist):  # numpy arrays and scalars
        return _jsonable(x.tolist(), warnings_, where)
    if is_dataclass(x) and not isinstance(x, type):
        return _jsonable(asdict(x), warnings_, where)
    warnings_.append(f"{where}: {type(x).__name__} stored as its repr")
    return repr(x)


def error_info(exc: BaseException) -> dict[str, str]:
    """``{type, message, traceback}`` of an exception, the traceback cut to its last lines."""
    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    lines = tb.rstrip("\n").splitlines()
    return {
        "type": type(exc).__name__,
        "message": str(exc),
        "traceback": "\n".join(lines[-TRACEBACK_LINES:]),
    }


def make_row(
    job: Job,
    result: Mapping[str, Any] | None,
    error: Mapping[str, str] | None = None,
    wall_time_s: float | None = None,
) -> dict[str, Any]:
    """A row: the job's identity, every metric column (None where absent), the result's
    extras, ``error`` (None or {type, message, traceback}), timing and a format version."""
    warns: list[str] = []
    row: dict[str, Any] = {}
    if result is not None:
        if not isinstance(result, Mapping):
            error = {
                "type": "TypeError",
                "message": f"job function returned {type(result).__name__}, not a dict",
                "traceback": "",
            }
        else:
            row.update(_jsonable(result, warns))
    metric_columns = ROOM_METRIC_COLUMNS if job.mission == "room" else METRIC_COLUMNS
    missing = [c for c in metric_columns if c not in row]
    if result is not None and error is None and missing:
        warns.append(f"missing metric column(s): {', '.join(missing)}")
    for c in metric_columns:
        row.setdefault(c, None)
    clash = [k for k in IDENTITY_FIELDS if k in row and k != "method"]
    if clash:
        warns.append(f"result key(s) {', '.join(clash)} replaced by the job's identity")
    row.update(
        key=job.key,
        method=job.label,
        base_method=job.method,
        executor=job.executor,
        kind=job.kind,
        mission=job.mission,
        map=job.map_name,
        map_hash=job.map_hash,
        map_spec=job.map_spec,
        seed=job.seed,
        params=job.params,
        tracker=job.tracker,
        env=job.env,
        cold_start=job.cold_start,
        timeout_s=job.timeout_s,
    )
    if error is not None:
        row["success"] = False
        row["error"] = dict(error)
    else:
        row["success"] = bool(row["success"]) if row["success"] is not None else False
        row.setdefault("error", None)
    if warns:
        row["warnings"] = warns
    row["wall_time_s"] = wall_time_s
    row["finished_at"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    row["row_version"] = ROW_VERSION
    return row


@contextlib.contextmanager
def _deadline(seconds: float) -> Any:
    """Raise JobTimeout in this (main) thread after ``seconds``; no-op off the main thread."""
    usable = (hasattr(signal, "setitimer")
              and threading.current_thread() is threading.main_thread())
    if not usable:
        yield
        return

    def on_alarm(signum: int, frame: Any) -> None:
        raise JobTimeout(f"the job exceeded its timeout of {seconds:g} s (timeout_s)")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, float(seconds))
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)


def execute_job(job_fn: JobFn, job: Job) -> dict[str, Any]:
    """Run one job in the current process within its ``timeout_s`` and return its row;
    never raises for a failing job (KeyboardInterrupt aside)."""
    _limit_threads()
    t0 = time.perf_counter()
    try:
        with _deadline(job.timeout_s):
            result = job_fn(job)
        error = None
    except KeyboardInterrupt:
        raise
    except BaseException as e:  # noqa: BLE001 - a failing job is data, not a crash
        result, error = None, error_info(e)
    return make_row(job, result, error, time.perf_counter() - t0)


def execute_jobs(job_fn: JobFn, jobs: list[Job]) -> list[dict[str, Any]]:
    """:func:`execute_job` of each job in turn, in one process (jobs sharing a plan)."""
    return [execute_job(job_fn, job) for job in jobs]


def _worker_died(e: BaseException) -> dict[str, str]:
    """The same error for a dead worker on either backend."""
    return {
        "type": "WorkerDied",
        "message": f"the worker process died while running this job ({type(e).__name__}); "
        "see the worker's stderr",
        "traceback": "",
    }
