"""DQN (Mnih et al. 2015, "Human-level control through deep reinforcement learning") on
DisinfectNavDiscrete-v0: the discrete-action baseline of the generalisation protocol.

stable-baselines3's DQN on the same task distribution as :mod:`agents.learners.ppo` (random maps of
``DQNConfig.train_maps``, random start/goal, the geodesic observation), with the discrete
action set of the env (``DISCRETE_ACTION_NAMES``, ``reverse`` included). No observation
normalisation is needed: every entry of the observation is bounded (lidar in [0, 1],
distances in [0, 5], sines and cosines). Evaluate it with ``agents.learners.ppo.evaluate_tasks`` and
the held-out task lists there, on an env built with ``discrete=True`` and the policy's
``env_kwargs``.
"""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass
from typing import Any

from agents.learners.ppo import POLICY_ENV_KWARGS, NormalizedPolicy, _write_json, load_ppo
from disinfect_env.checks import check_int, check_positive, check_real


@dataclass(frozen=True)
class DQNConfig:
    """Training settings (SB3 names for the DQN hyper-parameters).

    Attributes:
        total_timesteps: environment steps to train for.
        learning_rate, buffer_size, learning_starts, batch_size, gamma, train_freq,
            target_update_interval, exploration_fraction, exploration_final_eps: DQN
            hyper-parameters.
        net_arch: hidden layer sizes of the Q network.
        train_maps: generators to train on; env i uses ``train_maps[i % len]``.
        n_envs: parallel envs.
        max_episode_steps: training episode length.
        seed: training seed.
        time_budget_s: stop after this many wall-clock seconds (None: no limit).
        checkpoint: file to save the model to (``dqn.zip``; None: not saved).
    """

    total_timesteps: int = 300_000
    learning_rate: float = 5e-4
    buffer_size: int = 100_000
    learning_starts: int = 5_000
    batch_size: int = 128
    gamma: float = 0.99
    train_freq: int = 4
    target_update_interval: int = 2_000
    exploration_fraction: float = 0.2
    exploration_final_eps: float = 0.05
    net_arch: tuple[int, ...] = (128, 128)
    train_maps: tuple[str, ...] = ("blocks", "rooms")
    n_envs: int = 2
    max_episode_steps: int | None = 1500
    seed: int = 0
    time_budget_s: float | None = None
    checkpoint: str | None = None

    def __post_init__(self) -> None:
        c = "DQNConfig."
        for name in ("total_timesteps", "buffer_size", "batch_size", "train_freq",
                     "target_update_interval", "n_envs"):
            check_int(c + name, getattr(self, name), 1)
        for name in ("learning_starts", "seed"):
            check_int(c + name, getattr(self, name), 0)
        check_positive(c + "learning_rate", self.learning_rate)
        for name in ("gamma", "exploration_fraction", "exploration_final_eps"):
            check_real(c + name, getattr(self, name), 0.0, 1.0)
        if not self.train_maps or isinstance(self.train_maps, str):
            raise ValueError("DQNConfig.train_maps must be a non-empty list of generators")
        object.__setattr__(self, "net_arch", tuple(int(n) for n in self.net_arch))
        object.__setattr__(self, "train_maps", tuple(self.train_maps))


def dqn_config(**params: Any) -> DQNConfig:
    """DQNConfig from keyword arguments; an unknown key is a TypeError listing the valid ones."""
    valid = [f.name for f in dataclasses.fields(DQNConfig)]
    unknown = [k for k in params if k not in valid]
    if unknown:
        raise TypeError(f"dqn got unknown parameter(s) {', '.join(map(repr, unknown))}; "
                        f"valid: {', '.join(valid)}")
    return DQNConfig(**params)


def _factory(cfg: DQNConfig, rank: int):
    def make():
        from stable_baselines3.common.monitor import Monitor

        from disinfect_env.envs import DisinfectNavEnv

        env = DisinfectNavEnv(discrete=True, minimal_info=True, random_start_goal=True,
                              random_maps=cfg.train_maps[rank % len(cfg.train_maps)],
                              max_episode_steps=cfg.max_episode_steps, **POLICY_ENV_KWARGS)
        return Monitor(env, info_keywords=("is_success",))

    return make


def train_dqn(seed: int | None = None, progress: bool = False, **params: Any) -> NormalizedPolicy:
    """Train DQN on random maps; returns a Policy (SB3 ``predict``) with ``env_kwargs``."""
    import torch
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import DummyVecEnv

    cfg = dqn_config(**params)
    if seed is not None:
        cfg = dataclasses.replace(cfg, seed=int(seed))
    torch.set_num_threads(1)
    set_random_seed(cfg.seed)
    venv = DummyVecEnv([_factory(cfg, i) for i in range(cfg.n_envs)])
    venv.seed(cfg.seed)
    model = DQN(
        "MlpPolicy", venv, learning_rate=cfg.learning_rate, buffer_size=cfg.buffer_size,
        learning_starts=cfg.learning_starts, batch_size=cfg.batch_size, gamma=cfg.gamma,
        train_freq=cfg.train_freq, target_update_interval=cfg.target_update_interval,
        exploration_fraction=cfg.exploration_fraction,
        exploration_final_eps=cfg.exploration_final_eps,
        policy_kwargs={"net_arch": list(cfg.net_arch)}, seed=cfg.seed, device="cpu", verbose=0,
    )
    t0 = time.perf_counter()

    class _Budget(BaseCallback):
        def _on_step(self) -> bool:
            return cfg.time_budget_s is None or time.perf_counter() - t0 <= cfg.time_budget_s

    model.learn(total_timesteps=cfg.total_timesteps, callback=_Budget(), progress_bar=progress)
    policy = NormalizedPolicy(model, env_kwargs={**POLICY_ENV_KWARGS, "discrete": True})
    if cfg.checkpoint:
        from agents.learners.policy_io import policy_dir

        policy.save(cfg.checkpoint)
        _write_json(os.path.join(policy_dir(cfg.checkpoint), "dqn_config.json"),
                    dataclasses.asdict(cfg))
    venv.close()
    return policy


def load_dqn(path: str) -> NormalizedPolicy:
    """Load a policy saved by :func:`train_dqn` (``dqn.zip`` or its directory)."""
    return load_ppo(path, algo="dqn")
