"""No planner beats the exact optimum on any task of the suite's dev split (issue 23).

Every planner that can come close to the optimum (the any-angle and continuous ones, and
csa-memetic with its continuous refinement) plans every dev task at the default robot's
clearance; its path must be valid (BasePlanner checks) and no shorter than ``optimal``'s
``info["exact_length"]`` (to 1e-9 relative), which itself is within 0.1 % of its polyline.
"""

from __future__ import annotations

import pytest

from agents import NoPathError, make_planner
from disinfect_env.world import RobotConfig
from experiments.suite import suite_tasks, task_map

CLOSE = ("grid-optimal", "theta*", "prm", "rrt*", "csa-memetic", "csa-seeded")
DEV = [t.name for t in suite_tasks("v1", "dev")]


@pytest.mark.parametrize("name", DEV)
def test_no_planner_below_the_exact_optimum(name):
    grid = task_map(name)
    clearance = RobotConfig().clearance_m / grid.cell_size
    ref = make_planner("optimal", clearance=clearance).plan(grid)
    exact = ref.info["exact_length"]
    assert exact <= ref.length <= exact * 1.001
    for method in CLOSE:
        try:
            plan = make_planner(method, seed=0, clearance=clearance).plan(grid)
        except NoPathError:
            assert method.startswith("csa"), f"{method} found no path on {name}"
            continue
        assert plan.length >= exact * (1 - 1e-9), (method, name, plan.length, exact)
