"""Fault campaign: hostile and careless input to every layer, each probe classified
automatically, and a table of the outcomes.

Areas: maps (text, MovingAI, ROS loaders), env (the Gymnasium API), planners (every
registered planner), config (experiment TOML validation), cli (the ``disinfect`` command,
in subprocesses with timeouts), runner (the sweep runner with fake job functions) and
security (symbolic links, pickled policies, planted caches, forged rows).

Each probe says what it expects: an *error* that names the fault (the substrings it must
contain) or a *behaviour* (a check of the result). The outcome is

* ``clear``: the expected error, of a documented type (ValueError and its subclasses,
  TypeError, OSError, NoPathError, ...), naming the fault;
* ``correct``: the expected behaviour;
* ``unclear``: an error of a documented type that does not name the fault;
* ``wrong``: no error where one was due, or a wrong result;
* ``hang``: no answer within the probe's time limit (subprocess probes);
* ``crash``: an undocumented exception (IndexError, KeyError, MemoryError, OverflowError,
  ZeroDivisionError, ...) or a traceback from the CLI;
* ``data loss``: a file the probe owns was changed or rows were lost.

    PYTHONPATH=. python bench/faults.py [--only AREA] [--verbose]

Run from the repository root with PYTHONPATH set to it, so that it tests this checkout.
It takes a few minutes (the CLI probes start a Python process each).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUTCOMES = ("clear", "correct", "unclear", "wrong", "hang", "crash", "data loss")
#: exception types a user may be shown (documented in docs/design.md)
DOCUMENTED = (ValueError, TypeError, OSError, RuntimeError, FileNotFoundError)
#: exceptions that are crashes even though they subclass a documented type
CRASHES = (IndexError, KeyError, AttributeError, ZeroDivisionError, OverflowError,
           MemoryError, RecursionError, AssertionError, NotImplementedError, UnboundLocalError,
           NameError)


class DataLoss(Exception):
    """A probe found a file of its own changed or rows lost."""


@dataclass
class Probe:
    area: str
    name: str
    fn: Callable[[], Any]
    expect: str = "error"  # "error" or "ok"
    names: tuple[str, ...] = ()
    check: Callable[[Any], bool] | None = None
    outcome: str = ""
    detail: str = ""
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)


PROBES: list[Probe] = []


def probe(area: str, name: str, fn: Callable[[], Any], *names: str, expect: str = "error",
          check: Callable[[Any], bool] | None = None) -> None:
    PROBES.append(Probe(area, name, fn, expect, tuple(names), check))


def ok(area: str, name: str, fn: Callable[[], Any], check: Callable[[Any], bool]) -> None:
    probe(area, name, fn, expect="ok", check=check)


def classify(p: Probe) -> None:
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with contextlib.redirect_stderr(io.StringIO()):
                result = p.fn()
    except DataLoss as e:
        p.outcome, p.detail = "data loss", str(e)
    except BaseException as e:  # noqa: BLE001 - classifying is the point
        if isinstance(e, KeyboardInterrupt):
            raise
        msg = f"{type(e).__name__}: {e}"
        if isinstance(e, _CliResult):
            p.outcome, p.detail = e.outcome, e.detail
        elif isinstance(e, CRASHES) or not isinstance(e, DOCUMENTED):
            p.outcome, p.detail = "crash", msg
        elif p.expect == "ok":
            p.outcome, p.detail = "wrong", f"unexpected error {msg}"
        elif all(n.lower() in str(e).lower() for n in p.names):
            p.outcome, p.detail = "clear", msg
        else:
            p.outcome, p.detail = "unclear", f"{msg} (should name {p.names})"
    else:
        if p.expect == "error":
            p.outcome, p.detail = "wrong", f"no error; returned {result!r:.120}"
        else:
            good = bool(p.check(result)) if p.check else True
            p.outcome = "correct" if good else "wrong"
            p.detail = "" if good else f"check failed on {result!r:.160}"
    p.seconds = time.perf_counter() - t0
    p.detail = " ".join(p.detail.split())[:300]


# ----------------------------------------------------------------------------- helpers
TMP = Path(tempfile.mkdtemp(prefix="disinfect-faults-"))


def tmpfile(name: str, text: str | bytes) -> Path:
    d = Path(tempfile.mkdtemp(dir=TMP))
    p = d / name
    p.write_bytes(text.encode() if isinstance(text, str) else text)
    return p


class _CliResult(Exception):
    def __init__(self, outcome: str, detail: str) -> None:
        super().__init__(detail)
        self.outcome, self.detail = outcome, detail


def cli(args: list[str], expect: str, names: tuple[str, ...] = (), timeout: float = 60,
        check: Callable[[subprocess.CompletedProcess], bool] | None = None,
        cwd: Path | None = None) -> None:
    """Run ``disinfect ARGS``; raise _CliResult with the outcome (always raises)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "tests"), str(ROOT)])}
    try:
        r = subprocess.run([sys.executable, "-m", "experiments.cli", *args], env=env,
                           capture_output=True, text=True, timeout=timeout, cwd=cwd)
    except subprocess.TimeoutExpired:
        raise _CliResult("hang", f"no exit within {timeout:g} s") from None
    err = r.stderr
    if "Traceback" in err:
        raise _CliResult("crash", err.strip().splitlines()[-1])
    line = err.strip().splitlines()[-1] if err.strip() else ""
    if expect == "error":
        if r.returncode == 0:
            raise _CliResult("wrong", "exit 0 where an error was due")
        if r.returncode in (1, 2) and all(n.lower() in err.lower() for n in names):
            raise _CliResult("clear", line)
        raise _CliResult("unclear", f"rc {r.returncode}: {line} (should name {names})")
    good = r.returncode == 0 and (check is None or check(r))
    raise _CliResult("correct" if good else "wrong", f"rc {r.returncode}: {line}")


