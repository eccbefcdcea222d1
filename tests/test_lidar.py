"""The batched lidar against pymunk's own segment queries and against hand-computed walls."""

import math
import pickle

import numpy as np
import pytest

from disinfect_env.lidar import Lidar, LidarConfig, cast_rays, pymunk_ranges, ray_offsets
from disinfect_env.maps import GridMap, builtin_maps
from disinfect_env.world import World


def world_for(grid):
    start = tuple(grid.free_centers()[0])
    return World(grid, start)


@pytest.mark.parametrize("name", ["paper20", "rooms30"])
def test_matches_pymunk_on_random_poses(name):
    grid = builtin_maps()[name]
    w = world_for(grid)
    lid = Lidar(LidarConfig(n_rays=32, max_range_m=8.0), grid.boxes)
    rng = np.random.default_rng(1)
    centres = grid.free_centers()
    worst = 0.0
    hits = 0
    for _ in range(300):
        p = centres[rng.integers(len(centres))] + rng.uniform(-0.5, 0.5, 2)
        h = rng.uniform(-math.pi, math.pi)
        fast = lid.ranges(p, h)
        ref = pymunk_ranges(w.space, p, h, lid.offsets, lid.max_range, w.obstacle_query_filter)
        worst = max(worst, float(np.abs(fast - ref).max()))
        hits += int((ref < lid.max_range).sum())
    assert worst <= 1e-5
    assert hits > 1000  # most rays hit something: the comparison is not vacuous


def test_matches_pymunk_on_rays_grazing_corners():
    grid = builtin_maps()["paper20"]
    w = world_for(grid)
    rects = grid.obstacle_rects
    corners = np.concatenate([rects[:, [0, 1]], rects[:, [2, 1]], rects[:, [0, 3]],
                              rects[:, [2, 3]]])
    rng = np.random.default_rng(2)
    centres = grid.free_centers()
    worst = 0.0
    n = 0
    for _ in range(400):
        p = centres[rng.integers(len(centres))] + rng.uniform(-0.4, 0.4, 2)
        c = corners[rng.integers(len(corners))]
        d = c - p
        dist = float(np.hypot(*d))
        if dist < 1e-3 or dist > 15:
            continue
        # aim at the corner, then nudge the ray by +-1e-7 rad (clip or just miss the corner)
        for nudge in (-1e-7, 0.0, 1e-7):
            h = math.atan2(d[1], d[0]) + nudge
            fast = cast_rays(p, h, np.zeros(1), grid.boxes, 20.0)
            ref = pymunk_ranges(w.space, p, h, np.zeros(1), 20.0, w.obstacle_query_filter)
            diff = abs(fast[0] - ref[0])
            if nudge == 0.0 and diff > 1e-5:
                # exactly through a corner (measure zero): the hit may be the corner itself
                # or the next face; both implementations must see the corner's distance or
                # farther, never nearer
                assert fast[0] >= dist - 1e-9 and ref[0] >= dist - 1e-9
                continue
            worst = max(worst, diff)
            n += 1
    assert n > 700
    assert worst <= 1e-5


def test_wall_at_known_distance():
    occ = np.zeros((10, 10), dtype=np.int8)
    occ[:, 7] = 1  # wall face at x = 7
    grid = GridMap.from_array(occ)
    lid = Lidar(LidarConfig(n_rays=4, fov_deg=360.0, max_range_m=10.0), grid.boxes)
    # rays at heading + (-pi, -pi/2, 0, pi/2): back, right, ahead, left
    r = lid.ranges((2.5, 4.0), 0.0)
    np.testing.assert_allclose(r, [2.5, 4.0, 4.5, 6.0], atol=1e-12)
    # at 60 degrees off the wall normal the range is 4.5 / cos(60) = 9
    r60 = cast_rays((2.5, 1.0), math.radians(60), np.zeros(1), grid.boxes, 10.0)
    assert r60[0] == pytest.approx(9.0, abs=1e-12)
    # normalised float32 encoding, ray N/2 = straight ahead
    s = lid.scan((2.5, 4.0), 0.0)
    assert s.dtype == np.float32
    np.testing.assert_allclose(s, np.array([2.5, 4.0, 4.5, 6.0]) / 10.0, atol=1e-7)


