"""Plots: files written when the data is there, None when it is not, the map drawn with row 0
at the bottom, the speed colouring red-slow / green-fast, dose edges in DoseModel order."""

from __future__ import annotations

import json

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.image import imread

from agents.base import PlanResult
from disinfect_env.maps import GridMap, builtin_maps
from disinfect_env.metrics import count_turns, path_length
from experiments import plots
from experiments.leaderboard import aggregate
from experiments.plots import (
    learning_curve_groups,
    plot_all,
    plot_convergence,
    plot_dose,
    plot_learning_curve,
    plot_metrics,
    plot_paths,
    plot_plan,
    plot_speed,
    speed_figure,
)

PAPER20 = builtin_maps()["paper20"]


def png_ok(path) -> tuple[int, int]:
    assert path is not None and path.exists()
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = imread(path)
    h, w = img.shape[:2]
    assert 200 < w < 2500 and 150 < h < 2500  # small figures
    return h, w


def mkrow(method, seed=0, **extra):
    from experiments.schema import NAV_COLUMNS

    r = {c: None for c in NAV_COLUMNS}
    r.update({"method": method, "base_method": method, "map": "paper20", "seed": seed,
              "success": True, "path_length": 28.0 + seed, "turns": 5,
              "executor": "adaptive" if method == "csa" else "raw",
              "map_spec": "paper20", "map_hash": PAPER20.content_hash(), "env": {},
              "key": f"{method}-{seed}"})
    r.update(extra)
    return r


def runner_row(r):
    """``r`` with the identity fields of a runner row and the key they give (rows whose
    fields do not recompute their key are left out, experiments.provenance)."""
    from experiments.config import job_key

    r = {"mission": "nav", "params": {}, "tracker": {}, "env": {}, **r}
    r["key"] = job_key(r["base_method"], r["method"], r["map_hash"], r["seed"], r["params"],
                       r["executor"], r["env"], r["tracker"], r["mission"])
    return r


WP = [[0.5, 0.5], [1.5, 1.5], [5.5, 1.5], [9.5, 5.5], [19.5, 19.5]]


def test_paths_plot_and_missing_data(tmp_path):
    rows = [mkrow("csa", waypoints=WP), mkrow("pso", waypoints=[[0.5, 0.5], [19.5, 19.5]]),
            mkrow("ppo")]
    png_ok(plot_paths(rows, PAPER20, tmp_path / "p.png"))
    assert plot_paths([mkrow("csa")], PAPER20, tmp_path / "none.png") is None
    assert not (tmp_path / "none.png").exists()


def test_map_row_zero_is_drawn_at_the_bottom():
    occ = np.zeros((6, 4), dtype=np.int8)
    occ[0, :] = 1  # only row 0 (y in [0, 1]) is blocked
    grid = GridMap.from_array(occ)
    fig, ax = plots._map_figure(grid)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    img = np.asarray(canvas.buffer_rgba())[..., :3].astype(int)
    height = img.shape[0]

    def pixel(x, y):
        px, py = ax.transData.transform((x, y))
        return img[int(round(height - py)), int(round(px))]

    assert pixel(2.0, 0.5).sum() < 3 * 100  # dark obstacle at the bottom
    assert pixel(2.0, 5.5).sum() > 3 * 240  # white free space at the top
    assert ax.get_ylim() == (0.0, 6.0)  # y grows upwards


def test_speed_colours_are_red_when_slow_and_green_when_fast():
    pts = np.column_stack([np.linspace(0.5, 19.5, 50), np.full(50, 0.5)])
    v = np.linspace(0.1, 1.0, 50)
    fig, ax, lc = speed_figure(PAPER20, pts, v)
    FigureCanvasAgg(fig).draw()  # colours are mapped from the speeds at draw time
    colors = lc.get_colors()
    assert len(colors) == len(pts) - 1
    slow, fast = colors[0], colors[-1]
    assert slow[0] > 0.4 and slow[0] > 2 * slow[1]  # red
    assert fast[1] > 0.4 and fast[1] > 1.5 * fast[0]  # green
    assert len(lc.get_segments()) == len(pts) - 1


def test_speed_plot_needs_matching_trajectory_and_speeds(tmp_path):
    traj = [[0.5 + 0.1 * i, 0.5 + 0.05 * i] for i in range(30)]
    good = mkrow("csa", trajectory=traj, speeds=[0.2 + 0.02 * i for i in range(30)],
                 waypoints=WP)
    png_ok(plot_speed([good, mkrow("astar", trajectory=traj, speeds=[1.0] * 30)], PAPER20,
                      tmp_path / "s.png"))
    mismatched = mkrow("csa", trajectory=traj, speeds=[1.0] * 29)
    assert plot_speed([mismatched], PAPER20, tmp_path / "x.png") is None
    # only the reference method is drawn
    assert plot_speed([mkrow("astar", trajectory=traj, speeds=[1.0] * 30)], PAPER20,
                      tmp_path / "y.png") is None
    # a labelled adaptive-speed variant of csa stands in for it (ablation configs)
    variant = {**good, "method": "csa-adaptive", "base_method": "csa"}
    png_ok(plot_speed([variant], PAPER20, tmp_path / "v.png"))


