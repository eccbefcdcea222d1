"""DisinfectNavEnv: API checkers, determinism, cloning, action validation, metrics, rewards."""

import copy
import dataclasses
import math
import pickle
import subprocess
import sys
import tracemalloc
import warnings

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import disinfect_env  # noqa: F401  (registers the ids)
from disinfect_env.envs import (
    DISCRETE_ACTION_NAMES,
    DISCRETE_ACTIONS,
    INFO_KEYS,
    MINIMAL_INFO_KEYS,
    OBSERVATION_NAMES,
    REWARD_TERMS,
    DisinfectNavEnv,
    EnvOptions,
    RewardConfig,
    env_kwargs_from_config,
    geodesic_distance_field,
    observation_names,
)
from disinfect_env.maps import GridMap, builtin_maps
from disinfect_env.metrics import path_clearance, path_length, trajectory_turns

IDS = ["DisinfectNav-v0", "DisinfectNavDiscrete-v0"]


def open_grid(h=8, w=12, start=(1.5, 4.5), goal=(10.5, 4.5), cell_size=1.0):
    return GridMap.from_array(np.zeros((h, w), dtype=np.int8), start=start, goal=goal,
                              cell_size=cell_size)


# ----------------------------------------------------------------------------- API checkers
@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_and_sb3_checkers_silent(env_id):
    from gymnasium.utils.env_checker import check_env
    from gymnasium.utils.passive_env_checker import env_render_passive_checker
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        env = gym.make(env_id, render_mode="rgb_array")
        # the "human" mode needs a display (it raises otherwise, see test_render), so the
        # checker's render pass is run on rgb_array explicitly instead
        check_env(env.unwrapped, skip_render_check=True)
        env.unwrapped.reset(seed=0)
        env_render_passive_checker(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True)
        env.close()
    assert [str(w.message) for w in rec] == []


def test_make_with_module_prefix_and_registration_kwargs():
    env = gym.make("disinfect_env:DisinfectNav-v0")
    assert isinstance(env.unwrapped, DisinfectNavEnv)
    assert isinstance(env.action_space, gym.spaces.Box) and env.action_space.shape == (2,)
    d = gym.make("disinfect_env:DisinfectNavDiscrete-v0")
    assert d.action_space == gym.spaces.Discrete(len(DISCRETE_ACTIONS))
    assert len(DISCRETE_ACTIONS) == len(DISCRETE_ACTION_NAMES) == 8
    assert DISCRETE_ACTION_NAMES[7] == "reverse" and DISCRETE_ACTIONS[7][0] < 0


def test_observation_layout_documented():
    env = DisinfectNavEnv()
    assert env.observation_space.shape == (len(OBSERVATION_NAMES),)
    assert env.observation_names == OBSERVATION_NAMES
    assert observation_names(4)[-5:] == OBSERVATION_NAMES[-5:]
    for name in OBSERVATION_NAMES[-5:]:
        assert name in DisinfectNavEnv.__doc__
    for section in ("Description", "Action Space", "Observation Space", "Rewards",
                    "Starting State", "Episode End", "Arguments", "Version History"):
        assert f"## {section}" in DisinfectNavEnv.__doc__


# ----------------------------------------------------------------------------- determinism
def rollout(seed, steps=300, env_id="DisinfectNav-v0", **kw):
    kw.setdefault("random_start_goal", True)
    kw.setdefault("lidar", {"noise_std_m": 0.02})
    env = gym.make(env_id, **kw)
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [(obs.tobytes(), info["pose"].tobytes())]
    for _ in range(steps):
        obs, r, te, tr, info = env.step(env.action_space.sample())
        out.append((obs.tobytes(), r, te, tr, _info_bytes(info)))
        if te or tr:
            obs, info = env.reset()
            out.append((obs.tobytes(), info["pose"].tobytes()))
    return out


def _info_bytes(info):
    return tuple((k, v.tobytes() if isinstance(v, np.ndarray) else v) for k, v in info.items())


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_bit_identical_different_seed_differs(env_id):
    a = rollout(7, env_id=env_id)
    b = rollout(7, env_id=env_id)
    c = rollout(8, env_id=env_id)
    assert a == b
    assert a != c
    assert a[0] != c[0]  # the seed changes the start already


