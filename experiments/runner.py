"""Resumable sweep runner: every (method, map, seed) job of a config, in worker processes
(``local``) or Ray tasks (``ray``), one atomically written row per job.

Layout of an output directory (DESIGN.md "Results")::

    DIR/experiment.json        the config and the job keys in config order (provenance)
    DIR/rows/<key>.json        one row per job: identity, metric columns, extras, error
    DIR/results.csv            rebuilt from the rows (experiments.leaderboard)
    DIR/leaderboard.csv/.md    rebuilt from the rows
    DIR/tables.md              the paper's Tables 1-2 format

Guarantees:

* Resume: a job whose ``rows/<key>.json`` exists is skipped, so a re-run with the same DIR
  computes only what is missing (``retry_failed=True`` also recomputes the rows of jobs that
  raised or whose worker died; a job function's own unsuccessful result, such as "no path",
  is a finished row). A row is written by the driver only, atomically: temp file in
  ``rows/``, flush, ``os.fsync``, ``os.replace``, then ``fsync`` of the directory. A
  ``kill -9`` at any moment leaves either the whole row or none (plus possibly a ``.*.tmp``
  file, removed on the next run); no row is lost or duplicated.
* Isolation: a job that raises becomes a row with ``success = false`` and
  ``error = {type, message, traceback}`` (the last lines), and the run goes on. A job that
  kills its worker process (segfault, OOM) breaks the pool; the jobs that may have been
  running are then re-run one by one in fresh single-worker pools, and the one that kills
  its worker again becomes an error row of type ``WorkerDied`` (on Ray: after 3 retries).
* Threads: worker processes start with ``OMP/MKL/OPENBLAS/NUMEXPR/NUMBA`` thread counts
  set to 1 in their environment (before they import numpy or torch) and call
  ``torch.set_num_threads(1)`` once torch is loaded, so N workers use N cores.
  A worker whose driver died (``kill -9``) exits within a second instead of lingering.

Backends: ``local`` is a ``ProcessPoolExecutor`` on the ``spawn`` context (workers default
``min(2, cpu count)``); ``ray`` runs each job as a ``@ray.remote(num_cpus=1, max_retries=3,
retry_exceptions=False)`` task (re-run on worker loss, not on a Python exception) on
``ray.init(address=...)`` or a fresh local instance with ``workers`` CPUs; the driver writes
the rows in both cases, so both give the same rows (timing fields aside: ``plan_time_s``,
``wall_time_s``, ``finished_at``).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import importlib
import importlib.util
import json
import multiprocessing as mp
import os
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any

from experiments.config import ExperimentConfig, Job, expand_jobs, load_config
from experiments.leaderboard import METRIC_COLUMNS, rebuild

__all__ = [
    "BACKENDS",
    "RunnerError",
    "TIMING_FIELDS",
    "error_info",
    "execute_job",
    "make_row",
    "resolve_job_fn",
    "row_path",
    "run",
    "write_json_atomic",
]

BACKENDS = ("local", "ray")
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
    "key", "method", "base_method", "map", "map_hash", "map_spec", "seed", "params",
    "execution", "env",
)
TRACEBACK_LINES = 30

JobFn = Callable[[Job], Mapping[str, Any]]


class RunnerError(RuntimeError):
    """The run cannot start (no job function, backend unavailable); nothing was run."""


# ----------------------------------------------------------------------------- job functions
def default_job_fn(job: Job) -> Mapping[str, Any]:
    """``experiments.evaluate.run_job``, imported in the worker (keeps the driver light)."""
    from experiments.evaluate import run_job

    return run_job(job)


def resolve_job_fn(spec: str | JobFn | None) -> JobFn:
    """A job function from ``None`` (the default), a callable, or ``"module:function"``.

    The ``"module:function"`` form (CLI ``--job-fn``) exists for tests: the function must be
    a top-level function of an importable module, so worker processes can unpickle it.
    """
    if spec is None:
        if importlib.util.find_spec("experiments.evaluate") is None:
            raise RunnerError(
                "experiments.evaluate (run_job) is not available, so there is nothing to run"
            )
        return default_job_fn
    if callable(spec):
        return spec
    mod_name, sep, fn_name = str(spec).partition(":")
    if not sep or not mod_name or not fn_name:
        raise ValueError(f"job function must be given as module:function, got {spec!r}")
    try:
        fn = getattr(importlib.import_module(mod_name), fn_name)
    except (ImportError, AttributeError) as e:
        raise ValueError(f"cannot load job function {spec!r}: {e}") from None
    if not callable(fn):
        raise ValueError(f"job function {spec!r} is not callable")
    return fn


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
    missing = [c for c in METRIC_COLUMNS if c not in row]
    if result is not None and error is None and missing:
        warns.append(f"missing metric column(s): {', '.join(missing)}")
    for c in METRIC_COLUMNS:
        row.setdefault(c, None)
    clash = [k for k in IDENTITY_FIELDS if k in row and k != "method"]
    if clash:
        warns.append(f"result key(s) {', '.join(clash)} replaced by the job's identity")
    row.update(
        key=job.key,
        method=job.label,
        base_method=job.method,
        map=job.map_name,
        map_hash=job.map_hash,
        map_spec=job.map_spec,
        seed=job.seed,
        params=job.params,
        execution=job.execution,
        env=job.env,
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


def execute_job(job_fn: JobFn, job: Job) -> dict[str, Any]:
    """Run one job in the current process and return its row; never raises for a failing
    job (KeyboardInterrupt aside)."""
    _limit_threads()
    t0 = time.perf_counter()
    try:
        result = job_fn(job)
        error = None
    except KeyboardInterrupt:
        raise
    except BaseException as e:  # noqa: BLE001 - a failing job is data, not a crash
        result, error = None, error_info(e)
    return make_row(job, result, error, time.perf_counter() - t0)


def row_path(out_dir: str | os.PathLike, key: str) -> Path:
    return Path(out_dir) / "rows" / f"{key}.json"


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write a file so that readers see the old or the new content, never a part: temp file
    in the same directory, flush, fsync, rename over the target, fsync the directory."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)


def write_json_atomic(path: str | os.PathLike, obj: Any) -> None:
    """:func:`write_text_atomic` of compact JSON (NaN and inf kept, as Python writes them)."""
    write_text_atomic(path, json.dumps(obj, separators=(",", ":")) + "\n")


def _clean_temp_files(directory: Path) -> None:
    for p in directory.glob(".*.tmp"):
        with contextlib.suppress(OSError):
            p.unlink()


def _crashed(row: Mapping[str, Any]) -> bool:
    """The job raised (or its worker died): the runner recorded ``error`` as a dict. A job
    function may also report an ``error`` string of its own (e.g. no path found); such a
    row is a finished, unsuccessful run."""
    return isinstance(row.get("error"), Mapping)


def _read_row(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


# ----------------------------------------------------------------------------- backends
RowSink = Callable[[Job, dict[str, Any]], None]


def _pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=mp.get_context("spawn"),
        initializer=_init_worker,
        initargs=(os.getpid(),),
    )


def _shared_pool_pass(jobs: list[Job], job_fn: JobFn, workers: int, sink: RowSink) -> bool:
    """Run jobs in one pool, rows to ``sink``; True if the pool broke (a worker died)."""
    ex = _pool(min(workers, len(jobs)))
    with _thread_env():  # the first submit starts the worker processes
        futures = {ex.submit(execute_job, job_fn, job): job for job in jobs}
    pending = set(futures)
    broken = False
    try:
        while pending and not broken:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                job = futures[fut]
                try:
                    row = fut.result()
                except BrokenProcessPool:
                    broken = True
                    continue
                except Exception as e:  # e.g. an unpicklable job function or result
                    row = make_row(job, None, error_info(e))
                sink(job, row)
    except BaseException:  # Ctrl-C (or a failing row write): stop now, not after the queue
        _terminate(ex)
        raise
    ex.shutdown(wait=not broken, cancel_futures=True)
    return broken


def _terminate(ex: ProcessPoolExecutor) -> None:
    """Cancel what is queued and stop the workers without waiting for their jobs; the rows
    already written stay, the interrupted jobs run again on the next run."""
    procs = list((getattr(ex, "_processes", None) or {}).values())  # no public API in 3.11
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(timeout=5)


def _worker_died(e: BaseException) -> dict[str, str]:
    """The same error for a dead worker on either backend."""
    return {
        "type": "WorkerDied",
        "message": f"the worker process died while running this job ({type(e).__name__}); "
        "see the worker's stderr",
        "traceback": "",
    }


def _run_isolated(job: Job, job_fn: JobFn) -> dict[str, Any]:
    """One job in its own single-worker pool: a dead worker is this job's fault."""
    ex = _pool(1)
    try:
        with _thread_env():
            fut = ex.submit(execute_job, job_fn, job)
        return fut.result()
    except BrokenProcessPool as e:
        return make_row(job, None, _worker_died(e))
    except BaseException:
        _terminate(ex)
        raise
    finally:
        ex.shutdown(wait=True)