def test_cell_size_scales_range():
    occ = np.zeros((10, 10), dtype=np.int8)
    occ[:, 7] = 1
    grid = GridMap.from_array(occ, cell_size=0.5)
    lid = Lidar(LidarConfig(n_rays=1, fov_deg=10.0, max_range_m=2.0), grid.boxes, 0.5)
    assert lid.max_range == 4.0  # world units
    assert lid.scan((5.0, 4.0), 0.0)[0] == pytest.approx(2.0 / 4.0)  # 2 cells of 4
    assert lid.scan((1.0, 4.0), 0.0)[0] == 1.0  # 6 cells away: out of range


def test_out_of_range_reads_one_and_inside_box_reads_zero():
    grid = GridMap.from_array(np.zeros((50, 50), dtype=np.int8))
    lid = Lidar(LidarConfig(max_range_m=5.0), grid.boxes)
    assert (lid.scan((25.0, 25.0), 0.3) == 1.0).all()
    occ = np.zeros((5, 5), dtype=np.int8)
    occ[2, 2] = 1
    g2 = GridMap.from_array(occ)
    assert (cast_rays((2.5, 2.5), 0.0, ray_offsets(8, 360.0), g2.boxes, 5.0) == 0.0).all()


def test_ray_offsets_layout():
    off = ray_offsets(32, 360.0)
    assert off[0] == pytest.approx(-math.pi) and off[16] == pytest.approx(0.0)
    np.testing.assert_allclose(np.diff(off), 2 * math.pi / 32)
    off = ray_offsets(5, 90.0)
    np.testing.assert_allclose(off, np.radians([-45, -22.5, 0, 22.5, 45]))
    assert ray_offsets(1, 30.0).tolist() == [0.0]


def test_noise_is_seeded_and_clipped():
    grid = builtin_maps()["paper20"]
    lid = Lidar(LidarConfig(noise_std_m=0.05), grid.boxes)
    clean = lid.ranges((10.5, 10.5), 0.2) / lid.max_range
    a = lid.scan((10.5, 10.5), 0.2, np.random.default_rng(5))
    b = lid.scan((10.5, 10.5), 0.2, np.random.default_rng(5))
    c = lid.scan((10.5, 10.5), 0.2, np.random.default_rng(6))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert ((a >= 0) & (a <= 1)).all()
    err = (a - clean) * lid.max_range
    hit = clean < 1.0
    assert 0.01 < float(np.std(err[hit])) < 0.1
    with pytest.raises(ValueError, match="Generator"):
        lid.scan((10.5, 10.5), 0.2)


@pytest.mark.parametrize(
    "kw",
    [{"n_rays": 0}, {"n_rays": 3.0}, {"fov_deg": 0.0}, {"fov_deg": 361.0},
     {"max_range_m": -1.0}, {"noise_std_m": -0.1}, {"max_range_m": math.inf}],
)
def test_config_validation(kw):
    with pytest.raises(ValueError):
        LidarConfig(**kw)


# ------------------------------------------------------------------ spatial culling (large maps)
def _big_map():
    from disinfect_env.maps import random_blocks, rooms

    return [random_blocks(128, 128, density=0.25, rng=np.random.default_rng(0)),
            rooms(96, 96, rng=np.random.default_rng(1), room=16, door=3)]


