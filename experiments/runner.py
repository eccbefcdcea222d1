"""Resumable sweep runner: every (method, executor, map, seed) job of a config, in worker
processes (``local``) or Ray tasks (``ray``), one atomically written row per job.

Layout of an output directory (docs/design.md "Results")::

    DIR/.lock                  held (flock) by the run using DIR; holds its PID
    DIR/experiment.json        the config and the job keys in config order (provenance)
    DIR/rows/<key>.json        one row per job: identity, metric columns, extras, error
    DIR/artifacts/             what learners cache (Job.artifacts_dir), e.g. a trained policy
    DIR/results.csv            rebuilt from the rows (experiments.leaderboard)
    DIR/leaderboard.csv/.md    rebuilt from the rows
    DIR/tables.md              the paper's Tables 1-2 format
    DIR/figures/, report.html  written by the CLI after a run (experiments.plots, .report)

Guarantees:

* One run per directory: a run holds an exclusive lock on ``DIR/.lock``; a second run on
  the same DIR stops at once with an error naming the holder's PID (``wait=True``,
  CLI ``--wait``: it waits for the holder instead). The kernel releases the lock when its
  holder exits, however it exits.
* Resume: a job whose ``rows/<key>.json`` holds a valid row of that job is skipped, so a
  re-run with the same DIR computes only what is missing (``retry_failed=True`` also
  recomputes the rows of jobs that raised or whose worker died; a job function's own
  unsuccessful result, such as "no path", is a finished row). Every row file is validated on
  load (:func:`experiments.schema.validate_row`: a JSON object with every column of the
  schema at its type, and the key inside equal to the file name's): an invalid, truncated,
  empty or unparsable row file is reported by path and recomputed. A row is written by the
  driver only, atomically (:mod:`experiments.io`). A ``kill -9`` at any moment leaves
  either the whole row or none (plus possibly a temp file, removed by the next run once its
  writer is gone); no row is lost or duplicated.
* Timeout: every job has a wall-clock limit (``Job.timeout_s``, config ``timeout_s``,
  default 1800 s). A job over it is interrupted and becomes an error row of type
  ``JobTimeout`` naming the limit. The limit is enforced twice: a ``SIGALRM`` timer in the
  process that runs the job interrupts Python code, and the driver, which knows when each
  job started (:mod:`experiments.pool`), stops a job still running 1 s after its limit (a
  long compiled call the timer cannot interrupt) from outside: the local worker process is
  killed and replaced, a Ray task is cancelled with ``force=True`` (its worker process is
  killed). Either way the row is written within 2 s of the limit.
* Shared plans: jobs with the same ``Job.plan_key`` (one plan driven by several executors)
  go to one worker together, which plans once (``experiments.evaluate``).
* Isolation: a job that raises becomes a row with ``success = false`` and
  ``error = {type, message, traceback}`` (the last lines), and the run goes on. A job that
  kills its worker process (segfault, OOM) becomes an error row of type ``WorkerDied``: the
  driver knows which job each worker runs, so no other job is blamed; the rest of its unit
  runs on a fresh worker (on both backends; Ray does not retry the task).
* Threads: worker processes start with ``OMP/MKL/OPENBLAS/NUMEXPR/NUMBA`` thread counts
  set to 1 in their environment (before they import numpy or torch) and call
  ``torch.set_num_threads(1)`` once torch is loaded, so N workers use N cores.
  A worker whose driver died (``kill -9``) exits within a second instead of lingering.

Modules: this one schedules the jobs and writes the rows; what runs in a worker (thread
limits, the timeout, building a row) is :mod:`experiments.worker`, whose public names are
re-exported here.

Backends: ``local`` is a pool of spawned worker processes (:mod:`experiments.pool`;
workers default ``min(2, cpu count)``); ``ray`` runs each unit as a
``@ray.remote(num_cpus=1, max_retries=0)`` streaming-generator task (at most ``workers`` in
flight) on ``ray.init(address=...)`` or a fresh local instance with ``workers`` CPUs, bound
to 127.0.0.1 (no dashboard) so it listens on no outside interface; the driver writes the
rows in both cases, so both give the same rows (timing fields aside: ``plan_time_s``,
``wall_time_s``, ``finished_at``).

Ray's processes and a killed driver: ``address`` must be reachable (a dead one is a
:class:`RunnerError` naming it within 30 s); ``address`` with the local backend is an error.
When the driver stops normally or by Ctrl-C it ends the local Ray instance it started
(``ray.shutdown``) and cancels its tasks. A driver killed with ``kill -9`` cannot: the Ray
instance it started (GCS server, raylet and workers, listening on 127.0.0.1) stays up until
Ray notices, which can take minutes; run ``ray stop`` to end it at once (with ``address``,
the cluster is yours to manage: its workers finish or fail the tasks they hold).

Security: a Ray cluster has no authentication: anyone who can reach its address can run
code on it. Pass ``address`` only for a cluster on a trusted network. Saved policies are
read without pickle (:mod:`agents.learners.policy_io`: weights and JSON, sha256-checked in
the artifact cache), so a results folder from someone else runs no code when resumed; a
foreign stable-baselines3 zip loads only with ``trust_pickle = true``.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import json
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from experiments.config import ExperimentConfig, Job, expand_jobs, load_config
from experiments.io import (
    DirLock,
    LockedError,
    SymlinkError,
    remove_stale_temp_files,
    write_json_atomic,
    write_text_atomic,
)
from experiments.leaderboard import rebuild
from experiments.schema import columns_for, validate_row

# the worker side (thread limits, timeout, rows), re-exported: its names were defined here
from experiments.worker import (
    IDENTITY_FIELDS,
    ROW_VERSION,
    THREAD_ENV,
    TIMING_FIELDS,
    JobFn,
    JobTimeout,
    _worker_died,
    error_info,
    execute_job,
    execute_jobs,
    make_row,
)

__all__ = [
    "BACKENDS",
    "IDENTITY_FIELDS",
    "JobTimeout",
    "LockedError",
    "ROW_VERSION",
    "RunnerError",
    "THREAD_ENV",
    "TIMING_FIELDS",
    "error_info",
    "execute_job",
    "execute_jobs",
    "make_row",
    "resolve_job_fn",
    "row_path",
    "run",
    "write_json_atomic",
    "write_text_atomic",
]

BACKENDS = ("local", "ray")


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


def row_path(out_dir: str | os.PathLike, key: str) -> Path:
    return Path(out_dir) / "rows" / f"{key}.json"


def _crashed(row: Mapping[str, Any]) -> bool:
    """The job raised (or its worker died): the runner recorded ``error`` as a dict. A job
    function may also report an ``error`` string of its own (e.g. no path found); such a
    row is a finished, unsuccessful run."""
    return isinstance(row.get("error"), Mapping)


def _read_json(path: Path) -> Any:
    """The parsed JSON of a file, or None if it is unreadable or not JSON."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def check_row_file(path: Path, job: Job) -> tuple[dict[str, Any] | None, str | None]:
    """(row, None) for a valid row of ``job`` in ``path``, else (None, why)."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, ValueError) as e:
        return None, f"unreadable ({type(e).__name__}: {e})"
    if not text.strip():
        return None, "empty file"
    try:
        row = json.loads(text)
    except ValueError as e:
        return None, f"not JSON ({e})"
    problems = validate_row(row, job.key, columns_for(job.mission))
    if problems:
        return None, "; ".join(problems)
    from experiments.provenance import key_problem

    why = key_problem(row)
    if why:
        return None, why
    return row, None


# ----------------------------------------------------------------------------- backends
RowSink = Callable[[Job, dict[str, Any]], None]
Unit = list[Job]  # jobs run together in one worker (they share a plan)


def group_units(jobs: Iterable[Job]) -> list[Unit]:
    """The jobs grouped by ``plan_key``, in order of first appearance, except that learner
    units (one training run each, the longest units) go first so the other workers run the
    planner jobs meanwhile."""
    units: dict[str, Unit] = {}
    for job in jobs:
        units.setdefault(job.plan_key, []).append(job)
    return sorted(units.values(), key=lambda unit: unit[0].kind != "learner")


def _run_local(jobs: list[Job], job_fn: JobFn, workers: int, sink: RowSink) -> None:
    """The local backend: :func:`experiments.pool.run_units` (workers stopped from outside
    at their job's limit, dead workers attributed exactly)."""
    from experiments.pool import run_units

    run_units(group_units(jobs), job_fn, workers, sink)


def _ray_init_kwargs(workers: int, address: str | None, quiet: bool) -> dict[str, Any]:
    kwargs: dict[str, Any] = {
        "include_dashboard": False,
        "log_to_driver": not quiet,
        "runtime_env": {"env_vars": dict(THREAD_ENV)},
    }
    if address:
        kwargs["address"] = address
    else:
        kwargs.update(num_cpus=workers, _node_ip_address="127.0.0.1")
    return kwargs


# Ray on Linux replaces a loopback node address by the machine's reachable one and then
# listens on every interface; with its "local only" switch off (what it does on macOS and
# Windows) a fresh instance listens on 127.0.0.1 only.
_RAY_LOCAL_ONLY_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


@contextlib.contextmanager
def _ray_loopback_only() -> Any:
    """While a local Ray instance starts: bind its processes to 127.0.0.1."""
    saved = os.environ.get(_RAY_LOCAL_ONLY_ENV)
    os.environ[_RAY_LOCAL_ONLY_ENV] = "0"
    consts = None
    try:
        from ray._private import ray_constants as consts  # read by services at call time

        old = consts.ENABLE_RAY_CLUSTER
        consts.ENABLE_RAY_CLUSTER = False
    except (ImportError, AttributeError):
        consts = None
    try:
        yield
    finally:
        if consts is not None:
            consts.ENABLE_RAY_CLUSTER = old
        if saved is None:
            os.environ.pop(_RAY_LOCAL_ONLY_ENV, None)
        else:
            os.environ[_RAY_LOCAL_ONLY_ENV] = saved


#: seconds to reach and join a Ray cluster at a given address before giving up
RAY_CONNECT_TIMEOUT_S = 25.0


def _check_reachable(address: str) -> None:
    """RunnerError naming ``address`` if nothing accepts a TCP connection there (Ray itself
    retries a dead address for minutes). ``auto``/``local`` are left to Ray."""
    import socket

    if address in ("auto", "local"):
        return
    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        raise RunnerError(f"Ray address {address!r} must be HOST:PORT (or ray://HOST:PORT)")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=5.0):
            pass
    except OSError as e:
        raise RunnerError(f"cannot reach the Ray cluster at {address}: "
                          f"{e.strerror or type(e).__name__}") from None


