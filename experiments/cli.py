"""The ``disinfect`` command (DESIGN.md "CLI").

::

    disinfect plan --map PATH|NAME [--start X,Y --goal X,Y] --method NAME [--seed N]
                   [--param KEY=VALUE ...] [--json] [--plot FILE.png]
    disinfect run [--config FILE.toml|NAME] [--out DIR] [--workers N] [--backend local|ray]
                  [--address ADDR] [--quiet] [--retry-failed] [--no-plots]
    disinfect leaderboard DIR
    disinfect plots DIR
    disinfect render --map NAME --method NAME --out FILE.png|.gif [--seed N]

``disinfect run`` with no arguments runs the packaged default experiment into
``results/default``; a re-run with the same ``--out`` resumes. ``run --job-fn
module:function`` (not listed in ``--help``) replaces ``experiments.evaluate.run_job`` and
exists for tests of the runner (crash, resume, ``kill -9``).

Bad input (unknown map, method, parameter or config key, a start inside an obstacle, a
missing file) prints one line ``disinfect: error: ...`` to stderr and exits with status 2,
without a traceback (set ``DISINFECT_DEBUG=1`` to get one). A query without a solution
exits with status 1.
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


def _cmd_plan(args: argparse.Namespace) -> int:
    from agents import make_planner, planner_names
    from disinfect_env.maps import get_map

    if args.method == "ppo":
        raise UsageError("ppo is a learned policy, not a planner; use `disinfect run` or "
                         "`disinfect render`")
    if args.method not in planner_names():
        raise UsageError(f"unknown method {args.method!r}; valid: {', '.join(planner_names())}")
    grid = get_map(args.map)
    start, goal = _point(args.start, "start"), _point(args.goal, "goal")
    planner = make_planner(args.method, seed=args.seed, **_params(args.param))
    _warm_up(args.method)
    result = planner.plan(grid, start=start, goal=goal)
    if args.json:
        print(json.dumps(result.to_dict()))
    else:
        name = grid.name or args.map
        print(
            f"{args.method} on {name}: length {result.length:.4f}, turns {result.turns}, "
            f"plan time {result.plan_time_s:.3f} s, {len(result.waypoints)} waypoints"
        )
    if args.plot:
        from experiments.plots import plot_plan

        path = plot_plan(grid, result, args.plot)
        print(f"wrote {path}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from experiments.config import load_config
    from experiments.runner import run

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
    )
    figures: list[Path] = []
    if not args.no_plots:
        try:
            from experiments.plots import plot_all

            figures = plot_all(out)
        except Exception as e:  # noqa: BLE001 - the rows and tables are written already
            print(f"{PROG}: warning: plots failed: {type(e).__name__}: {e}", file=sys.stderr)
    print(Path(summary["leaderboard_md"]).read_text())
    print(
        f"{summary['jobs']} jobs: {summary['ran']} run, {summary['skipped']} resumed, "
        f"{summary['failed']} errors; results in {out}"
        + (f" ({len(figures)} figures)" if figures else "")
    )
    return 0


def _cmd_leaderboard(args: argparse.Namespace) -> int:
    from experiments.leaderboard import rebuild

    out = Path(args.dir)
    if not (out / "rows").is_dir():
        raise UsageError(f"{out} has no rows/ directory (not a run output)")
    tables = rebuild(out)
    print(tables.markdown)
    print(f"{len(tables.results)} rows; wrote " + ", ".join(str(p) for p in tables.paths.values()))
    return 0


def _cmd_plots(args: argparse.Namespace) -> int:
    from experiments.plots import plot_all

    out = Path(args.dir)
    if not (out / "rows").is_dir():
        raise UsageError(f"{out} has no rows/ directory (not a run output)")
    for p in plot_all(out):
        print(p)
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    import importlib.util

    from disinfect_env.maps import get_map
    from experiments.config import method_names

    if args.method not in method_names():
        raise UsageError(f"unknown method {args.method!r}; valid: {', '.join(method_names())}")
    if not str(args.out).lower().endswith((".png", ".gif")):
        raise UsageError(f"--out must end in .png or .gif, got {args.out!r}")
    get_map(args.map)  # a bad map fails here, before anything runs
    if importlib.util.find_spec("experiments.evaluate") is None:
        raise UsageError("render needs experiments.evaluate, which is not installed")
    from experiments.evaluate import render_run

    result = render_run(args.map, args.method, args.out, args.seed)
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
    q.add_argument("--start", help="start point X,Y (default: the map's S)")
    q.add_argument("--goal", help="goal point X,Y (default: the map's T)")
    q.add_argument("--seed", type=int, default=0, help="planner seed (default 0)")
    q.add_argument("--param", "-p", action="append", metavar="KEY=VALUE",
                   help="planner keyword argument (repeatable; VALUE read as TOML)")
    q.add_argument("--json", action="store_true", help="print the PlanResult as JSON")
    q.add_argument("--plot", metavar="FILE.png", help="draw the map and the path")
    q.set_defaults(func=_cmd_plan)

    r = sub.add_parser("run", help="run an experiment sweep (resumable)")
    r.add_argument("--config", help="config file or packaged name (default: default)")
    r.add_argument("--out", help="output directory (default: results/<config name>)")
    r.add_argument("--workers", type=int, help="parallel jobs (default: min(2, cpu count))")
    r.add_argument("--backend", choices=("local", "ray"), default="local")
    r.add_argument("--address", help="Ray cluster address (ray backend)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--retry-failed", action="store_true",
                   help="also recompute rows that hold an error")
    r.add_argument("--no-plots", action="store_true", help="do not write figures/")
    r.add_argument("--job-fn", help=argparse.SUPPRESS)  # module:function, for tests
    r.set_defaults(func=_cmd_run)

    lb = sub.add_parser("leaderboard", help="rebuild results.csv and the leaderboard of DIR")
    lb.add_argument("dir", metavar="DIR")
    lb.set_defaults(func=_cmd_leaderboard)

    pl = sub.add_parser("plots", help="write the figures of DIR to DIR/figures")
    pl.add_argument("dir", metavar="DIR")
    pl.set_defaults(func=_cmd_plots)

    rd = sub.add_parser("render", help="draw a run of one method in the env")
    rd.add_argument("--map", required=True)
    rd.add_argument("--method", required=True)
    rd.add_argument("--out", required=True, metavar="FILE.png|.gif")
    rd.add_argument("--seed", type=int, default=0)
    rd.set_defaults(func=_cmd_render)
    return p


def _user_errors() -> tuple[type[BaseException], ...]:
    from experiments.runner import RunnerError

    return (ValueError, TypeError, FileNotFoundError, IsADirectoryError, RunnerError)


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
    text = str(e).strip() or type(e).__name__
    if isinstance(e, FileNotFoundError) and e.filename and str(e.filename) not in text:
        text = f"{text}: {e.filename}"
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
