"""DisinfectNavEnv: API checkers, determinism, cloning, action validation, metrics, rewards."""

import copy
import math
import pickle
import subprocess
import sys
import tracemalloc
import warnings

import gymnasium as gym
import numpy as np
import pytest

import disinfect_env  # noqa: F401  (registers the ids)
from disinfect_env.env import (
    _TURN_RAD,
    DISCRETE_ACTION_NAMES,
    DISCRETE_ACTIONS,
    INFO_KEYS,
    OBSERVATION_NAMES,
    DisinfectNavEnv,
    RewardConfig,
    _trajectory_turns,
    env_kwargs_from_config,
    geodesic_distance_field,
    observation_names,
)
from disinfect_env.maps import GridMap, builtin_maps
from disinfect_env.metrics import TRAJ_RDP_TOL, path_clearance, path_length, trajectory_turns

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


@pytest.mark.parametrize("bad", [7, -1, 100, 1.5, np.nan, np.array([1, 2]), True, "x"])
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
        run(3000)  # warm-up: caches, buffers, numba dispatch
        before = tracemalloc.get_traced_memory()[0]
        n = 20_000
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
        terms = sum(info[f"reward_{t}"] for t in ("progress", "coverage", "collision", "time",
                                                   "goal"))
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
    costs, pens = [], []
    for _ in range(100):
        _, _, te, tr, info = env.step(np.array([1.0, 0.0]))
        costs.append(info["cost"])
        pens.append(info["reward_collision"])
    assert info["collisions"] == 1
    assert env.world.touching
    assert info["pose"][0] == pytest.approx(6.0 - 0.3, abs=2e-3)
    assert pens[-1] == -RewardConfig().collision and costs[-1] == 1.0
    assert info["min_clearance"] == pytest.approx(0.3, abs=0.013)
    # cost starts before contact: the safety distance 0.4 is crossed first
    first_cost = costs.index(1.0)
    first_pen = pens.index(-1.0)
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


def test_coverage_reward_sums_to_weighted_coverage():
    env = DisinfectNavEnv(map_name="paper20", reward={"coverage": 3.0})
    env.reset(seed=0, options={"start": (1.5, 3.5)})  # beside the block x in [2, 5]
    total = 0.0
    for _ in range(300):
        _, _, te, tr, info = env.step(np.array([0.2, 0.5]))
        total += info["reward_coverage"]
    assert info["coverage"] > 0
    assert total == pytest.approx(3.0 * info["coverage"], abs=1e-9)


def test_truncation_inside_env_and_default_length():
    env = DisinfectNavEnv()
    assert env.max_episode_steps == math.ceil(8 * 40 * 1.0 / (0.5 * 0.1))
    env = DisinfectNavEnv(max_episode_steps=5)
    env.reset(seed=0)
    for k in range(5):
        _, _, te, tr, _ = env.step(np.zeros(2))
        assert tr == (k == 4) and not te
    with pytest.raises(RuntimeError):
        env.step(np.zeros(2))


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
        DisinfectNavEnv(goal_tolerance=0.0)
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


def test_compiled_turns_equal_metrics_trajectory_turns():
    rng = np.random.default_rng(0)
    keep = np.zeros(3000, dtype=np.bool_)
    stack = np.zeros((3001, 2), dtype=np.int64)
    for t in range(240):
        n = int(rng.integers(1, 1500))
        kind = t % 4
        if kind == 0:  # random walk
            p = np.cumsum(rng.normal(size=(n, 2)) * rng.uniform(0.01, 0.3), 0)
        elif kind == 1:  # smooth wandering
            th = np.cumsum(rng.normal(size=n) * 0.1)
            p = np.cumsum(np.c_[np.cos(th), np.sin(th)] * 0.05, 0)
        elif kind == 2:  # grid moves with repeated points (stops)
            steps = rng.integers(-1, 2, size=(n // 3 + 1, 2)).astype(float) * 0.5
            p = np.repeat(np.cumsum(steps, 0), 3, axis=0)[:n]
        else:  # rounded: many exact collinear runs and duplicates
            p = np.round(np.cumsum(rng.normal(size=(n, 2)) * 0.05, 0), 1)
        p = np.ascontiguousarray(p)
        assert _trajectory_turns(p, TRAJ_RDP_TOL, _TURN_RAD, keep, stack) == trajectory_turns(p)