def _init_within(ray: Any, kwargs: dict[str, Any], address: str, timeout_s: float) -> None:
    """``ray.init(**kwargs)`` that gives up after ``timeout_s`` (a port that answers but is
    not a Ray cluster would otherwise hang the run)."""
    import threading

    box: dict[str, BaseException] = {}

    def target() -> None:
        try:
            ray.init(**kwargs)
        except BaseException as e:  # noqa: BLE001 - re-raised below
            box["error"] = e

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(timeout_s)
    if t.is_alive():
        raise RunnerError(f"could not join the Ray cluster at {address} within "
                          f"{timeout_s:g} s (is it a Ray cluster, of a matching version?)")
    if "error" in box:
        e = box["error"]
        raise RunnerError(f"could not join the Ray cluster at {address}: "
                          f"{type(e).__name__}: {e}") from None


def ray_init(workers: int, address: str | None = None, quiet: bool = True) -> None:
    """``ray.init`` as the runner does it: ``address`` (a cluster on a trusted network), or
    a fresh local instance with ``workers`` CPUs listening on 127.0.0.1 only."""
    import ray

    kwargs = _ray_init_kwargs(workers, address, quiet)
    if address:
        _check_reachable(address)
        _init_within(ray, kwargs, address, RAY_CONNECT_TIMEOUT_S)
        return
    with _ray_loopback_only():
        ray.init(**kwargs)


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
        ray_init(workers, address, quiet)
        started = True
    try:
        _ray_loop(ray, group_units(jobs), job_fn, workers, sink)
    finally:
        if started:
            ray.shutdown()


