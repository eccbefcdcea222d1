"""The generated floor plan (disinfect_env.maps.floor_plan) and the geometry rule at doors."""

from __future__ import annotations

import numpy as np
import pytest

from agents import NoPathError, make_planner
from disinfect_env.maps import GridMap, floor_plan


@pytest.fixture(scope="module")
def plan01() -> GridMap:
    return floor_plan(24.0, 24.0, cell_size=0.1, rng=np.random.default_rng(5))


def test_floor_plan_is_deterministic_and_sized_in_metres(plan01):
    again = floor_plan(24.0, 24.0, cell_size=0.1, rng=np.random.default_rng(5))
    other = floor_plan(24.0, 24.0, cell_size=0.1, rng=np.random.default_rng(6))
    assert np.array_equal(plan01.occupancy, again.occupancy)
    assert (plan01.start, plan01.goal) == (again.start, again.goal)
    assert not np.array_equal(plan01.occupancy, other.occupancy)
    assert plan01.shape == (240, 240) and plan01.cell_size == 0.1
    fine = floor_plan(24.0, 12.0, cell_size=0.05)
    assert fine.shape == (240, 480)


def _door_runs(occ: np.ndarray, cell_size: float) -> list[int]:
    """Widths (cells) of the openings in the long east-west walls of the office block
    (between the 1.8 m end corridors inside the 0.2 m outer wall): rows of it that are at
    least 60 % wall (an office row, desks and all, is less), runs of free cells not
    touching the block's ends."""
    h, w = occ.shape
    x_lo = round(0.2 / cell_size) + round(1.8 / cell_size)
    x_hi = w - x_lo
    runs = []
    for r in range(1, h - 1):
        row = occ[r, x_lo:x_hi]
        if row.mean() < 0.6:
            continue
        free = np.flatnonzero(np.diff(np.concatenate([[1], row, [1]])) != 0)
        for a, b in zip(free[::2], free[1::2], strict=True):
            if a > 0 and b < len(row):
                runs.append(int(b - a))
    return runs


def test_floor_plan_doors_are_0_8_to_1_0_m_wide(plan01):
    runs = _door_runs(plan01.occupancy, plan01.cell_size)
    assert len(runs) >= 20  # an office door on every office
    widths = np.array(runs) * plan01.cell_size
    assert widths.min() >= 0.8 - 1e-9 and widths.max() <= 1.0 + 1e-9


def test_floor_plan_query_is_feasible_at_the_env_clearance(plan01):
    clearance = 0.4 / plan01.cell_size  # the paper robot's 0.3 m radius + 0.1 m margin
    res = make_planner("optimal", clearance=clearance).plan(plan01)
    straight = float(np.hypot(*np.subtract(plan01.goal, plan01.start)))
    assert res.length >= straight
    assert res.length * plan01.cell_size > 10.0  # offices far apart, not next door
    astar = make_planner("astar", clearance=clearance).plan(plan01)
    assert astar.length >= res.length


@pytest.mark.parametrize("name", ["optimal", "astar", "theta*", "grid-optimal"])
def test_a_door_exactly_as_wide_as_the_robot_is_closed_and_one_cell_more_opens_it(name):
    # two rooms split by a wall at row 10 with a 4-cell door; clearance 2 = half the door:
    # every point of the door is exactly 2 from a jamb, so the strict rule closes it
    occ = np.zeros((21, 21), dtype=np.int8)
    occ[10, :] = 1
    occ[10, 8:12] = 0
    grid = GridMap(occ, (10.5, 4.5), (10.5, 16.5), 1.0, "door")
    with pytest.raises(NoPathError):
        make_planner(name, clearance=2.0).plan(grid)
    wider = occ.copy()
    wider[10, 8:13] = 0  # 5 cells: 0.5 of play on each side
    res = make_planner(name, clearance=2.0).plan(GridMap(wider, (10.5, 4.5), (10.5, 16.5)))
    assert res.length >= 12.0 - 1e-9
