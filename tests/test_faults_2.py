"""Regression tests of the second reliability round (issue 27): no file clobbered through
a symbolic link, policies that load no code, limits enforced from outside the job, rows
that belong to their key and map, sizes checked up front, no silent options, loaders.

Each test fails on the code before that round and passes after it.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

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
