"""The sweep runner: one atomic row per job, crashes kept as rows, resume without loss or
duplication (also after kill -9), worker isolation, thread limits, local vs Ray backends.

The job functions below are fakes (top-level, so spawned workers can import them as
``test_runner.<name>``: pytest puts tests/ on sys.path and spawn passes sys.path on).
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from experiments.config import ConfigError, config_from_dict, expand_jobs
from experiments.leaderboard import RESULT_COLUMNS
from experiments.runner import (
    TIMING_FIELDS,
    execute_job,
    make_row,
    row_path,
    run,
    write_json_atomic,
)

TESTS_DIR = Path(__file__).resolve().parent
ROOT = TESTS_DIR.parent


# ----------------------------------------------------------------------------- fake jobs
def _log(job) -> None:
    log = os.environ.get("FAKE_JOB_LOG")
    if log:
        fd = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, f"{job.key}\n".encode())
        finally:
            os.close(fd)


def fake_job(job) -> dict:
    """Deterministic metrics from the job's identity."""
    _log(job)
    pid_log = os.environ.get("FAKE_JOB_PIDS")
    if pid_log:
        with open(pid_log, "a") as f:
            f.write(f"{job.plan_key} {os.getpid()}\n")
    length = 10.0 + job.seed + 0.5 * len(job.label)
    return {
        "success": True,
        "plan_time_s": 0.001 * (job.seed + 1),
        "path_length": length,
        "turns": job.seed % 3,
        "optimal_length": 10.0,
        "optimality_gap": length / 10.0 - 1.0,
        "grid_gap": length / 10.5 - 1.0,
        "traj_length": length + 0.25,
        "traj_turns": 1,
        "travel_time_s": 2.0 * length,
        "coverage": 0.5,
        "mean_dose": 120.0,
        "min_clearance": 0.3,
        "collisions": 0,
        "max_curvature": None,
        "waypoints": [[0.5, 0.5], [0.5 + job.seed, 19.5], [19.5, 19.5]],
    }


def crashing_job(job) -> dict:
    if job.seed == 1:
        return 1 // 0
    return fake_job(job)


def slow_job(job) -> dict:
    started = os.environ.get("FAKE_JOB_STARTED")
    if started:
        with open(started, "a") as f:
            f.write(f"{job.key}\n")
    gate = os.environ.get("FAKE_JOB_GATE")
    if gate:  # hold the job until the test creates this file (at most 5 minutes)
        deadline = time.monotonic() + 300
        while not os.path.exists(gate) and time.monotonic() < deadline:
            time.sleep(0.02)
    time.sleep(float(os.environ.get("FAKE_JOB_SLEEP", "0.3")))
    return fake_job(job)


def dying_job(job) -> dict:
    if job.seed == 1:
        os._exit(17)  # the worker process dies, as on a segfault
    return fake_job(job)


def threads_job(job) -> dict:
    import torch

    row = fake_job(job)
    row["omp"] = os.environ.get("OMP_NUM_THREADS")
    row["torch_threads"] = torch.get_num_threads()
    # the environment the process was started with (before numpy loaded OpenBLAS)
    env0 = Path("/proc/self/environ")
    if env0.exists():
        pairs = [kv.partition("=") for kv in env0.read_bytes().decode().split("\0") if kv]
        start_env = {k: v for k, _, v in pairs}
        row["start_openblas"] = start_env.get("OPENBLAS_NUM_THREADS")
        row["start_omp"] = start_env.get("OMP_NUM_THREADS")
    return row


# ----------------------------------------------------------------------------- helpers
def small_config(n_seeds: int = 3, methods=("astar", "dijkstra"), executors=("raw",)):
    return config_from_dict(
        {"name": "t", "seeds": list(range(n_seeds)), "maps": ["paper20"],
         "methods": list(methods), "executors": list(executors)}
    )


def logged(path: Path) -> list[str]:
    return path.read_text().split() if path.exists() else []


def row_files(out: Path) -> dict[str, Path]:
    return {p.stem: p for p in (out / "rows").glob("*.json")}


def strip_timing(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in TIMING_FIELDS}


