"""Regression tests of the reliability issue (items 1, 2, 5, 9, 10 (CLI), 11, 12): no lost
or wrong rows, one run per output directory, per-job timeouts, readable CLI errors, config
faults before any job, and a local Ray bound to the loopback interface.

The corrupt-row and concurrent-run tests run the real CLI in a subprocess; their job
function is a fake from tests/test_runner.py (``test_runner:slow_job``), which the spawned
workers import from tests/ on PYTHONPATH.
"""

from __future__ import annotations

import csv
import errno
import importlib.util
import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from experiments.cli import main
from experiments.config import ConfigError, config_from_dict, expand_jobs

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


def config_file(tmp_path: Path, seeds=(0, 1, 2, 3), extra: str = "") -> Path:
    p = tmp_path / "cfg.toml"
    p.write_text(f'name = "f"\nseeds = {list(seeds)}\nmaps = ["paper20"]\n'
                 f'methods = ["astar", "dijkstra"]\nexecutors = ["raw"]\n{extra}')
    return p


def rows_of(out: Path) -> dict[str, Path]:
    return {p.stem: p for p in (out / "rows").glob("*.json")}


# ----------------------------------------------------------------------------- item 1
def test_bad_row_files_are_reported_by_path_and_recomputed_by_a_plain_rerun(tmp_path):
    cfg = config_file(tmp_path, seeds=range(6))
    out = tmp_path / "out"
    rc, _, err = run_cli("run", "--config", str(cfg), "--out", str(out), "--quiet",
                         "--no-plots", "--job-fn", "test_runner:slow_job",
                         env_extra={"FAKE_JOB_SLEEP": "0"})
    assert rc == 0, err
    files = rows_of(out)
    keys = sorted(files)
    assert len(keys) == 12
    good = json.loads(files[keys[0]].read_text())
    bad = {
        keys[1]: "{}",
        keys[2]: "[]",
        keys[3]: "null",
        keys[4]: files[keys[0]].read_text(),  # another job's row
        keys[5]: json.dumps({**good, "key": keys[5], "success": "yes"}),
        keys[6]: json.dumps({**good, "key": keys[6], "path_length": "29.8"}),
        keys[7]: json.dumps({**good, "key": keys[7], "method": 5}),
        keys[8]: files[keys[8]].read_text()[:40],  # truncated
        keys[9]: "\x00\x01garbage",
        keys[10]: "",  # zero bytes
    }
    for k, text in bad.items():
        files[k].write_text(text)
    untouched = {k: files[k].read_bytes() for k in keys if k not in bad}
    log = tmp_path / "log"
    rc, stdout, err = run_cli("run", "--config", str(cfg), "--out", str(out), "--quiet",
                              "--no-plots", "--job-fn", "test_runner:slow_job",
                              env_extra={"FAKE_JOB_SLEEP": "0", "FAKE_JOB_LOG": str(log)})
    assert rc == 0, err
    assert "Traceback" not in err
    for k in bad:  # each bad file is named
        assert str(files[k]) in err, k
    assert sorted(log.read_text().split()) == sorted(bad)  # exactly the bad ones, once each
    assert f"{len(bad)} invalid row files recomputed" in stdout
    for k, data in untouched.items():
        assert files[k].read_bytes() == data
    with open(out / "results.csv", newline="") as f:
        recs = list(csv.DictReader(f))
    assert sorted(r["key"] for r in recs) == keys
    assert {r["method"] for r in recs} == {"astar", "dijkstra"}  # no phantom method "5"
    assert all(r["success"] == "True" for r in recs)
    board = (out / "leaderboard.md").read_text()
    assert "| astar | raw | 6 | 100% |" in board and "Row files left out" not in board