def _ray_unit(job_fn: JobFn, unit: Unit) -> Iterable[tuple[str, int, Any]]:
    """A Ray streaming-generator task: ("start", i, None) before job i, ("row", i, row)
    after it, so the driver knows which job runs and since when."""
    for i, job in enumerate(unit):
        yield ("start", i, None)
        yield ("row", i, execute_job(job_fn, job))


def _ray_loop(ray: Any, units: list[Unit], job_fn: JobFn, workers: int,
              sink: RowSink) -> None:
    """At most ``workers`` unit tasks in flight; a job still running KILL_GRACE_S after its
    timeout_s is cancelled with force (its Ray worker process is killed) and becomes a
    JobTimeout row; a task lost with its worker makes a WorkerDied row of the job it ran
    (no retry: exact attribution); the rest of such a unit goes to a new task."""
    import collections
    import math

    from experiments.pool import KILL_GRACE_S, timeout_row

    task = ray.remote(num_cpus=1, max_retries=0)(_ray_unit)
    queue = collections.deque(units)
    inflight: dict[Any, dict[str, Any]] = {}

    def requeue(st: dict[str, Any]) -> None:
        rest = st["unit"][st["index"] + 1:]
        if rest:
            queue.appendleft(rest)

    try:
        while queue or inflight:
            while queue and len(inflight) < workers:
                unit = queue.popleft()
                inflight[task.remote(job_fn, unit)] = {
                    "unit": unit, "index": -1, "finished": False, "deadline": math.inf}
            now = time.monotonic()
            wait_s = min(max(0.0, min(st["deadline"] for st in inflight.values()) - now), 1.0)
            ready, _ = ray.wait(list(inflight), num_returns=1, timeout=wait_s)
            for gen in ready:
                st = inflight[gen]
                try:
                    kind, i, row = ray.get(next(gen))
                except StopIteration:
                    del inflight[gen]
                    continue
                except Exception as e:  # noqa: BLE001 - the worker or the task was lost
                    del inflight[gen]
                    if st["index"] >= 0 and not st["finished"]:
                        job = st["unit"][st["index"]]
                        lost = isinstance(e, ray.exceptions.WorkerCrashedError)
                        sink(job, make_row(job, None, _worker_died(e) if lost
                                           else error_info(e)))
                        requeue(st)
                    elif st["index"] < 0:
                        for job in st["unit"]:
                            sink(job, make_row(job, None, error_info(e)))
                    else:
                        requeue(st)
                    continue
                if kind == "start":
                    st.update(index=i, finished=False,
                              deadline=time.monotonic() + st["unit"][i].timeout_s
                              + KILL_GRACE_S)
                else:
                    sink(st["unit"][i], row)
                    st.update(finished=True, deadline=math.inf)
            now = time.monotonic()
            for gen, st in list(inflight.items()):
                if now > st["deadline"]:
                    ray.cancel(gen, force=True)
                    del inflight[gen]
                    job = st["unit"][st["index"]]
                    sink(job, timeout_row(job))
                    requeue(st)
    except BaseException:
        for gen in inflight:
            with contextlib.suppress(Exception):
                ray.cancel(gen, force=True)
        raise


