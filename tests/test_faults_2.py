"""Regression tests of the second reliability round (issue 27): no file clobbered through
a symbolic link, policies that load no code, limits enforced from outside the job, rows
that belong to their key and map, sizes checked up front, no silent options, loaders.

Each test fails on the code before that round and passes after it.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from experiments.cli import main

TESTS_DIR = Path(__file__).resolve().parent
ROOT = TESTS_DIR.parent


def cli(*args: str, env_extra: dict | None = None, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS_DIR), str(ROOT)]),
           **(env_extra or {})}
    return subprocess.Popen([sys.executable, "-m", "experiments.cli", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def run_cli(*args: str, env_extra: dict | None = None, timeout: float = 300):
    p = cli(*args, env_extra=env_extra)
    out, err = p.communicate(timeout=timeout)
    return p.returncode, out, err


def config_file(tmp_path: Path, seeds=(0, 1), extra: str = "", methods=("astar",),
                maps='["paper20"]') -> Path:
    p = tmp_path / "cfg.toml"
    p.write_text(f'name = "f"\nseeds = {list(seeds)}\nmaps = {maps}\n'
                 f'methods = {list(methods)!r}\nexecutors = ["raw"]\n{extra}'.replace("'", '"'))
    return p


def one_line(capsys, *parts: str) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("disinfect: error: "), err
    for p in parts:
        assert p in lines[0], lines[0]
    return lines[0]


RUN = ("--quiet", "--no-plots", "--job-fn", "test_runner:fake_job")


# ----------------------------------------------------------------------------- 1 symlinks
def test_symlinked_lock_is_an_error_naming_it_and_its_target_is_untouched(tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / ".lock").symlink_to(victim)
    cfg = config_file(tmp_path)
    assert main(["run", "--config", str(cfg), "--out", str(out), *RUN]) == 2
    one_line(capsys, str(out / ".lock"), "symbolic link")
    assert victim.read_text() == "precious\n"
    assert not (out / "rows").exists() or not list((out / "rows").iterdir())


def test_symlinked_row_or_table_is_an_error_naming_it(tmp_path, capsys):
    from experiments.config import expand_jobs, load_config

    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    cfg = config_file(tmp_path)
    out = tmp_path / "out"
    (out / "rows").mkdir(parents=True)
    key = expand_jobs(load_config(cfg))[0].key
    row = out / "rows" / f"{key}.json"
    row.symlink_to(victim)
    assert main(["run", "--config", str(cfg), "--out", str(out), *RUN]) == 2
    one_line(capsys, str(row), "symbolic link")
    assert victim.read_text() == "precious\n"
    row.unlink()
    (out / "leaderboard.md").symlink_to(victim)
    assert main(["run", "--config", str(cfg), "--out", str(out), *RUN]) == 2
    one_line(capsys, str(out / "leaderboard.md"), "symbolic link")
    assert victim.read_text() == "precious\n"


def test_figures_renders_and_ros_maps_are_not_written_through_links(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from disinfect_env.files import SymlinkError
    from disinfect_env.maps import get_map, save_ros_map
    from disinfect_env.render import save_frames
    from experiments.drawing import save_png

    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    for name in ("a.png", "b.png", "m.yaml", "m.pgm"):
        (tmp_path / name).symlink_to(victim)
    fig = plt.figure()
    with pytest.raises(SymlinkError, match="a.png"):
        save_png(fig, tmp_path / "a.png")
    plt.close(fig)
    with pytest.raises(SymlinkError, match="b.png"):
        save_frames([np.zeros((4, 4, 3), np.uint8)], tmp_path / "b.png")
    with pytest.raises(SymlinkError, match="m.pgm"):
        save_ros_map(get_map("paper20"), tmp_path / "m.yaml")
    assert victim.read_text() == "precious\n"
    assert sorted(p.name for p in tmp_path.iterdir() if not p.is_symlink()) == ["victim.txt"]


# ----------------------------------------------------------------------------- 2 policies
TINY = dict(total_timesteps=128, n_envs=1, n_steps=64, batch_size=64, n_epochs=1,
            eval_every=0, eval_episodes=1, max_episode_steps=30, net_arch=(8,))


class _Payload:
    """Unpickling it creates the directory ``marker``: code run by a loader."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.mkdir, (self.marker,))