def test_identical_across_processes():
    code = (
        "import hashlib, pickle\n"
        "from tests.test_env import rollout\n"
        "print(hashlib.sha256(pickle.dumps(rollout(3, 200))).hexdigest())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=str(_repo_root()))
    import hashlib

    assert out.stdout.strip() == hashlib.sha256(pickle.dumps(rollout(3, 200))).hexdigest()


def _repo_root():
    from pathlib import Path

    return Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("clone", ["pickle", "deepcopy"])
@pytest.mark.parametrize("discrete", [False, True])
def test_clone_mid_episode_continues_identically(clone, discrete):
    env = DisinfectNavEnv(discrete=discrete, random_start_goal=True,
                          lidar={"noise_std_m": 0.02})
    env.reset(seed=11)
    env.action_space.seed(11)
    acts = [env.action_space.sample() for _ in range(400)]
    touched = False
    for a in acts[:250]:
        env.step(a)
        touched |= env.world.touching
    twin = pickle.loads(pickle.dumps(env)) if clone == "pickle" else copy.deepcopy(env)
    assert np.array_equal(twin.trajectory, env.trajectory)
    for a in acts[250:]:
        o1, r1, t1, u1, i1 = env.step(a)
        o2, r2, t2, u2, i2 = twin.step(a)
        assert o1.tobytes() == o2.tobytes() and r1 == r2 and (t1, u1) == (t2, u2)
        assert _info_bytes(i1) == _info_bytes(i2)
        if t1 or u1:
            break
    assert np.array_equal(twin.trajectory, env.trajectory)
    assert np.array_equal(np.asarray(twin.dose_model.dose), np.asarray(env.dose_model.dose))


def test_clone_through_wrappers():
    env = gym.make("DisinfectNav-v0", random_start_goal=True)
    env.reset(seed=2)
    for _ in range(50):
        env.step(np.array([1.0, 0.3], dtype=np.float32))
    twin = copy.deepcopy(env)
    for _ in range(50):
        a = env.step(np.array([0.5, -0.4], dtype=np.float32))
        b = twin.step(np.array([0.5, -0.4], dtype=np.float32))
        assert a[0].tobytes() == b[0].tobytes() and a[1] == b[1]


# ----------------------------------------------------------------------------- actions
@pytest.mark.parametrize(
    "bad",
    [np.array([np.nan, 0.0]), np.array([0.0, np.inf]), np.array([1.0]), np.zeros(3),
     np.zeros((1, 2)), "ab", None],
)
def test_bad_continuous_actions_raise(bad):
    env = DisinfectNavEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(bad)


@pytest.mark.parametrize("bad", [8, -1, 100, 1.5, np.nan, np.array([1, 2]), True, "x", 1j,
                                 2 + 0j])
def test_bad_discrete_actions_raise(bad):
    env = DisinfectNavEnv(discrete=True)
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(bad)


def test_discrete_accepts_numpy_scalars():
    env = DisinfectNavEnv(discrete=True)
    env.reset(seed=0)
    for a in (np.int64(0), np.array(1), np.array([2]), 3):
        env.step(a)


def test_out_of_range_actions_are_clipped():
    a = DisinfectNavEnv()
    b = DisinfectNavEnv()
    a.reset(seed=0)
    b.reset(seed=0)
    for big, clipped in (([5.0, -3.0], [1.0, -1.0]), ([-9.0, 0.2], [-1.0, 0.2]),
                         ([0.3, 1e9], [0.3, 1.0])):
        ra = a.step(np.array(big))
        rb = b.step(np.array(clipped, dtype=np.float32))
        assert ra[0].tobytes() == rb[0].tobytes() and ra[1] == rb[1]


# ----------------------------------------------------------------------------- memory
def test_soak_memory_flat():
    env = gym.make("DisinfectNav-v0", random_start_goal=True)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, size=(4096, 2)).astype(np.float32)

    def run(n):
        for k in range(n):
            _, _, te, tr, _ = env.step(acts[k % 4096])
            if te or tr:
                env.reset()

    tracemalloc.start()
    try:
        run(1500)  # warm-up: caches, buffers, numba dispatch
        before = tracemalloc.get_traced_memory()[0]
        n = 5000  # a leak of 64 B/step would be 320 kB here
        run(n)
        after = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    assert (after - before) / n < 64


# ----------------------------------------------------------------------------- info / metrics
def test_info_keys_and_metric_consistency():
    env = DisinfectNavEnv(random_start_goal=True, turns_every=7)
    _, info = env.reset(seed=4)
    assert set(INFO_KEYS) <= set(info)
    rng = np.random.default_rng(4)
    last_turns = []
    for k in range(1, 401):
        _, r, te, tr, info = env.step(rng.uniform(-0.3, 1.0, 2))
        assert set(INFO_KEYS) <= set(info)
        terms = sum(info[f"reward_{t}"] for t in REWARD_TERMS)
        assert r == pytest.approx(terms, abs=1e-12)
        assert info["pose"].dtype == np.float64 and info["pose"].shape == (3,)
        assert -math.pi <= info["pose"][2] <= math.pi
        traj = env.trajectory
        assert len(traj) == k + 1
        assert np.array_equal(traj[-1], info["pose"][:2])
        if k % 7 == 0:
            assert info["turns"] == trajectory_turns(traj)
        last_turns.append(info["turns"])
        if te or tr:
            break
    traj = env.trajectory
    assert info["path_length"] == pytest.approx(path_length(traj), rel=1e-12)
    assert info["min_clearance"] == pytest.approx(path_clearance(traj, env.grid.boxes),
                                                  abs=1e-12)
    assert info["time_s"] == pytest.approx(len(traj[1:]) * 0.1)
    assert info["coverage"] == env.dose_model.coverage
    assert info["mean_dose"] == env.dose_model.mean_dose
    assert env.clearance == pytest.approx(0.4)
    with pytest.raises(ValueError):
        env.trajectory[0, 0] = 1.0  # read-only view


def test_turns_exact_on_terminal_step():
    grid = open_grid()
    env = DisinfectNavEnv(grid=grid, turns_every=10_000, max_episode_steps=37,
                          robot={"a_max": math.inf, "alpha_max": math.inf})
    env.reset(seed=0, options={"heading": 0.0})
    # straight 0.5 m, turn in place 1.05 rad, straight, turn back, straight: two turns
    plan = [(1.0, 0.0)] * 10 + [(0.0, 1.0)] * 7 + [(1.0, 0.0)] * 10 + [(0.0, -1.0)] * 7
    plan += [(1.0, 0.0)] * 3
    for k, a in enumerate(plan):
        _, _, te, tr, info = env.step(np.array(a))
        if k < 36:
            assert info["turns"] == 0 and not tr
    assert tr and not te
    assert info["turns"] == trajectory_turns(env.trajectory) == 2


def test_reach_goal_terminates_with_bonus_and_progress():
    grid = open_grid()
    env = DisinfectNavEnv(grid=grid, uv={"enabled": False})
    _, info0 = env.reset(seed=0)
    assert info0["pose"][2] == pytest.approx(0.0)  # faces the goal
    total_progress = 0.0
    for _ in range(400):
        _, r, te, tr, info = env.step(np.array([1.0, 0.0]))
        total_progress += info["reward_progress"]
        if te or tr:
            break
    assert te and not tr and info["success"] and info["is_success"]
    assert info["reward_goal"] == RewardConfig().goal
    assert info["goal_distance"] <= 0.5
    # undiscounted potential shaping telescopes: D(start) - D(end)
    assert total_progress == pytest.approx(info0["geodesic_distance"] - info["geodesic_distance"],
                                           abs=1e-9)
    assert info["collisions"] == 0 and info["cost"] == 0.0
    assert info["path_length"] == pytest.approx(9.0 - info["goal_distance"], abs=1e-9)