@pytest.mark.parametrize("max_range", [3.0, 20.0, 500.0])
def test_culled_lidar_equals_the_full_scan_bit_for_bit(max_range):
    for grid in _big_map():
        lid = Lidar(LidarConfig(n_rays=48, max_range_m=max_range), grid.boxes)
        assert lid.index is not None and isinstance(lid.scan_boxes, tuple)
        rng = np.random.default_rng(3)
        centres = grid.free_centers()
        hits = 0
        for k in range(400):
            p = centres[rng.integers(len(centres))] + rng.uniform(-0.5, 0.5, 2)
            if k % 4 == 0:
                p = np.floor(p) + rng.choice([0.0, 0.5])  # rays along grid lines and corners
            h = float(rng.choice([0.0, math.pi / 2, math.pi / 4, rng.uniform(-4, 4)]))
            full = cast_rays(p, h, lid.offsets, lid.boxes, lid.max_range)
            assert np.array_equal(lid.ranges(p, h), full)
            out = lid.scan(p, h)
            assert np.array_equal(out, (full / lid.max_range).astype(np.float32))
            hits += int((full < lid.max_range).sum())
        assert hits > 1000


def test_culled_lidar_matches_pymunk_on_a_large_map():
    grid = _big_map()[0]
    w = world_for(grid)
    lid = Lidar(LidarConfig(n_rays=32, max_range_m=10.0), grid.boxes)
    assert lid.index is not None
    rng = np.random.default_rng(4)
    centres = grid.free_centers()
    worst = 0.0
    for _ in range(150):
        p = centres[rng.integers(len(centres))] + rng.uniform(-0.5, 0.5, 2)
        h = rng.uniform(-math.pi, math.pi)
        ref = pymunk_ranges(w.space, p, h, lid.offsets, lid.max_range, w.obstacle_query_filter)
        worst = max(worst, float(np.abs(lid.ranges(p, h) - ref).max()))
    assert worst <= 1e-5


def test_small_maps_keep_the_plain_scan():
    lid = Lidar(LidarConfig(), builtin_maps()["paper20"].boxes)
    assert lid.index is None and lid.scan_boxes is lid.boxes


def test_near_lists_hold_every_box_within_range_of_the_scan():
    """Lidar.boxes_near: on indexed maps a scan tests the boxes within range of its bucket
    (a plain list of at most NEAR_MAX_BOXES), or the index where that list would be longer
    or the point is off the index; the readings are the full scan's (test above)."""
    from disinfect_env.lidar import NEAR_MAX_BOXES

    grid = _big_map()[1]
    lid = Lidar(LidarConfig(max_range_m=6.0), grid.boxes)
    rng = np.random.default_rng(7)
    centres = grid.free_centers()
    plain = 0
    for _ in range(200):
        p = centres[rng.integers(len(centres))] + rng.uniform(-0.5, 0.5, 2)
        near = lid.boxes_near(float(p[0]), float(p[1]))
        if isinstance(near, tuple):
            continue
        plain += 1
        assert len(near) <= NEAR_MAX_BOXES
        b = lid.boxes
        gap = np.hypot(np.maximum(np.maximum(b[:, 0] - p[0], p[0] - b[:, 2]), 0.0),
                       np.maximum(np.maximum(b[:, 1] - p[1], p[1] - b[:, 3]), 0.0))
        within = {tuple(r) for r in b[gap < lid.max_range]}
        listed = {tuple(r) for r in near}
        assert within <= listed <= {tuple(r) for r in b}
    assert plain > 150
    for off in ((-1e6, 3.0), (math.nan, 3.0), (3.0, math.inf)):
        assert isinstance(lid.boxes_near(*off), tuple)
    # a long range holds too many boxes near every bucket: the index is walked instead
    far = Lidar(LidarConfig(max_range_m=500.0), grid.boxes)
    assert isinstance(far.boxes_near(*centres[0]), tuple)
    # the lists are a cache: not pickled
    lid2 = pickle.loads(pickle.dumps(lid))
    assert all(x is None for x in lid2._near)
    p = centres[3]
    assert np.array_equal(lid2.ranges(p, 0.3), lid.ranges(p, 0.3))
    # a Lidar pickled before the near lists existed loads and scans the same
    state = {k: v for k, v in lid.__dict__.items() if k not in ("_near", "_grid")}
    old = object.__new__(Lidar)
    old.__setstate__(pickle.loads(pickle.dumps(state)))
    assert np.array_equal(old.ranges(p, 0.3), lid.ranges(p, 0.3))
    assert pickle.loads(pickle.dumps(old))._near is not None