# ----------------------------------------------------------------------------- item 2
def test_second_run_on_a_directory_in_use_names_the_holder_and_leaves_it_alone(tmp_path):
    cfg = config_file(tmp_path, seeds=range(4))
    out = tmp_path / "out"
    started = tmp_path / "started"
    gate = tmp_path / "gate"  # the first run's first job holds until this file exists
    first = cli("run", "--config", str(cfg), "--out", str(out), "--quiet", "--no-plots",
                "--workers", "1", "--job-fn", "test_runner:slow_job",
                env_extra={"FAKE_JOB_SLEEP": "0", "FAKE_JOB_STARTED": str(started),
                           "FAKE_JOB_GATE": str(gate)})
    waiter = None
    try:
        deadline = time.monotonic() + 120
        while not started.exists():
            assert first.poll() is None, first.stderr.read()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        # a live writer's temp file and a dead writer's one
        live = out / "rows" / f".x.json.{first.pid}.abc.tmp"
        live.write_text("in flight")
        dead = out / "rows" / ".y.json.999999999.abc.tmp"
        dead.write_text("stale")
        rc, _, err = run_cli("run", "--config", str(cfg), "--out", str(out), "--quiet",
                             "--no-plots", "--job-fn", "test_runner:slow_job", timeout=60)
        assert rc == 2 and "Traceback" not in err
        assert err.strip().splitlines() == [err.strip()]
        assert f"in use by process {first.pid}" in err and "--wait" in err
        assert live.exists() and dead.exists()  # the refused run touched nothing
        # --wait waits for the first run, then resumes from its rows: nothing left to do
        waiter = cli("run", "--config", str(cfg), "--out", str(out), "--quiet", "--no-plots",
                     "--wait", "--job-fn", "test_runner:slow_job")
        # it says whom it waits for, once, and blocks on the lock
        ready, _, _ = select.select([waiter.stderr], [], [], 120)
        assert ready, "the --wait run said nothing within 120 s"
        line = waiter.stderr.readline()
        assert line == f"disinfect: {out} is in use by process {first.pid}; waiting for it\n"
        time.sleep(0.5)
        assert waiter.poll() is None, waiter.communicate()
        assert first.poll() is None  # the first run still holds its first job
        gate.write_text("go")
        stdout, err = waiter.communicate(timeout=300)
        assert waiter.returncode == 0, err
        assert first.wait(timeout=60) == 0, first.stderr.read()
        assert "8 jobs: 0 run, 8 resumed" in stdout
    finally:
        gate.write_text("go")
        for p in (first, waiter):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    # the --wait run got the lock when the first run released it: the dead writer's temp
    # file went then; the first run's own one only once that process had gone (it may
    # still have been printing its leaderboard), which a later run sees
    assert not dead.exists()
    rc, _, err = run_cli("run", "--config", str(cfg), "--out", str(out), "--quiet",
                         "--no-plots", "--job-fn", "test_runner:slow_job")
    assert rc == 0, err
    assert not live.exists()
    assert len(rows_of(out)) == 8


def test_stale_temp_files_only(tmp_path):
    from experiments.io import remove_stale_temp_files, write_text_atomic

    mine = tmp_path / f".a.json.{os.getpid()}.q.tmp"
    mine.write_text("x")
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        other = tmp_path / f".b.json.{sleeper.pid}.q.tmp"
        other.write_text("x")
        gone = tmp_path / ".c.json.999999999.q.tmp"
        gone.write_text("x")
        removed = remove_stale_temp_files(tmp_path)
        assert removed == [gone] and mine.exists() and other.exists()
    finally:
        sleeper.kill()
        sleeper.wait()
    assert remove_stale_temp_files(tmp_path) == [other]
    write_text_atomic(tmp_path / "z.txt", "hello")
    assert (tmp_path / "z.txt").read_text() == "hello"
    assert sorted(p.name for p in tmp_path.iterdir()) == [mine.name, "z.txt"]


