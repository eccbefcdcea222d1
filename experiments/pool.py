"""Worker processes that the driver stops from outside: the local backend's pool.

Each worker is a spawned process with a pipe to the driver. The driver sends it a unit
(jobs that share a plan); the worker runs them one by one (:func:`experiments.worker.
execute_job`, which keeps its own ``SIGALRM`` limit for Python code) and reports
``("start", i)`` before job ``i`` and ``("row", i, row)`` after it. The driver knows at
every moment which job each worker runs and since when, so:

* **Timeout from outside** (as Slurm and Ray enforce job limits): a job still running
  :data:`KILL_GRACE_S` after its ``timeout_s`` (a compiled call that the in-worker alarm
  cannot interrupt) has its worker killed (``SIGKILL``) and replaced, and becomes a
  ``JobTimeout`` error row saying so; the rest of its unit goes to another worker.
* **A worker that dies** (segfault, OOM kill) is attributed exactly: the job it was running
  becomes a ``WorkerDied`` row, the rest of its unit runs on a fresh worker.
* **Ctrl-C** (or any error in the driver) kills every worker at once.
"""

from __future__ import annotations

import collections
import contextlib
import math
import multiprocessing as mp
import os
import time
from collections.abc import Callable
from multiprocessing.connection import Connection
from multiprocessing.connection import wait as mp_wait
from typing import Any

from experiments.config import Job
from experiments.worker import (
    JobFn,
    _init_worker,
    _thread_env,
    error_info,
    execute_job,
    make_row,
)

__all__ = ["KILL_GRACE_S", "run_units"]

#: seconds past a job's timeout_s before its worker is killed from outside
KILL_GRACE_S = 1.0

RowSink = Callable[[Job, dict[str, Any]], None]


def _worker_main(conn: Connection, parent_pid: int) -> None:
    from agents.budget import die_with_parent

    die_with_parent()  # also when stuck in a compiled call, where no thread can watch
    _init_worker(parent_pid)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        job_fn, unit = msg
        for i, job in enumerate(unit):
            conn.send(("start", i))
            row = execute_job(job_fn, job)
            try:
                conn.send(("row", i, row))
            except Exception as e:  # noqa: BLE001 - an unpicklable row is this job's error
                conn.send(("row", i, make_row(job, None, error_info(e))))
        conn.send(("done",))


def timeout_row(job: Job) -> dict[str, Any]:
    return make_row(job, None, {
        "type": "JobTimeout",
        "message": f"the job exceeded its timeout of {job.timeout_s:g} s (timeout_s) and was "
                   "stopped from outside (its worker process was killed)",
        "traceback": "",
    }, wall_time_s=job.timeout_s)


def died_row(job: Job, exitcode: int | None) -> dict[str, Any]:
    return make_row(job, None, {
        "type": "WorkerDied",
        "message": f"the worker process died while running this job (exit code {exitcode}); "
                   "see the worker's stderr",
        "traceback": "",
    })


class _Worker:
    def __init__(self, ctx: Any) -> None:
        self.conn, child = ctx.Pipe()
        # not a daemon: a job's planner may fork a child of its own (agents.budget)
        self.proc = ctx.Process(target=_worker_main, args=(child, os.getpid()), daemon=False)
        with _thread_env():
            self.proc.start()
        child.close()
        self.unit: list[Job] | None = None
        self.index = -1  # the job running now (-1: none yet)
        self.finished = False  # the row of job `index` arrived
        self.deadline = math.inf

    def give(self, job_fn: JobFn, unit: list[Job]) -> None:
        self.conn.send((job_fn, unit))
        self.unit, self.index, self.finished, self.deadline = unit, -1, False, math.inf

    def rest(self) -> list[Job]:
        """The jobs of its unit after the running one."""
        assert self.unit is not None
        return self.unit[self.index + 1:] if self.index >= 0 else list(self.unit)

    def kill(self) -> None:
        with contextlib.suppress(Exception):
            self.proc.kill()
        with contextlib.suppress(Exception):
            self.proc.join(timeout=5)
        with contextlib.suppress(Exception):
            self.conn.close()


def run_units(units: list[list[Job]], job_fn: JobFn, workers: int, sink: RowSink) -> None:
    """Run every unit on at most ``workers`` worker processes; each job's row goes to
    ``sink`` (in the driver) as soon as it is known (module doc)."""
    ctx = mp.get_context("spawn")
    queue = collections.deque(units)
    idle: list[_Worker] = []
    busy: list[_Worker] = []
    try:
        while queue or busy:
            while queue and len(busy) < workers:
                unit = queue.popleft()
                w = idle.pop() if idle else _Worker(ctx)
                try:
                    w.give(job_fn, unit)
                except Exception as e:  # noqa: BLE001 - e.g. an unpicklable job function
                    if not w.proc.is_alive():  # an idle worker that had gone: replace it
                        w.kill()
                        queue.appendleft(unit)
                        continue
                    idle.append(w)
                    for job in unit:
                        sink(job, make_row(job, None, error_info(e)))
                    continue
                busy.append(w)
            if not busy:
                continue
            now = time.monotonic()
            wait_s = max(0.0, min(w.deadline for w in busy) - now)
            handles = [w.conn for w in busy] + [w.proc.sentinel for w in busy]
            mp_wait(handles, timeout=min(wait_s, 1.0))
            for w in list(busy):
                lost = False
                try:
                    while w.conn.poll():
                        msg = w.conn.recv()
                        if msg[0] == "start":
                            w.index, w.finished = msg[1], False
                            job = w.unit[w.index]
                            w.deadline = time.monotonic() + job.timeout_s + KILL_GRACE_S
                        elif msg[0] == "row":
                            sink(w.unit[msg[1]], msg[2])
                            w.finished, w.deadline = True, math.inf
                        else:  # done
                            busy.remove(w)
                            idle.append(w)
                            w.unit = None
                            break
                except (EOFError, OSError):
                    lost = True
                if w.unit is None:
                    continue
                if lost or not w.proc.is_alive():
                    busy.remove(w)
                    w.kill()
                    if w.index >= 0 and not w.finished:
                        sink(w.unit[w.index], died_row(w.unit[w.index], w.proc.exitcode))
                    if w.rest():
                        queue.appendleft(w.rest())
                elif time.monotonic() > w.deadline:
                    busy.remove(w)
                    w.kill()
                    sink(w.unit[w.index], timeout_row(w.unit[w.index]))
                    if w.rest():
                        queue.appendleft(w.rest())
    except BaseException:  # Ctrl-C or a failing row write: stop every worker now
        for w in busy + idle:
            w.kill()
        raise
    for w in idle:
        with contextlib.suppress(Exception):
            w.conn.send(None)
    for w in idle:
        w.proc.join(timeout=5)
        if w.proc.is_alive():
            w.kill()
