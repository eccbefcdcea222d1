"""The pymunk world: contacts stop the robot, free motion follows the unicycle, dt rules."""

import copy
import math
import pickle

import numpy as np
import pytest

from disinfect_env.maps import GridMap
from disinfect_env.world import RobotConfig, World, WorldConfig, config_from

FREE = RobotConfig(a_max=math.inf, alpha_max=math.inf)


def open_grid(h=10, w=10, cell_size=1.0):
    return GridMap.from_array(np.zeros((h, w), dtype=np.int8), cell_size=cell_size)


def wall_grid():
    occ = np.zeros((5, 12), dtype=np.int8)
    occ[:, 8] = 1  # a wall whose face is at x = 8
    return GridMap.from_array(occ)


def test_straight_drive_covers_v_t():
    w = World(open_grid(), (1.0, 2.0), 0.0, robot=FREE)
    steps = 40  # 4 s at control_dt 0.1
    for _ in range(steps):
        w.step(0.5, 0.0)
    x, y = w.position
    assert x - 1.0 == pytest.approx(0.5 * 4.0, abs=1e-9)
    assert y == pytest.approx(2.0, abs=1e-12)
    assert w.time_s == pytest.approx(4.0)
    assert w.speed == pytest.approx(0.5)
    assert w.collisions == 0 and not w.touching


def test_straight_drive_with_cell_size_and_heading():
    # 0.25 m cells: 0.4 m/s for 2 s = 0.8 m = 3.2 cells, along 30 degrees
    w = World(open_grid(20, 20, 0.25), (2.0, 2.0), math.radians(30), robot=FREE)
    for _ in range(20):
        w.step(0.4, 0.0)
    x, y = w.position
    assert math.hypot(x - 2.0, y - 2.0) == pytest.approx(3.2, abs=1e-9)
    assert math.atan2(y - 2.0, x - 2.0) == pytest.approx(math.radians(30), abs=1e-9)


def test_acceleration_limit_ramp():
    # a_max 1 m/s^2, control_dt 0.1: commanded speeds 0.1, 0.2, ..., 0.5, 0.5, ...
    w = World(open_grid(), (1.0, 5.0), 0.0)
    for _ in range(10):
        w.step(0.5, 0.0)
    expected = 0.1 * (0.1 + 0.2 + 0.3 + 0.4 + 0.5 * 6)
    assert w.position[0] - 1.0 == pytest.approx(expected, abs=1e-9)


def test_speed_limits_clip():
    w = World(open_grid(), (5.0, 5.0), 0.0, robot=FREE)
    w.step(10.0, 10.0)
    assert w.v_cmd == 0.5 and w.omega_cmd == 1.5
    w.step(-10.0, -10.0)
    assert w.v_cmd == -0.5 and w.omega_cmd == -1.5
    w2 = World(open_grid(), (5.0, 5.0), 0.0, robot=RobotConfig(reverse=False, a_max=math.inf))
    w2.step(-1.0, 0.0)
    assert w2.v_cmd == 0.0


def test_turning_in_place_integrates_heading():
    w = World(open_grid(), (5.0, 5.0), 0.0, robot=FREE)
    for _ in range(10):
        w.step(0.0, 1.0)
    assert w.heading == pytest.approx(1.0, abs=1e-12)
    assert w.position == pytest.approx((5.0, 5.0), abs=1e-12)


def test_drive_into_wall_stops_at_wall_and_counts_collision():
    w = World(wall_grid(), (2.0, 2.5), 0.0, robot=FREE)
    xs = []
    for _ in range(300):  # 30 s: long enough to reach x = 7.7 and push against it
        w.step(0.5, 0.0)
        xs.append(w.position[0])
    radius = 0.3
    # pymunk contact stops it with the rim at the wall face x = 8 (within the slop)
    assert xs[-1] == pytest.approx(8.0 - radius, abs=2e-3)
    assert max(xs) <= 8.0 - radius + 0.5 * 0.025 + 1e-9  # at most one physics step of overlap
    assert w.collisions == 1  # one contact episode, kept while pushing
    assert w.touching
    assert abs(w.speed) < 1e-6  # the solver cancelled the velocity into the wall
    # back off: contact ends, then drive in again: a second collision
    for _ in range(10):
        w.step(-0.5, 0.0)
    assert not w.touching
    for _ in range(20):
        w.step(0.5, 0.0)
    assert w.collisions == 2