def test_collision_counted_penalised_and_costed():
    occ = np.zeros((6, 10), dtype=np.int8)
    occ[:, 6] = 1
    grid = GridMap.from_array(occ, start=(2.5, 2.5), goal=(2.5, 4.5))
    env = DisinfectNavEnv(grid=grid, robot={"a_max": math.inf})
    env.reset(seed=0, options={"heading": 0.0})
    costs, pens, contacts = [], [], []
    for _ in range(100):
        _, _, te, tr, info = env.step(np.array([1.0, 0.0]))
        costs.append(info["cost"])
        pens.append(info["reward_collision"])
        contacts.append(info["reward_contact"])
    assert info["collisions"] == 1
    assert env.world.touching
    assert info["pose"][0] == pytest.approx(6.0 - 0.3, abs=2e-3)
    # the collision penalty is paid once, on the step the contact begins; every step in
    # contact after it pays the per-second contact cost
    cfg = RewardConfig()
    first_pen = pens.index(-cfg.collision)
    assert pens.count(-cfg.collision) == 1 and costs[-1] == 1.0
    assert all(p == 0.0 for p in pens[first_pen + 1:])
    assert contacts[first_pen] == pytest.approx(-cfg.contact * 0.1)
    assert all(c == pytest.approx(-cfg.contact * 0.1) for c in contacts[first_pen:])
    assert all(c == 0.0 for c in contacts[:first_pen])
    assert info["min_clearance"] == pytest.approx(0.3, abs=0.013)
    # cost starts before contact: the safety distance 0.4 is crossed first
    first_cost = costs.index(1.0)
    assert first_cost < first_pen
    # terminate_on_collision ends the episode on contact
    env2 = DisinfectNavEnv(grid=grid, terminate_on_collision=True, robot={"a_max": math.inf})
    env2.reset(seed=0, options={"heading": 0.0})
    n_steps = 0
    for _ in range(100):
        _, _, te, _, info = env2.step(np.array([1.0, 0.0]))
        n_steps += 1
        if te:
            break
    assert te and not info["success"] and info["collisions"] == 1 and n_steps == first_pen + 1


@pytest.mark.parametrize("x, intrusion", [(5.65, 2.0 / 3.0), (5.4, 0.0), (5.68, 0.13 / 0.15)])
def test_proximity_cost_is_linear_in_the_gap_below_the_margin(x, intrusion):
    # wall face at x = 6; radius 0.3 m, cell 1 m: the gap is 6 - 0.3 - x metres
    occ = np.zeros((6, 10), dtype=np.int8)
    occ[:, 6] = 1
    grid = GridMap.from_array(occ, start=(2.5, 2.5), goal=(2.5, 4.5))
    assert RewardConfig().proximity == 0.0  # opt-in
    cfg = RewardConfig(proximity=1.0)
    env = DisinfectNavEnv(grid=grid, uv={"enabled": False}, reward=cfg)
    env.reset(seed=0, options={"start": (x, 2.5, 0.0)})
    for _ in range(3):  # standing still: the same gap on every step
        _, _, _, _, info = env.step(np.zeros(2))
        assert info["reward_proximity"] == pytest.approx(-cfg.proximity * 0.1 * intrusion,
                                                         abs=1e-9)
    # the margin scales it, 0 switches it off
    for margin, want in ((0.3, (0.3 - (5.7 - x)) / 0.3), (0.0, 0.0)):
        env = DisinfectNavEnv(grid=grid, uv={"enabled": False},
                              reward={"proximity": 2.0, "proximity_margin_m": margin})
        env.reset(seed=0, options={"start": (x, 2.5, 0.0)})
        _, _, _, _, info = env.step(np.zeros(2))
        assert info["reward_proximity"] == pytest.approx(-2.0 * 0.1 * min(max(want, 0), 1),
                                                         abs=1e-9)


def test_coverage_reward_sums_to_weighted_coverage():
    env = DisinfectNavEnv(map_name="paper20", reward={"coverage": 3.0})
    env.reset(seed=0, options={"start": (1.5, 3.5)})  # beside the block x in [2, 5]
    total = 0.0
    for _ in range(300):
        _, _, te, tr, info = env.step(np.array([0.2, 0.5]))
        total += info["reward_coverage"]
    assert info["coverage"] > 0
    assert total == pytest.approx(3.0 * info["coverage"], abs=1e-9)


def test_truncation_inside_env_and_step_after_end_raises():
    env = DisinfectNavEnv(max_episode_steps=5)
    env.reset(seed=0)
    for k in range(5):
        _, _, te, tr, _ = env.step(np.zeros(2))
        assert tr == (k == 4) and not te
    with pytest.raises(RuntimeError, match="truncated"):
        env.step(np.zeros(2))
    # after termination too: the goal bonus is not paid again
    env = DisinfectNavEnv(grid=open_grid(), robot={"a_max": math.inf})
    env.reset(seed=0)
    te = False
    while not te:
        _, r, te, tr, info = env.step(np.array([1.0, 0.0]))
        assert not tr
    assert info["success"] and info["reward_goal"] == RewardConfig().goal
    with pytest.raises(RuntimeError, match="terminated"):
        env.step(np.zeros(2))
    env.reset(seed=0)  # a reset starts a new episode
    env.step(np.zeros(2))


# ----------------------------------------------------------------------------- horizon
def test_default_horizon_sized_to_the_map():
    # open map: the geodesic distance is the straight 9 cells; 4 x (9 m / 0.5 m/s) / 0.1 s
    assert DisinfectNavEnv(grid=open_grid()).max_episode_steps == 720
    assert DisinfectNavEnv(grid=open_grid(), horizon_factor=2.0).max_episode_steps == 360
    # random queries: half of height + width (10 m) instead of the query's own distance
    assert DisinfectNavEnv(grid=open_grid(), random_start_goal=True).max_episode_steps == 800
    assert DisinfectNavEnv(random_maps="rooms").max_episode_steps == math.ceil(4 * 30 / 0.05)
    # own limits, in steps or seconds
    assert DisinfectNavEnv(max_episode_steps=77).max_episode_steps == 77
    assert DisinfectNavEnv(time_limit_s=12.34).max_episode_steps == 124
    assert DisinfectNavEnv(time_limit_s=12.3).max_episode_steps == 123
    with pytest.raises(ValueError, match="not both"):
        DisinfectNavEnv(max_episode_steps=10, time_limit_s=5.0)
    # the built-in maps: a few times the centre optimum's (grid-optimal) time at v_max
    from agents import make_planner

    for name in ("paper20", "rooms30"):
        env = DisinfectNavEnv(map_name=name)
        opt = make_planner("grid-optimal", clearance=env.clearance).plan(env.grid).length
        opt_steps = opt / (0.5 * 0.1)
        assert 4 * opt_steps <= env.max_episode_steps <= 4.5 * opt_steps