def _evil_zip(path: Path, marker: Path) -> Path:
    """A stable-baselines3 zip whose ``data`` holds a pickle that runs code on load."""
    import base64
    import pickle
    import zipfile

    from stable_baselines3 import PPO

    from disinfect_env.envs import DisinfectNavEnv

    model = PPO("MlpPolicy", DisinfectNavEnv(map_name="paper20"), n_steps=64,
                batch_size=64, policy_kwargs={"net_arch": [8]}, device="cpu")
    model.save(path)
    with zipfile.ZipFile(path) as z:
        files = {n: z.read(n) for n in z.namelist()}
    data = json.loads(files["data"])
    data["observation_space"][":serialized:"] = base64.b64encode(
        pickle.dumps(_Payload(str(marker)))).decode()
    files["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(path, "w") as z:
        for n, b in files.items():
            z.writestr(n, b)
    return path


def test_a_foreign_sb3_zip_loads_only_with_trust_pickle(tmp_path):
    from agents.learners.policy_io import UntrustedPolicyError
    from agents.learners.ppo import load_ppo, policy_for_job
    from disinfect_env.maps import get_map
    from experiments.config import ConfigError, config_from_dict

    marker = tmp_path / "code-ran"
    z = _evil_zip(tmp_path / "ppo.zip", marker)
    for call in (lambda: load_ppo(str(z)), lambda: load_ppo(str(tmp_path)),
                 lambda: policy_for_job(grid=get_map("paper20"), env_config={}, seed=0,
                                        params={"pretrained": str(z)}, artifacts_dir=None)):
        with pytest.raises(UntrustedPolicyError, match="trust_pickle"):
            call()
    assert not marker.exists()
    with pytest.raises(ConfigError, match="trust_pickle"):
        config_from_dict({"seeds": [0], "maps": ["paper20"], "methods": ["ppo"],
                          "params": {"ppo": {"pretrained": str(z)}}})
    # the gate is what stopped it: with trust_pickle the payload runs, with a warning
    with pytest.warns(UserWarning, match="can run code"), pytest.raises(Exception):  # noqa: B017
        load_ppo(str(z), trust_pickle=True)
    assert marker.is_dir()


def test_the_artifact_cache_loads_only_hashed_policy_format_files(tmp_path, monkeypatch):
    import agents.learners.ppo as ppo_mod
    from agents.learners.ppo import _cache_key, policy_for_job, ppo_config
    from disinfect_env.maps import get_map

    grid = get_map("paper20")
    key = _cache_key(ppo_config(**TINY), {})
    d = tmp_path / f"ppo-{key}"
    d.mkdir()
    marker = tmp_path / "code-ran"
    _evil_zip(d / "ppo.zip", marker)  # an earlier version's cache, planted
    (d / "done.json").write_text(json.dumps({"train_time_s": 1.0, "key": key}))
    (d / "curve.json").write_text("{}")
    trained = []
    real = ppo_mod.train_ppo
    monkeypatch.setattr(ppo_mod, "train_ppo",
                        lambda *a, **k: trained.append(1) or real(*a, **k))
    with pytest.warns(UserWarning, match="no recorded hashes"):
        pol, meta = policy_for_job(grid=grid, env_config={}, seed=0, params=TINY,
                                   artifacts_dir=str(tmp_path))
    assert trained == [1] and not marker.exists()  # trained again, the zip never loaded
    rec = json.loads((d / "done.json").read_text())
    assert sorted(rec["files"]) == ["curve.json", "policy.json", "policy.pt"]
    again, meta2 = policy_for_job(grid=grid, env_config={}, seed=0, params=TINY,
                                  artifacts_dir=str(tmp_path))
    assert trained == [1] and meta2["train_time_s"] == 0.0
    obs = np.zeros(pol.obs_mean.shape)
    assert np.array_equal(pol.predict(obs)[0], again.predict(obs)[0])
    # a replaced weights file no longer matches its recorded hash
    data = bytearray((d / "policy.pt").read_bytes())
    data[-20] ^= 0xFF
    (d / "policy.pt").write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"policy\.pt does not match the sha256"):
        policy_for_job(grid=grid, env_config={}, seed=0, params=TINY,
                       artifacts_dir=str(tmp_path))


