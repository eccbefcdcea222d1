"""Dose-optimal speed LPs: closed forms, physics check, errors."""

import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix

from agents.execution.dose_speed import (
    acceleration_pass,
    dose_optimal_profile,
    irradiance_matrix,
    make_dose_optimal_tracker,
    max_sufficiency_lp,
    min_time_lp,
    segment_boundaries,
)
from disinfect_env.disinfection import DoseModel, SprayConfig, UVConfig
from disinfect_env.envs import DisinfectRoomEnv
from disinfect_env.maps import GridMap


def _wall_map(length: int = 200, height: int = 6) -> GridMap:
    occ = np.zeros((height, length), dtype=int)
    occ[0, :] = 1  # a straight wall: its +y faces at y = 1 are the only targets
    return GridMap.from_array(occ)


@pytest.mark.parametrize("d", [1.0, 2.0])
def test_straight_wall_min_time_speed_matches_closed_form(d):
    grid = _wall_map()
    uv = UVConfig()
    dm = DoseModel(grid, uv, SprayConfig())
    y = 1.0 + d
    path = np.array([[0.5, y], [grid.width - 0.5, y]])
    plan = dose_optimal_profile(path, dm, v_max=0.5, a_max=10.0, margin=0.0,
                                segment_length=1.0, n_sub=20)
    v_closed = uv.power_w / (2 * math.pi * d * uv.target_dose)
    assert v_closed < 0.5  # not capped
    mid = 0.5 * (plan.s[:-1] + plan.s[1:])
    # far from the wall's ends, and long, so the LP's uneven (vertex) time split evens out
    core = (mid > 60) & (mid < grid.width - 60)
    v_lp = float(np.sum(plan.lengths[core]) / np.sum(plan.lp_times[core]))
    assert v_lp == pytest.approx(v_closed, rel=0.01)
    assert len(plan.unseen) == 0
    assert plan.covered.all()


def test_straight_wall_speed_capped_at_v_max():
    grid = _wall_map()
    dm = DoseModel(grid, UVConfig(), SprayConfig())
    d = 0.3  # closed form 0.80 m/s > v_max = 0.5: the LP drives at v_max in the middle
    path = np.array([[0.5, 1.0 + d], [grid.width - 0.5, 1.0 + d]])
    plan = dose_optimal_profile(path, dm, v_max=0.5, a_max=10.0, margin=0.0,
                                segment_length=0.5)
    mid = 0.5 * (plan.s[:-1] + plan.s[1:])
    core = (mid > 60) & (mid < grid.width - 60)
    assert np.allclose(plan.lengths[core] / plan.lp_times[core], 0.5, rtol=1e-9)


def test_lp_optimum_against_hand_solved_case():
    # two segments, two faces: face 0 only from segment 0, face 1 from both
    A = csr_matrix(np.array([[2.0, 0.0], [1.0, 4.0]]))
    t, _ = min_time_lp(A, np.array([0.1, 0.1]), np.array([10.0, 12.0]))
    # t0 = 5 (face 0), then face 1 needs 4 t1 >= 12 - 5 -> t1 = 1.75
    assert t.tolist() == pytest.approx([5.0, 1.75])
    t, y, _ = max_sufficiency_lp(A, np.array([0.1, 0.1]), target=10.0, budget_s=3.0)
    assert t.sum() == pytest.approx(3.0)
    assert y.mean() == pytest.approx(np.minimum(A @ t / 10.0, 1).mean(), abs=1e-7)


def test_unseen_faces_are_reported_not_dropped():
    occ = np.zeros((8, 12), dtype=int)
    occ[3:5, 2] = 1  # block A, left
    occ[3:5, 9] = 1  # block B, right
    grid = GridMap.from_array(occ)
    dm = DoseModel(grid, UVConfig(), SprayConfig())
    # a short path left of block A sees neither B's hidden faces nor A's right side
    plan = dose_optimal_profile(np.array([[0.5, 1.5], [0.5, 6.5]]), dm, v_max=0.5, a_max=0.5)
    assert len(plan.unseen) > 0
    assert not plan.visible[plan.unseen].any()
    assert len(plan.visible) == dm.n_targets
    assert plan.covered[plan.visible].all()