@pytest.mark.parametrize("env_id", IDS)
def test_spec_tells_the_truth_and_make_override_both_ways(env_id):
    still = 6 if env_id.endswith("Discrete-v0") else np.zeros(2)
    env = gym.make(env_id)
    assert env.spec.max_episode_steps == env.unwrapped.max_episode_steps
    assert gym.make(env_id, map_name="rooms30").spec.max_episode_steps == \
        DisinfectNavEnv(map_name="rooms30").max_episode_steps
    grid = open_grid()  # default horizon 720
    for n in (30, 1000):  # shorter and longer than the default
        env = gym.make(env_id, grid=grid, max_episode_steps=n)
        assert env.spec.max_episode_steps == n and env.unwrapped.max_episode_steps == n
        env.reset(seed=0)
        for k in range(1, n + 1):
            _, _, te, tr, _ = env.step(still)
            assert not te and tr == (k == n)
        assert env.unwrapped.trajectory.shape == (n + 1, 2)
    env = gym.make(env_id, grid=grid)
    assert env.spec.max_episode_steps == 720
    # the spec recreates the same env
    again = gym.make(gym.make(env_id, grid=grid, max_episode_steps=50).spec)
    assert again.unwrapped.max_episode_steps == 50


# ----------------------------------------------------------------------------- reward scale
class _Still:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros(2, dtype=np.float32), state


class _Random:
    def __init__(self, seed):
        self.rng = np.random.default_rng(seed)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.rng.uniform(-1.0, 1.0, 2).astype(np.float32), state


#: following optimal's path must beat standing still by at least this much (return units)
REWARD_MARGIN = 50.0
#: documented band of the mean return of uniformly random actions per episode (paper20)
RANDOM_RETURN_BAND = (-300.0, -20.0)


@pytest.mark.parametrize("name", ["paper20", "rooms30"])
def test_reward_following_optimal_beats_standing_still(name):
    from agents import make_planner
    from agents.execution.rollout import rollout
    from agents.execution.tracking import PathTracker, TrackerConfig

    env = DisinfectNavEnv(map_name=name)
    res = make_planner("grid-optimal", clearance=env.clearance).plan(env.grid)
    tracker = PathTracker.for_env(env, res.waypoints, TrackerConfig(smooth=True,
                                                                    adaptive_speed=False))
    follow = rollout(env, tracker, seed=0)
    still = rollout(env, _Still(), seed=0)
    assert follow.success and not still.success and still.truncated
    # standing still pays exactly the time cost of the horizon
    horizon_s = env.max_episode_steps * 0.1
    # (plus the dose it gathers where it stands)
    cfg = RewardConfig()
    assert still.total_reward == pytest.approx(
        -cfg.time * horizon_s + cfg.coverage * still.info["coverage"], abs=1e-6)
    assert follow.total_reward - still.total_reward >= REWARD_MARGIN
    # the goal dominates: bonus plus progress outweigh every penalty of the run
    assert follow.total_reward > 0.5 * (RewardConfig().goal + res.length)


def test_random_policy_return_band():
    from agents.execution.rollout import rollout

    env = DisinfectNavEnv(map_name="paper20")
    returns = [rollout(env, _Random(k), seed=k).total_reward for k in range(4)]
    lo, hi = RANDOM_RETURN_BAND
    assert lo <= float(np.mean(returns)) <= hi, returns


# ----------------------------------------------------------------------------- reset options
def test_reset_options_map_start_goal():
    env = DisinfectNavEnv()
    _, info = env.reset(seed=0, options={"map": "rooms30"})
    assert env.grid.name == "rooms30" and env.grid.width == 30
    assert env.trajectory.shape == (1, 2)
    g = open_grid()
    _, info = env.reset(options={"map": g, "start": (2.5, 2.5, 1.0), "goal": (9.5, 6.5)})
    assert env.grid is g
    assert tuple(info["pose"]) == (2.5, 2.5, 1.0)
    assert env.goal == (9.5, 6.5)
    _, info = env.reset()  # the map stays, start/goal go back to the map's
    assert env.grid is g and env.start == g.start and env.goal == g.goal
    with pytest.raises(ValueError, match="start"):
        env.reset(options={"map": "paper20", "start": (3.5, 2.5)})  # inside an obstacle
    with pytest.raises(ValueError, match="off the map"):
        env.reset(options={"goal": (50.0, 1.0)})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"starts": (1.5, 1.5)})


def test_unreachable_goal_raises():
    occ = np.zeros((5, 9), dtype=np.int8)
    occ[:, 4] = 1
    env = DisinfectNavEnv(grid=GridMap.from_array(occ, start=(1.5, 1.5), goal=(7.5, 1.5)))
    with pytest.raises(ValueError, match="not reachable"):
        env.reset(seed=0)
    # a pocket that touches the goal's region only at a corner is not connected either
    occ = np.array([[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0]], dtype=np.int8)
    env = DisinfectNavEnv(grid=GridMap.from_array(occ, start=(0.65, 0.65), goal=(3.5, 2.5)))
    with pytest.raises(ValueError, match="not reachable"):
        env.reset(seed=0)


def test_random_start_goal_and_random_maps():
    env = DisinfectNavEnv(random_start_goal=True)
    starts = set()
    for s in range(5):
        env.reset(seed=s)
        starts.add(env.start)
        assert env.grid.occupancy[env.grid.cell_of(env.start)] == 0
        assert math.isfinite(env.distance_field[env.grid.cell_of(env.start)])
    assert len(starts) == 5
    for kind in ("blocks", "rooms", "maze"):
        env = DisinfectNavEnv(random_maps=kind, random_start_goal=True)
        hashes = set()
        env.reset(seed=0)
        for _ in range(4):
            env.reset()
            hashes.add(env.grid.content_hash())
            env.step(env.action_space.sample())
        assert len(hashes) == 4
        assert len(env._map_cache) <= 8


