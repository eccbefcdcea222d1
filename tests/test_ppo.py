"""PPO and DQN: train/predict smoke tests with tiny budgets (training to a useful policy is
bench/ppo_generalise.py's job), determinism, checkpoints, the job cache, bad params."""

import json
import threading

import numpy as np
import pytest

import agents.learners.ppo as ppo_mod
from agents.execution.rollout import rollout
from agents.learners.ppo import (
    POLICY_ENV_KWARGS,
    PPOConfig,
    load_ppo,
    policy_for_job,
    ppo_config,
    train_ppo,
)
from disinfect_env.maps import GridMap
from experiments.evaluate import make_env

TINY = dict(total_timesteps=256, n_envs=2, n_steps=64, batch_size=64, n_epochs=1,
            eval_every=0, eval_episodes=1, max_episode_steps=60, net_arch=(16, 16))


@pytest.fixture(scope="module")
def small_map():
    occ = np.zeros((6, 6), dtype=int)
    occ[2:4, 2:4] = 1
    return GridMap.from_array(occ, start=(0.5, 0.5), goal=(5.5, 5.5))


def params(policy):
    return np.concatenate([p.detach().numpy().ravel() for p in policy.model.policy.parameters()])


def test_train_predict_and_checkpoint(small_map, tmp_path):
    ckpt = tmp_path / "ppo.zip"
    policy, curve = train_ppo(small_map, seed=1, checkpoint=str(ckpt), **TINY)
    n = policy.model.num_timesteps
    assert curve["timesteps"] == [n] and n >= 256
    assert 0.0 <= curve["success_rate"][0] <= 1.0
    assert policy.env_kwargs == POLICY_ENV_KWARGS
    env = make_env(small_map, {}, max_episode_steps=60, **policy.env_kwargs)
    ep = rollout(env, policy, seed=0)
    assert ep.steps == 60 or ep.terminated
    for f in ("policy.json", "policy.pt", "curve.json"):  # the policy format, no pickle
        assert (tmp_path / f).exists(), f
    assert not (tmp_path / "ppo.zip").exists()
    assert json.loads((tmp_path / "policy.json").read_text())["env_kwargs"] == POLICY_ENV_KWARGS
    loaded = load_ppo(str(ckpt))
    assert loaded.env_kwargs == policy.env_kwargs
    obs, _ = env.reset(seed=0)
    a1, _ = policy.predict(obs, deterministic=True)
    a2, _ = loaded.predict(obs, deterministic=True)
    assert np.array_equal(a1, a2)
    assert env.action_space.contains(a1.astype(np.float32))
    # the frozen normalisation is the VecNormalize statistics: (obs - mean) / sqrt(var + eps)
    z = policy.normalize(obs)
    expect = np.clip((obs - policy.obs_mean) / np.sqrt(policy.obs_var + policy.epsilon),
                     -policy.clip_obs, policy.clip_obs)
    assert np.allclose(z, expect, atol=1e-6)


def test_shielded_policy_trains_with_the_filter_and_saves_it(small_map, tmp_path):
    from agents.learners.shield import ShieldWrapper

    made = []
    orig = ppo_mod._env_factory

    def spy(grid, env_config, cfg, rank, discrete=False):
        make = orig(grid, env_config, cfg, rank, discrete)
        return lambda: made.append(make()) or made[-1]

    ppo_mod._env_factory = spy
    try:
        policy, _ = train_ppo(small_map, seed=1, shield=True, checkpoint=str(tmp_path / "ppo.zip"),
                              **TINY)
    finally:
        ppo_mod._env_factory = orig
    assert made and all(isinstance(m.env, ShieldWrapper) for m in made)  # Monitor(Shield(env))
    assert policy.shield == made[0].env.shield
    loaded = load_ppo(str(tmp_path / "ppo.zip"))
    assert json.loads((tmp_path / "policy.json").read_text())["shield"] is not None
    assert loaded.shield == policy.shield
    assert loaded.recovery is not None and loaded.recovery.to_json() == policy.recovery.to_json()
    env = make_env(small_map, {}, max_episode_steps=60, **policy.env_kwargs)
    obs, _ = env.reset(seed=0)
    loaded.recovery = policy.recovery = None  # the plain filter (recovery: test_shield.py)
    for _ in range(20):
        a, _ = loaded.predict(obs)
        raw, _ = loaded.model.predict(loaded.normalize(obs), deterministic=True)
        assert np.array_equal(a, policy.shield.filter(obs, raw))  # predict = filter(model)
        assert np.array_equal(a, policy.predict(obs)[0])
        obs, *_ = env.step(a)
    # saving an unshielded policy over it leaves no stale shield
    loaded.shield = None
    loaded.save(str(tmp_path / "ppo.zip"))
    assert load_ppo(str(tmp_path)).shield is None and load_ppo(str(tmp_path)).recovery is None
    # without shield_recovery the policy has the filter only
    plain, _ = train_ppo(small_map, seed=1, shield=True, shield_recovery=False, **TINY)
    assert plain.shield is not None and plain.recovery is None


