"""The ``disinfect`` command: bad input is one line on stderr and exit status 2 (no
traceback); plan prints the planner's own numbers; run resumes; leaderboard rebuilds."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from disinfect_env.maps import builtin_maps
from disinfect_env.metrics import count_turns, path_length
from experiments.cli import main

ROOT = Path(__file__).resolve().parents[1]
TESTS_DIR = Path(__file__).resolve().parent


def fake_job(job) -> dict:
    """Top-level fake for ``run --job-fn test_cli:fake_job``."""
    return {"success": True, "path_length": 20.0 + job.seed, "turns": 2, "plan_time_s": 0.0}


def one_line_error(capsys, code: int, *parts: str) -> str:
    out = capsys.readouterr()
    lines = out.err.strip().splitlines()
    assert len(lines) == 1, out.err
    assert lines[0].startswith("disinfect: ")
    assert "Traceback" not in out.err
    for p in parts:
        assert p in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize(
    "argv, parts",
    [
        (["plan", "--map", "atlantis", "--method", "astar"], ["unknown map 'atlantis'"]),
        (["plan", "--map", "paper20", "--method", "warp"], ["unknown method 'warp'", "astar"]),
        (["plan", "--map", "paper20", "--method", "ppo"], ["not a planner"]),
        (["plan", "--map", "paper20", "--method", "astar", "--start", "1"], ["X,Y"]),
        (["run", "--config", "/no/such.toml"], ["config file not found"]),
        (["leaderboard", "/no/such/dir"], ["no rows/ directory"]),
        (["plots", "/no/such/dir"], ["no rows/ directory"]),
        (["render", "--map", "paper20", "--method", "warp", "--out", "x.png"],
         ["unknown method 'warp'"]),
        (["render", "--map", "paper20", "--method", "astar", "--out", "x.mp4"], [".png or .gif"]),
        (["render", "--map", "atlantis", "--method", "astar", "--out", "x.png"],
         ["unknown map"]),
        (["render", "--map", "paper20", "--method", "astar", "--out", "x.png", "--executor",
          "warp"], ["unknown executor 'warp'"]),
        (["plan", "--map", "paper20", "--method", "astar", "-p", "clearance=abc"],
         ["--param clearance must be a number, got 'abc'"]),
        (["render", "--map", "paper20", "--out", "x.png"], ["--method", "--policy"]),
        (["render", "--map", "paper20", "--method", "astar", "--policy", "nav-generalist",
          "--out", "x.png"], ["not both"]),
        (["render", "--map", "paper20", "--policy", "nav-specialist", "--out", "x.png"],
         ["nav-generalist", "'nav-specialist'"]),
        (["render", "--map", "paper20", "--method", "ppo", "--out", "x.png"], ["--policy"]),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, parts, capsys):
    assert main(argv) == 2
    one_line_error(capsys, 2, *parts)


def test_bad_config_key_is_named(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('seeds = [0]\nmaps = ["paper20"]\nmethods = ["astar"]\nworkerz = 3\n')
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    one_line_error(capsys, 2, "'workerz'", str(cfg))
    assert not (tmp_path / "o").exists()


def test_planner_errors_exit_2(capsys):
    assert main(["plan", "--map", "paper20", "--method", "astar", "--param", "bogus=1"]) == 2
    one_line_error(capsys, 2, "bogus")
    # cell (row 2, col 2) of paper20 is an obstacle
    assert builtin_maps()["paper20"].occupancy[2, 2] == 1
    assert main(["plan", "--map", "paper20", "--method", "astar", "--start", "2.5,2.5"]) == 2
    one_line_error(capsys, 2, "start", "obstacle")


def test_plan_prints_the_planners_numbers(tmp_path, capsys):
    assert main(["plan", "--map", "paper20", "--method", "astar", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    wp = np.asarray(res["waypoints"])
    grid = builtin_maps()["paper20"]
    assert res["length_m"] == res["length"] * grid.cell_size and res["cell_size"] == 1.0
    np.testing.assert_allclose(wp[0], grid.start)
    np.testing.assert_allclose(wp[-1], grid.goal)
    assert res["length"] == pytest.approx(path_length(wp))
    assert res["turns"] == count_turns(wp)
    png = tmp_path / "plan.png"
    assert main(["plan", "--map", "paper20", "--method", "astar", "--start", "0.5,0.5",
                 "--goal", "19.5,0.5", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("astar on paper20: length ")
    length = float(out.split("length ")[1].split(" m,")[0])  # metres (1 m cells here)
    # (0.5, 0.5) to (19.5, 0.5): row 0 of paper20 is free, a straight line
    assert grid.occupancy[0].sum() == 0 and length == pytest.approx(19.0, abs=1e-4)
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_plan_takes_a_scenario_or_cells_or_map_frame(tmp_path, capsys):
    (tmp_path / "my room.map").write_text("type octile\nheight 3\nwidth 4\nmap\n....\n"
                                          ".@..\n....\n")
    scen = tmp_path / "a.scen"
    scen.write_text("version 1\n0\tmaps/my room.map\t4\t3\t0\t0\t3\t2\t3.8\n"
                    "1\tmaps/my room.map\t4\t3\t3\t0\t0\t2\t3.8\n")
    m = str(tmp_path / "my room.map")

    def plan(*extra):
        assert main(["plan", "--map", m, "--method", "astar", "--json", *extra]) == 0
        return np.asarray(json.loads(capsys.readouterr().out)["waypoints"])

    wp = plan("--scen", str(scen), "--query", "1")
    np.testing.assert_allclose([wp[0], wp[-1]], [(3.5, 0.5), (0.5, 2.5)])
    # the same query three ways: cell indices, world, map frame (no origin: y up from the
    # bottom edge, one metre a cell)
    cells = plan("--start", "3,0", "--goal", "0,2", "--frame", "cells")
    world = plan("--start", "3.5,0.5", "--goal", "0.5,2.5")
    frame = plan("--start", "3.5,2.5", "--goal", "0.5,0.5", "--frame", "map")
    np.testing.assert_allclose(cells, wp)
    np.testing.assert_allclose(world, wp)
    np.testing.assert_allclose(frame, wp)
    for argv, part in [
        (["--scen", str(scen)], "--scen and --query go together"),
        (["--scen", str(scen), "--query", "2"], "--query 2 is out of range"),
        (["--scen", str(scen), "--query", "0", "--start", "0,0"], "exclusive"),
        (["--start", "0.5,0", "--goal", "3,2", "--frame", "cells"], "cell indices"),
        (["--start", "0,0", "--goal", "4,2", "--frame", "cells"], "outside the 4 x 3 map"),
    ]:
        assert main(["plan", "--map", m, "--method", "astar", *argv]) == 2
        one_line_error(capsys, 2, part)
    # a scenario of another map is refused, naming line and column
    bad = tmp_path / "b.scen"
    bad.write_text("version 1\n0\tmaps/arena.map\t4\t3\t0\t0\t3\t2\t3.8\n")
    assert main(["plan", "--map", m, "--method", "astar", "--scen", str(bad), "--query",
                 "0"]) == 2
    one_line_error(capsys, 2, "line 2, column 2", "is not this map ('my room')")


def test_run_then_resume_then_leaderboard(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "c.toml"
    cfg.write_text('name = "cli"\nseeds = [0, 1]\nmaps = ["paper20"]\nmethods = ["astar"]\n'
                   'executors = ["raw"]\n')
    argv = ["run", "--config", str(cfg), "--quiet", "--no-plots", "--workers", "1",
            "--job-fn", "test_cli:fake_job"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    # the board (tasks pooled, with intervals) is printed; the per-map leaderboard is a file
    assert "| astar | raw | 2 | 1 | 2/2 [0.34, 1.00] |" in out
    assert ("2 jobs: 2 run, 0 resumed, 0 errors; results in results/cli (leaderboard.md, "
            "factorial.md, board.md)") in out
    assert (tmp_path / "results" / "cli" / "results.csv").exists()  # default --out
    assert main(argv) == 0
    assert "2 jobs: 0 run, 2 resumed" in capsys.readouterr().out
    assert main(["leaderboard", "results/cli"]) == 0
    assert "| 1 | astar | raw | 2 | 100% |" in capsys.readouterr().out
    # a profile figure in the run (the fake rows have too little for plot_profiles to draw)
    (tmp_path / "results" / "cli" / "figures").mkdir()
    (tmp_path / "results" / "cli" / "figures" / "profiles.png").write_bytes(b"\x89PNG fake")
    assert main(["findings", "results/cli", "--out", "f.md"]) == 0
    out = capsys.readouterr().out
    assert "# Findings" in out and "| astar | all | 2/2 |" in out
    assert (tmp_path / "f.md").read_text().startswith("# Findings")
    # the run's profile figure is copied beside the text and linked from it
    assert ((tmp_path / "f_profiles.png").read_bytes()
            == (tmp_path / "results" / "cli" / "figures" / "profiles.png").read_bytes())
    assert "![Performance profiles of the run](f_profiles.png)" in (tmp_path / "f.md").read_text()
    assert main(["findings", str(tmp_path)]) == 2  # not a run output


def test_job_fn_must_be_module_colon_function(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('seeds = [0]\nmaps = ["paper20"]\nmethods = ["astar"]\n')
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "o"), "--quiet",
                 "--job-fn", "nocolon"]) == 2
    one_line_error(capsys, 2, "module:function")


def test_console_script_exit_status_and_no_traceback(tmp_path):
    exe = Path(sys.executable).with_name("disinfect")
    if exe.exists():  # the installed entry point, run from elsewhere: no help from sys.path
        cmd, env = [str(exe)], {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    else:
        cmd = [sys.executable, "-m", "experiments.cli"]
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([*cmd, "plan", "--map", "atlantis", "--method", "astar"],
                       capture_output=True, text=True, env=env, cwd=tmp_path)
    assert p.returncode == 2
    assert p.stderr.strip().startswith("disinfect: error: unknown map 'atlantis'")
    assert "Traceback" not in p.stderr
    p = subprocess.run([*cmd, "run", "--config", "nope"], capture_output=True, text=True,
                       env=env, cwd=tmp_path)
    assert p.returncode == 2 and "packaged configs: ablation, default, paper" in p.stderr
    h = subprocess.run([*cmd, "--help"], capture_output=True, text=True, env=env)
    assert h.returncode == 0
    for sub in ("plan", "run", "leaderboard", "render"):
        assert sub in h.stdout
    assert "--job-fn" not in subprocess.run([*cmd, "run", "--help"], capture_output=True,
                                            text=True, env=env).stdout


def test_plan_mission_room_calls_experiments_room_plan_room(monkeypatch, capsys, tmp_path):
    import types

    log = tmp_path / "calls"  # plan runs in a child process (Ctrl-C): it logs to a file

    def plan_room(map_spec, method, seed=0, plot=None):
        with open(log, "a") as f:
            f.write(json.dumps([map_spec, method, seed, plot]) + "\n")
        return {"total_time_s": 321.0, "room_coverage": 0.95}

    fake = types.ModuleType("experiments.room")
    fake.plan_room = plan_room
    monkeypatch.setitem(sys.modules, "experiments.room", fake)
    import experiments

    monkeypatch.setattr(experiments, "room", fake, raising=False)
    monkeypatch.setattr("importlib.util.find_spec", lambda name, *a: object())
    png = str(tmp_path / "r.png")
    assert main(["plan", "--mission", "room", "--map", "rooms30", "--method", "sweep",
                 "--seed", "3", "--plot", png, "--json"]) == 0
    assert [json.loads(x) for x in log.read_text().splitlines()] == [["rooms30", "sweep", 3,
                                                                       png]]
    assert json.loads(capsys.readouterr().out) == {"total_time_s": 321.0,
                                                   "room_coverage": 0.95}
    assert main(["plan", "--mission", "room", "--map", "rooms30", "--method", "sweep",
                 "--goal", "1,1"]) == 2
    assert "do not apply to --mission room" in capsys.readouterr().err


def test_render_draws_the_shipped_policy(tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "p.png"
    assert main(["render", "--map", "paper20", "--policy", "nav-generalist", "--out",
                 str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    with Image.open(out) as im:
        assert im.size[0] > 100 and im.size[1] > 100


def test_commands_run_in_process_when_ray_is_running(monkeypatch):
    """A forked child of a process with a running Ray can crash in Ray's gRPC fork handlers
    (seen under pytest, exit -11): the command then runs in this process; otherwise in a
    child."""
    import os
    import types

    from experiments.cli import _in_child

    monkeypatch.delitem(sys.modules, "ray", raising=False)
    assert _in_child(os.getpid) != os.getpid()
    monkeypatch.setitem(sys.modules, "ray", types.SimpleNamespace(is_initialized=lambda: True))
    assert _in_child(os.getpid) == os.getpid()
    monkeypatch.setitem(sys.modules, "ray", types.SimpleNamespace(is_initialized=lambda: False))
    assert _in_child(os.getpid) != os.getpid()
