"""The path tracker and the shared evaluation loop, in the real env."""

import numpy as np
import pytest

from agents import make_planner
from agents.execution.rollout import rollout
from agents.execution.tracking import PathTracker, TrackerConfig, polyline_samples
from disinfect_env.geometry import points_distance
from disinfect_env.maps import GridMap, builtin_maps
from experiments.evaluate import execute_path, make_env


@pytest.fixture(scope="module")
def paper20():
    return builtin_maps()["paper20"]


@pytest.fixture(scope="module")
def csa_run(paper20):
    env = make_env(paper20)
    res = make_planner("csa", seed=0, clearance=env.unwrapped.clearance).plan(paper20)
    runs = {}
    for smooth, adaptive in [(False, False), (True, False), (True, True)]:
        ep, pol = execute_path(env, res.waypoints, seed=0, smooth=smooth,
                               adaptive_speed=adaptive)
        runs[smooth, adaptive] = (ep, pol)
    return res, runs


def test_csa_agent_reaches_goal_on_paper20_without_collision(csa_run, paper20):
    res, runs = csa_run
    for (smooth, adaptive), (ep, _) in runs.items():
        assert ep.success, (smooth, adaptive)
        assert ep.info["collisions"] == 0, (smooth, adaptive)
        assert ep.terminated and not ep.truncated
        # the executed trajectory ends within the goal tolerance
        assert np.hypot(*(ep.trajectory[-1] - np.array(paper20.goal))) < 0.5
        # the robot stays off the obstacles by more than its radius
        assert ep.info["min_clearance"] > 0.3


def test_executed_path_follows_the_plan(csa_run):
    res, runs = csa_run
    ep, pol = runs[True, True]
    # every trajectory point is near the reference path (cross-track error)
    d = np.min(np.hypot(ep.trajectory[:, None, 0] - pol.path.points[None, :, 0],
                        ep.trajectory[:, None, 1] - pol.path.points[None, :, 1]), axis=1)
    assert d.max() < 0.25
    assert ep.info["path_length"] == pytest.approx(res.length, rel=0.05)


def test_adaptive_speed_raises_coverage_and_takes_longer(csa_run):
    _, runs = csa_run
    const, _ = runs[True, False]
    adapt, _ = runs[True, True]
    assert adapt.info["coverage"] > const.info["coverage"]
    assert adapt.info["mean_dose"] > const.info["mean_dose"]
    assert adapt.info["time_s"] > const.info["time_s"]
    # the constant-speed run cruises at v_max (0.5 m/s) most of the way
    assert np.median(const.speeds) == pytest.approx(0.5, rel=0.02)


def test_speed_profile_slows_in_corners(csa_run):
    _, runs = csa_run
    _, pol = runs[True, True]
    mask = pol.path.corner_mask()
    assert mask.any()
    assert pol.speeds[mask].max() <= pol.speed_config.corner_speed + 1e-12
    assert pol.speeds.max() == pytest.approx(pol.speed_config.v_max)


def test_command_to_action_inverts_the_action_mapping(paper20):
    env = make_env(paper20)
    u = env.unwrapped
    a = u.command_to_action(0.25, -0.75)
    assert a.tolist() == pytest.approx([0.25 / u.robot_config.v_max,
                                        -0.75 / u.robot_config.omega_max])
    assert u.command_to_action(99.0, 99.0).tolist() == [1.0, 1.0]


def test_lidar_min_distance_matches_geometry():
    g = GridMap.from_array(np.zeros((9, 9), dtype=int))  # only the border walls
    env = make_env(g)
    obs, info = env.reset(seed=0, options={"start": (2.5, 4.5), "goal": (6.5, 4.5)})
    d = env.unwrapped.lidar_min_distance(obs)
    truth = points_distance(np.array([[2.5, 4.5]]), g.boxes)[0]
    # 32 rays: the nearest wall (x = 0, straight left) lies on a ray
    assert d == pytest.approx(truth, abs=1e-5)


def test_polyline_samples():
    p = polyline_samples(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]]), step=0.1)
    assert p.s[-1] == pytest.approx(3.0)
    assert p.points[0].tolist() == [0, 0] and p.points[-1].tolist() == [1, 2]
    assert not p.corners


def test_predict_needs_pose(paper20):
    env = make_env(paper20)
    res = make_planner("theta*", clearance=env.unwrapped.clearance).plan(paper20)
    pol = PathTracker.for_env(env, res.waypoints, TrackerConfig())
    obs, _ = env.reset(seed=0)
    with pytest.raises(RuntimeError, match="observe_info"):
        pol.predict(obs)


