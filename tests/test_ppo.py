"""PPO: train/predict smoke test with a tiny budget, determinism, checkpoints, bad params."""

import numpy as np
import pytest

from agents.evaluation import rollout
from agents.ppo import PPOConfig, load_ppo, ppo_config, train_ppo
from disinfect_env.maps import GridMap
from experiments.evaluate import make_env

TINY = dict(total_timesteps=256, n_envs=2, n_steps=64, batch_size=64, n_epochs=1,
            eval_every=0, eval_episodes=1, max_episode_steps=60)


@pytest.fixture(scope="module")
def small_map():
    occ = np.zeros((6, 6), dtype=int)
    occ[2:4, 2:4] = 1
    return GridMap.from_array(occ, start=(0.5, 0.5), goal=(5.5, 5.5))


def params(model):
    return np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()])


def test_train_predict_and_checkpoint(small_map, tmp_path):
    ckpt = tmp_path / "ppo.zip"
    model, curve = train_ppo(small_map, seed=1, checkpoint=str(ckpt), **TINY)
    assert curve["timesteps"] == [model.num_timesteps] and model.num_timesteps >= 256
    assert 0.0 <= curve["success_rate"][0] <= 1.0
    env = make_env(small_map, {}, max_episode_steps=60)
    ep = rollout(env, model, seed=0)
    assert ep.steps == 60 or ep.terminated
    loaded = load_ppo(str(ckpt))
    obs, _ = env.reset(seed=0)
    a1, _ = model.predict(obs, deterministic=True)
    a2, _ = loaded.predict(obs, deterministic=True)
    assert np.array_equal(a1, a2)
    assert env.action_space.contains(a1.astype(np.float32))


def test_same_seed_same_model(small_map):
    m1, c1 = train_ppo(small_map, seed=3, **TINY)
    m2, c2 = train_ppo(small_map, seed=3, **TINY)
    m3, _ = train_ppo(small_map, seed=4, **TINY)
    assert np.array_equal(params(m1), params(m2))
    assert c1 == c2
    assert not np.array_equal(params(m1), params(m3))


def test_bad_parameters():
    with pytest.raises(TypeError, match="unknown parameter.*'nope'.*valid: total_timesteps"):
        ppo_config(nope=1)
    with pytest.raises(ValueError, match="total_timesteps"):
        PPOConfig(total_timesteps=0)
    with pytest.raises(ValueError, match="gamma"):
        PPOConfig(gamma=1.5)