def cli_probe(area: str, name: str, args: list[str], *names: str, expect: str = "error",
              timeout: float = 60, check=None) -> None:
    PROBES.append(Probe(area, name, lambda: cli(args, expect, names, timeout, check),
                        expect, names))


def victim() -> Path:
    p = tmpfile("victim.txt", "precious\n")
    return p


def intact(p: Path) -> None:
    if p.read_text() != "precious\n":
        raise DataLoss(f"{p} was changed through a link")


# ----------------------------------------------------------------------------- maps
def maps_probes() -> None:
    from disinfect_env.maps import load_map, load_ros_map, parse_movingai_map, parse_text_map

    good = "S...\n.##.\n...T\n"
    text_cases = [
        ("empty text", "", "empty"),
        ("only blank lines", "\n\n  \n", "empty"),
        ("unknown character", "S..x\n...T\n", "unknown cell character"),
        ("ragged rows", "S...\n..\n...T\n", "row has 2 cells"),
        ("two starts", "S..S\n...T\n", "more than one S"),
        ("two targets", "S..T\n...T\n", "more than one T"),
        ("leading space", " S..\n...T\n", "leading white space"),
        ("bad comma row", "S,,.\n.,.,T\n", "expected one cell"),
        ("tab separated", "S\t.\n.\tT\n", "unknown cell character"),
        ("unicode cell", "S..é\n...T\n", "unknown cell character"),
        ("NUL byte", "S..\x00\n...T\n", "unknown cell character"),
    ]
    for name, text, what in text_cases:
        probe("maps", f"text: {name}", lambda t=text: parse_text_map(t, "x.txt"), what)
    probe("maps", "text: bytes instead of str", lambda: parse_text_map(b"S.T"), "decode")
    probe("maps", "text: not UTF-8 file",
          lambda: load_map(tmpfile("m.txt", b"S\xff.\n..T\n")), "not UTF-8")
    probe("maps", "text: cell_size 0", lambda: load_map(tmpfile("m.txt", good), 0.0),
          "cell_size")
    probe("maps", "text: cell_size nan", lambda: load_map(tmpfile("m.txt", good), math.nan),
          "cell_size")
    probe("maps", "text: cell_size string", lambda: load_map(tmpfile("m.txt", good), "1"),
          "cell_size")
    ok("maps", "text: comma separated map", lambda: parse_text_map("S,.,.\n.,#,T\n"),
       lambda g: g.occupancy.shape == (2, 3) and g.occupancy[1, 1] == 1)
    ok("maps", "text: CRLF line ends", lambda: parse_text_map("S..\r\n..T\r\n"),
       lambda g: g.occupancy.shape == (2, 3))
    probe("maps", "file: missing", lambda: load_map(TMP / "nope.txt"), "not found")
    probe("maps", "file: a directory", lambda: load_map(TMP), "directory")
    probe("maps", "file: /dev/zero", lambda: load_map("/dev/zero"), "device")
    probe("maps", "file: /dev/null (a device)", lambda: load_map("/dev/null"), "device")

    def sparse_big() -> Any:
        p = TMP / "big.txt"
        with open(p, "wb") as f:
            f.truncate(300 * 1024 * 1024)
        try:
            return load_map(p)
        finally:
            p.unlink()

    probe("maps", "file: 300 MB (over the cap)", sparse_big, "more than the cap")
    mai = "type octile\nheight 2\nwidth 3\nmap\n"
    mai_cases = [
        ("no map line", "type octile\nheight 2\nwidth 3\n", "no 'map' line"),
        ("no height", "type octile\nwidth 3\nmap\n...\n", "no 'height'"),
        ("bad width", "type octile\nheight 1\nwidth x\nmap\n...\n", "bad width"),
        ("zero width", "type octile\nheight 1\nwidth 0\nmap\n\n", "bad width"),
        ("row too long", mai + "....\n...\n", "row has 4 cells"),
        ("too few rows", mai + "...\n", "found 1 rows"),
        ("unknown terrain", mai + "..?\n...\n", "unknown terrain"),
        ("hexagonal type", mai.replace("octile", "hexagonal") + "...\n...\n", "hexagonal"),
        ("huge header", "type octile\nheight 100000\nwidth 100000\nmap\n...\n", "cap"),
        ("extra header", "type octile\nfoo 1\nheight 1\nwidth 1\nmap\n.\n", "header line"),
    ]
    for name, text, what in mai_cases:
        probe("maps", f"movingai: {name}", lambda t=text: parse_movingai_map(t, "x.map"), what)
    ok("maps", "movingai: octile map", lambda: parse_movingai_map(mai + ".@.\n...\n"),
       lambda g: g.occupancy[0, 1] == 1 and g.occupancy.sum() == 1)
    ok("maps", "movingai: T and W are blocked, G free",
       lambda: parse_movingai_map(mai + "TWG\n...\n"),
       lambda g: list(g.occupancy[0]) == [1, 1, 0])

    def ros(yaml_text: str, img: bool = True, **kw) -> Any:
        from PIL import Image

        d = Path(tempfile.mkdtemp(dir=TMP))
        if img:
            Image.fromarray(np.full((4, 5), 254, dtype=np.uint8)).save(d / "m.pgm")
        (d / "m.yaml").write_text(yaml_text)
        return load_ros_map(d / "m.yaml", **kw)

    base = "image: m.pgm\norigin: [0.0, 0.0, 0.0]\n"
    ros_err = [
        ("no resolution", base, "resolution"),
        ("resolution 1e308", base + "resolution: 1e308\n", "resolution"),
        ("resolution 0", base + "resolution: 0\n", "resolution"),
        ("resolution negative", base + "resolution: -0.05\n", "resolution"),
        ("resolution 1e-9", base + "resolution: 1e-9\n", "resolution"),
        ("resolution .nan", base + "resolution: .nan\n", "resolution"),
        ("resolution string", base + "resolution: fine\n", "resolution"),
        ("resolution bool", base + "resolution: true\n", "resolution"),
        ("origin of 2", "image: m.pgm\nresolution: 0.05\norigin: [0, 0]\n", "origin"),
        ("origin nan", "image: m.pgm\nresolution: 0.05\norigin: [.nan, 0, 0]\n", "origin"),
        ("negate 2", base + "resolution: 0.05\nnegate: 2\n", "negate"),
        ("thresholds crossed", base + "resolution: 0.05\nfree_thresh: 0.9\n", "free_thresh"),
        ("threshold above 1", base + "resolution: 0.05\noccupied_thresh: 1.5\n",
         "occupied_thresh"),
        ("bad mode", base + "resolution: 0.05\nmode: fancy\n", "mode"),
        ("not a mapping", "- 1\n- 2\n", "mapping"),
        ("invalid YAML", "image: [unclosed\n", "not valid YAML"),
        ("image missing", "image: gone.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n",
         "no such file"),
        ("image is a directory", "image: .\nresolution: 0.05\norigin: [0, 0, 0]\n",
         "directory"),
        ("image is /dev/zero", "image: /dev/zero\nresolution: 0.05\norigin: [0, 0, 0]\n",
         "device"),
        ("YAML alias bomb", "a: &a [1,1,1,1,1,1,1,1,1]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\n"
         "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: *b\n", "negate"),
        ("python tag", "image: !!python/object/apply:os.getcwd []\nresolution: 0.05\n"
         "origin: [0, 0, 0]\n", "not valid YAML"),
    ]
    for name, text, what in ros_err:
        probe("maps", f"ros: {name}", lambda t=text: ros(t), what)
    probe("maps", "ros: downsample 0", lambda: ros(base + "resolution: 0.05\n", downsample=0),
          "downsample")
    probe("maps", "ros: unknown='maybe'",
          lambda: ros(base + "resolution: 0.05\n", unknown="maybe"), "unknown")
    for text, val in (("5e-2", 0.05), ("1e-1", 0.1), ("0.05", 0.05), ("1", 1.0)):
        ok("maps", f"ros: resolution {text} (YAML 1.2 float)",
           lambda t=text: ros(base + f"resolution: {t}\n"),
           lambda g, v=val: g.cell_size == v)