def test_map_without_start_goal_gets_random_ones():
    grid = GridMap.from_array(np.zeros((6, 6), dtype=np.int8))
    env = DisinfectNavEnv(grid=grid)
    env.reset(seed=1)
    assert env.start != env.goal


# ----------------------------------------------------------------------------- config
def test_kwargs_accept_dicts_and_name_unknown_keys():
    env = DisinfectNavEnv(robot={"v_max": 1.0}, lidar={"n_rays": 8}, reward={"time": 0.1},
                          world={"physics_dt": 0.02, "control_dt": 0.1})
    assert env.robot_config.v_max == 1.0 and env.observation_space.shape == (13,)
    assert env.world_config.substeps == 5
    with pytest.raises(ValueError, match="'n_ray'"):
        DisinfectNavEnv(lidar={"n_ray": 8})
    with pytest.raises(ValueError, match="whole multiple"):
        DisinfectNavEnv(world={"control_dt": 0.11})
    with pytest.raises(ValueError):
        DisinfectNavEnv(random_maps="caves")
    with pytest.raises(ValueError):
        DisinfectNavEnv(goal_tolerance_m=0.0)
    with pytest.raises(TypeError, match="goal_tolerance_m"):
        DisinfectNavEnv(goal_tolerance=0.5)  # the old world-unit option names its successor
    with pytest.raises(ValueError):
        RewardConfig(collision=-1.0)
    with pytest.raises(ValueError):
        RewardConfig(discount=0.0)


def test_env_kwargs_from_config():
    kw = env_kwargs_from_config(
        {"map_name": "rooms30", "robot": {"v_max": 0.8}, "uv": {"power_w": 100.0},
         "random_start_goal": True, "max_episode_steps": 500}
    )
    env = DisinfectNavEnv(**kw)
    assert env.robot_config.v_max == 0.8 and env.uv_config.power_w == 100.0
    assert env.max_episode_steps == 500 and env.grid.name == "rooms30"
    with pytest.raises(ValueError, match="'mapname'"):
        env_kwargs_from_config({"mapname": "x"})
    with pytest.raises(ValueError, match="'powerw'"):
        env_kwargs_from_config({"uv": {"powerw": 1.0}})
    with pytest.raises(ValueError):
        env_kwargs_from_config({"max_episode_steps": 0})
    with pytest.raises(ValueError):
        env_kwargs_from_config({"discrete": "yes"})


def test_cell_size_units():
    grid = open_grid(8, 12, cell_size=0.5)
    env = DisinfectNavEnv(grid=grid, robot={"a_max": math.inf})
    env.reset(seed=0)
    assert env.clearance == pytest.approx(0.8) and env.radius == pytest.approx(0.6)
    for _ in range(10):
        env.step(np.array([1.0, 0.0]))
    # 0.5 m/s for 1 s = 0.5 m = 1 cell
    assert env.trajectory[-1, 0] - 1.5 == pytest.approx(1.0, abs=1e-9)


# ----------------------------------------------------------------------------- distance field
def test_geodesic_field_open_map_is_octile():
    occ = np.zeros((5, 7), dtype=np.int8)
    f = geodesic_distance_field(occ, (0.5, 0.5))
    r, c = np.mgrid[0:5, 0:7]
    octile = np.maximum(r, c) + (math.sqrt(2) - 1) * np.minimum(r, c)
    np.testing.assert_allclose(f, octile, atol=1e-12)


def test_geodesic_field_no_corner_cutting_and_walls():
    # . # .      goal at (0,0); cell (1,1) is diagonal to it past two obstacle corners
    # # . .      -> unreachable (both side cells blocked); (0,2) via the right column
    occ = np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]], dtype=np.int8)
    f = geodesic_distance_field(occ, (0.5, 0.5))
    assert f[0, 0] == 0.0
    assert np.isinf(f[1, 1]) and np.isinf(f[0, 1]) and np.isinf(f[1, 0])
    # a wall with a gap forces a detour: U shape
    occ = np.zeros((4, 5), dtype=np.int8)
    occ[0:3, 2] = 1
    f = geodesic_distance_field(occ, (0.5, 0.5))
    # (0,0) -> (3,2) around the wall: the diagonal (2,1)->(3,2) would cut the corner of the
    # blocked (2,2), so 3 + sqrt(2); the same again down to (0,4)
    assert f[0, 4] == pytest.approx(6 + 2 * math.sqrt(2), abs=1e-12)
    assert f[0, 4] == pytest.approx(_brute_force(occ, (0, 0), (0, 4)), abs=1e-12)


def _brute_force(occ, src, dst):
    import heapq

    h, w = occ.shape
    dist = {src: 0.0}
    pq = [(0.0, src)]
    while pq:
        d, (r, c) = heapq.heappop(pq)
        if (r, c) == dst:
            return d
        if d > dist[(r, c)]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr == dc == 0:
                    continue
                rr, cc = r + dr, c + dc
                if not (0 <= rr < h and 0 <= cc < w) or occ[rr, cc]:
                    continue
                if dr and dc and (occ[r + dr, c] or occ[r, c + dc]):
                    continue
                nd = d + (math.sqrt(2) if dr and dc else 1.0)
                if nd < dist.get((rr, cc), math.inf):
                    dist[(rr, cc)] = nd
                    heapq.heappush(pq, (nd, (rr, cc)))
    return math.inf


def test_geodesic_field_matches_brute_force_on_paper20():
    grid = builtin_maps()["paper20"]
    f = geodesic_distance_field(grid.occupancy, (19.5, 19.5))
    for r, c in [(0, 0), (5, 7), (12, 3), (19, 0), (9, 15)]:
        if grid.occupancy[r, c] == 0:
            assert f[r, c] == pytest.approx(_brute_force(grid.occupancy, (19, 19), (r, c)))


def test_info_turns_equal_metrics_trajectory_turns_at_episode_end():
    """info['turns'] on the last step is the trajectory rule (docs/design.md "Metrics") of the
    whole trajectory."""
    for seed in range(3):
        env = DisinfectNavEnv(map_name="paper20", max_episode_steps=400)
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        done = False
        while not done:
            a = np.array([0.8, rng.uniform(-1, 1)], dtype=np.float32)
            _, _, term, trunc, info = env.step(a)
            done = term or trunc
        assert info["turns"] == trajectory_turns(np.asarray(env.trajectory))
        assert info["turns"] > 0