# ----------------------------------------------------------------------------- item 5
def test_timeout_is_a_config_key_with_a_generous_default_and_makes_an_error_row(tmp_path):
    from experiments.runner import run

    assert config_from_dict({"seeds": [0], "maps": ["paper20"],
                             "methods": ["astar"]}).timeout_s == 1800.0
    cfg = config_file(tmp_path, seeds=[0, 1], extra="timeout_s = 1.0\n")
    t0 = time.monotonic()
    summary = run(cfg, tmp_path / "out", workers=2, quiet=True,
                  job_fn="test_runner:sleepy_job")
    assert time.monotonic() - t0 < 25
    errors = [json.loads(p.read_text())["error"] for p in rows_of(tmp_path / "out").values()]
    timed_out = [e for e in errors if e]
    assert len(timed_out) == 2 and summary["failed"] == 2  # seed 1 of astar and dijkstra
    assert all(e["type"] == "JobTimeout" and "timeout of 1 s" in e["message"]
               for e in timed_out)


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray not installed")
@pytest.mark.xdist_group("ray")  # one local Ray at a time under pytest -n
def test_timeout_on_the_ray_backend_and_local_ray_binds_loopback(tmp_path, local_ray):
    import ray.cloudpickle
    import test_runner

    from experiments.runner import _ray_init_kwargs, run

    ray = local_ray  # started by experiments.runner.ray_init (conftest.py)
    assert "_node_ip_address" not in _ray_init_kwargs(2, "10.0.0.1:6379", True)
    ray.cloudpickle.register_pickle_by_value(test_runner)
    addrs = {n["NodeManagerAddress"] for n in ray.nodes()}
    assert addrs == {"127.0.0.1"}
    listening = _listening_addresses(_descendants(os.getpid()))
    assert listening, "found no listening socket of the Ray processes"
    assert all(a in ("127.0.0.1", "[::ffff:127.0.0.1]") for a in listening), listening
    cfg = config_file(tmp_path, seeds=[0, 1], extra="timeout_s = 1.0\n")
    run(cfg, tmp_path / "out", workers=2, backend="ray", quiet=True,
        job_fn=test_runner.sleepy_job)
    assert ray.is_initialized()  # the runner leaves a Ray it did not start alone
    errors = [json.loads(p.read_text())["error"] for p in rows_of(tmp_path / "out").values()]
    assert sorted(e["type"] for e in errors if e) == ["JobTimeout", "JobTimeout"]


def _descendants(pid: int) -> set[int]:
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = (task / "children").read_text().split()
            except OSError:
                continue
            for k in map(int, kids):
                if k not in out:
                    out.add(k)
                    todo.append(k)
    return out


def _listening_addresses(pids: set[int]) -> set[str]:
    """Local addresses of the TCP sockets the processes listen on (``ss -ltnp``)."""
    import shutil

    if shutil.which("ss") is None:
        pytest.skip("needs ss to list listening sockets")
    text = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True).stdout
    addrs = set()
    for line in text.splitlines():
        if any(f"pid={p}," in line for p in pids | {os.getpid()}):
            addrs.add(line.split()[3].rsplit(":", 1)[0])
    return addrs


# ----------------------------------------------------------------------------- item 9
def one_line(capsys, *parts: str) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("disinfect: error: "), err
    assert "Traceback" not in err
    for p in parts:
        assert p in lines[0], lines[0]
    return lines[0]


def test_out_path_under_a_file_and_permission_denied_are_one_line(tmp_path, capsys):
    cfg = config_file(tmp_path, seeds=[0])
    (tmp_path / "file").write_text("x")
    argv = ["run", "--config", str(cfg), "--quiet", "--no-plots", "--job-fn",
            "test_runner:fake_job"]
    assert main([*argv, "--out", str(tmp_path / "file" / "out")]) == 2
    one_line(capsys, "Not a directory", str(tmp_path / "file"))
    assert main([*argv, "--out", str(tmp_path / "file")]) == 2
    one_line(capsys, "not a directory")
    if os.path.isdir("/sys"):  # sysfs refuses new directories, even to root
        assert main([*argv, "--out", "/sys/disinfect-test-out"]) == 2
        one_line(capsys, "Operation not permitted", "/sys/disinfect-test-out")


@pytest.mark.parametrize("code, text", [
    (errno.ENOSPC, "No space left on device"),
    (errno.EROFS, "Read-only file system"),
    (errno.EACCES, "Permission denied"),
])
def test_disk_full_read_only_and_permission_errors_are_one_line(tmp_path, capsys,
                                                                 monkeypatch, code, text):
    import experiments.runner as runner

    def failing(path, obj):
        raise OSError(code, os.strerror(code), str(path))

    monkeypatch.setattr(runner, "write_json_atomic", failing)
    cfg = config_file(tmp_path, seeds=[0])
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "o"), "--quiet",
                 "--no-plots", "--job-fn", "test_runner:fake_job"]) == 2
    one_line(capsys, text, "experiment.json")