def test_same_seed_same_model(small_map):
    m1, c1 = train_ppo(small_map, seed=3, **TINY)
    m2, c2 = train_ppo(small_map, seed=3, **TINY)
    m3, _ = train_ppo(small_map, seed=4, **TINY)
    assert np.array_equal(params(m1), params(m2))
    assert c1["success_rate"] == c2["success_rate"] and c1["timesteps"] == c2["timesteps"]
    assert not np.array_equal(params(m1), params(m3))


def test_generalist_trains_on_random_maps_only():
    made = []
    orig = ppo_mod._env_factory

    def spy(grid, env_config, cfg, rank, discrete=False):
        made.append(grid)
        return orig(grid, env_config, cfg, rank, discrete)

    ppo_mod._env_factory = spy
    try:
        policy, curve = train_ppo(None, seed=0, **TINY)
    finally:
        ppo_mod._env_factory = orig
    assert made == [None, None]  # both envs draw random maps
    env = policy.model.get_env()
    assert env is None or env.num_envs == 2
    assert len(curve["timesteps"]) == 1


def test_policy_for_job_trains_once_and_caches(small_map, tmp_path, monkeypatch):
    calls = []
    orig = ppo_mod.train_ppo

    def counting(*a, **k):
        calls.append(1)
        return orig(*a, **k)

    monkeypatch.setattr(ppo_mod, "train_ppo", counting)
    out = []

    def job(seed):
        out.append(policy_for_job(grid=small_map, env_config={"map_name": "paper20"},
                                  seed=seed, params=dict(TINY), artifacts_dir=str(tmp_path)))

    threads = [threading.Thread(target=job, args=(s,)) for s in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(calls) == 1 and len(out) == 3
    times = sorted(meta["train_time_s"] for _, meta in out)
    assert times[0] == 0.0 and times[1] == 0.0 and times[2] > 0.0
    for _, meta in out:
        assert meta["env_kwargs"] == POLICY_ENV_KWARGS
        assert meta["learning_curve"]["timesteps"]
    env = make_env(small_map, {}, max_episode_steps=60, **out[0][1]["env_kwargs"])
    obs, _ = env.reset(seed=0)
    acts = [pol.predict(obs)[0] for pol, _ in out]
    assert all(np.array_equal(acts[0], a) for a in acts)
    # a different configuration is a different policy
    policy_for_job(grid=small_map, env_config={}, seed=0, params={**TINY, "seed": 1},
                   artifacts_dir=str(tmp_path))
    assert len(calls) == 2
    # a pretrained checkpoint is loaded, not trained
    (d,) = [p for p in tmp_path.iterdir() if p.is_dir()][:1]
    pol, meta = policy_for_job(grid=small_map, env_config={}, seed=0,
                               params={"pretrained": str(d / "ppo.zip")}, artifacts_dir=None)
    assert len(calls) == 2 and meta["train_time_s"] == 0.0


def test_penalty_warmup_scales_the_training_penalties(small_map, monkeypatch):
    from disinfect_env.envs import DisinfectNavEnv, RewardConfig

    cfg = PPOConfig(total_timesteps=1000, penalty_warmup=0.5, penalty_start=0.2)
    assert ppo_mod.penalty_scale(cfg, 0) == pytest.approx(0.2)
    assert ppo_mod.penalty_scale(cfg, 250) == pytest.approx(0.6)
    assert ppo_mod.penalty_scale(cfg, 500) == 1.0 == ppo_mod.penalty_scale(cfg, 900)
    assert ppo_mod.penalty_scale(PPOConfig(penalty_warmup=0.0), 0) == 1.0
    seen = set()
    orig = DisinfectNavEnv.reward_terms

    def spy(self, ev):
        c = self.reward_config
        seen.add((round(c.collision, 9), round(c.contact, 9), round(c.proximity, 9)))
        return orig(self, ev)

    monkeypatch.setattr(DisinfectNavEnv, "reward_terms", spy)
    # two rollouts of 2 x 64 steps: scale 0 at step 0, 0.5 at step 128 (warm-up 256 steps)
    train_ppo(small_map, seed=0, **{**TINY, "penalty_warmup": 1.0, "penalty_start": 0.0})
    task = RewardConfig()  # the evaluation envs keep the task's reward
    full = ppo_mod.TRAIN_REWARD  # the training envs' reward at the end of the warm-up
    train_seen = {s for s in seen if s != (task.collision, task.contact, task.proximity)}
    assert train_seen == {(0.0, 0.0, 0.0), (round(0.5 * full["collision"], 9),
                                            round(0.5 * full["contact"], 9),
                                            round(0.5 * full["proximity"], 9))}


def test_bad_parameters():
    with pytest.raises(TypeError, match="unknown parameter.*'nope'.*valid: total_timesteps"):
        ppo_config(nope=1)
    with pytest.raises(ValueError, match="total_timesteps"):
        PPOConfig(total_timesteps=0)
    with pytest.raises(ValueError, match="gamma"):
        PPOConfig(gamma=1.5)
    with pytest.raises(ValueError, match="train_maps"):
        PPOConfig(train_maps=("caves",))
    with pytest.raises(ValueError, match="learning_rate"):
        PPOConfig(learning_rate="fast")
    with pytest.raises(ValueError, match="penalty_warmup"):
        PPOConfig(penalty_warmup=1.5)
    with pytest.raises(ValueError, match="unknown key 'nope' in PPOConfig.train_reward"):
        PPOConfig(train_reward={"nope": 1.0})
    with pytest.raises(ValueError, match="RewardConfig.collision must be finite and >= 0"):
        PPOConfig(train_reward={"collision": -1.0})
    with pytest.raises(ValueError, match="RewardConfig.contact must be a real number"):
        PPOConfig(train_reward={"contact": "high"})
    with pytest.raises(ValueError, match="PPOConfig.train_reward must be a RewardConfig or a dict"):
        PPOConfig(train_reward=5)
    with pytest.raises(ValueError, match="log_std_init"):
        PPOConfig(log_std_init=float("nan"))
    with pytest.raises(ValueError, match="PPOConfig.shield must be a bool"):
        PPOConfig(shield="yes")
    with pytest.raises(ValueError, match="shield_side_margin_m"):
        PPOConfig(shield_side_margin_m=-0.05)
    with pytest.raises(FileNotFoundError):
        load_ppo("/nonexistent/ppo.zip")


def test_dqn_smoke(tmp_path):
    from agents.learners.dqn import DQNConfig, dqn_config, load_dqn, train_dqn
    from disinfect_env.envs import DisinfectNavEnv

    pol = train_dqn(seed=0, total_timesteps=300, learning_starts=100, buffer_size=1000,
                    batch_size=32, target_update_interval=100, max_episode_steps=50,
                    net_arch=(16, 16), checkpoint=str(tmp_path / "dqn.zip"))
    env = DisinfectNavEnv(max_episode_steps=50, **pol.env_kwargs)
    assert env.discrete
    obs, _ = env.reset(seed=0)
    a, _ = pol.predict(obs)
    assert env.action_space.contains(int(a))
    loaded = load_dqn(str(tmp_path))
    assert int(loaded.predict(obs)[0]) == int(a)
    with pytest.raises(TypeError, match="'nope'"):
        dqn_config(nope=1)
    with pytest.raises(ValueError, match="gamma"):
        DQNConfig(gamma=2.0)


@pytest.mark.parametrize("case", ["curve_evaluations", "long_final_evaluation"])
def test_train_ppo_returns_within_its_time_budget(small_map, case):
    """time_budget_s covers set-up, training and every evaluation (the issue: 656 s for a 600 s
    budget, the final evaluation ran past it). The first case evaluates often; the second has
    one long final evaluation (8 tasks of up to 3000 steps) that training must leave time for
    or that is cut at the deadline."""
    import time

    import stable_baselines3  # noqa: F401  (imported before the clock: not what is tested)
    import torch  # noqa: F401

    budget = 5.0
    kw = dict(TINY, total_timesteps=10**7, time_budget_s=budget)
    if case == "curve_evaluations":
        kw.update(eval_every=512, eval_episodes=2)
    else:
        kw.update(eval_every=0, eval_episodes=8, max_episode_steps=3000)
    t = time.perf_counter()
    _, curve = train_ppo(small_map, seed=0, **kw)
    wall = time.perf_counter() - t
    assert wall <= budget + 1.0, f"{wall:.2f} s for a {budget} s budget"
    assert 0 < curve["timesteps"][-1] < 10**7  # it trained, and stopped for the budget
    assert len(curve["episodes"]) == len(curve["timesteps"])
    assert all(0 <= n <= kw["eval_episodes"] for n in curve["episodes"])
