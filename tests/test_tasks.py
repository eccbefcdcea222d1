"""The registered tasks by difficulty (disinfect_env.tasks): what each id builds, the
train/test seed split, and the Dict observation (observation_mode="dict")."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import disinfect_env  # noqa: F401  (registers the ids)
from disinfect_env.envs import DisinfectNavEnv
from disinfect_env.maps import GENERATORS, builtin_maps
from disinfect_env.tasks import TASKS, TEST_SPLIT_OFFSET, split_seed

GENERATED = {"DisinfectNav-Blocks-v0": "blocks", "DisinfectNav-Maze-v0": "maze",
             "DisinfectNav-Rooms-v0": "rooms", "DisinfectNav-Ward-v0": "ward"}
FIXED = {"DisinfectNav-Paper20-v0": "paper20", "DisinfectNav-Rooms30-v0": "rooms30",
         "DisinfectNav-Ward200-v0": "ward200"}


def test_every_task_id_is_registered_and_every_builtin_map_has_one():
    assert set(TASKS) == set(GENERATED) | set(FIXED)
    assert set(FIXED.values()) == set(builtin_maps())
    assert set(GENERATED.values()) == set(GENERATORS)
    assert all(k in gym.registry for k in TASKS)


@pytest.mark.parametrize("env_id", sorted(GENERATED))
def test_generated_task_draws_the_generators_map_from_the_reset_seed(env_id):
    kind = GENERATED[env_id]
    env = gym.make(env_id)
    u = env.unwrapped
    _, info = env.reset(seed=7)
    # the map is the generator's first draw from np_random seeded with 7 (train split)
    expected = GENERATORS[kind](rng=np.random.default_rng(7))
    assert np.array_equal(u.grid.occupancy, expected.occupancy)
    first = (u.grid.content_hash(), u.start, u.goal)
    env.reset(seed=8)
    assert u.grid.content_hash() != first[0]
    env.reset(seed=7)
    assert (u.grid.content_hash(), u.start, u.goal) == first  # reproducible
    env.close()


@pytest.mark.parametrize("env_id", sorted(FIXED))
def test_fixed_map_task_keeps_its_map_and_draws_start_and_goal(env_id):
    env = gym.make(env_id)
    u = env.unwrapped
    env.reset(seed=0)
    grid = u.grid
    assert np.array_equal(grid.occupancy, builtin_maps()[FIXED[env_id]].occupancy)
    pairs = set()
    for s in range(3):
        env.reset(seed=s)
        assert u.grid is grid
        pairs.add((u.start, u.goal))
    assert len(pairs) == 3
    env.close()


def test_seed_split_train_and_test_draw_from_disjoint_seeds():
    train = gym.make("DisinfectNav-Blocks-v0")
    test = gym.make("DisinfectNav-Blocks-v0", seed_split="test")
    plain = gym.make("DisinfectNav-v0", random_maps="blocks", random_start_goal=True)
    for s in (0, 1, 12345):
        train.reset(seed=s)
        test.reset(seed=s)
        plain.reset(seed=TEST_SPLIT_OFFSET + s)
        a, b, c = (e.unwrapped for e in (train, test, plain))
        # test episode s is the generator seed 2**31 + s, never a train seed
        assert b.grid.content_hash() == c.grid.content_hash() and b.start == c.start
        assert a.grid.content_hash() != b.grid.content_hash()
    for bad in (-1, TEST_SPLIT_OFFSET, 2**40):
        for env in (train, test):
            with pytest.raises(ValueError, match="seed"):
                env.reset(seed=bad)
    assert split_seed(5, None) == 5 and split_seed(None, "test") is None
    with pytest.raises(ValueError, match="seed_split"):
        DisinfectNavEnv(seed_split="validation")


@pytest.mark.parametrize("geodesic", [False, True])
def test_dict_observation_passes_the_checker_and_holds_the_flat_entries(geodesic):
    kw = dict(map_name="paper20", geodesic_observation=geodesic, lidar={"noise_std_m": 0.0})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(DisinfectNavEnv(observation_mode="dict", **kw), skip_render_check=True)
    flat = DisinfectNavEnv(**kw)
    lean = DisinfectNavEnv(observation_mode="dict", **kw)
    o1, _ = flat.reset(seed=0)
    o2, _ = lean.reset(seed=0)
    assert set(lean.observation_space.spaces) == {"lidar", "goal", "robot"}
    rng = np.random.default_rng(0)
    names = flat.observation_names
    for _ in range(20):
        assert lean.observation_space.contains(o2)
        parts = {"lidar": [n for n in names if n.startswith("lidar_")],
                 "robot": ["speed_v", "speed_omega"],
                 "goal": [n for n in names if n.startswith(("goal_", "geodesic_"))]}
        for k, keys in parts.items():
            assert np.array_equal(o2[k], o1[[names.index(n) for n in keys]]), k
        a = rng.uniform(-1, 1, 2)
        o1, *_ = flat.step(a)
        o2, *_ = lean.step(a)
    assert lean.lidar_min_distance(o2) == flat.lidar_min_distance(o1)
    envs = gym.make_vec("DisinfectNav-Maze-v0", num_envs=2, observation_mode="dict")
    obs, _ = envs.reset(seed=0)
    assert obs["lidar"].shape == (2, 32) and obs["goal"].shape == (2, 3)
    envs.close()