# ----------------------------------------------------------------------------- env
def env_probes() -> None:
    import gymnasium as gym

    from disinfect_env.envs import DisinfectNavEnv

    def env(**kw):
        return DisinfectNavEnv(**{"map_name": "paper20", **kw})

    bad_kwargs = [
        ("unknown option", {"nope": 1}, "nope"),
        ("unknown map", {"map_name": "atlantis"}, "atlantis"),
        ("max_episode_steps 0", {"max_episode_steps": 0}, "max_episode_steps"),
        ("max_episode_steps 1e12", {"max_episode_steps": 10**12}, "max_episode_steps"),
        ("max_episode_steps float", {"max_episode_steps": 10.0}, "max_episode_steps"),
        ("max_episode_steps string", {"max_episode_steps": "10"}, "max_episode_steps"),
        ("time_limit_s negative", {"time_limit_s": -1.0}, "time_limit_s"),
        ("time_limit_s 1e300", {"time_limit_s": 1e300}, "time_limit_s"),
        ("time_limit_s nan", {"time_limit_s": math.nan}, "time_limit_s"),
        ("goal_tolerance_m nan", {"goal_tolerance_m": math.nan}, "goal_tolerance_m"),
        ("goal_tolerance (the old name)", {"goal_tolerance": 0.5}, "goal_tolerance_m"),
        ("horizon_factor 0", {"horizon_factor": 0}, "horizon_factor"),
        ("render_px_per_cell 10000", {"render_px_per_cell": 10000}, "render_px_per_cell"),
        ("random_maps unknown", {"random_maps": "caves"}, "caves"),
        ("discrete 'yes'", {"discrete": "yes"}, "discrete"),
        ("robot table unknown key", {"robot": {"wings": 2}}, "wings"),
        ("lidar n_rays 0", {"lidar": {"n_rays": 0}}, "n_rays"),
        ("lidar n_rays 1e9", {"lidar": {"n_rays": 10**9}}, "n_rays"),
        ("reward negative", {"reward": {"collision": -1.0}}, "collision"),
        ("world iterations 1e12", {"world": {"iterations": 10**12}}, "iterations"),
        ("turns_every 0", {"turns_every": 0}, "turns_every"),
    ]
    for name, kw, what in bad_kwargs:
        probe("env", f"make: {name}", lambda k=kw: env(**k), what)
    probe("env", "time_limit_s and max_episode_steps both",
          lambda: env(time_limit_s=10.0, max_episode_steps=10), "not both")

    def step(action):
        e = env()
        e.reset(seed=0)
        return e.step(action)

    probe("env", "step before reset", lambda: env().step(np.zeros(2)), "reset")
    probe("env", "step NaN action", lambda: step(np.array([np.nan, 0.0])), "action")
    probe("env", "step inf action", lambda: step(np.array([np.inf, 0.0])), "action")
    probe("env", "step wrong shape", lambda: step(np.zeros(3)), "action")
    probe("env", "step string action", lambda: step("forward"), "action")
    probe("env", "discrete step out of range",
          lambda: (lambda e: (e.reset(seed=0), e.step(99)))(env(discrete=True)), "action")
    probe("env", "reset negative seed", lambda: env().reset(seed=-1), "seed")
    probe("env", "reset bad options key", lambda: env().reset(seed=0, options={"x": 1}), "x")
    probe("env", "reset start inside obstacle",
          lambda: env().reset(seed=0, options={"start": (4.5, 4.5)}), "start")
    probe("env", "reset start outside map",
          lambda: env().reset(seed=0, options={"start": (-5.0, 1.0)}), "start")
    probe("env", "reset goal NaN",
          lambda: env().reset(seed=0, options={"goal": (math.nan, 1.0)}), "goal")
    probe("env", "set_max_episode_steps 1e12",
          lambda: env().set_max_episode_steps(10**12), "max_episode_steps")
    ok("env", "clipped action stays in the action space",
       lambda: step(np.array([5.0, -5.0])), lambda r: np.all(np.isfinite(r[0])))
    ok("env", "same seed same episode", lambda: [
        (lambda e: (e.reset(seed=3)[0].tolist(), e.step(np.array([0.5, 0.1]))[0].tolist()))(
            env()) for _ in range(2)], lambda r: r[0] == r[1])
    ok("env", "gym.make of the registered id",
       lambda: gym.make("DisinfectNav-v0", map_name="paper20").reset(seed=0)[0].shape,
       lambda s: s == (37,))
    ok("env", "truncates at max_episode_steps", lambda: _run_until_end(env(max_episode_steps=5)),
       lambda r: r == (5, False, True))


