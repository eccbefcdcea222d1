"""The ``disinfect`` command (docs/design.md "CLI").

::

    disinfect plan --map PATH|NAME [--start X,Y --goal X,Y [--frame world|cells|map]
                   | --scen FILE --query K] --method NAME [--seed N] [--robot PRESET]
                   [--param KEY=VALUE ...] [--json] [--plot FILE.png] [--mission nav|room]
    disinfect run [--config FILE.toml|NAME] [--out DIR] [--workers N] [--backend local|ray]
                  [--address ADDR] [--quiet] [--retry-failed] [--no-plots] [--wait]
    disinfect leaderboard DIR
    disinfect plots DIR
    disinfect report DIR [--no-figures]
    disinfect render --map NAME --method NAME --out FILE.png|.gif [--seed N]
                     [--executor raw|spline|adaptive]
    disinfect render --map NAME --policy nav-generalist|DIR --out FILE.png|.gif

``disinfect run`` with no arguments runs the packaged default experiment into
``results/default``; a re-run with the same ``--out`` resumes. It ends by writing the
figures (``DIR/figures``, unless ``--no-plots``) and ``DIR/report.html``, one
self-contained HTML page (:mod:`experiments.report`; without figure images under
``--no-plots``); ``disinfect report DIR`` writes that page again, drawing the figures first
when they are missing or older than the rows. ``run --job-fn
module:function`` (not listed in ``--help``) replaces ``experiments.evaluate.run_job`` and
exists for tests of the runner (crash, resume, ``kill -9``).

Bad input (unknown map, method, parameter or config key, a start inside an obstacle, a
missing file) and file-system faults (permission denied, no space left, read-only file
system, an output path under a file) print one line ``disinfect: error: ...`` to stderr
and exit with status 2, without a traceback (set ``DISINFECT_DEBUG=1`` to get one); so does
a second ``run`` on an output directory in use (it names the PID of the run holding it;
``--wait`` waits for it instead). A query without a solution exits with status 1. Ctrl-C
stops any command within a second (status 130); the rows written so far stay.

``--backend ray`` without ``--address`` starts a local Ray instance bound to 127.0.0.1.
Ray has no authentication: give ``--address`` only for a cluster on a trusted network;
``--address`` without ``--backend ray`` is an error, and an address nothing answers on fails
within 30 s naming it. After ``kill -9`` of a ``run --backend ray`` that started its own Ray
instance, run ``ray stop`` to end Ray's processes (they outlive the driver for minutes).
Saved policies load no pickle; a foreign stable-baselines3 zip needs ``trust_pickle = true``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["build_parser", "main"]

PROG = "disinfect"


class UsageError(ValueError):
    """Bad command-line input."""


# ----------------------------------------------------------------------------- parsing helpers
def _point(text: str | None, what: str) -> tuple[float, float] | None:
    if text is None:
        return None
    parts = text.replace(" ", "").split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise UsageError(f"--{what} must be X,Y (two numbers), got {text!r}") from None


def _params(items: Sequence[str] | None) -> dict[str, Any]:
    """``KEY=VALUE`` pairs; VALUE is read as a TOML value (42, 0.5, true, [1, 2], "s"),
    anything that is not valid TOML as a plain string."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise UsageError(f"--param must be KEY=VALUE, got {item!r}")
        try:
            out[key] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            out[key] = value
    return out


# ----------------------------------------------------------------------------- commands
def _warm_up(method: str) -> None:
    """Plan once on a tiny map so that the reported plan time leaves out the one-off numba
    compilation / cache loading of a fresh process (the planner itself is not reused)."""
    from agents import NoPathError, make_planner
    from disinfect_env.maps import GridMap

    tiny = GridMap.from_array([[0, 0, 0], [0, 1, 0], [0, 0, 0]], start=(0.5, 0.5),
                              goal=(2.5, 2.5))
    try:
        make_planner(method, seed=0).plan(tiny)
    except (NoPathError, ValueError):
        pass


_NUMERIC_PARAMS = ("clearance",)