def test_ctrl_c_in_plan_acts_within_a_second(tmp_path):
    # csa with a huge iteration budget plans for minutes inside compiled kernels
    p = cli("plan", "--map", "rooms30", "--method", "csa", "-p", "max_iter=10000000",
            start_new_session=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        time.sleep(8.0)  # past start-up and warm-up, into the plan
        assert p.poll() is None, p.stderr.read()
        t0 = time.monotonic()
        os.killpg(p.pid, signal.SIGINT)
        rc = p.wait(timeout=30)
        dt = time.monotonic() - t0
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert rc == 130 and "disinfect: interrupted" in p.stderr.read()
    assert dt < 1.0, dt


# ----------------------------------------------------------------------------- item 10
def test_param_with_a_wrong_type_names_the_argument(capsys):
    assert main(["plan", "--map", "paper20", "--method", "astar", "-p", "clearance=abc"]) == 2
    one_line(capsys, "--param clearance must be a number, got 'abc'")
    assert main(["plan", "--map", "paper20", "--method", "csa", "-p", "max_iter=abc"]) == 2
    one_line(capsys, "max_iter")


# ----------------------------------------------------------------------------- item 11
@pytest.mark.parametrize("text, why", [
    ("....\n.##.\n....\n", "has no start S and no target T"),
    ("S...\n.##.\n....\n", "has no target T"),
    ("####\n####\n", "has no free cell"),
])
def test_config_map_without_start_goal_or_free_cell_fails_before_any_job(tmp_path, text,
                                                                        why, capsys):
    (tmp_path / "bad.txt").write_text(text)
    cfg = tmp_path / "c.toml"
    cfg.write_text('seeds = [0]\nmaps = ["paper20", { path = "bad.txt" }]\n'
                   'methods = ["astar"]\n')
    with pytest.raises(ConfigError, match=why):
        config_from_dict({"seeds": [0], "maps": [{"path": str(tmp_path / "bad.txt")}],
                          "methods": ["astar"]})
    out = tmp_path / "out"
    assert main(["run", "--config", str(cfg), "--out", str(out), "--quiet"]) == 2
    one_line(capsys, "maps[1] (bad)", why)
    assert not out.exists()  # nothing ran, nothing was written


def test_experiment_json_that_is_not_an_object_is_rebuilt_with_a_warning(tmp_path, capsys):
    cfg = config_file(tmp_path, seeds=[0])
    out = tmp_path / "out"
    out.mkdir()
    for junk in ("[1, 2]", "null", "7", "not json"):
        (out / "experiment.json").write_text(junk)
        assert main(["run", "--config", str(cfg), "--out", str(out), "--quiet",
                     "--no-plots", "--job-fn", "test_runner:fake_job"]) == 0
        err = capsys.readouterr().err
        assert "warning:" in err and "experiment.json is not a JSON object" in err
        exp = json.loads((out / "experiment.json").read_text())
        assert isinstance(exp, dict) and len(exp["jobs"]) == 2


def test_render_of_a_learner_is_refused_up_front(tmp_path, capsys):
    png = tmp_path / "ppo.png"
    t0 = time.monotonic()
    assert main(["render", "--map", "paper20", "--method", "ppo", "--out", str(png)]) == 2
    assert time.monotonic() - t0 < 5  # no training before the refusal
    one_line(capsys, "ppo is a learner", "--policy")
    assert not png.exists()
    # and plan no longer sends the user to render
    assert main(["plan", "--map", "paper20", "--method", "ppo"]) == 2
    assert "render" not in one_line(capsys, "not a planner")


# ----------------------------------------------------------------------------- item 12
def test_security_notes_are_documented():
    from experiments import cli as cli_mod
    from experiments import runner

    for doc in (runner.__doc__, cli_mod.__doc__):
        assert "127.0.0.1" in doc and "trusted network" in doc
        assert "pickle" in doc
    jobs = expand_jobs(config_from_dict({"seeds": [0], "maps": ["paper20"],
                                         "methods": ["astar"]}))
    assert jobs  # the docs describe the code that runs them