def test_dose_plot_uses_dose_model_targets(tmp_path):
    import disinfect_env.disinfection as dis

    targets, target_dose = plots._dose_targets(PAPER20)
    model = dis.DoseModel(PAPER20)
    n = len(model.targets)
    assert targets.shape == (n, 2, 2)
    # every edge segment is a unit edge centred on its target midpoint
    np.testing.assert_allclose(targets.mean(axis=1), model.targets)
    np.testing.assert_allclose(np.linalg.norm(targets[:, 1] - targets[:, 0], axis=1), 1.0)
    assert target_dose == model.uv.target_dose
    dose = np.linspace(0, 300, n).tolist()
    png_ok(plot_dose([mkrow("csa", dose=dose, trajectory=WP)], PAPER20, tmp_path / "d.png"))
    with pytest.warns(UserWarning, match="doses for"):
        assert plot_dose([mkrow("csa", dose=dose[:-1])], PAPER20, tmp_path / "e.png") is None
    assert plot_dose([mkrow("csa")], PAPER20, tmp_path / "f.png") is None


def test_metrics_convergence_and_learning_curve(tmp_path):
    rows = [mkrow("csa", 0, convergence=[40, 35, 30, 28]),
            mkrow("csa", 1, convergence=[41, 33, 29]),
            mkrow("pso", 0, convergence=[45, 40, 38, 36, 33]),
            mkrow("ppo", 0, learning_curve={"timesteps": [0, 1000, 2000],
                                            "success_rate": [0.0, 0.5, 1.0],
                                            "mean_return": [-10.0, 0.0, 5.0]})]
    board = aggregate(rows)
    png_ok(plot_metrics(board, "paper20", tmp_path / "m.png"))
    assert plot_metrics(board, "nowhere", tmp_path / "n.png") is None
    png_ok(plot_convergence(rows, tmp_path / "c.png"))
    assert plot_convergence([mkrow("astar")], tmp_path / "c2.png") is None
    png_ok(plot_learning_curve(rows, tmp_path / "l.png"))
    assert plot_learning_curve(rows[:3], tmp_path / "l2.png") is None
    # one generalist scored on two maps and two seeds is one curve; another policy is another
    lc = rows[3]["learning_curve"]
    other = {**lc, "success_rate": [0.0, 0.2, 0.4]}
    scored = [{**mkrow("ppo", s, learning_curve=lc), "map": m}
              for m in ("paper20", "rooms30") for s in (0, 1)]
    groups = learning_curve_groups([*scored, mkrow("ppo", 0, learning_curve=other), rows[0]])
    assert [(g[0]["success_rate"], g[1]) for g in groups] == [
        ([0.0, 0.5, 1.0], ["paper20", "rooms30"]), ([0.0, 0.2, 0.4], [rows[0]["map"]])]


def test_plot_plan_draws_a_plan_result(tmp_path):
    wp = np.array(WP)
    res = PlanResult(wp, path_length(wp), count_turns(wp), 0.01, "csa")
    png_ok(plot_plan(PAPER20, res, tmp_path / "plan.png"))
    straight = np.array([[0.5, 0.5], [0.5, 1.5]])
    res2 = PlanResult(straight, 1.0, 0, 0.0, "x")
    png_ok(plot_plan(PAPER20, res2, tmp_path / "plan2.png"))


def test_plot_all_writes_figures_dir(tmp_path):
    (tmp_path / "rows").mkdir()
    rows = [mkrow("csa", 0, waypoints=WP, convergence=[30, 29, 28], key="k1",
                  dose_sufficiency=0.5, coverage=0.1, travel_time_s=100.0),
            mkrow("csa", 0, waypoints=WP, key="k4", executor="raw", dose_sufficiency=0.2,
                  coverage=0.0, travel_time_s=50.0),
            mkrow("astar", 0, waypoints=WP, key="k2"),
            {**mkrow("csa", 0, waypoints=WP, key="k3"), "map": "unknown-map",
             "map_spec": {"path": "/no/such/file.txt"}, "map_hash": "unknown"}]
    rows = [runner_row(r) for r in rows]
    for r in rows:
        (tmp_path / "rows" / f"{r['key']}.json").write_text(json.dumps(r))
    (tmp_path / "rows" / "bad.json").write_text("{}")  # invalid rows are left out
    written = plot_all(tmp_path)
    names = sorted(p.name for p in written)
    assert names == ["paper20_convergence.png", "paper20_factorial.png", "paper20_metrics.png",
                     "paper20_paths.png", "profiles.png", "unknown-map_metrics.png"]
    assert all(p.parent == tmp_path / "figures" for p in written)