# ----------------------------------------------------------------------------- basics
def test_run_writes_one_row_per_job_and_results_csv(tmp_path):
    cfg = small_config()
    jobs = expand_jobs(cfg)
    summary = run(cfg, tmp_path, workers=2, quiet=True, job_fn=fake_job)
    assert summary["jobs"] == summary["ran"] == 6 and summary["skipped"] == 0
    files = row_files(tmp_path)
    assert set(files) == {j.key for j in jobs}
    for job in jobs:
        row = json.loads(files[job.key].read_text())
        want = fake_job(job)
        assert row["method"] == job.label and row["map"] == "paper20" and row["seed"] == job.seed
        assert row["path_length"] == want["path_length"]
        assert row["waypoints"] == want["waypoints"]
        assert row["error"] is None and row["success"] is True
    with open(tmp_path / "results.csv", newline="") as f:
        lines = list(csv.reader(f))
    assert tuple(lines[0]) == RESULT_COLUMNS
    assert ",".join(lines[0]) == (
        "method,executor,map,seed,success,plan_time_s,path_length,turns,optimal_length,"
        "optimality_gap,grid_gap,traj_length,traj_turns,travel_time_s,coverage,mean_dose,"
        "evaluations,dose_sufficiency,dose_per_s,min_clearance,collisions,max_curvature,key"
    )
    assert [r[-1] for r in lines[1:]] == [j.key for j in jobs]  # config order
    assert not list((tmp_path / "rows").glob(".*"))  # no temp files left


def test_crashing_job_is_an_error_row_and_the_run_goes_on(tmp_path):
    cfg = small_config()
    summary = run(cfg, tmp_path, workers=2, quiet=True, job_fn=crashing_job)
    assert summary["ran"] == 6 and summary["failed"] == 2
    rows = [json.loads(p.read_text()) for p in row_files(tmp_path).values()]
    bad = [r for r in rows if r["seed"] == 1]
    good = [r for r in rows if r["seed"] != 1]
    assert len(bad) == 2 and len(good) == 4
    for r in bad:
        assert r["success"] is False
        assert r["error"]["type"] == "ZeroDivisionError"
        assert r["error"]["message"] == "integer division or modulo by zero"
        assert "crashing_job" in r["error"]["traceback"]
        assert r["path_length"] is None
    assert all(r["success"] is True and r["error"] is None for r in good)
    md = (tmp_path / "leaderboard.md").read_text()
    assert "ZeroDivisionError: integer division or modulo by zero" in md


def test_dead_worker_becomes_an_error_row_and_others_finish(tmp_path):
    cfg = small_config(n_seeds=4)
    summary = run(cfg, tmp_path, workers=2, quiet=True, job_fn=dying_job)
    rows = {r["key"]: r for r in (json.loads(p.read_text()) for p in row_files(tmp_path).values())}
    assert len(rows) == 8 and summary["failed"] == 2
    for job in expand_jobs(cfg):
        r = rows[job.key]
        if job.seed == 1:
            assert r["error"]["type"] == "WorkerDied" and r["success"] is False
        else:
            assert r["error"] is None and r["path_length"] == fake_job(job)["path_length"]


def test_resume_skips_finished_rows_and_recomputes_missing(tmp_path, monkeypatch):
    cfg = small_config()
    log1, log2, log3 = (tmp_path / f"log{i}" for i in (1, 2, 3))
    out = tmp_path / "out"
    monkeypatch.setenv("FAKE_JOB_LOG", str(log1))
    run(cfg, out, workers=2, quiet=True, job_fn=fake_job)
    before = {k: (p.stat().st_mtime_ns, p.read_bytes()) for k, p in row_files(out).items()}
    assert len(before) == 6 and sorted(logged(log1)) == sorted(before)

    monkeypatch.setenv("FAKE_JOB_LOG", str(log2))
    s = run(cfg, out, workers=2, quiet=True, job_fn=fake_job)
    assert s["skipped"] == 6 and s["ran"] == 0 and logged(log2) == []
    after = {k: (p.stat().st_mtime_ns, p.read_bytes()) for k, p in row_files(out).items()}
    assert after == before

    victim = sorted(before)[2]
    row_path(out, victim).unlink()
    monkeypatch.setenv("FAKE_JOB_LOG", str(log3))
    s = run(cfg, out, workers=2, quiet=True, job_fn=fake_job)
    assert s["ran"] == 1 and logged(log3) == [victim]