# ----------------------------------------------------------------------------- discrete reverse
def test_discrete_reverse_drives_backwards_exactly():
    i = DISCRETE_ACTION_NAMES.index("reverse")
    env = DisinfectNavEnv(grid=open_grid(), discrete=True, robot={"a_max": math.inf})
    env.reset(seed=0, options={"start": (6.5, 4.5, 0.0)})
    for k in range(1, 21):
        _, _, _, _, info = env.step(i)
        # free motion is forward Euler: 0.5 v_max backwards, 0.025 m per 0.1 s step
        assert info["pose"][0] == pytest.approx(6.5 - 0.025 * k, abs=1e-9)
        assert info["pose"][1] == pytest.approx(4.5, abs=1e-12)
    assert env.speeds[-1] == pytest.approx(-0.25, abs=1e-9)
    # a robot that cannot reverse stops instead
    env = DisinfectNavEnv(grid=open_grid(), discrete=True,
                          robot={"a_max": math.inf, "reverse": False})
    env.reset(seed=0, options={"start": (6.5, 4.5, 0.0)})
    _, _, _, _, info = env.step(i)
    assert tuple(info["pose"][:2]) == (6.5, 4.5)


# ----------------------------------------------------------------------------- minimal info
@pytest.mark.parametrize("discrete", [False, True])
def test_minimal_info_per_step_and_full_info_at_episode_end(discrete):
    kw = dict(map_name="paper20", discrete=discrete, max_episode_steps=120,
              lidar={"noise_std_m": 0.02})
    full = DisinfectNavEnv(**kw)
    lean = DisinfectNavEnv(minimal_info=True, **kw)
    o1, i1 = full.reset(seed=3)
    o2, i2 = lean.reset(seed=3)
    assert set(i2) == set(MINIMAL_INFO_KEYS)
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = full.action_space.sample() if not discrete else int(rng.integers(8))
        if not discrete:
            a = rng.uniform(-1, 1, 2)
        o1, r1, te1, tr1, i1 = full.step(a)
        o2, r2, te2, tr2, i2 = lean.step(a)
        assert np.array_equal(o1, o2) and r1 == r2 and (te1, tr1) == (te2, tr2)
        if te1 or tr1:
            break
        assert set(i2) == set(MINIMAL_INFO_KEYS)
        assert all(i2[k] == i1[k] for k in MINIMAL_INFO_KEYS)
    assert te1 or tr1
    assert set(i2) == set(i1)  # the full dict at the episode end, unchanged
    for k in i1:
        assert np.array_equal(i1[k], i2[k]), k


# ----------------------------------------------------------------------------- observations
def test_goal_distance_is_metres_over_a_fixed_constant():
    for cell in (1.0, 0.5):
        env = DisinfectNavEnv(grid=open_grid(cell_size=cell))
        obs, _ = env.reset(seed=0)
        i = env.observation_names.index("goal_distance")
        assert obs[i] == pytest.approx(9.0 * cell / 20.0, abs=1e-6)


def test_geodesic_direction_points_round_the_wall():
    occ = np.zeros((9, 12), dtype=np.int8)
    occ[:7, 6] = 1  # a wall with a gap at the top (rows 7, 8)
    grid = GridMap.from_array(occ, start=(3.5, 2.5), goal=(9.5, 2.5))
    env = DisinfectNavEnv(grid=grid, geodesic_observation=True)
    obs, _ = env.reset(seed=0, options={"heading": 0.0})
    names = env.observation_names
    assert names[-3:] == ["geodesic_distance", "geodesic_dir_sin", "geodesic_dir_cos"]
    assert env.observation_space.shape == (len(names),) and env.observation_space.contains(obs)
    v = dict(zip(names, obs))
    assert v["goal_bearing_cos"] == pytest.approx(1.0)  # straight through the wall
    assert v["geodesic_dir_sin"] > 0.7  # the way is up, to the gap
    assert v["geodesic_distance"] * 20.0 == pytest.approx(env.distance_field[2, 3], abs=1e-5)
    assert v["geodesic_distance"] > v["goal_distance"]
    # in open space along a row the geodesic way is the straight one
    env = DisinfectNavEnv(grid=open_grid(), geodesic_observation=True)
    obs, _ = env.reset(seed=0, options={"heading": 0.0})
    v = dict(zip(env.observation_names, obs))
    assert v["geodesic_dir_cos"] == pytest.approx(1.0, abs=1e-6)
    assert v["geodesic_dir_sin"] == pytest.approx(0.0, abs=1e-6)


# ----------------------------------------------------------------------------- failed reset
def test_failed_reset_leaves_the_env_exactly_as_it_was():
    occ = np.zeros((5, 9), dtype=np.int8)
    occ[:, 4] = 1
    walled = GridMap.from_array(occ, start=(1.5, 1.5), goal=(2.5, 3.5))
    env = DisinfectNavEnv(map_name="paper20", lidar={"noise_std_m": 0.02})
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.array([0.5, 0.2]))
    twin = copy.deepcopy(env)
    before = (env.grid, env.max_episode_steps, env.lidar, env.dose_model, env.start, env.goal)
    bad = [
        dict(seed=5, options={"map": walled, "goal": (7.5, 1.5)}),  # unreachable
        dict(seed=6, options={"map": "rooms30", "start": (0.0, 0.0)}),  # in the wall
        dict(options={"goal": (1e6, 1.0)}),
        dict(options={"start": "1,1"}),
        dict(options={"map": "no-such-map"}),
    ]
    for kw in bad:
        with pytest.raises((ValueError, FileNotFoundError)):
            env.reset(**kw)
        assert (env.grid, env.max_episode_steps, env.lidar, env.dose_model, env.start,
                env.goal) == before
    # the episode, random generator included (lidar noise), goes on as if nothing happened
    for _ in range(20):
        a = np.array([0.7, -0.1])
        o1, r1, te1, tr1, i1 = env.step(a)
        o2, r2, te2, tr2, i2 = twin.step(a)
        assert np.array_equal(o1, o2) and r1 == r2
        assert np.array_equal(i1["pose"], i2["pose"])


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("opts, name", [
    ({"start": "1,1"}, "start"),
    ({"start": None, "goal": "a"}, "goal"),
    ({"heading": "north"}, "heading"),
    ({"heading": 1j}, "heading"),
    ({"start": [1 + 1j, 2]}, "start"),
    ({"heading": float("nan")}, "heading"),
])
def test_bad_reset_options_name_the_argument(opts, name):
    env = DisinfectNavEnv()
    with pytest.raises(ValueError, match=name):
        env.reset(seed=0, options=opts)