# ----------------------------------------------------------------------------- run
def _as_config(config: ExperimentConfig | str | os.PathLike | None) -> ExperimentConfig:
    if isinstance(config, ExperimentConfig):
        return config
    return load_config(config)


def default_workers() -> int:
    return max(1, min(2, os.cpu_count() or 1))


def _warn(message: str, warnings_: list[str]) -> None:
    warnings_.append(message)
    print(f"disinfect: warning: {message}", file=sys.stderr, flush=True)


def run(
    config: ExperimentConfig | str | os.PathLike | None,
    out_dir: str | os.PathLike,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    quiet: bool = False,
    job_fn: JobFn | str | None = None,
    retry_failed: bool = False,
    wait: bool = False,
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
        address: Ray cluster address (``ray`` backend; None starts a local instance bound to
            127.0.0.1). Only a cluster on a trusted network: Ray has no authentication.
        quiet: no progress bar.
        job_fn: the function run per job (a picklable top-level function, or
            ``"module:function"``); default ``experiments.evaluate.run_job``.
        retry_failed: also recompute the rows of jobs that raised (error recorded by the
            runner), e.g. after fixing a bug.
        wait: if another run holds ``out_dir``, wait for it instead of raising
            :class:`experiments.io.LockedError`.

    Returns:
        A summary: ``jobs``, ``skipped``, ``ran``, ``failed`` (error rows written now),
        ``unsuccessful`` (rows with success false written now), ``invalid`` (paths of bad
        row files found and recomputed), ``warnings``, ``wall_time_s``, paths.
    """
    config = _as_config(config)
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if address is not None and backend != "ray":
        raise ValueError(f"address {address!r} applies to the ray backend only (the {backend} "
                         "backend would ignore it); add backend=\"ray\" (--backend ray) or "
                         "drop it")
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    fn = resolve_job_fn(job_fn)
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise RunnerError("the ray backend needs Ray: pip install 'disinfect-nav[ray]' (or ray)")

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"output path {out} exists and is not a directory")
    rows_dir = out / "rows"
    for d in (rows_dir, out / "artifacts"):
        if d.is_symlink():
            raise SymlinkError(d)
    rows_dir.mkdir(parents=True, exist_ok=True)
    with DirLock(out, wait=wait):
        return _run_locked(config, out, workers, backend, address, quiet, fn, retry_failed)


def _run_locked(
    config: ExperimentConfig, out: Path, workers: int, backend: str, address: str | None,
    quiet: bool, fn: JobFn, retry_failed: bool,
) -> dict[str, Any]:
    rows_dir = out / "rows"
    jobs = expand_jobs(config, artifacts_dir=str((out / "artifacts").resolve()))
    warnings_: list[str] = []
    remove_stale_temp_files(rows_dir)
    remove_stale_temp_files(out)
    _write_experiment(out, config, jobs, warnings_)

    pending = []
    invalid: list[str] = []
    for job in jobs:
        p = row_path(out, job.key)
        if p.is_symlink():  # never read or replaced through a link
            raise SymlinkError(p)
        if not p.exists():
            pending.append(job)
            continue
        old, why = check_row_file(p, job)
        if old is None:
            invalid.append(str(p))
            _warn(f"invalid row file {p}: {why}; recomputing it", warnings_)
            pending.append(job)
        elif retry_failed and _crashed(old):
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
    for w in tables.warnings:
        _warn(f"row file left out of the tables: {w}", warnings_)
    return {
        "name": config.name,
        "out_dir": str(out),
        "backend": backend,
        "workers": workers,
        "jobs": len(jobs),
        "skipped": skipped,
        **counts,
        "invalid": invalid,
        "left_out": list(tables.warnings),
        "warnings": warnings_,
        "wall_time_s": time.perf_counter() - t0,
        **{k: str(v) for k, v in tables.paths.items()},
    }


def _progress(total: int, initial: int, name: str, quiet: bool) -> Any:
    if quiet:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc=name, unit="job", dynamic_ncols=True,
                smoothing=0.1)


def _write_experiment(out: Path, config: ExperimentConfig, jobs: Iterable[Job],
                      warnings_: list[str]) -> None:
    """experiment.json: this config, and the job order (this config's keys first, then the
    keys of earlier configs written to the same directory). A file that is not a JSON
    object is rebuilt, with a warning."""
    keys = [j.key for j in jobs]
    path = out / "experiment.json"
    old = _read_json(path) if path.exists() else None
    if path.exists() and not isinstance(old, dict):
        _warn(f"{path} is not a JSON object; rebuilding it (the order of earlier runs' rows "
              "is lost, the rows are not)", warnings_)
    elif old and isinstance(old.get("jobs"), list):
        seen = set(keys)
        keys += [k for k in old["jobs"] if isinstance(k, str) and k not in seen]
    write_json_atomic(path, {"config": config.to_dict(), "jobs": keys})