def _make_planner(method: str, seed: int, params: dict[str, Any]):
    """make_planner with --param errors that name the argument."""
    from agents import make_planner

    for k in _NUMERIC_PARAMS:
        v = params.get(k)
        if k in params and (isinstance(v, bool) or not isinstance(v, int | float)):
            raise UsageError(f"--param {k} must be a number, got {v!r}")
    try:
        return make_planner(method, seed=seed, **params)
    except (TypeError, ValueError) as e:
        msg = str(e)
        if params and not any(k in msg for k in params):
            given = ", ".join(f"{k}={v!r}" for k, v in params.items())
            raise UsageError(f"bad --param value ({given}): {msg}") from None
        raise


def _child_main(conn: Any, fn: Any, a: Any, kw: Any) -> None:
    import pickle
    import signal

    from agents.budget import die_with_parent

    die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent acts on Ctrl-C and kills us
    try:
        out: tuple[str, Any] = ("value", fn(*a, **kw))
    except BaseException as e:  # noqa: BLE001 - re-raised in the parent
        out = ("error", e)
    try:
        data = pickle.dumps(out)
        pickle.loads(data)  # what does not come back intact is sent as text
    except Exception:  # noqa: BLE001 - e.g. an exception class with its own __init__
        err = out[1]
        base = ValueError if isinstance(err, ValueError) else RuntimeError
        data = pickle.dumps(("error", base(str(err))))
    conn.send_bytes(data)
    conn.close()


def _in_child(fn, *a: Any, **kw: Any) -> Any:
    """``fn(*a, **kw)`` in a forked child process while this one waits, so Ctrl-C stops the
    command within a second even while a compiled kernel holds the interpreter (a thread
    would not do: a numba kernel keeps the GIL, and the main thread never runs its signal
    handler). On Ctrl-C the child is killed and KeyboardInterrupt raised here; the child's
    result or exception comes back through a pipe.

    In a process with a running Ray (its gRPC threads do not survive a fork: the child can
    crash in their fork handlers) ``fn`` runs here instead, without the early Ctrl-C."""
    import multiprocessing as mp
    import pickle
    import sys

    ray = sys.modules.get("ray")
    if ray is not None and getattr(ray, "is_initialized", lambda: False)():
        return fn(*a, **kw)
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    # not a daemon, so that a planner's time_limit_s (agents.budget) may fork its own child
    proc = ctx.Process(target=_child_main, args=(child, fn, a, kw), daemon=False)
    proc.start()
    child.close()
    try:
        data = None
        while data is None:
            if parent.poll(0.1):
                try:
                    data = parent.recv_bytes()
                except EOFError:
                    break
            elif not proc.is_alive() and not parent.poll(0):
                break
    except BaseException:
        proc.kill()
        proc.join(timeout=5)
        raise
    proc.join(timeout=5)
    if data is None:
        raise RuntimeError(f"the planning process died (exit code {proc.exitcode})")
    kind, value = pickle.loads(data)  # our own child's result
    if kind == "error":
        raise value
    return value


def _query(args: argparse.Namespace, grid: Any) -> tuple[Any, Any]:
    """Start and goal of ``disinfect plan`` in world coordinates: from ``--scen``/``--query``
    (checked against the map) or from ``--start``/``--goal`` in ``--frame``."""
    if args.scen is not None or args.query is not None:
        if args.scen is None or args.query is None:
            raise UsageError("--scen and --query go together (--query K: the K-th line of the "
                             "scenario file, from 0)")
        if args.start or args.goal:
            raise UsageError("--start/--goal and --scen/--query are exclusive")
        from disinfect_env.maps import load_scen

        scenarios = load_scen(args.scen, grid)
        if not 0 <= args.query < len(scenarios):
            raise UsageError(f"--query {args.query} is out of range: {args.scen} holds "
                             f"{len(scenarios)} scenarios (0..{len(scenarios) - 1})")
        sc = scenarios[args.query]
        return sc.start, sc.goal
    from experiments.suite import query_point  # the map tables' rule, one for both

    points = []
    for what in ("start", "goal"):
        p = _point(getattr(args, what), what)
        if p is not None and args.frame != "world":
            try:
                p = query_point(grid, list(p), args.frame, f"--{what}")
            except ValueError as e:
                raise UsageError(str(e)) from None
        points.append(p)
    return points[0], points[1]


