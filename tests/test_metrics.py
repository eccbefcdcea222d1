"""metrics.py against analytic values."""

import numpy as np
import pytest

from disinfect_env.maps import GridMap
from disinfect_env.metrics import (
    count_turns,
    curvature,
    heading_changes,
    max_curvature,
    optimality_gap,
    path_clearance,
    path_length,
    rdp,
    trajectory_turns,
)


def test_length_eq2():
    p = np.array([[0, 0], [3, 4], [3, 10]], dtype=float)
    assert path_length(p) == 11.0
    assert path_length(p[:1]) == 0.0


def test_turns_ignore_collinear_and_repeated_points():
    p = np.array([[0, 0], [1, 0], [2, 0], [2, 0], [2, 1], [3, 2], [4, 3]], dtype=float)
    assert count_turns(p) == 2  # at (2, 0) and (2, 1)
    assert heading_changes(p).tolist() == pytest.approx([0, np.pi / 2, np.pi / 4, 0])


def test_u_turn_counts_once():
    assert count_turns(np.array([[0, 0], [1, 0], [0, 0]], dtype=float)) == 1


def test_rdp_keeps_corners_drops_noise():
    rng = np.random.default_rng(0)
    x = np.linspace(0, 5, 200)
    line = np.column_stack([x, 0.02 * rng.standard_normal(200)])
    up = np.column_stack([np.full(200, 5.0) + 0.02 * rng.standard_normal(200),
                          np.linspace(0, 5, 200)])
    traj = np.vstack([line, up])
    simp = rdp(traj, 0.1)
    assert len(simp) <= 5
    assert trajectory_turns(traj) == 1


def test_trajectory_turns_threshold_10_degrees():
    a = np.deg2rad(9.0)
    p = np.array([[0, 0], [5, 0], [5 + 5 * np.cos(a), 5 * np.sin(a)]])
    assert trajectory_turns(p) == 0
    a = np.deg2rad(11.0)
    p = np.array([[0, 0], [5, 0], [5 + 5 * np.cos(a), 5 * np.sin(a)]])
    assert trajectory_turns(p) == 1


def test_curvature_of_circle():
    t = np.linspace(0, np.pi, 2000)
    r = 2.5
    pts = np.column_stack([r * np.cos(t), r * np.sin(t)])
    k = curvature(pts)
    assert np.median(k) == pytest.approx(1 / r, rel=1e-3)
    assert max_curvature(pts) == pytest.approx(1 / r, rel=1e-2)


def test_clearance():
    g = GridMap.from_array([[0, 0, 0], [0, 1, 0], [0, 0, 0]])
    p = np.array([[0.5, 0.5], [2.5, 0.5]])
    assert path_clearance(p, g.boxes) == 0.5
    assert path_clearance(np.array([[0.5, 0.2], [0.5, 0.8]]), g.boxes) == pytest.approx(0.2)


def test_gap():
    assert optimality_gap(11.0, 10.0) == pytest.approx(0.1)
    assert np.isnan(optimality_gap(float("nan"), 10.0))
    assert np.isnan(optimality_gap(10.0, 0.0))