@pytest.mark.parametrize("bad", [np.array([1 + 1j, 0]), [1j, 0], (0.5, "a"), None])
def test_complex_and_non_numeric_actions_raise(bad):
    env = DisinfectNavEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(bad)


@pytest.mark.parametrize("name", ["goal_tolerance_m", "turns_every", "max_episode_steps",
                                  "time_limit_s", "horizon_factor", "render_px_per_cell",
                                  "discrete", "minimal_info", "geodesic_observation"])
@pytest.mark.parametrize("value", ["1", "abc", None, 1j])
def test_strings_or_none_for_numeric_kwargs_name_the_argument(name, value):
    if value is None and name in ("max_episode_steps", "time_limit_s"):
        return  # None is their documented default
    with pytest.raises(ValueError, match=name):
        DisinfectNavEnv(**{name: value})


@pytest.mark.parametrize("table, key", [("robot", "v_max"), ("robot", "radius_m"),
                                        ("world", "physics_dt"), ("lidar", "n_rays"),
                                        ("reward", "goal"), ("reward", "contact")])
@pytest.mark.parametrize("value", ["1", None])
def test_bad_config_fields_name_the_field(table, key, value):
    with pytest.raises(ValueError, match=key):
        DisinfectNavEnv(**{table: {key: value}})


def test_tunnelling_configurations_rejected():
    with pytest.raises(ValueError, match="tunnelling limit"):
        DisinfectNavEnv(robot={"v_max": 1000.0})
    for dt in (2.0, 3.0, 4.0):
        with pytest.raises(ValueError, match="physics_dt"):
            DisinfectNavEnv(world={"physics_dt": dt, "control_dt": dt})
    with pytest.raises(ValueError, match="tunnelling"):
        env_kwargs_from_config({"robot": {"v_max": 1000.0}})


# ----------------------------------------------------------------------------- options
def test_every_option_declared_once_and_documented():
    import inspect

    names = EnvOptions.names()
    sig = inspect.signature(DisinfectNavEnv.__init__)
    for f in dataclasses.fields(EnvOptions):
        assert f.metadata["doc"].strip(), f.name
        assert f"``{f.name}``" in DisinfectNavEnv.__doc__, f.name
        assert f.name in sig.parameters, f.name
        assert sig.parameters[f.name].default == f.default
    # the [env] table accepts exactly the options
    assert env_kwargs_from_config({k: getattr(EnvOptions(), k) for k in names})
    with pytest.raises(TypeError, match="'max_steps'"):
        DisinfectNavEnv(max_steps=10)
    with pytest.raises(ValueError, match="'max_steps'"):
        env_kwargs_from_config({"max_steps": 10})


# ----------------------------------------------------------------------------- fuzz
_any_scalar = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                        st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=4),
                        st.complex_numbers(allow_nan=False, allow_infinity=False))
_any_value = st.one_of(_any_scalar, st.lists(_any_scalar, max_size=4),
                       st.tuples(_any_scalar, _any_scalar))


@pytest.fixture(scope="module")
def fuzz_envs():
    return DisinfectNavEnv(), DisinfectNavEnv(discrete=True)


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(action=_any_value, opts=st.dictionaries(st.sampled_from(["start", "goal", "heading"]),
                                               _any_value, max_size=3))
def test_fuzz_actions_and_reset_options(fuzz_envs, action, opts):
    """Arbitrary actions and reset options: a step / reset, or a ValueError, nothing else."""
    for env in fuzz_envs:
        try:
            env.reset(seed=0, options=opts)
        except ValueError:
            env.reset(seed=0)
        try:
            env.step(action)
        except ValueError:
            pass


def test_step_info_dose_sufficiency_is_the_results_column():
    """info["dose_sufficiency"] (README's first snippet reads it) is the mean over the faces of
    min(H, H_target) / H_target, computed here by hand from the dose model's doses."""
    env = gym.make("DisinfectNav-v0", map_name="paper20")
    _, info = env.reset(seed=0)
    assert info["dose_sufficiency"] == 0.0
    model = env.unwrapped.dose_model
    h_t = model.uv.target_dose
    for _ in range(100):
        _, _, te, tr, info = env.step(env.action_space.sample())
        by_hand = sum(min(h, h_t) / h_t for h in model.dose.tolist()) / model.n_targets
        assert info["dose_sufficiency"] == pytest.approx(by_hand, rel=1e-12, abs=1e-15)
        assert info["coverage"] <= info["dose_sufficiency"] <= 1.0
        if te or tr:
            break
    assert info["dose_sufficiency"] > 0.0
    empty = DisinfectNavEnv(grid=open_grid())  # no obstacle, no face: 1.0, as coverage
    _, info = empty.reset(seed=0)
    assert empty.dose_model.n_targets == 0
    assert info["dose_sufficiency"] == info["coverage"] == 1.0


def test_docstring_reward_weights_are_reward_configs_defaults():
    """Every ``w_<x> = <number>`` the env's docstring quotes (Rewards and Version History) is
    RewardConfig's default, not the learner's training reward."""
    import re

    fields = {"w_p": "progress", "w_c": "coverage", "w_x": "collision", "w_k": "contact",
              "w_q": "proximity", "w_t": "time", "w_g": "goal", "gamma": "discount"}
    # "w_x = 2" or a change "w_x 2 -> 5" (whose last value must be the default)
    quoted = re.findall(r"\b(w_[a-z]|gamma) (?:= )?([0-9.]+(?: -> [0-9.]+)*)",
                        DisinfectNavEnv.__doc__)
    assert {k for k, _ in quoted} == set(fields)
    for k, v in quoted:
        assert float(v.split(" -> ")[-1].rstrip(".")) == getattr(RewardConfig(), fields[k]), (k, v)