def test_errors_for_empty_and_infeasible_inputs():
    grid = _wall_map(20)
    dm = DoseModel(grid, UVConfig(), SprayConfig())
    with pytest.raises(ValueError, match="path"):
        dose_optimal_profile(np.zeros((0, 2)), dm, v_max=0.5, a_max=0.5)
    with pytest.raises(ValueError, match="zero length"):
        dose_optimal_profile(np.array([[1.5, 2.5], [1.5, 2.5]]), dm, v_max=0.5, a_max=0.5)
    path = np.array([[0.5, 2.0], [19.5, 2.0]])
    with pytest.raises(ValueError, match="time_budget_s"):
        dose_optimal_profile(path, dm, v_max=0.5, a_max=0.5, mode="max-dose")
    with pytest.raises(ValueError, match="infeasible"):
        dose_optimal_profile(path, dm, v_max=0.5, a_max=0.5, mode="max-dose",
                             time_budget_s=10.0)  # 19 units at 0.5/s take 38 s
    with pytest.raises(ValueError, match="mode"):
        dose_optimal_profile(path, dm, v_max=0.5, a_max=0.5, mode="fastest")
    with pytest.raises(ValueError, match="v_max"):
        dose_optimal_profile(path, dm, v_max=0.0, a_max=0.5)
    with pytest.raises(ValueError, match="no free segment"):
        min_time_lp(csr_matrix(np.array([[0.0, 1.0]])), np.ones(2), np.array([5.0]),
                    t_fixed=np.array([False, True]))
    with pytest.raises(ValueError, match="t_min is empty"):
        min_time_lp(csr_matrix((1, 0)), np.zeros(0), np.array([1.0]))
    with pytest.raises(ValueError, match="columns"):
        min_time_lp(csr_matrix(np.ones((1, 3))), np.ones(2), np.array([1.0]))


def test_acceleration_pass_only_lowers_and_respects_limit():
    rng = np.random.default_rng(0)
    ln = np.full(50, 0.1)
    v = rng.uniform(0.01, 0.5, 50)
    out = acceleration_pass(ln, v, a_max=0.5)
    assert np.all(out <= v + 1e-12)
    assert np.all(np.abs(np.diff(out**2)) <= 2 * 0.5 * 0.1 + 1e-12)
    assert out[0] ** 2 <= 0.5 * 0.1 + 1e-12 and out[-1] ** 2 <= 0.5 * 0.1 + 1e-12


def test_irradiance_matrix_matches_the_kernel():
    grid = _wall_map(20)
    dm = DoseModel(grid, UVConfig(), SprayConfig())
    sb, pts = segment_boundaries(np.array([[2.5, 2.5], [6.5, 2.5]]), None, 1.0)
    A = irradiance_matrix(dm, pts, n_sub=1).toarray()
    for i in range(len(pts) - 1):
        assert np.array_equal(A[:, i], dm.irradiance(0.5 * (pts[i] + pts[i + 1])))
    assert sb[-1] == pytest.approx(4.0)


def _run(env, pol, seed=0):
    obs, info = env.reset(seed=seed, options={"heading": float(pol.path.heading[0])})
    pol.reset()
    done = False
    while not done:
        pol.observe_info(info)
        a, _ = pol.predict(obs)
        obs, _, term, trunc, info = env.step(a)
        done = term or trunc or pol.done
    return info


@pytest.mark.parametrize("mode", ["min-time", "max-dose"])
def test_lp_solution_executed_in_physics_covers_what_it_marks(mode):
    occ = np.zeros((9, 14), dtype=int)
    occ[3:6, 4:6] = 1
    occ[2, 10] = 1
    occ[6:8, 9] = 1
    grid = GridMap.from_array(occ, start=(1.5, 1.5))
    env = DisinfectRoomEnv(grid=grid, coverage_target=1.0, time_limit_s=2000.0)
    env.reset(seed=0)
    wp = np.array([[1.5, 1.5], [1.5, 7.5], [7.5, 7.5], [7.5, 1.5], [12.5, 1.5], [12.5, 7.5]])
    kw = {"time_budget_s": 60.0} if mode == "max-dose" else {}
    pol = make_dose_optimal_tracker(env, wp, mode=mode, **kw)
    plan = pol.speed_plan
    assert plan.marked.any()
    info = _run(env, pol)
    assert info["collisions"] == 0
    dose = env.dose_model.dose
    assert np.all(dose[plan.marked] >= 0.99 * plan.target_dose)
    # the robot did follow the profile: measured time within 15% of the plan
    assert info["time_s"] == pytest.approx(plan.total_time_s, rel=0.15)


def _straight_pass():
    """(dose model, path, segment boundaries, least time) of a 19-unit pass along a wall at
    v_max = a_max = 0.5 with 0.1-unit segments; the least time is every segment at its
    ramp-limited top speed from and to rest."""
    dm = DoseModel(_wall_map(20), UVConfig(), SprayConfig())
    path = np.array([[0.5, 2.0], [19.5, 2.0]])
    sb, _ = segment_boundaries(path, None, 0.1)
    ln = np.diff(sb)
    least = float(np.sum(ln / acceleration_pass(ln, np.full(len(ln), 0.5), 0.5)))
    return dm, path, sb, least