def test_slides_along_wall_without_friction():
    w = World(wall_grid(), (7.0, 1.0), math.radians(45), robot=FREE)
    for _ in range(30):
        w.step(0.5, 0.0)
    x, y = w.position
    assert x == pytest.approx(7.7, abs=2e-3)
    assert y > 1.0 + 1.0  # kept moving up along the face
    assert w.collisions == 1


def test_control_dt_must_be_multiple_of_physics_dt():
    with pytest.raises(ValueError, match="whole multiple"):
        WorldConfig(physics_dt=0.025, control_dt=0.11)
    with pytest.raises(ValueError, match="whole multiple"):
        WorldConfig(physics_dt=0.03, control_dt=0.1)
    with pytest.raises(ValueError, match="whole multiple"):
        WorldConfig(physics_dt=0.1, control_dt=0.05)  # less than one physics step
    # float ratios that are whole up to rounding are accepted
    assert WorldConfig(physics_dt=0.1 / 3, control_dt=0.1).substeps == 3
    assert WorldConfig(physics_dt=0.01, control_dt=0.07).substeps == 7
    assert WorldConfig(physics_dt=0.025, control_dt=0.1).substeps == 4
    w = World(open_grid(), (5.0, 5.0), world={"physics_dt": 0.01, "control_dt": 0.05})
    assert w.substeps == 5


@pytest.mark.parametrize(
    "kw",
    [
        {"physics_dt": 0.0},
        {"physics_dt": -0.01},
        {"control_dt": math.nan},
        {"iterations": 0},
        {"iterations": 2.5},
        {"collision_slop": -1.0},
    ],
)
def test_world_config_validation(kw):
    with pytest.raises(ValueError):
        WorldConfig(**kw)


@pytest.mark.parametrize(
    "kw",
    [{"radius_m": 0.0}, {"v_max": -1.0}, {"omega_max": math.inf}, {"a_max": math.nan},
     {"safety_margin_m": -0.1}, {"reverse": 1}, {"mass_kg": "3"}],
)
def test_robot_config_validation(kw):
    with pytest.raises(ValueError):
        RobotConfig(**kw)


def test_config_from_dict_and_unknown_key():
    assert config_from(RobotConfig, {"v_max": 1.0}).v_max == 1.0
    assert config_from(RobotConfig, None) == RobotConfig()
    with pytest.raises(ValueError, match="'vmax'"):
        config_from(RobotConfig, {"vmax": 1.0})
    with pytest.raises(ValueError):
        World(open_grid(), (5.0, 5.0), robot={"radius": 0.2})


def test_positions_buffer_receives_substeps():
    w = World(open_grid(), (1.0, 1.0), 0.0, robot=FREE)
    buf = np.zeros((4, 2))
    w.step(0.4, 0.0, buf)
    np.testing.assert_allclose(buf[:, 0], 1.0 + 0.4 * 0.025 * np.arange(1, 5), atol=1e-12)


@pytest.mark.parametrize("clone", ["pickle", "deepcopy"])
def test_clone_mid_contact_continues_identically(clone):
    w = World(wall_grid(), (6.0, 1.2), 0.3)
    rng = np.random.default_rng(0)
    cmds = rng.uniform([-0.2, -1.5], [0.5, 1.5], size=(60, 2))
    cmds[:20, 0] = 0.5  # keep pushing into the wall for a while after cloning
    for _ in range(50):  # pressed against the wall (and sliding up it) when cloned
        w.step(0.5, 0.0)
    assert w.touching
    w2 = pickle.loads(pickle.dumps(w)) if clone == "pickle" else copy.deepcopy(w)
    assert w2.position == w.position and w2.collisions == w.collisions and w2.touching
    for v, om in cmds:
        w.step(v, om)
        w2.step(v, om)
        assert w2.position == w.position
        assert w2.heading == w.heading
        assert tuple(w2.body.velocity) == tuple(w.body.velocity)
    assert w2.collisions == w.collisions
    # the copies are independent
    w2.step(0.5, 0.0)
    assert w2.steps == w.steps + 1