def test_config_rejects_the_ignored_checkpoint_and_a_non_bool_trust_pickle():
    from experiments.config import ConfigError, config_from_dict

    base = {"seeds": [0], "maps": ["paper20"], "methods": ["ppo"]}
    with pytest.raises(ConfigError, match=r"\[params.ppo\].*checkpoint is not a config key"):
        config_from_dict({**base, "params": {"ppo": {"checkpoint": "x/ppo.zip"}}})
    with pytest.raises(ConfigError, match="trust_pickle must be a bool"):
        config_from_dict({**base, "params": {"ppo": {"trust_pickle": "yes"}}})


# ----------------------------------------------------------------------------- 3 limits
def compiled_hang_job(job) -> dict:
    """Stands for a long compiled call: SIGALRM is blocked, so the in-worker timer cannot
    interrupt it; only a stop from outside can. Logs its start beside the artifacts dir."""
    if job.seed == 1:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM, signal.SIGINT})
        with open(os.path.join(os.path.dirname(job.artifacts_dir), "started"), "a") as f:
            f.write(f"{time.time()}\n")
        time.sleep(120)
    return {"success": True, "path_length": 1.0}


def _check_outside_timeout(out: Path, limit: float) -> None:
    started = out / "started"
    rows = [json.loads(p.read_text()) for p in (out / "rows").glob("*.json")]
    assert len(rows) == 2
    (bad,) = [r for r in rows if r["seed"] == 1]
    (good,) = [r for r in rows if r["seed"] == 0]
    assert good["error"] is None and good["success"] is True
    assert bad["error"]["type"] == "JobTimeout" and "stopped from outside" in \
        bad["error"]["message"]
    t_start = float(started.read_text().split()[0])
    written = (out / "rows" / f"{bad['key']}.json").stat().st_mtime
    assert written - t_start < limit + 2.0, written - t_start


def test_a_job_stuck_in_a_compiled_call_is_stopped_from_outside_at_its_limit(
        tmp_path):
    from experiments.runner import run

    cfg = config_file(tmp_path, seeds=[0, 1], extra="timeout_s = 2.0\n")
    t0 = time.monotonic()
    summary = run(cfg, tmp_path / "out", workers=2, quiet=True,
                  job_fn="test_faults_2:compiled_hang_job")
    assert time.monotonic() - t0 < 60
    assert summary["failed"] == 1
    _check_outside_timeout(tmp_path / "out", 2.0)


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray not installed")
@pytest.mark.xdist_group("ray")
def test_ray_cancels_a_stuck_job_with_force_at_its_limit(tmp_path, local_ray):
    import ray.cloudpickle
    import test_faults_2

    from experiments.runner import run

    ray.cloudpickle.register_pickle_by_value(test_faults_2)
    cfg = config_file(tmp_path, seeds=[0, 1], extra="timeout_s = 2.0\n")
    run(cfg, tmp_path / "out", workers=2, backend="ray", quiet=True,
        job_fn=test_faults_2.compiled_hang_job)
    _check_outside_timeout(tmp_path / "out", 2.0)


