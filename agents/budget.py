"""A wall-clock budget enforced from outside the planner: :func:`run_with_budget` runs a
call in a forked child process and kills it when its ``time_limit_s`` runs out.

Planners whose search is one long numba kernel without a clock (``dijkstra``, ``astar``,
``theta*``, ``optimal``, ``q-learning``, the PSO family) cannot stop themselves; for them
:func:`agents.base.make_planner` accepts ``time_limit_s`` too, and :meth:`agents.base.
BasePlanner.plan` then runs the search in a child process (fork, Linux/macOS) and raises
:class:`PlanningBudgetError` (a :class:`agents.base.NoPathError`) naming the planner and the
limit when it is spent. The result comes back through a pipe (pickled by our own child).
Planners with a clock of their own (``csa``, ``csa-memetic``, ``prm``, ``rrt*``) keep it.
"""

from __future__ import annotations

import multiprocessing as mp
import pickle
import time
from collections.abc import Callable
from typing import Any

__all__ = ["die_with_parent", "run_with_budget"]


def die_with_parent() -> None:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux
    ``PR_SET_PDEATHSIG``; a no-op elsewhere): a child stuck in a compiled call, which no
    Python thread can watch, then does not outlive a parent killed with ``kill -9``."""
    import ctypes
    import signal
    import sys

    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


def _child(conn: Any, fn: Callable[..., Any], a: tuple, kw: dict) -> None:
    import signal

    die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    try:
        out: tuple[str, Any] = ("value", fn(*a, **kw))
    except BaseException as e:  # noqa: BLE001 - re-raised in the parent
        out = ("error", e)
    try:
        data = pickle.dumps(out)
        pickle.loads(data)
    except Exception:  # noqa: BLE001 - an exception that does not survive pickling
        err = out[1]
        data = pickle.dumps(("error", (ValueError if isinstance(err, ValueError)
                                       else RuntimeError)(str(err))))
    conn.send_bytes(data)
    conn.close()


def run_with_budget(fn: Callable[..., Any], limit_s: float, on_timeout: Callable[[], Exception],
                    *a: Any, **kw: Any) -> Any:
    """``fn(*a, **kw)`` in a forked child; ``raise on_timeout()`` if it is not done within
    ``limit_s`` seconds (the child is killed). Exceptions of ``fn`` are re-raised here."""
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    # not a daemon: a daemonic process may not start children of its own
    proc = ctx.Process(target=_child, args=(child, fn, a, kw), daemon=False)
    deadline = time.monotonic() + limit_s
    proc.start()
    child.close()
    data = None
    try:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            if parent.poll(min(left, 0.1)):
                try:
                    data = parent.recv_bytes()
                except EOFError:
                    pass
                break
            if not proc.is_alive() and not parent.poll(0):
                break
    finally:
        if data is None:
            proc.kill()
        proc.join(timeout=5)
        parent.close()
    if data is None:
        if time.monotonic() >= deadline:
            raise on_timeout()
        raise RuntimeError(f"the planning process died (exit code {proc.exitcode})")
    kind, value = pickle.loads(data)
    if kind == "error":
        raise value
    return value