def test_retry_failed_recomputes_only_crashed_rows(tmp_path, monkeypatch):
    cfg = small_config()
    run(cfg, tmp_path, workers=2, quiet=True, job_fn=crashing_job)
    log = tmp_path / "log"
    monkeypatch.setenv("FAKE_JOB_LOG", str(log))
    s = run(cfg, tmp_path, workers=2, quiet=True, job_fn=fake_job, retry_failed=True)
    crashed = {j.key for j in expand_jobs(cfg) if j.seed == 1}
    assert s["ran"] == 2 and set(logged(log)) == crashed
    assert all(json.loads(p.read_text())["error"] is None for p in row_files(tmp_path).values())


def test_config_errors_stop_before_any_job_runs(tmp_path, monkeypatch):
    log = tmp_path / "log"
    monkeypatch.setenv("FAKE_JOB_LOG", str(log))
    cfg = tmp_path / "bad.toml"
    out = tmp_path / "out"
    for body, fault in [
        ('methods = ["astar", "teleport"]\nmaps = ["paper20"]', "teleport"),
        ('methods = ["astar"]\nmaps = ["paper20", "narnia"]', "narnia"),
        ('methods = ["astar"]\nmaps = ["paper20"]\nlegacy = true', "legacy"),
    ]:
        cfg.write_text(f"seeds = [0, 1]\n{body}\n")
        with pytest.raises(ConfigError, match=fault):
            run(cfg, out, workers=2, quiet=True, job_fn=fake_job)
    assert not out.exists() and not log.exists()


def test_workers_get_one_thread(tmp_path):
    cfg = small_config(n_seeds=1, methods=("astar",))
    parent_omp = os.environ.get("OMP_NUM_THREADS")
    run(cfg, tmp_path, workers=1, quiet=True, job_fn=threads_job)
    (row,) = [json.loads(p.read_text()) for p in row_files(tmp_path).values()]
    assert row["error"] is None, row["error"]
    assert row["omp"] == "1" and row["torch_threads"] == 1
    if "start_omp" in row:
        assert row["start_omp"] == "1" and row["start_openblas"] == "1"
    assert os.environ.get("OMP_NUM_THREADS") == parent_omp  # the driver's env is restored


def test_execute_job_and_make_row_in_process():
    (job,) = expand_jobs(small_config(n_seeds=1, methods=("astar",)))
    row = execute_job(crashing_job, job)
    assert row["success"] is True and row["wall_time_s"] >= 0
    bad = make_row(job, {"success": True, "path_length": 3.0, "key": "forged", "seed": 99})
    assert bad["key"] == job.key and bad["seed"] == 0  # identity cannot be overwritten
    assert any("missing metric" in w for w in bad["warnings"])
    assert any("replaced" in w for w in bad["warnings"])
    notdict = make_row(job, [1, 2, 3])
    assert notdict["success"] is False and notdict["error"]["type"] == "TypeError"


def test_write_json_atomic_keeps_old_content_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "row.json"
    write_json_atomic(target, {"v": 1})

    def boom(src, dst):
        raise OSError("disk on fire")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk on fire"):
        write_json_atomic(target, {"v": 2})
    assert json.loads(target.read_text()) == {"v": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["row.json"]  # temp file removed


# ----------------------------------------------------------------------------- kill -9
def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.skipif(
    not Path(f"/proc/{os.getpid()}/task/{os.getpid()}/children").exists(),
    reason="needs Linux /proc/<pid>/task/<tid>/children",
)
def test_kill_9_mid_run_then_rerun_loses_and_duplicates_nothing(tmp_path, monkeypatch):
    cfg_path = tmp_path / "cfg.toml"
    cfg_path.write_text(
        'name = "k"\nseeds = [0, 1, 2, 3, 4, 5, 6, 7]\nmaps = ["paper20"]\n'
        'methods = ["astar", "dijkstra"]\n'
    )
    keys = {j.key for j in expand_jobs(config_from_dict(
        {"name": "k", "seeds": list(range(8)), "maps": ["paper20"],
         "methods": ["astar", "dijkstra"]}))}
    out = tmp_path / "out"
    log1, log2 = tmp_path / "log1", tmp_path / "log2"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS_DIR), str(ROOT)]),
           "FAKE_JOB_LOG": str(log1), "FAKE_JOB_SLEEP": "0.4"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "experiments.cli", "run", "--config", str(cfg_path), "--out",
         str(out), "--workers", "2", "--quiet", "--no-plots", "--job-fn",
         "test_runner:slow_job"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True,
    )
    workers: set[int] = set()
    deadline = time.monotonic() + 120
    try:
        while len(row_files(out)) < 3:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "the run did not write 3 rows in time"
            workers.update(_children(proc.pid))
            time.sleep(0.05)
        workers.update(_children(proc.pid))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
    # the orphaned workers notice their driver is gone and exit by themselves
    deadline = time.monotonic() + 30
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    lingering = [w for w in workers if _alive(w)]
    for w in lingering:
        os.kill(w, signal.SIGKILL)
    assert not lingering, f"worker processes {lingering} outlived their driver"

    snap = {k: (p.stat().st_mtime_ns, p.read_bytes()) for k, p in row_files(out).items()}
    assert 3 <= len(snap) < len(keys), "the kill did not land mid-run"
    for k, (_, data) in snap.items():
        assert json.loads(data)["key"] == k  # every row on disk is whole

    monkeypatch.setenv("FAKE_JOB_LOG", str(log2))
    monkeypatch.setenv("FAKE_JOB_SLEEP", "0.0")
    summary = run(cfg_path, out, workers=2, quiet=True, job_fn=slow_job)
    files = row_files(out)
    assert set(files) == keys  # none lost
    assert summary["skipped"] == len(snap) and summary["ran"] == len(keys) - len(snap)
    rerun = logged(log2)
    assert sorted(rerun) == sorted(keys - set(snap))  # finished rows not recomputed, once each
    for k, (mtime, data) in snap.items():
        assert files[k].stat().st_mtime_ns == mtime and files[k].read_bytes() == data
    with open(out / "results.csv", newline="") as f:
        csv_keys = [r["key"] for r in csv.DictReader(f)]
    assert sorted(csv_keys) == sorted(keys)  # each exactly once
    assert not list((out / "rows").glob(".*"))