@pytest.mark.parametrize("preset", ["paper", "turtlebot3-burger", "turtlebot3-waffle-pi"])
def test_robot_presets_build_the_pymunk_body_of_their_size(preset):
    from disinfect_env.world import ROBOT_PRESETS

    env = gym.make("DisinfectNav-v0", map_name="ward200", robot=preset)
    env.reset(seed=0)
    u = env.unwrapped
    robot = ROBOT_PRESETS[preset]
    assert u.world.robot == robot
    # pymunk's own circle: the preset's radius in cells of the 0.1 m map
    assert u.world.shape.radius == pytest.approx(robot.radius_m / u.grid.cell_size)
    env.step(env.action_space.sample())
    env.close()


def test_min_clearance_through_the_box_index_equals_every_box_tested():
    """On a map with many boxes each step's clearance tests the boxes near the step:
    info["min_clearance"] is still the minimum over the whole trajectory against every box,
    bit for bit."""
    from disinfect_env.geometry import seg_boxes_distance_nb
    from disinfect_env.maps import random_blocks

    grid = random_blocks(60, 60, 0.2, rng=np.random.default_rng(3), max_block=3)
    assert len(grid.boxes) > 64
    env = gym.make("DisinfectNav-v0").unwrapped
    rng = np.random.default_rng(1)
    for episode in range(3):
        env.reset(seed=episode, options={"map": grid})
        assert env._clear_index is not None
        for _ in range(300):
            _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            if term or trunc:
                break
        traj = env._traj[: env._n + 1]
        boxes = np.ascontiguousarray(grid.boxes, dtype=np.float64)
        brute = min(seg_boxes_distance_nb(a[0], a[1], b[0], b[1], boxes)
                    for a, b in zip(traj[:-1], traj[1:], strict=True))
        brute = min(brute, seg_boxes_distance_nb(*traj[0], *traj[0], boxes))
        assert info["min_clearance"] == brute * grid.cell_size
    env.close()


def test_cost_and_proximity_follow_the_step_not_the_minimum_on_large_maps():
    """Regression: on a map with many boxes, once the robot had come within the clearance,
    every later step cost 1 and paid the proximity penalty (the step's distance was capped
    at the minimum so far). Each step's cost and proximity term are those of the step's own
    distance, against every box, on a large map as on a small one."""
    from disinfect_env.envs.helpers import _intrusion
    from disinfect_env.geometry import seg_boxes_distance_nb
    from disinfect_env.maps import random_blocks

    for grid in (random_blocks(60, 60, 0.2, rng=np.random.default_rng(3), max_block=3),
                 builtin_maps()["paper20"]):
        env = gym.make("DisinfectNav-v0").unwrapped
        boxes = np.ascontiguousarray(grid.boxes, dtype=np.float64)
        indexed = len(boxes) > 64
        cfg = env.reward_config
        near = far = 0
        for episode in range(4):
            env.reset(seed=episode, options={"map": grid})
            assert (env._clear_index is not None) == indexed
            rng = np.random.default_rng(episode)
            for k in range(400):
                px, py = env._x, env._y
                # drive ahead, then back off and turn: near a wall, then away from it
                a = [1.0, 0.0] if k % 80 < 50 else [-1.0, float(rng.uniform(-1, 1))]
                _, _, term, trunc, info = env.step(np.array(a, dtype=np.float32))
                seg = seg_boxes_distance_nb(px, py, env._x, env._y, boxes)
                touching = env.world.contacts.touching > 0
                expected = 1.0 if (touching or seg <= env.clearance) else 0.0
                assert info["cost"] == expected
                gap_m = (seg - env.radius) * env.cell_size
                prox = -cfg.proximity * env.world.control_dt * _intrusion(
                    gap_m, cfg.proximity_margin_m)
                assert info["reward_proximity"] == prox
                if term or trunc:
                    break
                near += expected == 1.0
                far += expected == 0.0 and info["min_clearance"] <= env.clearance * env.cell_size
        # steps clear of the walls after the robot had been within the clearance occur
        assert near >= 5 and far >= 5, (near, far)
        env.close()


def test_a_reset_on_the_same_map_restarts_its_world_with_the_same_bits():
    """A reset on the map already loaded restarts the pymunk world (World.restart) instead
    of rebuilding its obstacles: each episode equals a new env's on that map and seed, bit
    for bit, also right after an episode that ended in contact."""
    from disinfect_env.maps import random_blocks

    grid = random_blocks(40, 40, 0.3, rng=np.random.default_rng(2))
    env = gym.make("DisinfectNav-v0", random_start_goal=True,
                   terminate_on_collision=False).unwrapped
    env.reset(seed=0, options={"map": grid})
    world = env.world
    rng = np.random.default_rng(5)
    ended_touching = 0
    for episode in range(6):
        for _ in range(150):  # full speed ahead, gently turning: into a wall, and kept there
            a = np.array([1.0, rng.uniform(-0.2, 0.2)], dtype=np.float32)
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
        ended_touching += env.world.touching
        seed = 100 + episode
        o1, i1 = env.reset(seed=seed)
        assert env.world is world  # restarted, not rebuilt
        new = gym.make("DisinfectNav-v0", random_start_goal=True,
                       terminate_on_collision=False).unwrapped
        o2, i2 = new.reset(seed=seed, options={"map": grid})
        assert o1.tobytes() == o2.tobytes() and _info_bytes(i1) == _info_bytes(i2)
        for a in rng.uniform(-1, 1, (80, 2)).astype(np.float32):
            s1, s2 = env.step(a), new.step(a)
            assert s1[0].tobytes() == s2[0].tobytes() and s1[1:4] == s2[1:4]
            assert _info_bytes(s1[4]) == _info_bytes(s2[4])
            if s1[2] or s1[3]:
                break
        new.close()
    assert ended_touching >= 1
    env.reset(seed=1, options={"map": "paper20"})
    assert env.world is not world  # another map: a new world
    env.close()
