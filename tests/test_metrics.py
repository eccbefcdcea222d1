"""metrics.py against analytic values."""

import numpy as np
import pytest

from disinfect_env.maps import GridMap
from disinfect_env.metrics import (
    count_turns,
    curvature,
    dose_per_s,
    dose_sufficiency,
    heading_changes,
    max_curvature,
    optimality_gap,
    path_clearance,
    path_length,
    rdp,
    trajectory_turns,
    turn_stretches,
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
    # the turn rule on a trajectory with the jitter of an executed one (heading noise that
    # changes sign from sample to sample): the one corner counts once
    jitter = 0.002
    line = np.column_stack([x, jitter * rng.standard_normal(200)])
    up = np.column_stack([np.full(200, 5.0) + jitter * rng.standard_normal(200),
                          np.linspace(0, 5, 200)])
    assert trajectory_turns(np.vstack([line, up])) == 1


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


def _polyline(angles_deg, seg=4.0):
    """A polyline from the origin turning by the given signed angles, segments ``seg``."""
    pts = [np.zeros(2)]
    h = 0.0
    for a in [0.0, *angles_deg]:
        h += np.deg2rad(a)
        pts.append(pts[-1] + seg * np.array([np.cos(h), np.sin(h)]))
    return np.array(pts)


@pytest.mark.parametrize("angles", [
    [90, -90, 45],
    [30, 30, 30, 30],  # same-way corners separated by straights: each counts
    [60, 5, -120, 15, 8],  # 5 and 8 degrees are not turns, 15 is
    [170, -170],
    [25, -25, 25, -25, 25, -25],
])
def test_spline_smoothed_path_has_one_trajectory_turn_per_polyline_corner(angles):
    from agents.execution.smoothing import SmoothingConfig, smooth_path

    wp = _polyline(angles)
    corners = int((heading_changes(wp) > np.deg2rad(10.0)).sum())
    assert corners == sum(abs(a) > 10 for a in angles)
    assert trajectory_turns(wp) == corners  # the raw polyline
    for kmax in (0.5, 1.0, 3.0):
        sm = smooth_path(wp, SmoothingConfig(kmax=kmax))
        assert len(sm.points) > 10 * len(wp)
        assert trajectory_turns(sm.points) == corners, kmax
        # the old RDP rule split a spline corner into several vertices
    stretches = turn_stretches(smooth_path(wp, SmoothingConfig(kmax=1.0)).points)
    big = [np.rad2deg(t) for t in stretches if abs(t) > np.deg2rad(10.0)]
    want = [a for a in angles if abs(a) > 10]
    assert np.allclose(big, want, atol=3.0)  # each stretch holds its corner's whole angle


def test_turn_rule_splits_at_straights_and_reversals_only():
    # a circle arc of 90 degrees sampled densely is one turn, whatever the sampling
    for n in (20, 200, 2000):
        t = np.linspace(0, np.pi / 2, n)
        arc = np.column_stack([3 * np.sin(t), 3 * (1 - np.cos(t))])
        assert trajectory_turns(arc) == 1
        (total,) = turn_stretches(arc)
        # the sampled (then resampled) arc is a polyline of chords: its heading turns by
        # 90 degrees less one chord's angle (the longer of the sample and the 0.1 step)
        chord = max(np.pi / 2 / (n - 1), 0.1 / 3)
        assert total == pytest.approx(np.pi / 2 - chord, abs=0.01)
    # an S-bend (left then right arc) is two turns; a gentle 8 degree bend none
    t = np.linspace(0, np.pi / 3, 100)
    left = np.column_stack([2 * np.sin(t), 2 * (1 - np.cos(t))])
    right = left[-1] + np.column_stack([2 * np.sin(t), -2 * (1 - np.cos(t))]) @ np.array(
        [[np.cos(np.pi / 3), np.sin(np.pi / 3)], [-np.sin(np.pi / 3), np.cos(np.pi / 3)]])
    assert trajectory_turns(np.vstack([left, right[1:]])) == 2
    assert trajectory_turns(_polyline([8.0])) == 0
    # an in-place rotation (repeated points) between two straights is one turn
    p = np.array([[0, 0], [1, 0], [2, 0], [2, 0], [2, 0], [2, 1], [2, 2]], dtype=float)
    assert trajectory_turns(p) == 1
    assert trajectory_turns(np.zeros((5, 2))) == 0


def test_dose_sufficiency_on_hand_computed_doses():
    # targets at 0, 50, 100 and 300 J/m^2 against 100: (0 + 0.5 + 1 + 1) / 4
    assert dose_sufficiency([0.0, 50.0, 100.0, 300.0], 100.0) == pytest.approx(0.625)
    assert dose_sufficiency([99.0], 100.0) == pytest.approx(0.99)  # no knife edge at 100
    assert dose_sufficiency([100.0, 1e9], 100.0) == 1.0
    assert dose_sufficiency([0.0, 0.0], 100.0) == 0.0
    # per-target thresholds
    assert dose_sufficiency([10.0, 10.0], [20.0, 5.0]) == pytest.approx(0.75)
    assert np.isnan(dose_sufficiency([], 100.0))
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="target dose"):
            dose_sufficiency([1.0], bad)
    with pytest.raises(ValueError, match="dose"):
        dose_sufficiency([-1.0], 100.0)


def test_dose_per_s_is_mean_dose_over_time():
    assert dose_per_s([10.0, 30.0], 4.0) == pytest.approx(5.0)
    assert np.isnan(dose_per_s([10.0], 0.0)) and np.isnan(dose_per_s([], 3.0))


def test_turn_rule_is_in_metres_on_every_map():
    """The same drive in world units of a 1 m and a 0.05 m map (20x the coordinates): the
    same stretches and turns; read with the wrong cell size a 0.3 m wiggle would be a turn."""
    rng = np.random.default_rng(5)
    t = np.linspace(0, np.pi / 2, 400)
    arc = np.column_stack([3 * np.sin(t), 3 * (1 - np.cos(t))])
    s_bend = np.vstack([arc, arc[-1] + (arc[1:] @ np.array([[0.0, -1.0], [1.0, 0.0]]))])
    noisy = s_bend + rng.normal(0, 0.002, s_bend.shape)
    for path in (arc, s_bend, noisy, _polyline([30.0, -45.0, 90.0])):
        assert trajectory_turns(path * 20, cell_size=0.05) == trajectory_turns(path)
    # two 45-degree kinks 0.3 m apart: within the 0.5 m gap, one stretch of 90 degrees, one turn
    kinks = np.array([[0, 0], [1, 0], [1 + 0.3 / np.sqrt(2), 0.3 / np.sqrt(2)],
                      [1 + 0.3 / np.sqrt(2), 1.3]], dtype=float)
    assert trajectory_turns(kinks) == trajectory_turns(kinks * 20, cell_size=0.05) == 1
    assert trajectory_turns(kinks * 20) == 2  # read as 20 m apart they are two corners
    with pytest.raises(ValueError, match="cell_size"):
        trajectory_turns(arc, cell_size=0.0)