def test_ctrl_c_stops_running_jobs_instead_of_waiting_for_them(tmp_path):
    cfg_path = tmp_path / "cfg.toml"
    cfg_path.write_text('seeds = [0, 1, 2, 3]\nmaps = ["paper20"]\nmethods = ["astar"]\n')
    started = tmp_path / "started"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS_DIR), str(ROOT)]),
           "FAKE_JOB_STARTED": str(started), "FAKE_JOB_SLEEP": "600"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "experiments.cli", "run", "--config", str(cfg_path), "--out",
         str(tmp_path / "out"), "--workers", "2", "--quiet", "--no-plots", "--job-fn",
         "test_runner:slow_job"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
        # a shell without job control starts background commands with SIGINT ignored, and
        # an ignored signal stays ignored across exec: give the CLI the default handling a
        # terminal user has, whatever started the test run
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 120
        while len(logged(started)) < 2:
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, "the jobs did not start"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole foreground group
        rc = proc.wait(timeout=60)  # the jobs would sleep for 600 s
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert rc == 130 and "disinfect: interrupted" in proc.stderr.read()
    assert row_files(tmp_path / "out") == {}  # interrupted jobs leave no row


# ----------------------------------------------------------------------------- ray
@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray not installed")
@pytest.mark.xdist_group("ray")  # one local Ray at a time under pytest -n
def test_local_and_ray_backends_give_identical_rows(tmp_path, local_ray):
    import ray.cloudpickle

    # Ray workers do not share pytest's sys.path: ship this module's functions by value
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    cfg = small_config(n_seeds=2)
    run(cfg, tmp_path / "local", workers=2, quiet=True, job_fn=crashing_job)
    run(cfg, tmp_path / "ray", workers=2, backend="ray", quiet=True, job_fn=crashing_job)

    def rows(d: Path) -> dict:
        out = {}
        for k, p in row_files(d).items():
            r = strip_timing(json.loads(p.read_text()))
            if r.get("error"):  # the traceback names the frames, not the backend
                r["error"] = {k2: v for k2, v in r["error"].items() if k2 != "traceback"}
            out[k] = r
        return out

    local, remote = rows(tmp_path / "local"), rows(tmp_path / "ray")
    assert len(local) == 4 and local == remote
    # the fake's plan_time_s is deterministic, so even the CSVs agree byte for byte
    assert (tmp_path / "local" / "results.csv").read_text() == (
        (tmp_path / "ray" / "results.csv").read_text()
    )


def sleepy_job(job) -> dict:
    if job.seed == 1:
        time.sleep(30)
    return fake_job(job)