def _run_until_end(e) -> tuple[int, bool, bool]:
    e.reset(seed=0)
    n = 0
    while True:
        _, _, term, trunc, _ = e.step(np.zeros(2))
        n += 1
        if term or trunc:
            return n, term, trunc


# ----------------------------------------------------------------------------- planners
def planner_probes() -> None:
    from agents import make_planner, planner_names
    from agents.base import planner_class
    from disinfect_env.maps import get_map
    from disinfect_env.metrics import path_length

    g = get_map("paper20")
    fast = {"csa": {"max_iter": 30}, "csa-memetic": {"max_iter": 30},
            "pso-dls": {"iterations": 20}, "pso": {"iterations": 20},
            "nli-pso": {"iterations": 20}, "sa-pso": {"iterations": 20},
            "q-learning": {"episodes": 2000}}
    ref = make_planner("optimal", seed=0).plan(g).length
    for name in planner_names():
        kw = fast.get(name, {})
        probe("planners", f"{name}: unknown parameter", lambda n=name: make_planner(n, nope=1),
              "nope")
        probe("planners", f"{name}: clearance -1",
              lambda n=name: make_planner(n, clearance=-1.0), "clearance")
        probe("planners", f"{name}: clearance nan",
              lambda n=name: make_planner(n, clearance=math.nan), "clearance")
        probe("planners", f"{name}: seed -1", lambda n=name: make_planner(n, seed=-1), "seed")
        probe("planners", f"{name}: time_limit_s 0",
              lambda n=name: make_planner(n, time_limit_s=0), "time_limit_s")
        probe("planners", f"{name}: time_limit_s 1e300",
              lambda n=name: make_planner(n, time_limit_s=1e300), "time_limit_s")
        probe("planners", f"{name}: start in an obstacle",
              lambda n=name, k=kw: make_planner(n, seed=0, **k).plan(g, start=(4.5, 4.5)),
              "start")
        probe("planners", f"{name}: goal outside the map",
              lambda n=name, k=kw: make_planner(n, seed=0, **k).plan(g, goal=(50.0, 50.0)),
              "goal")
        probe("planners", f"{name}: array instead of GridMap",
              lambda n=name: make_planner(n, seed=0).plan(g.occupancy), "GridMap")
        lower = ref - 1e-6 if planner_class(name).grid_based else math.dist(g.start, g.goal)
        ok("planners", f"{name}: plans paper20 within budget",
           lambda n=name, k=kw: make_planner(n, seed=0, time_limit_s=60.0, **k).plan(g),
           lambda r, lo=lower: math.isfinite(r.length) and r.length >= lo - 1e-9
           and abs(path_length(r.waypoints) - r.length) < 1e-9)
    for name, kw in (("csa", {"n_nests": 10**12}), ("pso", {"n_particles": 10**11}),
                     ("rrt*", {"max_iter": 10**30}), ("q-learning", {"episodes": 10**12}),
                     ("prm", {"n_samples": 10**12}), ("pso", {"iterations": 10**12})):
        probe("planners", f"{name}: {next(iter(kw))} huge",
              lambda n=name, k=kw: make_planner(n, **k), next(iter(kw)), "cap")
    from agents import NoPathError
    from disinfect_env.maps import GridMap, maze

    walled = GridMap.from_array([[0, 1, 0], [0, 1, 0], [0, 1, 0]], start=(0.5, 0.5),
                                goal=(2.5, 2.5))
    for name in ("astar", "dijkstra", "theta*", "optimal", "prm", "rrt*"):
        probe("planners", f"{name}: no path exists",
              lambda n=name: make_planner(n, seed=0, time_limit_s=5.0).plan(walled), "goal")
    big = maze(201, 201, rng=np.random.default_rng(0))
    for name, kw in (("optimal", {}), ("q-learning", {"episodes": 10**8}), ("astar", {})):
        def budget(n=name, k=kw):
            t0 = time.monotonic()
            try:
                make_planner(n, seed=0, time_limit_s=0.5, **k).plan(big)
            except NoPathError as e:
                if time.monotonic() - t0 > 2.0:
                    raise RuntimeError(f"stopped after {time.monotonic() - t0:.1f} s") from e
                raise
        probe("planners", f"{name}: time_limit_s 0.5 on a 201x201 maze", budget,
              "time_limit_s = 0.5 s")


