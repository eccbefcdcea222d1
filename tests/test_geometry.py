"""Segment/box distances and the geometry rule (docs/design.md "Geometry rule") against hand
cases and brute force."""

import numpy as np
import pytest

from disinfect_env.geometry import (
    line_of_sight,
    path_is_valid,
    points_distance,
    polyline_distance,
    seg_boxes_distance_nb,
    seg_free_nb,
    segment_distances,
    segments_free,
)
from disinfect_env.maps import GridMap

BOX = np.array([[1.0, 1.0, 2.0, 2.0]])


def seg(a, b, boxes=BOX):
    return float(segment_distances(np.array([a]), np.array([b]), boxes)[0])


def test_hand_cases():
    assert seg((0.5, 0.5), (1.5, 0.5)) == 0.5  # parallel below the box
    assert seg((0.5, 0.5), (1.0, 1.0)) == 0.0  # ends on the corner
    assert seg((0.5, 1.5), (1.5, 0.5)) == 0.0  # passes through the corner (1, 1)
    assert seg((0.0, 1.0), (3.0, 1.0)) == 0.0  # runs along the bottom edge
    assert seg((0.0, 1.5), (3.0, 1.5)) == 0.0  # crosses the box
    assert seg((1.2, 1.2), (1.8, 1.8)) == 0.0  # inside
    assert seg((3.0, 0.0), (4.0, 1.0)) == pytest.approx(np.sqrt(2) / 2 + np.sqrt(2) / 2)
    # corner-to-segment distance: segment x + y = 1 is 1/sqrt(2) from corner (1, 1)
    assert seg((0.0, 1.0), (1.0, 0.0)) == pytest.approx(1 / np.sqrt(2))
    assert seg((0.5, 0.5), (0.5, 0.5)) == pytest.approx(np.hypot(0.5, 0.5))  # degenerate


def test_corner_touch_from_centres_is_exactly_zero():
    # diagonal between centres of two free cells sharing a corner with an obstacle cell
    for r in range(5):
        for c in range(5):
            box = np.array([[c + 1.0, r + 1.0, c + 2.0, r + 2.0]])
            assert seg((c + 0.5, r + 1.5), (c + 1.5, r + 0.5), box) == 0.0
            assert not segments_free(np.array([[c + 0.5, r + 1.5]]),
                                     np.array([[c + 1.5, r + 0.5]]), box)[0]


def brute(a, b, box, n=4001):
    t = np.linspace(0, 1, n)[:, None]
    pts = np.asarray(a) + t * (np.asarray(b) - np.asarray(a))
    return points_distance(pts, box[None]).min()


def test_random_against_dense_sampling():
    rng = np.random.default_rng(0)
    for _ in range(300):
        x0, y0 = rng.uniform(0, 5, 2)
        w, h = rng.uniform(0.2, 2, 2)
        box = np.array([x0, y0, x0 + w, y0 + h])
        a, b = rng.uniform(-1, 7, (2, 2))
        exact = seg(a, b, box[None])
        approx = brute(a, b, box)
        # dense sampling over-estimates by at most half the sample spacing
        step = np.hypot(*(b - a)) / 4000
        assert exact <= approx + 1e-12
        assert approx - exact <= step + 1e-9


def test_min_over_many_boxes_and_chunking():
    rng = np.random.default_rng(1)
    boxes = np.column_stack([rng.uniform(0, 10, (50, 2)), np.zeros((50, 2))])
    boxes[:, 2:] = boxes[:, :2] + rng.uniform(0.1, 1, (50, 2))
    p0 = rng.uniform(0, 10, (500, 2))
    p1 = rng.uniform(0, 10, (500, 2))
    d = segment_distances(p0, p1, boxes)
    each = np.array([[seg(a, b, bx[None]) for bx in boxes] for a, b in zip(p0[:20], p1[:20])])
    assert np.array_equal(d[:20], each.min(axis=1))


def test_points_distance():
    d = points_distance(np.array([[0.0, 0.0], [1.5, 1.5], [3.0, 1.5], [1.0, 1.0]]), BOX)
    assert d.tolist() == pytest.approx([np.sqrt(2), 0.0, 1.0, 0.0])


def test_clearance_rule_strict():
    a, b = np.array([[0.5, 0.5]]), np.array([[1.5, 0.5]])
    assert segments_free(a, b, BOX, 0.49)[0]
    assert not segments_free(a, b, BOX, 0.5)[0]  # distance must be greater than clearance


def test_path_validity_and_line_of_sight():
    g = GridMap.from_array([[0, 0, 0], [0, 1, 0], [0, 0, 0]])
    ok = np.array([[0.5, 0.5], [2.5, 0.5], [2.5, 2.5]])
    assert path_is_valid(ok, g.boxes, (0.5, 0.5), (2.5, 2.5))
    assert not path_is_valid(ok, g.boxes, (0.5, 0.5), (2.5, 1.5))  # wrong end
    bad = np.array([[0.5, 0.5], [2.5, 2.5]])
    assert not path_is_valid(bad, g.boxes, (0.5, 0.5), (2.5, 2.5))
    assert not line_of_sight(g.boxes, (0.5, 0.5), (2.5, 2.5))
    assert line_of_sight(g.boxes, (0.5, 0.5), (0.5, 2.5))
    assert not line_of_sight(g.boxes, (0.5, 0.5), (0.5, 2.5), clearance=0.5)
    # leaving the map hits the border walls
    assert not line_of_sight(g.boxes, (0.5, 0.5), (-0.5, 0.5))
    assert polyline_distance(ok, g.boxes) == 0.5


def test_compiled_kernels_are_bit_identical_to_numpy():
    rng = np.random.default_rng(7)
    boxes = np.column_stack([rng.uniform(0, 10, (30, 2)), np.zeros((30, 2))])
    boxes[:, 2:] = boxes[:, :2] + rng.uniform(0.1, 2, (30, 2))
    # random segments plus half-integer ones that touch corners exactly
    p0 = np.vstack([rng.uniform(-1, 11, (300, 2)), rng.integers(0, 20, (100, 2)) / 2])
    p1 = np.vstack([rng.uniform(-1, 11, (300, 2)), rng.integers(0, 20, (100, 2)) / 2])
    ref = segment_distances(p0, p1, boxes)
    got = np.array([seg_boxes_distance_nb(a[0], a[1], b[0], b[1], boxes) for a, b in zip(p0, p1)])
    assert np.array_equal(got, ref)
    for c in (0.0, 0.3):
        free = [seg_free_nb(a[0], a[1], b[0], b[1], boxes, c) for a, b in zip(p0, p1)]
        assert np.array_equal(free, ref > c)