def test_job_over_its_timeout_becomes_an_error_row_naming_it(tmp_path):
    cfg = config_from_dict({"name": "t", "seeds": [0, 1], "maps": ["paper20"],
                            "methods": ["astar"], "executors": ["raw"], "timeout_s": 1.5})
    t0 = time.monotonic()
    summary = run(cfg, tmp_path, workers=2, quiet=True, job_fn=sleepy_job)
    assert time.monotonic() - t0 < 25  # not the 30 s the job wanted
    rows = {json.loads(p.read_text())["seed"]: json.loads(p.read_text())
            for p in row_files(tmp_path).values()}
    assert rows[0]["success"] is True and rows[0]["error"] is None
    err = rows[1]["error"]
    assert err["type"] == "JobTimeout" and "timeout of 1.5 s" in err["message"]
    assert summary["failed"] == 1


def test_jobs_sharing_a_plan_run_in_one_worker(tmp_path, monkeypatch):
    pids = tmp_path / "pids"
    monkeypatch.setenv("FAKE_JOB_PIDS", str(pids))
    cfg = small_config(n_seeds=3, executors=("raw", "spline", "adaptive"))
    summary = run(cfg, tmp_path / "out", workers=2, quiet=True, job_fn=fake_job)
    assert summary["ran"] == 18
    by_plan: dict[str, set[str]] = {}
    for line in pids.read_text().split("\n"):
        if line:
            plan, pid = line.split()
            by_plan.setdefault(plan, set()).add(pid)
    assert len(by_plan) == 6 and all(len(p) == 1 for p in by_plan.values())


def fake_room_job(job) -> dict:
    """A whole-room row (ROOM_COLUMNS minus the identity) from the job's identity."""
    assert job.kind == "room" and job.executor == ""
    return {"success": job.seed == 0, "plan_time_s": 0.5, "time_to_full_coverage_s":
            100.0 + job.seed if job.seed == 0 else float("nan"), "total_time_s": 120.0,
            "room_coverage": 0.9, "dose_sufficiency": 0.95, "predicted_coverage": 0.92,
            "path_length": 50.0, "turns": 12, "collisions": 0, "n_dwell": 3,
            "dwell_time_s": 20.0, "lower_bound_s": 80.0, "time_over_bound": 1.25}


def test_room_mission_jobs_and_results_use_the_room_columns(tmp_path, monkeypatch):
    import agents
    from experiments.schema import ROOM_COLUMNS

    monkeypatch.setattr(agents, "room_planner_names", lambda: ["sweep", "conroy"],
                        raising=False)
    with pytest.raises(ConfigError, match="executors do not apply"):
        config_from_dict({"mission": "room", "seeds": [0], "maps": ["rooms30"],
                          "methods": ["sweep"], "executors": ["raw"]})
    with pytest.raises(ConfigError, match="unknown method 'astar'; valid: sweep, conroy"):
        config_from_dict({"mission": "room", "seeds": [0], "maps": ["rooms30"],
                          "methods": ["astar"]})
    cfg = config_from_dict({"name": "room", "mission": "room", "seeds": [0, 1],
                            "maps": ["rooms30"], "methods": ["sweep", "conroy"]})
    jobs = expand_jobs(cfg)
    assert len(jobs) == 4 and {(j.kind, j.executor) for j in jobs} == {("room", "")}
    summary = run(cfg, tmp_path, workers=1, quiet=True, job_fn=fake_room_job)
    assert summary["ran"] == 4 and summary["failed"] == 0
    with open(tmp_path / "results.csv", newline="") as f:
        lines = list(csv.reader(f))
    assert tuple(lines[0]) == ROOM_COLUMNS and len(lines) == 5
    board = (tmp_path / "leaderboard.md").read_text()
    assert "| sweep | 2 | 50% |" in board
    # resume validates room rows against the room schema
    assert run(cfg, tmp_path, workers=1, quiet=True, job_fn=fake_room_job)["skipped"] == 4


def artifacts_job(job) -> dict:
    row = fake_job(job)
    row["artifacts_dir"] = job.artifacts_dir
    return row


def test_runner_gives_jobs_the_artifacts_directory_outside_the_key(tmp_path):
    cfg = small_config(n_seeds=1)
    keys = {j.key for j in expand_jobs(cfg)}
    run(cfg, tmp_path / "out", workers=1, quiet=True, job_fn=artifacts_job)
    rows = [json.loads(p.read_text()) for p in row_files(tmp_path / "out").values()]
    assert {r["key"] for r in rows} == keys  # same keys as jobs without the directory
    assert {r["artifacts_dir"] for r in rows} == {str((tmp_path / "out" / "artifacts")
                                                      .resolve())}