def test_rebuild_gives_identical_runs():
    runs = []
    for _ in range(2):
        w = World(wall_grid(), (6.0, 1.2), 0.3)
        for k in range(80):
            w.step(0.5, 0.8 * math.sin(0.1 * k))
        runs.append((w.position, w.heading, w.collisions))
    assert runs[0] == runs[1]


def test_restart_drives_exactly_as_a_new_world():
    """World.restart (what a reset on the same map does) against a new World: whole drives
    with contacts, several of them starting right after one that ended in contact."""
    from disinfect_env.maps import random_blocks

    grid = random_blocks(40, 40, density=0.3, rng=np.random.default_rng(2))
    centres = grid.free_centers()
    rng = np.random.default_rng(0)
    reused = None
    ended_touching = collisions = 0
    pa, pb = np.empty((4, 2)), np.empty((4, 2))
    for _ in range(30):
        s = tuple(centres[rng.integers(len(centres))])
        h = float(rng.uniform(-3.0, 3.0))
        fresh = World(grid, s, h)
        if reused is None:
            reused = World(grid, s, h)
        else:
            ended_touching += reused.touching
            reused.restart(s, h)
        assert reused.steps == 0 and reused.collisions == 0 and not reused.touching
        assert reused.position == fresh.position and reused.heading == fresh.heading
        for v, om in rng.uniform([-1.0, -2.0], [1.0, 2.0], size=(120, 2)):
            fresh.step(v, om, pa)
            reused.step(v, om, pb)
            assert np.array_equal(pa, pb)
            assert reused.heading == fresh.heading
            assert tuple(reused.body.velocity) == tuple(fresh.body.velocity)
            assert reused.touching == fresh.touching
        assert reused.collisions == fresh.collisions
        collisions += fresh.collisions
    assert collisions > 20 and ended_touching >= 3
    # a restarted world pickles as the drive since its restart
    w2 = pickle.loads(pickle.dumps(reused))
    assert w2.position == reused.position and w2.start == reused.start
    with pytest.raises(ValueError, match="finite"):
        reused.restart((math.nan, 1.0))


def test_rejects_non_finite_commands():
    w = World(open_grid(), (5.0, 5.0))
    with pytest.raises(ValueError):
        w.step(math.nan, 0.0)
    with pytest.raises(ValueError):
        World(open_grid(), (math.inf, 5.0))


def test_step_size_limit_rejects_tunnelling_configurations():
    from disinfect_env.world import MAX_STEP_FRACTION, check_step_size

    with pytest.raises(ValueError, match="tunnelling limit"):
        World(wall_grid(), (2.5, 2.5), 0.0, robot=RobotConfig(v_max=1000.0))
    for dt in (2.0, 3.0, 4.0):
        with pytest.raises(ValueError, match=r"physics_dt <= 0\.3 s"):
            check_step_size(WorldConfig(physics_dt=dt, control_dt=dt), RobotConfig())
    # the limit itself is allowed
    r = RobotConfig().radius_m
    check_step_size(WorldConfig(physics_dt=0.025, control_dt=0.1),
                    RobotConfig(v_max=MAX_STEP_FRACTION * r / 0.025))


@pytest.mark.parametrize("heading_deg", [0, 15, 30, 45, 60, 75])
def test_no_tunnelling_through_a_thin_wall_at_the_limit(heading_deg):
    """At the largest allowed step (half the radius per physics step) the robot, driven at a
    one-cell wall from any angle, never gets past it and sinks into it by less than half its
    radius (pymunk ground truth)."""
    from disinfect_env.world import MAX_STEP_FRACTION

    occ = np.zeros((12, 12), dtype=np.int8)
    occ[:, 6] = 1  # a one-cell wall x in [6, 7]
    grid = GridMap.from_array(occ)
    r = RobotConfig().radius_m
    v = MAX_STEP_FRACTION * r / 0.025
    robot = RobotConfig(v_max=v, a_max=math.inf, alpha_max=math.inf)
    h = math.radians(heading_deg)
    w = World(grid, (4.5, 2.0), h, robot=robot)
    for _ in range(60):
        w.step(v, 0.0)
        assert w.position[0] <= 6.0 - 0.5 * r
    assert w.collisions >= 1