def test_every_planner_takes_time_limit_s_and_stops_at_it():
    import numpy as np

    from agents import PlanningBudgetError, make_planner, planner_names, planner_params
    from disinfect_env.maps import maze

    for name in planner_names():
        assert "time_limit_s" in planner_params(name), name
        make_planner(name, seed=0, time_limit_s=5.0)
        with pytest.raises(ValueError, match="time_limit_s"):
            make_planner(name, seed=0, time_limit_s=-1.0)
    grid = maze(201, 201, rng=np.random.default_rng(0))
    for name, kw in (("optimal", {}), ("q-learning", {"episodes": 10**8}), ("astar", {})):
        t0 = time.monotonic()
        with pytest.raises(PlanningBudgetError, match=rf"{name}: time_limit_s = 0.5 s"):
            make_planner(name, seed=0, time_limit_s=0.5, **kw).plan(grid)
        assert time.monotonic() - t0 < 1.5, name
    # a budget that suffices changes nothing
    a = make_planner("astar", seed=0).plan(maze(21, 21, rng=np.random.default_rng(0)))
    b = make_planner("astar", seed=0, time_limit_s=30.0).plan(
        maze(21, 21, rng=np.random.default_rng(0)))
    assert np.array_equal(a.waypoints, b.waypoints)


