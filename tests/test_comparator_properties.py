"""Properties of the comparator planners over 200 random maps, against exact ground truth.

Ground truth: ``grid.is_reachable`` (exact connectivity for clearance < 0.5), the geometry
rule (``path_is_valid``), the exact optimum through free cell centres (``grid-optimal``) and
the exact continuous optimum (``optimal``'s ``exact_length``).
The maps are small (8-15 cells a side, densities 0.1-0.45) with start and goal drawn at
random, so about a quarter of the queries have no solution; every fourth map is planned with
clearance 0.2. Budgets are small so the file stays fast.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from agents import NoPathError, PlanResult, make_planner, planner_names
from disinfect_env.geometry import path_is_valid
from disinfect_env.maps import random_blocks

# one worker computes the module fixtures below (every test here reads them) under pytest -n
pytestmark = pytest.mark.xdist_group("comparator-properties")

N_MAPS = 200
BUDGETS = {
    "pso": {"n_particles": 20, "iterations": 50},
    "nli-pso": {"n_particles": 20, "iterations": 50},
    "sa-pso": {"n_particles": 20, "iterations": 50},
    "pso-dls": {"n_particles": 10, "iterations": 40},
    "prm": {"n_samples": 100},
    "rrt*": {"max_iter": 300},
    "q-learning": {"episodes": 200},
}
PSO_FAMILY = ("pso", "nli-pso", "sa-pso")
# must find every reachable query (pso-dls: a restart grows its waypoints, and its random
# nests of csa's size see each other on maps this small)
COMPLETE = ("prm", "rrt*", "q-learning", "pso-dls")
GRID_BASED = (*PSO_FAMILY, "pso-dls", "q-learning")
# Measured with these budgets on these 200 maps (154 reachable queries): pso fails on 14,
# nli-pso and sa-pso on 13 (8-9 %): narrow passages where several waypoints must each land on
# one exact cell. PSO is not complete; these are honest search failures, not bugs.
PSO_MAX_FAILURE_RATE = 0.12


def make_case(i: int):
    rng = np.random.default_rng(1000 + i)
    h, w = (int(v) for v in rng.integers(8, 16, size=2))
    density = float(rng.uniform(0.1, 0.45))
    start = (int(rng.integers(w)) + 0.5, int(rng.integers(h)) + 0.5)
    goal = (int(rng.integers(w)) + 0.5, int(rng.integers(h)) + 0.5)
    grid = random_blocks(h, w, density, rng=rng, start=start, goal=goal)
    clearance = 0.2 if i % 4 == 3 else 0.0
    return grid, clearance


def run(method: str, grid, clearance: float, seed: int) -> PlanResult | NoPathError:
    try:
        return make_planner(method, seed=seed, clearance=clearance, **BUDGETS[method]).plan(grid)
    except NoPathError as e:
        return e


@pytest.fixture(scope="module")
def cases():
    out = []
    for i in range(N_MAPS):
        grid, clearance = make_case(i)
        reachable = grid.is_reachable()
        opt = None  # (grid-optimal length, exact continuous length)
        if reachable:
            exact = make_planner("optimal", clearance=clearance).plan(grid).info["exact_length"]
            opt = (make_planner("grid-optimal", clearance=clearance).plan(grid).length, exact)
        out.append((i, grid, clearance, reachable, opt))
    n_reach = sum(c[3] for c in out)
    assert 0.5 * N_MAPS < n_reach < 0.95 * N_MAPS  # both kinds of query are well represented
    return out


@pytest.fixture(scope="module")
def outcomes(cases):
    return {
        m: [run(m, grid, clearance, i) for i, grid, clearance, _, _ in cases] for m in BUDGETS
    }


@pytest.mark.parametrize("method", list(BUDGETS))
def test_valid_path_or_nopath(method, cases, outcomes):
    for (i, grid, clearance, reachable, _), res in zip(cases, outcomes[method]):
        if isinstance(res, NoPathError):
            continue
        assert reachable, f"map {i}: a path on an unreachable query"
        assert path_is_valid(res.waypoints, grid.boxes, grid.start, grid.goal, clearance), i
        assert res.length == pytest.approx(np.hypot(*np.diff(res.waypoints, axis=0).T).sum())


@pytest.mark.parametrize("method", COMPLETE)
def test_nopath_exactly_when_unreachable(method, cases, outcomes):
    for (i, _, _, reachable, _), res in zip(cases, outcomes[method]):
        assert isinstance(res, NoPathError) == (not reachable), f"map {i}: {res}"


@pytest.mark.parametrize("method", PSO_FAMILY)
def test_pso_failures_are_rare_and_honest(method, cases, outcomes):
    fails = 0
    n_reach = 0
    for (i, _, _, reachable, _), res in zip(cases, outcomes[method]):
        if not reachable:
            assert isinstance(res, NoPathError) and "not reachable" in str(res), i
            continue
        n_reach += 1
        if isinstance(res, NoPathError):
            fails += 1
            assert "colliding" in str(res)  # a search failure, said as such
    rate = fails / n_reach
    assert rate <= PSO_MAX_FAILURE_RATE, f"{method}: {fails}/{n_reach} reachable queries failed"


@pytest.mark.parametrize("method", GRID_BASED)
def test_grid_planners_never_beat_grid_optimal(method, cases, outcomes):
    gaps = []
    for (i, _, _, _, opts), res in zip(cases, outcomes[method]):
        if isinstance(res, NoPathError):
            continue
        opt = opts[0]
        assert res.length >= opt - 1e-9, f"map {i}: {res.length} < optimum {opt}"
        assert np.all(np.mod(res.waypoints[1:-1], 1.0) == 0.5)  # interior points at centres
        gaps.append(res.length / opt - 1)
    assert min(gaps) == pytest.approx(0.0, abs=1e-9)  # the optimum is reached on some maps


@pytest.mark.parametrize("method", ["prm", "rrt*"])
def test_continuous_planners_stay_near_optimal(method, cases, outcomes):
    gaps = [res.length / opt[1] - 1 for (_, _, _, _, opt), res in zip(cases, outcomes[method])
            if not isinstance(res, NoPathError)]
    assert min(gaps) >= -1e-12 and np.median(gaps) < 0.15


@pytest.mark.parametrize("method", list(BUDGETS))
def test_no_planner_beats_the_exact_optimum(method, cases, outcomes):
    for (i, _, _, _, opt), res in zip(cases, outcomes[method]):
        if not isinstance(res, NoPathError):
            assert res.length >= opt[1] * (1 - 1e-12), f"map {i}: {res.length} < {opt[1]}"
    # and the centre optimum is never below it
    assert all(c[4][0] >= c[4][1] * (1 - 1e-12) for c in cases if c[4] is not None)


def _digest(res: PlanResult | NoPathError) -> str:
    if isinstance(res, NoPathError):
        return "nopath"
    return hashlib.sha256(np.ascontiguousarray(res.waypoints).tobytes()).hexdigest()


@pytest.mark.parametrize("method", list(BUDGETS))
def test_same_seed_same_result(method, cases, outcomes):
    for i, grid, clearance, _, _ in cases[::10]:
        again = run(method, grid, clearance, i)
        assert _digest(again) == _digest(outcomes[method][i])


def test_same_seed_same_result_across_processes(cases, outcomes):
    picks = [1, 2, 5, 7]
    code = textwrap.dedent(
        f"""
        import hashlib, numpy as np
        from tests.test_comparator_properties import make_case, run, _digest, BUDGETS
        for i in {picks!r}:
            grid, clearance = make_case(i)
            for m in BUDGETS:
                print(i, m, _digest(run(m, grid, clearance, i)))
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).parents[1])
    lines = out.stdout.split("\n")
    want = [f"{i} {m} {_digest(outcomes[m][i])}" for i in picks for m in BUDGETS]
    assert [ln for ln in lines if ln] == want


@pytest.mark.parametrize("method", list(BUDGETS))
def test_unknown_name_or_parameter_lists_the_valid_ones(method):
    with pytest.raises(TypeError) as err:
        make_planner(method, bogus_param=1)
    msg = str(err.value)
    assert "bogus_param" in msg and "clearance" in msg
    assert next(iter(BUDGETS[method])) in msg
    with pytest.raises(ValueError) as err:
        make_planner("no-such-planner")
    for name in planner_names():
        assert name in str(err.value)