def test_max_dose_budget_at_the_least_time_is_feasible():
    # a budget just above the least time (v_max throughout, ramps from and to rest) has one
    # answer: that profile. The first version's budget loop overshot below the full-speed
    # time and raised "infeasible" here.
    dm, path, sb, least = _straight_pass()
    assert least > 19.0 / 0.5  # the ramps cost time
    plans = []
    for budget in (least * (1 + 1e-9), least + 0.05):
        plan = dose_optimal_profile(path, dm, v_max=0.5, a_max=0.5, mode="max-dose",
                                    time_budget_s=budget, segment_length=0.1)
        assert plan.info["least_time_s"] == pytest.approx(least, rel=1e-12)
        assert least * (1 - 1e-9) <= plan.total_time_s <= budget * (1 + 1e-6)
        plans.append(plan)
    # the 0.05 s of slack is used (bisection of the LP's budget), and it buys dose
    assert plans[1].total_time_s >= least + 0.04
    assert plans[1].dose.sum() > plans[0].dose.sum()


def test_max_dose_budget_below_the_least_time_raises_or_is_raised():
    dm, path, sb, least = _straight_pass()
    with pytest.raises(ValueError, match="least time"):
        dose_optimal_profile(path, dm, v_max=0.5, a_max=0.5, mode="max-dose",
                             time_budget_s=38.2, segment_length=0.1)
    plan = dose_optimal_profile(path, dm, v_max=0.5, a_max=0.5, mode="max-dose",
                                time_budget_s=38.2, segment_length=0.1, raise_budget=True)
    assert plan.info["budget_raised_from_s"] == 38.2
    assert plan.info["budget_s"] == pytest.approx(least, rel=1e-12)
    # the least-time profile: every segment at its ramp-limited top speed
    top = acceleration_pass(np.diff(sb), np.full(len(sb) - 1, 0.5), 0.5)
    np.testing.assert_allclose(plan.move_speed, top, rtol=1e-6)
    assert plan.total_time_s == pytest.approx(least, rel=1e-6)


def test_dose_optimal_executor_on_a_path_driven_at_v_max_throughout():
    # a straight path through open space: the adaptive heuristic drives it at v_max, ramping
    # from and to a crawl; the executor's budget (the heuristic's time) used to make the LP
    # raise "infeasible" (found on a generated blocks map)
    from agents.execution.executors import make_executor
    from agents.execution.speed import travel_time
    from agents.execution.tracking import PathTracker, TrackerConfig
    from experiments.evaluate import make_env

    occ = np.zeros((24, 24), dtype=int)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 1
    grid = GridMap.from_array(occ, start=(5.5, 8.5), goal=(5.5, 18.5))
    env = make_env(grid)
    env.reset(seed=0)
    wp = np.array([[5.5, 8.5], [5.5, 18.5]])
    ad = PathTracker.for_env(env, wp, TrackerConfig(smooth=True, adaptive_speed=True))
    t_adapt = travel_time(ad.path.s, ad.speeds)
    assert t_adapt == pytest.approx(10.0 / 0.5, rel=0.05)  # v_max nearly throughout
    pol = make_executor(env, wp, "dose-optimal")
    plan = pol.speed_plan
    # here the heuristic's time is above the least time: the budget is the heuristic's
    assert t_adapt > plan.info["least_time_s"]
    assert "budget_raised_from_s" not in plan.info
    assert plan.info["budget_s"] == t_adapt
    assert t_adapt - 1e-3 <= plan.total_time_s <= t_adapt * (1 + 1e-6)
    # a tracker that ramps at twice the LP's acceleration (the LP plans at half the robot's
    # limit) drives it faster than the LP's least time: the budget is raised to that time
    fast = PathTracker.for_env(env, wp, TrackerConfig(smooth=True, adaptive_speed=True,
                                                      a_max=1.0))
    t_fast = travel_time(fast.path.s, fast.speeds)
    pol = make_executor(env, wp, "dose-optimal", tracker={"a_max": 1.0})
    plan = pol.speed_plan
    assert t_fast < plan.info["least_time_s"]
    assert plan.info["budget_raised_from_s"] == pytest.approx(t_fast, rel=1e-12)
    assert plan.total_time_s == pytest.approx(plan.info["least_time_s"], rel=1e-6)
    env.close()