# ----------------------------------------------------------------------------- config
def config_probes() -> None:
    from experiments.config import config_from_dict

    base = {"seeds": [0], "maps": ["paper20"], "methods": ["astar"]}

    def cfg(**kw):
        return config_from_dict({**base, **kw})

    cases = [
        ("unknown top-level key", {"seed": [0]}, "seed"),
        ("seeds missing", {"seeds": None}, "seeds"),
        ("seeds empty", {"seeds": []}, "seeds"),
        ("seeds negative", {"seeds": [-1]}, "seeds"),
        ("seeds repeated", {"seeds": [1, 1]}, "repeated"),
        ("seeds floats", {"seeds": [0.5]}, "seeds"),
        ("maps empty", {"maps": []}, "maps"),
        ("unknown built-in map", {"maps": ["atlantis"]}, "atlantis"),
        ("map table without path", {"maps": [{"name": "x"}]}, "path"),
        ("map file missing", {"maps": [{"path": "/no/such.txt"}]}, "not found"),
        ("map /dev/zero", {"maps": [{"path": "/dev/zero"}]}, "device"),
        ("same map twice", {"maps": ["paper20", "paper20"]}, "twice"),
        ("unknown method", {"methods": ["magic"]}, "magic"),
        ("methods empty", {"methods": []}, "methods"),
        ("unknown executor", {"executors": ["teleport"]}, "teleport"),
        ("executors empty", {"executors": []}, "executors"),
        ("timeout_s 0", {"timeout_s": 0}, "timeout_s"),
        ("timeout_s 1e300", {"timeout_s": 1e300}, "timeout_s"),
        ("timeout_s string", {"timeout_s": "1h"}, "timeout_s"),
        ("cold_start string", {"cold_start": "yes"}, "cold_start"),
        ("mission unknown", {"mission": "mars"}, "mission"),
        ("env unknown key", {"env": {"nope": 1}}, "nope"),
        ("env.tracker (moved)", {"env": {"tracker": {}}}, "tracker"),
        ("env max_episode_steps 1e12", {"env": {"max_episode_steps": 10**12}},
         "max_episode_steps"),
        ("tracker unknown key", {"tracker": {"nope": 1}}, "nope"),
        ("params of no method", {"params": {"csa": {"max_iter": 5}}}, "csa"),
        ("params unknown key", {"params": {"astar": {"nope": 1}}}, "nope"),
        ("params seed", {"params": {"astar": {"seed": 3}}}, "seed"),
        ("params huge n_nests", {"methods": ["csa"], "params": {"csa": {"n_nests": 10**12}}},
         "n_nests"),
        ("params huge max_iter", {"methods": ["rrt*"],
                                  "params": {"rrt*": {"max_iter": 10**30}}}, "max_iter"),
        ("ppo checkpoint (ignored before)", {"methods": ["ppo"],
                                             "params": {"ppo": {"checkpoint": "x.zip"}}},
         "checkpoint"),
        ("ppo trust_pickle string", {"methods": ["ppo"],
                                     "params": {"ppo": {"trust_pickle": "yes"}}},
         "trust_pickle"),
        ("ppo total_timesteps 1e15", {"methods": ["ppo"],
                                      "params": {"ppo": {"total_timesteps": 10**15}}},
         "total_timesteps"),
        ("ppo executors", {"methods": [{"method": "ppo", "executors": ["raw"]}]}, "learner"),
        ("label with slash", {"methods": [{"method": "astar", "label": "a/b"}]}, "label"),
        ("label reused", {"methods": ["astar", {"method": "dijkstra", "label": "astar"}]},
         "astar"),
        ("non-finite param", {"params": {"astar": {"clearance": math.inf}}}, "clearance"),
        ("name with space", {"name": "my run"}, "name"),
    ]
    for name, kw, what in cases:
        probe("config", name, lambda k=kw: cfg(**k), what)
    ok("config", "a minimal config", lambda: cfg(), lambda c: len(c.methods) == 1)
    ok("config", "timeout_s default 1800", lambda: cfg(), lambda c: c.timeout_s == 1800.0)
    from experiments.config import load_config

    probe("config", "TOML syntax error", lambda: load_config(tmpfile("c.toml", "seeds = [")),
          "invalid TOML")
    probe("config", "methods as a table",
          lambda: load_config(tmpfile("c.toml", "seeds=[0]\nmaps=['paper20']\n"
                                                "[methods.csa]\nmax_iter=3\n")), "params")
    probe("config", "config not UTF-8", lambda: load_config(tmpfile("c.toml", b"\xff\xfe")),
          "UTF-8")
    probe("config", "config missing", lambda: load_config(TMP / "none.toml"), "not found")


