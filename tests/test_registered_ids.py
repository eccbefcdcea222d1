"""Every id the package registers: it builds, steps with ``minimal_info=True`` (alone and in
``gymnasium.make_vec``, sync and async), and keeps the minimal-info contract."""

import gymnasium as gym
import numpy as np
import pytest

import disinfect_env  # noqa: F401  (registers the ids)
from disinfect_env.envs import INFO_KEYS, MINIMAL_INFO_KEYS

IDS = sorted(k for k, s in gym.registry.items()
             if isinstance(s.entry_point, str) and s.entry_point.startswith("disinfect_env."))


def test_the_known_ids_are_registered():
    assert {"DisinfectNav-v0", "DisinfectNavDiscrete-v0", "DisinfectRoom-v0"} <= set(IDS)


@pytest.mark.parametrize("env_id", IDS)
def test_minimal_info_steps(env_id):
    env = gym.make(env_id, minimal_info=True)
    env.action_space.seed(0)
    _, info = env.reset(seed=0)
    assert set(info) == set(MINIMAL_INFO_KEYS)
    for _ in range(5):
        _, r, te, tr, info = env.step(env.action_space.sample())
        assert np.isfinite(r)
        if te or tr:
            assert set(INFO_KEYS) <= set(info)
            break
        assert set(info) == set(MINIMAL_INFO_KEYS)
        assert info["cost"] in (0.0, 1.0) and isinstance(info["is_success"], bool)
    env.close()


@pytest.mark.parametrize("mode", ["sync", "async"])
@pytest.mark.parametrize("env_id", IDS)
def test_minimal_info_under_make_vec(env_id, mode):
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode, minimal_info=True)
    envs.action_space.seed(0)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, *envs.single_observation_space.shape)
    for _ in range(3):
        obs, r, te, tr, infos = envs.step(envs.action_space.sample())
        assert np.isfinite(r).all() and envs.observation_space.contains(obs)
        assert {"is_success", "cost"} <= set(infos)
    envs.close()


def test_room_minimal_info_matches_the_full_run():
    """Same seed and actions: the lean room env gives the same observations, rewards and
    episode end as the full one, and its is_success/cost agree with the full info."""
    kw = dict(time_limit_s=3.0)
    full = gym.make("DisinfectRoom-v0", **kw)
    lean = gym.make("DisinfectRoom-v0", minimal_info=True, **kw)
    full.reset(seed=1)
    lean.reset(seed=1)
    rng = np.random.default_rng(1)
    while True:
        a = rng.uniform(-1, 1, 2)
        o1, r1, te1, tr1, i1 = full.step(a)
        o2, r2, te2, tr2, i2 = lean.step(a)
        assert np.array_equal(o1, o2) and r1 == r2 and (te1, tr1) == (te2, tr2)
        if te1 or tr1:
            break
        assert all(i2[k] == i1[k] for k in MINIMAL_INFO_KEYS)
    assert set(i2) == set(i1) and i2["room_coverage"] == i1["room_coverage"]


def test_the_package_docstring_lists_every_registered_id():
    assert set(disinfect_env.REGISTERED_IDS) == set(IDS)
    for env_id in IDS:
        assert f"``{env_id}``" in disinfect_env.__doc__, env_id