def _run_local(jobs: list[Job], job_fn: JobFn, workers: int, sink: RowSink) -> None:
    finished: set[str] = set()

    def record(job: Job, row: dict[str, Any]) -> None:
        finished.add(job.key)
        sink(job, row)

    todo = list(jobs)
    while todo:
        if not _shared_pool_pass(todo, job_fn, workers, record):
            return
        # A worker died. The pool hands out work in submission order, at most workers + 1
        # items ahead, so the culprit is among the first workers + 1 unfinished jobs: re-run
        # those one by one in isolation, then the rest in a fresh shared pool.
        unfinished = [j for j in todo if j.key not in finished]
        suspects, todo = unfinished[: workers + 1], unfinished[workers + 1 :]
        for job in suspects:
            record(job, _run_isolated(job, job_fn))


def _run_ray(
    jobs: list[Job], job_fn: JobFn, workers: int, address: str | None, quiet: bool,
    sink: RowSink,
) -> None:
    try:
        import ray
    except ImportError:
        raise RunnerError(
            "the ray backend needs Ray: pip install 'disinfect-nav[ray]' (or ray)"
        ) from None
    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": not quiet,
            "runtime_env": {"env_vars": dict(THREAD_ENV)},
        }
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=workers, **kwargs)
        started = True
    try:
        task = ray.remote(num_cpus=1, max_retries=3, retry_exceptions=False)(execute_job)
        refs = {task.remote(job_fn, job): job for job in jobs}
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1)
            for ref in done:
                job = refs.pop(ref)
                try:
                    row = ray.get(ref)
                except ray.exceptions.WorkerCrashedError as e:  # lost after max_retries
                    row = make_row(job, None, _worker_died(e))
                except Exception as e:  # any other Ray error
                    row = make_row(job, None, error_info(e))
                sink(job, row)
    finally:
        if started:
            ray.shutdown()


