"""PPO (Schulman et al. 2017, "Proximal Policy Optimization Algorithms") on DisinfectNav-v0.

A thin, reproducible training wrapper around stable-baselines3's PPO: vectorised envs
(``DummyVecEnv``: the env is cheap, so one process steps them all), one torch thread,
TensorBoard logs when a log directory is given, checkpoint save/load, and a learning curve
measured by periodic deterministic evaluation episodes. Seeding: ``set_random_seed(seed)``,
the model's ``seed`` and the vec env's per-env seeds, so a seed fixes the result.

The trained model is itself a Policy (SB3 ``predict``), evaluated by the same loop as every
other agent (:func:`agents.evaluation.rollout`).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from disinfect_env.maps import GridMap


@dataclass(frozen=True)
class PPOConfig:
    """Training settings. Defaults were chosen for paper20 (see bench/ppo_paper20.py).

    Attributes:
        total_timesteps: environment steps to train for.
        n_envs: parallel envs in the DummyVecEnv.
        n_steps, batch_size, n_epochs, learning_rate, gamma, gae_lambda, clip_range,
            ent_coef: PPO hyper-parameters (SB3 names).
        net_arch: hidden layer sizes of the policy and value networks.
        random_start_goal: train on random reachable start/goal pairs (generalisation).
        max_episode_steps: training episode length (None: ``2 (H + W) cell_size / (v_max
            control_dt)`` steps, time to drive twice the map's half-perimeter at v_max —
            a quarter of the env's default, which leaves room for slow disinfection runs).
        eval_every: timesteps between learning-curve evaluations (0: only at the end).
        eval_episodes: episodes per evaluation.
        tensorboard_log: directory for TensorBoard logs (None: no logging).
        checkpoint: file to save the trained model to (None: not saved).
    """

    total_timesteps: int = 300_000
    n_envs: int = 8
    n_steps: int = 256
    batch_size: int = 512
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    net_arch: tuple[int, ...] = (64, 64)
    random_start_goal: bool = False
    max_episode_steps: int | None = None
    eval_every: int = 25_000
    eval_episodes: int = 5
    tensorboard_log: str | None = None
    checkpoint: str | None = None

    def __post_init__(self) -> None:
        for name in ("total_timesteps", "n_envs", "n_steps", "batch_size", "n_epochs",
                     "eval_episodes"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"PPOConfig.{name} must be a positive int, got {v!r}")
        if not isinstance(self.eval_every, int) or self.eval_every < 0:
            raise ValueError(f"PPOConfig.eval_every must be an int >= 0, got {self.eval_every!r}")
        for name in ("learning_rate", "clip_range"):
            if not getattr(self, name) > 0:
                raise ValueError(f"PPOConfig.{name} must be > 0")
        if not (0 < self.gamma <= 1 and 0 < self.gae_lambda <= 1):
            raise ValueError("gamma and gae_lambda must be in (0, 1]")
        if self.ent_coef < 0:
            raise ValueError("ent_coef must be >= 0")
        object.__setattr__(self, "net_arch", tuple(int(n) for n in self.net_arch))


def ppo_config(**params: Any) -> PPOConfig:
    """PPOConfig from keyword arguments; an unknown key is a TypeError listing the valid ones."""
    valid = [f.name for f in dataclasses.fields(PPOConfig)]
    unknown = [k for k in params if k not in valid]
    if unknown:
        raise TypeError(
            f"ppo got unknown parameter(s) {', '.join(map(repr, unknown))}; "
            f"valid: {', '.join(valid)}"
        )
    return PPOConfig(**params)


def _train_horizon(grid: GridMap, env_kwargs: dict, cfg: PPOConfig) -> int:
    if cfg.max_episode_steps is not None:
        return cfg.max_episode_steps
    from disinfect_env.world import RobotConfig, WorldConfig, config_from

    rc = config_from(RobotConfig, env_kwargs.get("robot"), "robot")
    wc = config_from(WorldConfig, env_kwargs.get("world"), "world")
    span = 2.0 * (grid.width + grid.height) * grid.cell_size
    return int(math.ceil(span / (rc.v_max * wc.control_dt) - 1e-9))


def _env_factory(grid: GridMap, env_config: dict, cfg: PPOConfig, rank: int):
    def make():
        from disinfect_env.env import DisinfectNavEnv, env_kwargs_from_config

        kw = env_kwargs_from_config(dict(env_config))
        kw.setdefault("random_start_goal", cfg.random_start_goal)
        kw["max_episode_steps"] = _train_horizon(grid, kw, cfg)
        from stable_baselines3.common.monitor import Monitor

        return Monitor(DisinfectNavEnv(grid=grid, **kw))

    return make


def evaluate_policy_success(model, grid: GridMap, env_config: dict, episodes: int,
                            seed: int) -> tuple[float, float]:
    """(success rate, mean return) of deterministic episodes, through the shared loop."""
    from agents.evaluation import rollout
    from disinfect_env.env import DisinfectNavEnv, env_kwargs_from_config

    env = DisinfectNavEnv(grid=grid, **env_kwargs_from_config(dict(env_config)))
    succ, ret = [], []
    for k in range(episodes):
        ep = rollout(env, model, seed=seed + k)
        succ.append(ep.success)
        ret.append(ep.total_reward)
    env.close()
    return float(np.mean(succ)), float(np.mean(ret))


def train_ppo(
    grid: GridMap,
    env_config: dict | None = None,
    seed: int = 0,
    progress: bool = False,
    **params: Any,
):
    """Train PPO on ``grid``; returns (model, learning_curve dict)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import DummyVecEnv

    cfg = ppo_config(**params)
    env_config = dict(env_config or {})
    torch.set_num_threads(1)
    set_random_seed(seed)
    venv = DummyVecEnv([_env_factory(grid, env_config, cfg, i) for i in range(cfg.n_envs)])
    venv.seed(seed)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=cfg.n_steps,
        batch_size=cfg.batch_size,
        n_epochs=cfg.n_epochs,
        learning_rate=cfg.learning_rate,
        gamma=cfg.gamma,
        gae_lambda=cfg.gae_lambda,
        clip_range=cfg.clip_range,
        ent_coef=cfg.ent_coef,
        policy_kwargs={"net_arch": list(cfg.net_arch)},
        tensorboard_log=cfg.tensorboard_log,
        seed=seed,
        device="cpu",
        verbose=0,
    )
    curve: dict[str, list] = {"timesteps": [], "success_rate": [], "mean_return": []}
    eval_seed = 10_000 + seed

    def record() -> None:
        rate, ret = evaluate_policy_success(model, grid, env_config, cfg.eval_episodes,
                                            eval_seed)
        curve["timesteps"].append(int(model.num_timesteps))
        curve["success_rate"].append(rate)
        curve["mean_return"].append(ret)

    class _Curve(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self._next = cfg.eval_every

        def _on_step(self) -> bool:
            if cfg.eval_every and self.num_timesteps >= self._next:
                record()
                self._next += cfg.eval_every
            return True

    model.learn(total_timesteps=cfg.total_timesteps, callback=_Curve(), progress_bar=progress)
    if not curve["timesteps"] or curve["timesteps"][-1] != model.num_timesteps:
        record()
    if cfg.checkpoint:
        os.makedirs(os.path.dirname(os.path.abspath(cfg.checkpoint)), exist_ok=True)
        model.save(cfg.checkpoint)
    venv.close()
    return model, curve


def load_ppo(path: str):
    """Load a checkpoint saved by :func:`train_ppo` (a Policy with SB3's predict)."""
    from stable_baselines3 import PPO

    return PPO.load(path, device="cpu")