def _warm_and_plan(method: str, planner: Any, grid: Any, start: Any, goal: Any) -> Any:
    _warm_up(method)
    return planner.plan(grid, start=start, goal=goal)


def _cmd_plan(args: argparse.Namespace) -> int:
    if args.mission == "room":
        return _cmd_plan_room(args)
    from agents import planner_names
    from experiments.config import LEARNERS
    from experiments.suite import resolve_map

    if args.method in LEARNERS:
        raise UsageError(f"{args.method} is a learner (a trained policy), not a planner: it "
                         "has no plan to print; run it in an experiment with `disinfect run`")
    if args.method not in planner_names():
        raise UsageError(f"unknown method {args.method!r}; valid: {', '.join(planner_names())}")
    grid = resolve_map(args.map)
    start, goal = _query(args, grid)
    params = _params(args.param)
    if args.robot is not None:
        from disinfect_env.world import robot_config

        if "clearance" in params:
            raise UsageError("--robot sets the planner's clearance; do not also pass "
                             "--param clearance")
        try:
            robot = robot_config(args.robot, "--robot")
        except ValueError as e:
            raise UsageError(str(e)) from None
        params["clearance"] = robot.clearance_m / grid.cell_size
    planner = _make_planner(args.method, args.seed, params)
    result = _in_child(_warm_and_plan, args.method, planner, grid, start, goal)
    cs = float(grid.cell_size)
    if args.json:
        # the PlanResult in world units (cells), plus its length in metres
        print(json.dumps({**result.to_dict(), "length_m": result.length * cs,
                          "cell_size": cs}))
    else:
        name = grid.name or args.map
        print(
            f"{args.method} on {name}: length {result.length * cs:.4f} m, turns "
            f"{result.turns}, plan time {result.plan_time_s:.3f} s, "
            f"{len(result.waypoints)} waypoints"
        )
    if args.plot:
        from experiments.plots import plot_plan

        path = plot_plan(grid, result, args.plot)
        print(f"wrote {path}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _cmd_plan_room(args: argparse.Namespace) -> int:
    import importlib.util

    if args.start or args.goal or args.param or args.scen or args.query is not None:
        raise UsageError("--start, --goal, --scen, --query and --param do not apply to "
                         "--mission room")
    if importlib.util.find_spec("experiments.room") is None:
        raise UsageError("--mission room needs experiments.room, which this version lacks")
    from experiments.room import plan_room

    result = _in_child(plan_room, args.map, args.method, seed=args.seed, plot=args.plot)
    print(json.dumps(result) if args.json else _room_summary(args, result))
    return 0


def _room_summary(args: argparse.Namespace, result: Any) -> str:
    if not isinstance(result, dict):
        return str(result)
    keys = [k for k in ("total_time_s", "coverage", "room_coverage", "plan_time_s")
            if isinstance(result.get(k), int | float)]
    return f"{args.method} on {args.map} (room): " + ", ".join(
        f"{k} {result[k]:.4g}" for k in keys)


def _cmd_run(args: argparse.Namespace) -> int:
    from experiments.config import load_config
    from experiments.runner import run

    if args.address is not None and args.backend != "ray":
        raise UsageError(f"--address {args.address} applies to --backend ray only; add "
                         "--backend ray (the local backend would ignore it)")
    config = load_config(args.config)
    out = Path(args.out) if args.out else Path("results") / config.name
    summary = run(
        config,
        out,
        workers=args.workers,
        backend=args.backend,
        address=args.address,
        quiet=args.quiet,
        job_fn=args.job_fn,
        retry_failed=args.retry_failed,
        wait=args.wait,
    )
    figures: list[Path] = []
    if not args.no_plots:
        try:
            from experiments.plots import plot_all

            figures = plot_all(out)
        except Exception as e:  # noqa: BLE001 - the rows and tables are written already
            print(f"{PROG}: warning: plots failed: {type(e).__name__}: {e}", file=sys.stderr)
    report = None
    try:
        from experiments.report import write_report

        # under --no-plots the page has the tables and the trajectory viewer, no figures
        report = write_report(out, figures=not args.no_plots)
    except Exception as e:  # noqa: BLE001 - the rows and tables are written already
        print(f"{PROG}: warning: report failed: {type(e).__name__}: {e}", file=sys.stderr)
    # the cross-task board (every task pooled, with intervals) when there is one, else the
    # per-map leaderboard; the other tables are files (named on the last line)
    board = summary.get("board_md")
    shown = board if board and Path(board).exists() else summary["leaderboard_md"]
    print(Path(shown).read_text())
    tables = [Path(summary[k]).name for k in ("leaderboard_md", "factorial_md", "board_md")
              if summary.get(k) and Path(summary[k]).exists()]
    print(
        f"{summary['jobs']} jobs: {summary['ran']} run, {summary['skipped']} resumed, "
        f"{summary['failed']} errors"
        + (f", {len(summary['invalid'])} invalid row files recomputed" if summary.get("invalid")
           else "")
        + (f", {len(summary['left_out'])} row files left out of the tables (named above: "
           "not this config's, invalid, or of a map edited since)" if summary.get("left_out")
           else "")
        + f"; results in {out}"
        + (f" ({', '.join(tables)}" + (f", {len(figures)} figures)" if figures else ")"))
        + (f"; report {report}" if report else "")
    )
    return 0


def _cmd_leaderboard(args: argparse.Namespace) -> int:
    from experiments.leaderboard import rebuild

    out = Path(args.dir)
    if not (out / "rows").is_dir():
        raise UsageError(f"{out} has no rows/ directory (not a run output)")
    tables = rebuild(out)
    for w in tables.warnings:
        print(f"{PROG}: warning: row file left out of the tables: {w}", file=sys.stderr)
    if tables.warnings:
        print(f"{PROG}: {len(tables.warnings)} row files left out (a run recomputes only the "
              "invalid rows of its own jobs; delete the others)", file=sys.stderr)
    print(tables.markdown)
    print(f"{len(tables.results)} rows; wrote " + ", ".join(str(p) for p in tables.paths.values()))
    return 0


def _cmd_findings(args: argparse.Namespace) -> int:
    from disinfect_env.files import write_bytes_atomic
    from experiments.findings import findings_markdown
    from experiments.io import write_text_atomic
    from experiments.leaderboard import load_rows

    out = Path(args.dir)
    if not (out / "rows").is_dir():
        raise UsageError(f"{out} has no rows/ directory (not a run output)")
    bad: list[str] = []
    rows = load_rows(out, bad)
    for w in bad:
        print(f"{PROG}: warning: invalid row file {w} (left out)", file=sys.stderr)
    if not rows:
        raise UsageError(f"{out} has no valid row")
    path = Path(args.out) if args.out else out / "findings.md"
    fig = out / "figures" / "profiles.png"
    link = None
    if fig.is_file():  # the profile figure beside the text, so the link works where it lands
        dest = path.with_name(path.stem + "_profiles.png")
        write_bytes_atomic(dest, fig.read_bytes())
        link = dest.name
    text = findings_markdown(rows, source=args.source or out.name, profiles=link)
    write_text_atomic(path, text)
    print(text)
    print(f"wrote {path}")
    return 0


def _cmd_plots(args: argparse.Namespace) -> int:
    from experiments.plots import plot_all

    out = Path(args.dir)
    if not (out / "rows").is_dir():
        raise UsageError(f"{out} has no rows/ directory (not a run output)")
    for p in plot_all(out):
        print(p)
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from experiments.report import write_report

    # ReportError (a ValueError) for a DIR that is not a results directory: exit status 2
    path = write_report(Path(args.dir), figures=not args.no_figures, draw_missing=True)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    import importlib.util

    from agents import planner_names
    from agents.execution.executors import check_executor
    from experiments.config import LEARNERS
    from experiments.suite import resolve_map

    if not str(args.out).lower().endswith((".png", ".gif")):
        raise UsageError(f"--out must end in .png or .gif, got {args.out!r}")
    if args.policy is not None:
        from agents.learners.ppo import PRETRAINED

        if args.method is not None:
            raise UsageError("give --method (a planner) or --policy (a saved policy), not both")
        if args.policy not in PRETRAINED and not Path(args.policy).is_dir():
            raise UsageError(f"--policy must be a shipped policy ({', '.join(PRETRAINED)}) or "
                             f"a saved policy's directory, got {args.policy!r}")
        resolve_map(args.map)
        from experiments.evaluate import render_policy

        result = _in_child(render_policy, args.map, args.policy, args.out, args.seed)
        print(f"wrote {result}")
        return 0
    if args.method is None:
        raise UsageError("render needs --method (a planner) or --policy (a saved policy)")
    if args.method in LEARNERS:
        raise UsageError(
            f"render draws a planner's path driven by an executor; {args.method} is a learner: "
            "draw a saved policy with --policy (nav-generalist, or the directory a training "
            "run saved)"
        )
    if args.method not in planner_names():
        raise UsageError(f"unknown method {args.method!r}; valid: {', '.join(planner_names())}")
    check_executor(args.executor)
    resolve_map(args.map)  # a bad map fails here, before anything runs
    if importlib.util.find_spec("experiments.evaluate") is None:
        raise UsageError("render needs experiments.evaluate, which is not installed")
    from experiments.evaluate import render_run

    result = _in_child(render_run, args.map, args.method, args.out, args.seed,
                        executor=args.executor)
    print(f"wrote {args.out}" if result is None else f"wrote {result}")
    return 0


# ----------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Adaptive-speed navigation of a UV-C disinfection robot: plan, run "
        "experiments, leaderboards, renders.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    q = sub.add_parser("plan", help="plan one path and print length, turns and time")
    q.add_argument("--map", required=True, help="built-in map name or map file")
    q.add_argument("--method", required=True, help="planner name (e.g. csa, astar)")
    q.add_argument("--start", help="start point X,Y in --frame (default: the map's S)")
    q.add_argument("--goal", help="goal point X,Y in --frame (default: the map's T)")
    q.add_argument("--frame", choices=("world", "cells", "map"), default="world",
                   help="--start/--goal frame: world (default: the env's frame, one unit a "
                   "cell, cell COLUMN,ROW spans [COLUMN, COLUMN+1] x [ROW, ROW+1], row 0 the "
                   "map's first row), cells (integer cell indices COLUMN,ROW: the cell's "
                   "centre) or map (metres in the map frame: a ROS map's origin and y up)")
    q.add_argument("--robot", metavar="PRESET",
                   help="plan at this robot's clearance (radius + safety margin, in cells of "
                   "the map): paper, turtlebot3-burger, turtlebot3-waffle-pi (default: the "
                   "planner's clearance parameter, 0)")
    q.add_argument("--scen", metavar="FILE.scen",
                   help="take start and goal from a MovingAI scenario file (with --query)")
    q.add_argument("--query", type=int, metavar="K",
                   help="the K-th scenario of --scen (from 0)")
    q.add_argument("--seed", type=int, default=0, help="planner seed (default 0)")
    q.add_argument("--param", "-p", action="append", metavar="KEY=VALUE",
                   help="planner keyword argument (repeatable; VALUE read as TOML)")
    q.add_argument("--json", action="store_true", help="print the PlanResult as JSON")
    q.add_argument("--plot", metavar="FILE.png", help="draw the map and the path")
    q.add_argument("--mission", choices=("nav", "room"), default="nav",
                   help="nav: a start-goal path (default); room: a whole-room tour")
    q.set_defaults(func=_cmd_plan)

    r = sub.add_parser("run", help="run an experiment sweep (resumable)")
    r.add_argument("--config", help="config file or packaged name (default: default)")
    r.add_argument("--out", help="output directory (default: results/<config name>)")
    r.add_argument("--workers", type=int, help="parallel jobs (default: min(2, cpu count))")
    r.add_argument("--backend", choices=("local", "ray"), default="local")
    r.add_argument("--address", help="Ray cluster address (ray backend; a trusted network "
                   "only: Ray has no authentication). Without it a local instance bound to "
                   "127.0.0.1 is started")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--retry-failed", action="store_true",
                   help="also recompute rows that hold an error")
    r.add_argument("--no-plots", action="store_true",
                   help="do not write figures/ (report.html then has no figure images)")
    r.add_argument("--wait", action="store_true",
                   help="if another run uses --out, wait for it instead of stopping")
    r.add_argument("--job-fn", help=argparse.SUPPRESS)  # module:function, for tests
    r.set_defaults(func=_cmd_run)

    lb = sub.add_parser("leaderboard", help="rebuild results.csv and the leaderboard of DIR")
    lb.add_argument("dir", metavar="DIR")
    lb.set_defaults(func=_cmd_leaderboard)

    fd = sub.add_parser("findings", help="write DIR/findings.md: what the run says, each "
                        "number with its 95 %% interval")
    fd.add_argument("dir", metavar="DIR")
    fd.add_argument("--out", metavar="FILE.md", help="where to write (default DIR/findings.md)")
    fd.add_argument("--source", help="how the text names the run (default: DIR's name)")
    fd.set_defaults(func=_cmd_findings)

    pl = sub.add_parser("plots", help="write the figures of DIR to DIR/figures")
    pl.add_argument("dir", metavar="DIR")
    pl.set_defaults(func=_cmd_plots)

    rp = sub.add_parser("report", help="write DIR/report.html: leaderboard, figures and a "
                        "trajectory viewer in one self-contained HTML file")
    rp.add_argument("dir", metavar="DIR")
    rp.add_argument("--no-figures", action="store_true",
                    help="leave the figures out (and do not draw missing ones)")
    rp.set_defaults(func=_cmd_report)

    rd = sub.add_parser("render", help="draw a run of one method in the env")
    rd.add_argument("--map", required=True)
    rd.add_argument("--method", help="a planner (or give --policy)")
    rd.add_argument("--policy", metavar="NAME|DIR",
                    help="draw a saved policy instead: a shipped one (nav-generalist) or a "
                         "policy directory")
    rd.add_argument("--out", required=True, metavar="FILE.png|.gif")
    rd.add_argument("--seed", type=int, default=0)
    rd.add_argument("--executor", default="adaptive",
                    help="how the plan is driven: raw, spline or adaptive (default)")
    rd.set_defaults(func=_cmd_render)
    return p