# ----------------------------------------------------------------------------- run
def _as_config(config: ExperimentConfig | str | os.PathLike | None) -> ExperimentConfig:
    if isinstance(config, ExperimentConfig):
        return config
    return load_config(config)


def default_workers() -> int:
    return max(1, min(2, os.cpu_count() or 1))


def run(
    config: ExperimentConfig | str | os.PathLike | None,
    out_dir: str | os.PathLike,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    quiet: bool = False,
    job_fn: JobFn | str | None = None,
    retry_failed: bool = False,
) -> dict[str, Any]:
    """Run every job of ``config`` not already in ``out_dir/rows`` and rebuild the tables.

    Worker processes are spawned, so a script that calls this with the local backend needs
    the ``if __name__ == "__main__":`` guard (else every worker dies at start-up, and every
    job becomes a ``WorkerDied`` row).

    Args:
        config: an ExperimentConfig, a config path or packaged name, or None (default.toml).
        out_dir: output directory (created).
        workers: parallel jobs (default ``min(2, cpu count)``).
        backend: ``"local"`` (process pool) or ``"ray"``.
        address: Ray cluster address (``ray`` backend; None starts a local instance).
        quiet: no progress bar.
        job_fn: the function run per job (a picklable top-level function, or
            ``"module:function"``); default ``experiments.evaluate.run_job``.
        retry_failed: also recompute the rows of jobs that raised (error recorded by the
            runner), e.g. after fixing a bug.

    Returns:
        A summary: ``jobs``, ``skipped``, ``ran``, ``failed`` (error rows written now),
        ``unsuccessful`` (rows with success false written now), ``wall_time_s``, paths.
    """
    config = _as_config(config)
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    jobs = expand_jobs(config)
    fn = resolve_job_fn(job_fn)
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise RunnerError("the ray backend needs Ray: pip install 'disinfect-nav[ray]' (or ray)")

    out = Path(out_dir)
    rows_dir = out / "rows"
    rows_dir.mkdir(parents=True, exist_ok=True)
    _clean_temp_files(rows_dir)
    _clean_temp_files(out)
    _write_experiment(out, config, jobs)

    pending = []
    for job in jobs:
        p = row_path(out, job.key)
        if p.exists():
            if not retry_failed:
                continue
            old = _read_row(p)
            if old is not None and not _crashed(old):
                continue
        pending.append(job)
    skipped = len(jobs) - len(pending)

    counts = {"ran": 0, "failed": 0, "unsuccessful": 0}
    t0 = time.perf_counter()
    bar = _progress(len(jobs), skipped, config.name, quiet or not pending)

    def sink(job: Job, row: dict[str, Any]) -> None:
        write_json_atomic(row_path(out, job.key), row)
        counts["ran"] += 1
        counts["failed"] += _crashed(row)
        counts["unsuccessful"] += not row.get("success")
        if bar is not None:
            bar.update(1)
            if counts["failed"]:
                bar.set_postfix(errors=counts["failed"], refresh=False)

    try:
        if pending:
            if backend == "local":
                _run_local(pending, fn, workers, sink)
            else:
                _run_ray(pending, fn, workers, address, quiet, sink)
    finally:
        if bar is not None:
            bar.close()
    tables = rebuild(out)
    return {
        "name": config.name,
        "out_dir": str(out),
        "backend": backend,
        "workers": workers,
        "jobs": len(jobs),
        "skipped": skipped,
        **counts,
        "wall_time_s": time.perf_counter() - t0,
        **{k: str(v) for k, v in tables.paths.items()},
    }


def _progress(total: int, initial: int, name: str, quiet: bool) -> Any:
    if quiet:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc=name, unit="job", dynamic_ncols=True,
                smoothing=0.1)


def _write_experiment(out: Path, config: ExperimentConfig, jobs: Iterable[Job]) -> None:
    """experiment.json: this config, and the job order (this config's keys first, then the
    keys of earlier configs written to the same directory)."""
    keys = [j.key for j in jobs]
    path = out / "experiment.json"
    old = _read_row(path) if path.exists() else None
    if old and isinstance(old.get("jobs"), list):
        seen = set(keys)
        keys += [k for k in old["jobs"] if isinstance(k, str) and k not in seen]
    write_json_atomic(path, {"config": config.to_dict(), "jobs": keys})