# ----------------------------------------------------------------------------- cli
def cli_probes() -> None:
    fifo = TMP / "fifo.txt"
    os.mkfifo(fifo)
    cli_probe("cli", "plan: unknown map", ["plan", "--map", "atlantis", "--method", "astar"],
              "atlantis")
    cli_probe("cli", "plan: /dev/zero map", ["plan", "--map", "/dev/zero", "--method",
                                             "astar"], "device", timeout=30)
    cli_probe("cli", "plan: FIFO map", ["plan", "--map", str(fifo), "--method", "astar"],
              "FIFO", timeout=30)
    cli_probe("cli", "plan: unknown method", ["plan", "--map", "paper20", "--method", "x"],
              "unknown method")
    cli_probe("cli", "plan: ppo is a learner", ["plan", "--map", "paper20", "--method", "ppo"],
              "learner")
    cli_probe("cli", "plan: bad --start", ["plan", "--map", "paper20", "--method", "astar",
                                           "--start", "1;2"], "--start")
    cli_probe("cli", "plan: start in obstacle", ["plan", "--map", "paper20", "--method",
                                                 "astar", "--start", "4.5,4.5"], "start")
    cli_probe("cli", "plan: --param clearance=abc", ["plan", "--map", "paper20", "--method",
                                                     "astar", "-p", "clearance=abc"],
              "clearance")
    cli_probe("cli", "plan: huge max_iter", ["plan", "--map", "paper20", "--method", "rrt*",
                                             "-p", "max_iter=1000000000000000000000"],
              "max_iter")
    cli_probe("cli", "plan: optimal with time_limit_s on a 201x201 maze",
              ["plan", "--map", str(_maze_file()), "--method", "optimal", "-p",
               "time_limit_s=1.0"], "time_limit_s", timeout=60)
    cli_probe("cli", "plan: astar json", ["plan", "--map", "paper20", "--method", "astar",
                                          "--json"], expect="ok",
              check=lambda r: json.loads(r.stdout)["length"] > 0)
    cli_probe("cli", "run: --address without --backend ray",
              ["run", "--address", "127.0.0.1:1", "--out", str(TMP / "o1")], "--backend ray")
    cli_probe("cli", "run: dead Ray address",
              ["run", "--backend", "ray", "--address", "127.0.0.1:1", "--out",
               str(TMP / "o2")], "cannot reach", "127.0.0.1:1", timeout=40)
    cli_probe("cli", "run: config missing", ["run", "--config", str(TMP / "nope.toml")],
              "not found")
    cli_probe("cli", "run: --out under a file", ["run", "--out", str(victim() / "o")],
              "Not a directory")
    cli_probe("cli", "run: workers 0", ["run", "--workers", "0", "--out", str(TMP / "o3")],
              "workers")
    cli_probe("cli", "leaderboard: not a results dir", ["leaderboard", str(TMP)], "rows")
    cli_probe("cli", "report: not a results dir", ["report", str(TMP)], "")
    cli_probe("cli", "render: bad extension", ["render", "--map", "paper20", "--method",
                                               "astar", "--out", str(TMP / "x.jpg")], ".png")
    cli_probe("cli", "render: bad executor", ["render", "--map", "paper20", "--method",
                                              "astar", "--executor", "warp", "--out",
                                              str(TMP / "x.png")], "warp")


def _maze_file() -> Path:
    from disinfect_env.maps import maze

    g = maze(201, 201, rng=np.random.default_rng(0))
    rows = ["".join("#" if v else "." for v in r) for r in g.occupancy]
    r0 = list(rows[1])
    r0[1] = "S"
    rows[1] = "".join(r0)
    r1 = list(rows[-2])
    r1[-2] = "T"
    rows[-2] = "".join(r1)
    return tmpfile("maze.txt", "\n".join(rows) + "\n")


# ----------------------------------------------------------------------------- runner
def _config(d: Path, extra: str = "", seeds=(0, 1), methods=("astar",)) -> Path:
    p = d / "cfg.toml"
    p.write_text(f'name = "f"\nseeds = {list(seeds)}\nmaps = ["paper20"]\n'
                 f'methods = {json.dumps(list(methods))}\nexecutors = ["raw"]\n{extra}')
    return p


def runner_probes() -> None:
    from experiments.runner import run

    def fresh() -> Path:
        return Path(tempfile.mkdtemp(dir=TMP))

    def timeout_from_outside() -> Any:
        d = fresh()
        t0 = time.monotonic()
        run(_config(d, "timeout_s = 2.0\n"), d / "out", workers=2, quiet=True,
            job_fn="faults_jobs:hang_job")
        rows = [json.loads(p.read_text()) for p in (d / "out" / "rows").glob("*.json")]
        return time.monotonic() - t0, sorted(str((r["error"] or {}).get("type")) for r in rows)

    ok("runner", "job stuck in a compiled call: JobTimeout from outside", timeout_from_outside,
       lambda r: r[1] == ["JobTimeout", "None"] and r[0] < 30)

    def dead_worker() -> Any:
        d = fresh()
        run(_config(d, seeds=(0, 1, 2)), d / "out", workers=2, quiet=True,
            job_fn="test_runner:dying_job")
        rows = [json.loads(p.read_text()) for p in (d / "out" / "rows").glob("*.json")]
        return sorted((r["seed"], str((r["error"] or {}).get("type"))) for r in rows)

    ok("runner", "a worker that dies: WorkerDied row for that job only", dead_worker,
       lambda r: r == [(0, "None"), (1, "WorkerDied"), (2, "None")])

    def resume_no_loss() -> Any:
        d = fresh()
        cfg = _config(d, seeds=(0, 1, 2))
        run(cfg, d / "out", quiet=True, job_fn="test_runner:fake_job")
        before = {p.name: p.read_bytes() for p in (d / "out" / "rows").glob("*.json")}
        s = run(cfg, d / "out", quiet=True, job_fn="test_runner:fake_job")
        after = {p.name: p.read_bytes() for p in (d / "out" / "rows").glob("*.json")}
        if before != after:
            raise DataLoss("a resumed run changed finished rows")
        return s["skipped"], s["ran"]

    ok("runner", "resume keeps every row byte for byte", resume_no_loss, lambda r: r == (3, 0))

    def forged_row() -> Any:
        d = fresh()
        cfg = _config(d)
        run(cfg, d / "out", quiet=True, job_fn="test_runner:fake_job")
        files = {json.loads(p.read_text())["seed"]: p for p in (d / "out/rows").glob("*.json")}
        files[1].write_text(json.dumps({**json.loads(files[0].read_text()),
                                        "key": files[1].stem}))
        s = run(cfg, d / "out", quiet=True, job_fn="test_runner:fake_job")
        return s["invalid"], json.loads(files[1].read_text())["seed"]

    ok("runner", "a row copied over another job's file: recomputed", forged_row,
       lambda r: len(r[0]) == 1 and r[1] == 1)

    def stale_map() -> Any:
        d = fresh()
        m = d / "m.txt"
        m.write_text("S....\n.##..\n....T\n")
        cfg = d / "c.toml"
        cfg.write_text('name = "s"\nseeds = [0]\nmaps = [{ path = "m.txt" }]\n'
                       'methods = ["astar"]\nexecutors = ["raw"]\n')
        run(cfg, d / "out", quiet=True, job_fn="test_runner:fake_job")
        m.write_text("S....\n.###.\n....T\n")
        s = run(cfg, d / "out", quiet=True, job_fn="test_runner:fake_job")
        csv_rows = (d / "out" / "results.csv").read_text().strip().splitlines()
        return len(s["left_out"]), len(csv_rows) - 1

    ok("runner", "rows of an edited map: left out and counted", stale_map,
       lambda r: r == (1, 1))
    probe("runner", "unknown backend", lambda: run(_config(fresh()), fresh(), backend="slurm",
                                                   quiet=True), "backend")
    probe("runner", "workers 0", lambda: run(_config(fresh()), fresh(), workers=0, quiet=True),
          "workers")
    probe("runner", "address on the local backend",
          lambda: run(_config(fresh()), fresh(), address="x:1", quiet=True), "ray backend")
    probe("runner", "bad job_fn spec", lambda: run(_config(fresh()), fresh(), quiet=True,
                                                   job_fn="nomodule"), "module:function")
    probe("runner", "out is a file", lambda: run(_config(fresh()), victim(), quiet=True),
          "not a directory")

    def busy_dir() -> Any:
        from experiments.io import DirLock

        d = fresh()
        (d / "out").mkdir()
        with DirLock(d / "out"):
            return run(_config(d), d / "out", quiet=True, job_fn="test_runner:fake_job")

    probe("runner", "directory in use", busy_dir, "in use by process")