def test_ctrl_c_stops_plan_inside_a_gil_holding_compiled_call():
    p = cli("plan", "--map", "rooms30", "--method", "q-learning", "-p", "episodes=100000000",
            start_new_session=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        time.sleep(8.0)  # past start-up and warm-up, into the kernel
        assert p.poll() is None, p.stderr.read()
        t0 = time.monotonic()
        os.killpg(p.pid, signal.SIGINT)
        rc = p.wait(timeout=60)
        dt = time.monotonic() - t0
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert rc == 130 and "disinfect: interrupted" in p.stderr.read()
    assert dt < 1.0, dt


# ----------------------------------------------------------------------------- 4 rows
def test_stale_rows_of_an_edited_map_are_left_out_and_counted(tmp_path):
    import csv

    mp = tmp_path / "office.txt"
    mp.write_text("S....\n.##..\n....T\n")
    cfg = config_file(tmp_path, seeds=[0, 1], maps='[{ path = "office.txt" }]')
    out = tmp_path / "out"
    rc, _, err = run_cli("run", "--config", str(cfg), "--out", str(out), *RUN)
    assert rc == 0, err
    old = sorted(p for p in (out / "rows").glob("*.json"))
    assert len(old) == 2
    mp.write_text("S....\n.###.\n....T\n")  # the map is edited
    rc, stdout, err = run_cli("run", "--config", str(cfg), "--out", str(out), *RUN)
    assert rc == 0, err
    for p in old:  # each stale row is named, with the reason
        assert str(p) in err and "changed since the row was written" in err
    assert "2 row files left out of the tables" in stdout
    with open(out / "results.csv", newline="") as f:
        recs = list(csv.DictReader(f))
    assert len(recs) == 2 and not {r["key"] for r in recs} & {p.stem for p in old}
    board = (out / "leaderboard.md").read_text()
    assert "| astar | raw | 2 |" in board and "Row files left out of these tables: 2" in board


def test_a_row_copied_over_another_jobs_file_with_its_key_edited_is_rejected(tmp_path):
    cfg = config_file(tmp_path, seeds=[0, 1])
    out = tmp_path / "out"
    log = tmp_path / "log"
    rc, _, err = run_cli("run", "--config", str(cfg), "--out", str(out), *RUN)
    assert rc == 0, err
    files = {json.loads(p.read_text())["seed"]: p for p in (out / "rows").glob("*.json")}
    forged = {**json.loads(files[0].read_text()), "key": files[1].stem}
    files[1].write_text(json.dumps(forged))
    rc, stdout, err = run_cli("run", "--config", str(cfg), "--out", str(out), *RUN,
                              env_extra={"FAKE_JOB_LOG": str(log)})
    assert rc == 0, err
    assert str(files[1]) in err and "it is another job's row" in err
    assert log.read_text().split() == [files[1].stem]  # recomputed, and only it
    assert json.loads(files[1].read_text())["seed"] == 1
    # the leaderboard applies the same check to rows no config lists
    files[1].write_text(json.dumps(forged))
    from experiments.leaderboard import rebuild

    tables = rebuild(out)
    assert len(tables.results) == 1 and "another job's row" in tables.warnings[0]


def test_a_stray_copy_is_reported_truthfully(tmp_path):
    cfg = config_file(tmp_path, seeds=[0])
    out = tmp_path / "out"
    rc, _, err = run_cli("run", "--config", str(cfg), "--out", str(out), *RUN)
    assert rc == 0, err
    (row,) = (out / "rows").glob("*.json")
    copy = out / "rows" / f"{row.stem} (copy).json"
    copy.write_text(row.read_text())
    rc, _, err = run_cli("leaderboard", str(out))
    assert rc == 0 and str(copy) in err and "delete the others" in err
    board = (out / "leaderboard.md").read_text()
    assert "recomputes them" not in board  # no run ever looks at that file
    assert "never reads or replaces any other file" in board
    rc, _, _ = run_cli("run", "--config", str(cfg), "--out", str(out), *RUN)
    assert rc == 0 and copy.exists()  # indeed: the run left it alone


# ----------------------------------------------------------------------------- 5 sizes
@pytest.mark.parametrize("table, key, value, cap", [
    ("env", "max_episode_steps", 10**12, "1e+07"),
    ("csa", "n_nests", 10**12, "100000"),
    ("pso", "n_particles", 10**11, "100000"),
    ("pso", "iterations", 10**12, "1e+07"),
    ("rrt*", "max_iter", 10**30, "1e+07"),
    ("q-learning", "episodes", 10**12, "1e+08"),
    ("prm", "n_samples", 10**12, "1e+07"),
    ("ppo", "total_timesteps", 10**15, "1e+10"),
    ("astar", "time_limit_s", 1e300, "2.592e+06"),
    ("top", "timeout_s", 1e300, "2.592e+06"),
])
def test_sizes_are_checked_against_a_documented_cap_before_anything_runs(table, key, value,
                                                                         cap):
    from disinfect_env.limits import CAPS
    from experiments.config import ConfigError, config_from_dict

    assert key in CAPS
    data = {"seeds": [0], "maps": ["paper20"], "methods": ["astar"]}
    if table == "env":
        data["env"] = {key: value}
    elif table == "top":
        data[key] = value
    else:
        data.update(methods=[table], params={table: {key: value}})
    with pytest.raises(ConfigError, match=re.escape(f"{key} must be <= {cap}") + ".*cap"):
        config_from_dict(data)


def test_the_env_caps_max_episode_steps_before_allocating():
    from disinfect_env.envs import DisinfectNavEnv

    with pytest.raises(ValueError, match=r"max_episode_steps must be <= 1e\+07"):
        DisinfectNavEnv(map_name="paper20", max_episode_steps=10**12)


def test_map_files_must_be_regular_files_under_the_cap(tmp_path, capsys):
    from disinfect_env.maps import MapFormatError, load_map

    fifo = tmp_path / "m.txt"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    for path, kind in (("/dev/zero", "a device"), (str(fifo), "a FIFO"),
                       (str(tmp_path), "a directory")):
        with pytest.raises(MapFormatError, match=f"is {kind}, not a regular file"):
            load_map(path)
        assert main(["plan", "--map", path, "--method", "astar"]) == 2
        one_line(capsys, path, kind)
    assert time.monotonic() - t0 < 30  # nothing blocked on the FIFO or read /dev/zero
    big = tmp_path / "big.txt"
    with open(big, "wb") as f:
        f.truncate(300 * 1024 * 1024)  # sparse: 300 MB on paper
    with pytest.raises(MapFormatError, match="more than the cap"):
        load_map(big)


def _ros(tmp_path: Path, resolution: str) -> Path:
    from PIL import Image

    Image.fromarray(np.full((4, 5), 254, dtype=np.uint8)).save(tmp_path / "m.pgm")
    y = tmp_path / "m.yaml"
    y.write_text(f"image: m.pgm\nresolution: {resolution}\norigin: [0.0, 0.0, 0.0]\n")
    return y


@pytest.mark.parametrize("text, value", [("5e-2", 0.05), ("1e-1", 0.1), ("0.05", 0.05),
                                          ("1", 1.0), ("2.5E+0", 2.5)])
def test_ros_numbers_parse_as_yaml_1_2_floats(tmp_path, text, value):
    from disinfect_env.maps import load_ros_map

    assert load_ros_map(_ros(tmp_path, text)).cell_size == value


@pytest.mark.parametrize("text", ["1e308", "1e-9", "0", "-0.05", "101", ".inf", ".nan"])
def test_ros_resolution_out_of_its_range_is_an_error(tmp_path, text):
    from disinfect_env.maps import MapFormatError, load_ros_map

    with pytest.raises(MapFormatError, match="key 'resolution'"):
        load_ros_map(_ros(tmp_path, text))


# ----------------------------------------------------------------------------- 7 loaders
def test_movingai_accepts_octile_only():
    from disinfect_env.maps import MapFormatError, parse_movingai_map

    body = "height 2\nwidth 3\nmap\n...\n.@.\n"
    assert parse_movingai_map("type octile\n" + body).occupancy.shape == (2, 3)
    for kind in ("hexagonal", "tile", "rectangular"):
        with pytest.raises(MapFormatError, match=f"map type '{kind}' is not supported"):
            parse_movingai_map(f"type {kind}\n" + body)


# ----------------------------------------------------------------------------- 6 options
def test_address_without_the_ray_backend_is_an_error(tmp_path, capsys):
    from experiments.runner import run

    cfg = config_file(tmp_path)
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "o"), "--address",
                 "10.0.0.1:6379", *RUN]) == 2
    one_line(capsys, "--address 10.0.0.1:6379 applies to --backend ray only")
    with pytest.raises(ValueError, match="applies to the ray backend only"):
        run(cfg, tmp_path / "o", address="10.0.0.1:6379", job_fn="test_runner:fake_job")
    assert not (tmp_path / "o").exists()


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray not installed")
def test_a_dead_ray_address_fails_quickly_naming_it(tmp_path):
    import socket

    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cfg = config_file(tmp_path)
    t0 = time.monotonic()
    rc, _, err = run_cli("run", "--config", str(cfg), "--out", str(tmp_path / "o"),
                         "--backend", "ray", "--address", f"127.0.0.1:{port}", *RUN,
                         timeout=60)
    assert time.monotonic() - t0 < 30
    assert rc == 2 and f"cannot reach the Ray cluster at 127.0.0.1:{port}" in err


def test_ray_after_a_killed_driver_is_documented():
    from experiments import cli as cli_mod
    from experiments import runner

    for doc in (runner.__doc__, cli_mod.__doc__):
        assert "kill -9" in doc and "ray stop" in doc


def test_plan_with_a_time_limit_from_the_cli_stops_at_it(tmp_path):
    from disinfect_env.maps import maze

    g = maze(201, 201, rng=np.random.default_rng(0))
    rows = ["".join("#" if v else "." for v in r) for r in g.occupancy]
    rows[1] = rows[1][:1] + "S" + rows[1][2:]
    rows[-2] = rows[-2][:-2] + "T" + rows[-2][-1:]
    (tmp_path / "maze.txt").write_text("\n".join(rows) + "\n")
    t0 = time.monotonic()
    rc, _, err = run_cli("plan", "--map", str(tmp_path / "maze.txt"), "--method", "optimal",
                         "-p", "time_limit_s=1.0", timeout=60)
    assert rc == 1 and "optimal: time_limit_s = 1 s spent" in err, err
    assert "Traceback" not in err and time.monotonic() - t0 < 20