def test_rollout_is_deterministic(paper20):
    env = make_env(paper20)
    res = make_planner("theta*", clearance=env.unwrapped.clearance).plan(paper20)
    a = rollout(env, PathTracker.for_env(env, res.waypoints), seed=3)
    b = rollout(env, PathTracker.for_env(env, res.waypoints), seed=3)
    assert np.array_equal(a.trajectory, b.trajectory)
    assert a.total_reward == b.total_reward


def test_tracker_config_validation():
    with pytest.raises(ValueError, match="kmax"):
        TrackerConfig(kmax=0)
    with pytest.raises(ValueError, match="c must"):
        TrackerConfig(c=1.5)


def test_profile_tracker_follows_speeds_and_dwells():
    from agents.execution.tracking import ProfileTracker
    from disinfect_env.envs import DisinfectRoomEnv

    occ = np.zeros((5, 14), dtype=int)
    occ[0, :] = 1
    g = GridMap.from_array(occ, start=(1.5, 2.5))
    env = DisinfectRoomEnv(grid=g, time_limit_s=200.0)
    path = polyline_samples(np.array([[1.5, 2.5], [11.5, 2.5]]))
    # 0.5 units/s for 5 units, then 0.25 units/s for 5 units, and a 3 s stop at s = 5
    s_knots = np.array([0.0, 5.0, 10.0])
    pol = ProfileTracker.for_env(env, path, s_knots, np.array([0.5, 0.25]), [(5.0, 3.0)],
                                 TrackerConfig(smooth=False, adaptive_speed=False, a_max=1.0))
    obs, info = env.reset(seed=0, options={"heading": 0.0})
    pol.reset()
    held, t_at_5 = 0, None
    while not pol.done:
        pol.observe_info(info)
        a, _ = pol.predict(obs)
        obs, _, term, trunc, info = env.step(a)
        if info["pose"][0] >= 6.5 and t_at_5 is None:
            t_at_5 = info["time_s"]
        held += int(not a.any() and not pol.done)  # a hold command: v = omega = 0
        assert not trunc
    planned = 5 / 0.5 + 5 / 0.25 + 3.0
    assert info["time_s"] == pytest.approx(planned, rel=0.05)
    assert 3.0 <= held * 0.1 <= 3.5  # the stop, rounded up to whole control steps
    assert t_at_5 == pytest.approx(10.0, abs=1.0)
    assert np.hypot(*(info["pose"][:2] - [11.5, 2.5])) < 0.05
    with pytest.raises(ValueError, match="v_seg"):
        ProfileTracker.for_env(env, path, s_knots, np.array([0.5, 0.0]))


@pytest.mark.parametrize("executor", ["raw", "spline", "adaptive"])
def test_execution_is_the_same_in_metres_at_any_map_resolution(executor):
    # paper20 at 1 m cells and the same room at 0.5 m cells (every cell split in four): the
    # same physical path takes the same time and length in metres under the same executor
    occ = np.asarray(builtin_maps()["paper20"].occupancy)
    # start and goal a metre or more from every obstacle (the env inflates the grid by the
    # robot's radius in whole cells, which differs between the two resolutions at a wall)
    probe = GridMap.from_array(occ)
    centres = probe.free_centers()
    roomy = centres[points_distance(centres, probe.boxes) >= 1.0]
    start, goal = roomy[0], roomy[-1]
    g1 = GridMap.from_array(occ, start=tuple(start), goal=tuple(goal))
    g2 = GridMap.from_array(np.kron(occ, np.ones((2, 2), dtype=int)), start=tuple(2 * start),
                            goal=tuple(2 * goal), cell_size=0.5)
    wp = make_planner("grid-optimal", clearance=make_env(g1).unwrapped.clearance).plan(g1).waypoints
    out = {}
    for g, scale in ((g1, 1.0), (g2, 2.0)):
        env = make_env(g)
        ep, _ = execute_path(env, wp * scale, seed=0, executor=executor)
        assert ep.info["success"] and ep.info["collisions"] == 0
        length_m = float(np.hypot(*np.diff(ep.trajectory, axis=0).T).sum()) * g.cell_size
        out[scale] = (ep.info["time_s"], length_m)
    (t1, l1), (t2, l2) = out[1.0], out[2.0]
    assert t2 == pytest.approx(t1, rel=0.03) and l2 == pytest.approx(l1, rel=0.02)