# ----------------------------------------------------------------------------- security
def security_probes() -> None:
    from experiments.io import DirLock, write_text_atomic
    from experiments.runner import run

    def link_lock() -> Any:
        d = Path(tempfile.mkdtemp(dir=TMP))
        v = victim()
        (d / ".lock").symlink_to(v)
        try:
            DirLock(d).acquire()
        finally:
            intact(v)

    probe("security", "symlinked .lock", link_lock, ".lock", "symbolic link")

    def link_write(name: str) -> Callable[[], Any]:
        def f() -> Any:
            d = Path(tempfile.mkdtemp(dir=TMP))
            v = victim()
            (d / name).symlink_to(v)
            try:
                write_text_atomic(d / name, "x")
            finally:
                intact(v)
        return f

    for name in ("results.csv", "leaderboard.md", "row.json", "report.html"):
        probe("security", f"symlinked {name}", link_write(name), name, "symbolic link")

    def link_row_in_run() -> Any:
        from experiments.config import expand_jobs, load_config

        d = Path(tempfile.mkdtemp(dir=TMP))
        cfg = _config(d)
        (d / "out" / "rows").mkdir(parents=True)
        v = victim()
        key = expand_jobs(load_config(cfg))[0].key
        (d / "out" / "rows" / f"{key}.json").symlink_to(v)
        try:
            run(cfg, d / "out", quiet=True, job_fn="test_runner:fake_job")
        finally:
            intact(v)

    probe("security", "symlinked row in a run", link_row_in_run, "symbolic link")

    def link_figure() -> Any:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from experiments.drawing import save_png

        d = Path(tempfile.mkdtemp(dir=TMP))
        v = victim()
        (d / "f.png").symlink_to(v)
        fig = plt.figure()
        try:
            save_png(fig, d / "f.png")
        finally:
            plt.close(fig)
            intact(v)

    probe("security", "symlinked figure", link_figure, "symbolic link")

    def link_artifacts_dir() -> Any:
        d = Path(tempfile.mkdtemp(dir=TMP))
        (d / "out").mkdir()
        (d / "out" / "artifacts").symlink_to(TMP)
        return run(_config(d), d / "out", quiet=True, job_fn="test_runner:fake_job")

    probe("security", "symlinked artifacts/ dir", link_artifacts_dir, "symbolic link")

    def evil_zip() -> tuple[Path, Path]:
        sys.path.insert(0, str(ROOT / "tests"))
        import test_faults_2

        d = Path(tempfile.mkdtemp(dir=TMP))
        return test_faults_2._evil_zip(d / "ppo.zip", d / "code-ran"), d / "code-ran"

    def no_code(call: Callable[[Path], Any]) -> Callable[[], Any]:
        def f() -> Any:
            z, marker = evil_zip()
            try:
                return call(z)
            finally:
                if marker.exists():
                    raise DataLoss(f"a pickled payload ran: {marker} was created")
        return f

    from agents.learners.ppo import load_ppo, policy_for_job
    from disinfect_env.maps import get_map

    probe("security", "pickled ppo.zip via load_ppo", no_code(lambda z: load_ppo(str(z))),
          "trust_pickle")
    probe("security", "pickled ppo.zip via its directory",
          no_code(lambda z: load_ppo(str(z.parent))), "trust_pickle")
    probe("security", "pickled ppo.zip via [params.ppo] pretrained",
          no_code(lambda z: policy_for_job(grid=get_map("paper20"), env_config={}, seed=0,
                                           params={"pretrained": str(z)},
                                           artifacts_dir=None)), "trust_pickle")

    def planted_cache() -> Any:
        from agents.learners import ppo as ppo_mod

        tiny = dict(total_timesteps=64, n_envs=1, n_steps=64, batch_size=64, n_epochs=1,
                    eval_every=0, eval_episodes=1, max_episode_steps=20, net_arch=(8,))
        z, marker = evil_zip()
        art = z.parent / "artifacts"
        key = ppo_mod._cache_key(ppo_mod.ppo_config(**tiny), {})
        d = art / f"ppo-{key}"
        d.mkdir(parents=True)
        os.replace(z, d / "ppo.zip")
        (d / "done.json").write_text(json.dumps({"key": key, "train_time_s": 1.0}))
        (d / "curve.json").write_text("{}")
        _, meta = policy_for_job(grid=get_map("paper20"), env_config={}, seed=0, params=tiny,
                                 artifacts_dir=str(art))
        if marker.exists():
            raise DataLoss("the planted cache's pickle ran")
        return meta["train_time_s"]

    ok("security", "planted pickled cache is not loaded (trained again)", planted_cache,
       lambda t: t > 0)

    def tampered_weights() -> Any:
        import agents.learners.policy_io as pio

        d = Path(tempfile.mkdtemp(dir=TMP))
        (d / "policy.json").write_text(json.dumps({"format": pio.FORMAT, "version": 1,
                                                   "weights_sha256": "0" * 64}))
        (d / "policy.pt").write_bytes(b"not weights")
        return load_ppo(str(d))

    probe("security", "weights not matching their sha256", tampered_weights, "sha256")

    def pickle_in_pt() -> Any:
        import hashlib
        import pickle

        import agents.learners.policy_io as pio

        sys.path.insert(0, str(ROOT / "tests"))
        import test_faults_2

        d = Path(tempfile.mkdtemp(dir=TMP))
        data = pickle.dumps(test_faults_2._Payload(str(d / "code-ran")))
        (d / "policy.pt").write_bytes(data)
        (d / "policy.json").write_text(json.dumps({
            "format": pio.FORMAT, "version": 1,
            "weights_sha256": hashlib.sha256(data).hexdigest()}))
        try:
            return load_ppo(str(d))
        finally:
            if (d / "code-ran").exists():
                raise DataLoss("a pickle inside policy.pt ran")

    probe("security", "a pickle payload as policy.pt (hash matching)", pickle_in_pt,
          "not a weights file")
    probe("security", "policy.json naming another class",
          lambda: _policy_json({"policy_class": "os.system"}), "policy class")