def _user_errors() -> tuple[type[BaseException], ...]:
    from experiments.io import LockedError
    from experiments.runner import RunnerError

    # OSError covers PermissionError, NotADirectoryError, FileNotFoundError, ENOSPC, EROFS
    return (ValueError, TypeError, OSError, RunnerError, LockedError)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``disinfect`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    debug = os.environ.get("DISINFECT_DEBUG", "") not in ("", "0")
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        if argv is None:
            # the console script: the rows written so far are on disk (atomically); leave
            # now rather than let the interpreter's exit hooks wait on the stopped process
            # pool's helper threads, which can block after an interrupt
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(130)
        return 130
    except Exception as e:
        if debug:
            raise
        from agents.base import NoPathError

        if isinstance(e, NoPathError):
            print(f"{PROG}: no path: {_one_line(e)}", file=sys.stderr)
            return 1
        if isinstance(e, _user_errors()):
            print(f"{PROG}: error: {_one_line(e)}", file=sys.stderr)
            return 2
        raise


def _one_line(e: BaseException) -> str:
    if isinstance(e, OSError) and e.strerror:
        text = e.strerror
        if e.filename:
            text = f"{text}: {e.filename}"
        if getattr(e, "filename2", None):
            text = f"{text} -> {e.filename2}"
    else:
        text = str(e).strip() or type(e).__name__
    if isinstance(e, FileNotFoundError) and e.filename and str(e.filename) not in text:
        text = f"{text}: {e.filename}"
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