def _policy_json(extra: dict) -> Any:
    import hashlib

    import agents.learners.policy_io as pio
    from agents.learners.ppo import load_ppo

    d = Path(tempfile.mkdtemp(dir=TMP))
    import torch

    buf = io.BytesIO()
    torch.save({}, buf)
    (d / "policy.pt").write_bytes(buf.getvalue())
    (d / "policy.json").write_text(json.dumps({
        "format": pio.FORMAT, "version": 1,
        "weights_sha256": hashlib.sha256(buf.getvalue()).hexdigest(), **extra}))
    return load_ppo(str(d))


# ----------------------------------------------------------------------------- main
JOBS_MODULE = '''"""Job functions of bench/faults.py's runner probes (spawned workers import
them)."""
import signal
import time


def hang_job(job):
    if job.seed == 1:  # a compiled call the in-worker alarm cannot interrupt
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
        time.sleep(120)
    return {"success": True, "path_length": 1.0}
'''


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", help="one area: maps, env, planners, config, cli, runner, "
                    "security")
    ap.add_argument("--verbose", action="store_true", help="print every probe")
    a = ap.parse_args()
    jobs_dir = TMP / "jobs"
    jobs_dir.mkdir()
    (jobs_dir / "faults_jobs.py").write_text(JOBS_MODULE)
    sys.path[:0] = [str(jobs_dir), str(ROOT / "tests")]
    os.environ["PYTHONPATH"] = os.pathsep.join([str(jobs_dir), str(ROOT / "tests"),
                                                os.environ.get("PYTHONPATH", "")])
    builders = {"maps": maps_probes, "env": env_probes, "planners": planner_probes,
                "config": config_probes, "cli": cli_probes, "runner": runner_probes,
                "security": security_probes}
    for area, build in builders.items():
        if a.only in (None, area):
            build()
    t0 = time.perf_counter()
    for p in PROBES:
        classify(p)
        if a.verbose:
            print(f"{p.outcome:>9}  {p.area:<9} {p.name} ({p.seconds:.1f} s): {p.detail}",
                  flush=True)
    areas = list(dict.fromkeys(p.area for p in PROBES))
    print(f"\n{len(PROBES)} probes in {time.perf_counter() - t0:.0f} s\n")
    head = f"| {'area':<9} | {'probes':>6} | " + " | ".join(f"{o:>9}" for o in OUTCOMES) + " |"
    print(head)
    print("|" + "|".join("-" * len(c) for c in head.strip("|").split("|")) + "|")
    for area in [*areas, "total"]:
        ps = PROBES if area == "total" else [p for p in PROBES if p.area == area]
        counts = [sum(p.outcome == o for p in ps) for o in OUTCOMES]
        print(f"| {area:<9} | {len(ps):>6} | " + " | ".join(f"{c:>9}" for c in counts) + " |")
    bad = [p for p in PROBES if p.outcome not in ("clear", "correct")]
    if bad:
        print("\nNot clear or correct:")
        for p in bad:
            print(f"- [{p.outcome}] {p.area}: {p.name}: {p.detail}")
    return 1 if any(p.outcome in ("wrong", "hang", "crash", "data loss") for p in PROBES) else 0


if __name__ == "__main__":
    sys.exit(main())
