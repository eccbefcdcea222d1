"""PPO (Schulman et al. 2017, "Proximal Policy Optimization Algorithms") on DisinfectNav-v0.

A reproducible training wrapper around stable-baselines3's PPO that trains ONE generalist
policy on randomly generated maps and uses it on every map (the train/test protocol):

* **Train** on ``random_maps`` draws (``PPOConfig.train_maps``, the generators of
  :mod:`disinfect_env.maps`, one generator per vector env in turn) with random start/goal
  pairs and the geodesic observation (``geodesic_observation=True``: the way round walls).
  Observations and rewards are normalised by SB3's ``VecNormalize``; the observation
  statistics are frozen into the saved policy (``obs_norm.json``), so the loaded policy takes
  raw env observations.
* **Test** on tasks it never saw: held-out seeds of each generator
  (``env.reset(seed=TEST_SEED_BASE + k)``; training envs are seeded from ``seed + i`` and
  draw their maps from that stream, never re-seeded), and the built-in maps with random
  start/goal pairs (``bench/ppo_generalise.py``).

Seeding: ``set_random_seed(seed)``, the model's ``seed`` and the vec env's per-env seeds, so
a seed fixes the result. The policy is a Policy (SB3 ``predict``), evaluated by the same loop
as every other agent (:func:`agents.execution.rollout.rollout`).

Files of a saved policy (a directory; :mod:`agents.learners.policy_io`): ``policy.json``
(settings: the network's shape, the VecNormalize observation mean, variance and clip, the
env options the policy expects, observation options included: build the evaluation env
with them, the shield), ``policy.pt`` (the weights, loaded with ``weights_only=True``: no
code runs), ``curve.json`` (learning curve). A stable-baselines3 ``ppo.zip`` of earlier
versions (pickles inside) loads only with ``trust_pickle=True``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from disinfect_env.checks import check_int, check_positive, check_real, optional
from disinfect_env.maps import GridMap

#: env.reset(seed=TEST_SEED_BASE + k) draws held-out test task k.
TEST_SEED_BASE = 1_000_000
#: the learning curve's validation tasks are TEST_SEED_BASE + VALIDATION_OFFSET + k
VALIDATION_OFFSET = 500_000
#: the env options every ppo policy is trained and evaluated with (observation layout)
POLICY_ENV_KWARGS = {"geodesic_observation": True}
#: PPOConfig.train_reward's default: RewardConfig overrides for the training envs only
TRAIN_REWARD = {"collision": 5.0, "contact": 2.0, "proximity": 1.0}
#: keys of a job's [env] table that describe the task, not the robot/sensor (not used for
#: training, which draws its own tasks)
_TASK_KEYS = ("map_name", "random_maps", "random_start_goal", "max_episode_steps",
              "time_limit_s", "horizon_factor", "minimal_info", "discrete", "turns_every",
              "render_px_per_cell", "geodesic_observation", "tracker")


@dataclass(frozen=True)
class PPOConfig:
    """Training settings (SB3 names for the PPO hyper-parameters).

    Budgets: the default experiment (``make run``) sets ``total_timesteps = 300000`` in
    ``[params.ppo]`` to keep the default run short (the policy is trained once and
    shared by every ppo job); ``bench/ppo_generalise.py`` trains up to 1M steps (or 28
    minutes) and saves the policy in ``results/ppo_generalise/``, which
    ``pretrained = "results/ppo_generalise"`` puts on the leaderboard instead.

    Attributes:
        total_timesteps: environment steps to train for.
        n_envs: parallel envs in the DummyVecEnv.
        n_steps, batch_size, n_epochs, learning_rate, gamma, gae_lambda, clip_range,
            ent_coef: PPO hyper-parameters.
        net_arch: hidden layer sizes of the policy and value networks.
        log_std_init: initial log standard deviation of the Gaussian policy (SB3's default
            0.0 is a standard deviation of 1 on actions in [-1, 1]).
        penalty_warmup: fraction of ``total_timesteps`` over which the contact penalties
            (``RewardConfig.collision``, ``contact`` and ``proximity``) of the training envs
            rise linearly from ``penalty_start`` times their value to their full value (0: full
            from the start). A curriculum: the policy first learns to reach the goal, then to
            keep clear; evaluation always uses the full reward.
        penalty_start: the penalties' scale at step 0 of the warm-up, in [0, 1].
        train_reward: ``RewardConfig`` fields that the training envs override (the reward
            the learner is shaped with). Evaluation, the leaderboard and ``env_kwargs.json``
            keep the task's own reward; success and collisions do not depend on it. The
            default (collision 5 per new contact, contact 2 per second, proximity 1 per
            second at zero gap, with ``penalty_warmup`` 0.3) was chosen with
            ``bench/ppo_generalise.py`` on generated maps (never the built-in maps) among
            the variants in the README, and confirmed on a second draw of test tasks; the
            env's default reward leaves 1.2-2.5 contacts per held-out episode.
        shield: put the lidar speed shield of :mod:`agents.learners.shield` between the policy and
            the robot, in training (``ShieldWrapper`` around each training env) and in the
            saved policy's ``predict`` (``shield.json``): the speed command is capped so the
            robot can brake before the nearest lidar return on its way; the turn rate is
            never changed. Continuous actions only (a discrete policy trains unshielded).
            On by default: with it and the stuck recovery, ``bench/ppo_generalise.py``
            meets its targets with 0 contacts on two test draws at 1M steps (README).
            ``shield = false`` trains the unshielded policy of earlier versions, bit for
            bit.
        shield_stop_margin_m, shield_side_margin_m: the shield's distance left when braked
            and extra half-width of the swept body (``SpeedShield``).
        shield_penalty: training reward cost per second per unit of speed command the
            shield took away (``ShieldWrapper``); without it a deterministic policy can ask
            for a blocked speed forever (it reverses into a wall and stays).
        shield_recovery: with the shield, the saved policy's ``predict`` adds
            ``agents.learners.shield.StuckRecovery`` (after 10 steps standing still with more than
            half the asked speed taken away, drive 15 steps towards the freer side): a way
            out of the deadlock that the penalty makes rarer but does not remove. It acts
            at test time only (single observations), never in training.
        shield_progress_steps: the recovery's second trigger (``StuckRecovery.progress_steps``,
            0: off): after this many steps in which the way to the goal did not shrink by
            0.1 m, turn in place towards it and drive 15 steps forward (through the shield).
            The default 60 (6 s) was chosen with ``bench/ppo_generalise.py``'s validation
            tasks (40 blocks and 40 rooms tasks, never the test tasks) over the three
            training seeds, among 0, 30 and 60: it takes the median seed's validation
            success from 0.68 / 0.83 to 0.98 / 1.00 (a deterministic policy that dithers
            half a metre from a goal behind it); alone, behind a policy that never moves, it
            reaches 15 % / 5 % of those tasks.
        train_maps: generators to train on (``blocks``, ``rooms``, ``maze``), env i uses
            ``train_maps[i % len]``; empty: train on the given map only (``train_ppo(grid)``).
        random_start_goal: random start/goal pairs when training on one given map.
        max_episode_steps: training episode length (None: the env's map-sized default).
        normalize: VecNormalize observations and rewards.
        seed: training seed of the generalist (``policy_for_job`` trains one policy per
            configuration, whatever the job's seed).
        eval_every: timesteps between learning-curve evaluations (0: only at the end).
        eval_episodes: held-out tasks per generator per evaluation.
        time_budget_s: wall-clock seconds of the whole ``train_ppo`` call, set-up, training
            and every evaluation included (None: no limit); training stops early enough to
            leave time for the final evaluation, which is cut at the deadline if it still
            overruns (:mod:`agents.learners.budget`; the curve's ``episodes`` says how many
            evaluation episodes finished).
        pretrained: load this saved policy instead of training (``policy_for_job``): the
            name of a policy shipped with the package (:data:`PRETRAINED`, e.g.
            ``"nav-generalist"``, :func:`load_pretrained`) or a policy-format directory.
        trust_pickle: let ``pretrained`` name a foreign stable-baselines3 ``.zip``, whose
            pickles can run code (a warning is printed); off by default, when such a file
            is an error.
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
    net_arch: tuple[int, ...] = (128, 128)
    log_std_init: float = 0.0
    penalty_warmup: float = 0.3
    penalty_start: float = 0.3
    train_reward: dict[str, float] = field(default_factory=lambda: dict(TRAIN_REWARD))
    shield: bool = True
    shield_stop_margin_m: float = 0.05
    shield_side_margin_m: float = 0.05
    shield_penalty: float = 1.0
    shield_recovery: bool = True
    shield_progress_steps: int = 60
    train_maps: tuple[str, ...] = ("blocks", "rooms")
    random_start_goal: bool = True
    max_episode_steps: int | None = 1500
    normalize: bool = True
    seed: int = 0
    eval_every: int = 25_000
    eval_episodes: int = 5
    time_budget_s: float | None = None
    pretrained: str | None = None
    trust_pickle: bool = False
    tensorboard_log: str | None = None
    checkpoint: str | None = None

    def __post_init__(self) -> None:
        c = "PPOConfig."
        for name in ("total_timesteps", "n_envs", "n_steps", "batch_size", "n_epochs",
                     "eval_episodes"):
            check_int(c + name, getattr(self, name), 1)
        for name in ("eval_every", "seed", "shield_progress_steps"):
            check_int(c + name, getattr(self, name), 0)
        for name in ("learning_rate", "clip_range"):
            check_positive(c + name, getattr(self, name))
        for name in ("gamma", "gae_lambda"):
            check_real(c + name, getattr(self, name), 0.0, 1.0, lo_open=True)
        for name in ("penalty_warmup", "penalty_start"):
            check_real(c + name, getattr(self, name), 0.0, 1.0)
        check_real(c + "log_std_init", self.log_std_init)
        check_positive(c + "ent_coef", self.ent_coef, allow_zero=True)
        optional(lambda n, v: check_int(n, v, 1))(c + "max_episode_steps", self.max_episode_steps)
        optional(check_positive)(c + "time_budget_s", self.time_budget_s)
        if isinstance(self.train_maps, str):
            raise ValueError("PPOConfig.train_maps must be a list of generator names")
        from disinfect_env.maps import GENERATORS

        for k in self.train_maps:
            if k not in GENERATORS:
                raise ValueError(f"PPOConfig.train_maps: unknown generator {k!r} (known: "
                                 f"{', '.join(GENERATORS)})")
        for name in ("shield_stop_margin_m", "shield_side_margin_m"):
            check_real(c + name, getattr(self, name), 0.0, 1.0)
        check_positive(c + "shield_penalty", self.shield_penalty, allow_zero=True)
        for name in ("normalize", "random_start_goal", "shield", "shield_recovery",
                     "trust_pickle"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"PPOConfig.{name} must be a bool")
        object.__setattr__(self, "net_arch", tuple(int(n) for n in self.net_arch))
        object.__setattr__(self, "train_reward", _check_train_reward(self.train_reward))
        object.__setattr__(self, "train_maps", tuple(self.train_maps))


def _check_train_reward(v: Any) -> dict[str, float]:
    """The overrides as a plain dict, validated as the env validates a [reward] table."""
    from disinfect_env.envs import RewardConfig
    from disinfect_env.world import config_from

    cfg = config_from(RewardConfig, v, "PPOConfig.train_reward")
    keys = v if isinstance(v, dict) else [f.name for f in dataclasses.fields(RewardConfig)]
    return {k: float(getattr(cfg, k)) for k in keys}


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


# ----------------------------------------------------------------------------- policy
class NormalizedPolicy:
    """An SB3 model plus frozen observation normalisation: ``predict`` takes raw env obs."""

    def __init__(self, model, obs_mean: np.ndarray | None = None,
                 obs_var: np.ndarray | None = None, clip_obs: float = 10.0,
                 epsilon: float = 1e-8, env_kwargs: dict | None = None,
                 shield=None, recovery=None) -> None:
        self.model = model
        self.shield = shield  # an agents.learners.shield.SpeedShield applied to predict's actions
        self.recovery = recovery  # a shield.StuckRecovery (with the shield), or None
        self.obs_mean = None if obs_mean is None else np.asarray(obs_mean, dtype=np.float64)
        self.obs_var = None if obs_var is None else np.asarray(obs_var, dtype=np.float64)
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)
        self.env_kwargs = dict(env_kwargs or {})
        self.card: dict | None = None  # a shipped policy's card.json (load_pretrained)
        self.env_id = "DisinfectNav-v0"  # the registered id it acts in (a shipped card's)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        if self.obs_mean is None:
            return obs.astype(np.float32)
        z = (obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        action, state = self.model.predict(self.normalize(observation), state=state,
                                           episode_start=episode_start,
                                           deterministic=deterministic)
        if self.recovery is not None and np.asarray(observation).ndim == 1:
            action = self.recovery.act(observation, action)
        elif self.shield is not None:
            action = self.shield.filter(observation, action)
        return action, state

    def reset(self) -> None:
        """Start of an episode (the stuck-recovery's state; agents.execution.rollout.rollout calls
        it)."""
        if self.recovery is not None:
            self.recovery.reset()

    def save(self, path: str) -> None:
        """Save in the policy format (:mod:`agents.learners.policy_io`: ``policy.json`` and
        ``policy.pt``, which load no code) in ``path``, a directory, or beside it when
        ``path`` names a file (``.../ppo.zip``, the name earlier versions wrote)."""
        from agents.learners.policy_io import save_policy

        save_policy(self, path)


#: policies shipped with the package (agents/learners/pretrained/<name>/), by name:
#: the navigation generalist (DisinfectNav-v0) and the room policy (DisinfectRoom-v1)
PRETRAINED = ("nav-generalist", "room-generalist")
PRETRAINED_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "pretrained")
#: the file beside a shipped policy's weights that says how it was trained and how it scored
CARD_FILE = "card.json"


def load_pretrained(name: str) -> NormalizedPolicy:
    """A policy shipped with the package, by name (:data:`PRETRAINED`).

    ``"nav-generalist"``: the PPO generalist of ``bench/ppo_generalise.py``, trained on
    generated blocks and rooms maps only, with the lidar speed shield and stuck recovery
    inside ``predict``. ``"room-generalist"``: the PPO room policy of ``bench/ppo_room.py``
    for ``DisinfectRoom-v1`` (``policy.env_id``), trained on generated rooms maps. The loaded
    object is a Policy with SB3's ``predict`` signature and ``env_kwargs``, the ``gym.make``
    keyword arguments it was trained with::

        policy = load_pretrained("nav-generalist")
        env = gymnasium.make("DisinfectNav-v0", map_name="paper20", **policy.env_kwargs)

    ``policy.card`` is the shipped ``card.json``: the training command and seed, the torch
    build, and the held-out figures measured with that command. Loading runs no code from
    the files (:mod:`agents.learners.policy_io`; the weights' sha256 is checked).
    """
    if not isinstance(name, str):
        raise TypeError(f"load_pretrained takes a policy name (one of {', '.join(PRETRAINED)})")
    if name not in PRETRAINED:
        raise ValueError(f"unknown pretrained policy {name!r}; shipped: {', '.join(PRETRAINED)}"
                         " (load_ppo loads a saved policy from a directory)")
    d = os.path.join(PRETRAINED_DIR, name)
    policy = load_ppo(d)
    with open(os.path.join(d, CARD_FILE)) as f:
        policy.card = json.load(f)
    policy.env_id = str(policy.card.get("env_id", "DisinfectNav-v0"))
    return policy


def resolve_pretrained(ref: str) -> str:
    """A shipped policy's directory for its name, else ``ref`` unchanged (a path)."""
    return os.path.join(PRETRAINED_DIR, ref) if ref in PRETRAINED else ref


def load_policy_ref(ref: str, *, trust_pickle: bool = False) -> NormalizedPolicy:
    """A shipped policy by name (:func:`load_pretrained`, with its card) or a saved one by
    directory (:func:`load_ppo`)."""
    return load_pretrained(ref) if ref in PRETRAINED else load_ppo(ref, trust_pickle=trust_pickle)


def _write_json(path: str, obj: Any) -> None:
    from disinfect_env.files import write_text_atomic

    write_text_atomic(path, json.dumps(obj, indent=1))


def load_ppo(path: str, algo: str = "ppo", *, trust_pickle: bool = False) -> NormalizedPolicy:
    """Load a saved policy (its directory, or a file path inside it): a Policy with SB3's
    ``predict`` that takes raw observations of an env built with ``policy.env_kwargs``.

    The policy format loads no code (:mod:`agents.learners.policy_io`); a foreign
    stable-baselines3 ``.zip`` (pickles inside) loads only with ``trust_pickle=True``, and
    with a warning.
    """
    from agents.learners.policy_io import load_policy

    return load_policy(path, algo, trust_pickle=trust_pickle, policy_cls=NormalizedPolicy)


# ----------------------------------------------------------------------------- training
def robot_env_kwargs(env_config: dict | None) -> dict:
    """The part of a job's ``[env]`` table that shapes the robot and its sensors (kept for
    training and evaluation); task keys (map, horizon, info) are dropped."""
    return {k: v for k, v in dict(env_config or {}).items() if k not in _TASK_KEYS}


def _env_factory(grid: GridMap | None, env_config: dict, cfg: PPOConfig, rank: int,
                 discrete: bool = False):
    def make():
        from stable_baselines3.common.monitor import Monitor

        from disinfect_env.envs import DisinfectNavEnv, env_kwargs_from_config

        kw = env_kwargs_from_config(robot_env_kwargs(env_config))
        kw.update(POLICY_ENV_KWARGS, minimal_info=True, discrete=discrete)
        if cfg.max_episode_steps is not None:
            kw["max_episode_steps"] = cfg.max_episode_steps
        if grid is None:
            kw.update(random_maps=cfg.train_maps[rank % len(cfg.train_maps)],
                      random_start_goal=True)
            env = DisinfectNavEnv(**kw)
        else:
            env = DisinfectNavEnv(grid=grid, random_start_goal=cfg.random_start_goal, **kw)
        if cfg.shield and not discrete:
            from agents.learners.shield import ShieldWrapper

            env = ShieldWrapper(env, cfg.shield_stop_margin_m, cfg.shield_side_margin_m,
                                cfg.shield_penalty)
        return Monitor(env, info_keywords=("is_success",))

    return make


def evaluate_tasks(policy, tasks: list[tuple[dict, dict]], env_config: dict | None = None,
                   env_kwargs: dict | None = None,
                   max_episode_steps: int | None = None,
                   deadline: float | None = None,
                   reference: bool = False) -> dict[str, float]:
    """Success rate, mean collisions (new contacts per episode), the share of episodes with
    any contact, mean return and mean steps of deterministic episodes.

    ``reference``: also ``length_ratio``, the median over successful episodes of the driven
    trajectory's length over the exact shortest path (``optimal``, at the robot's clearance,
    from the episode's start to its goal; the episode ends within ``goal_tolerance`` of the
    goal, so a ratio a hair below 1 is possible), and ``length_ratio_max``.

    ``tasks``: (env options, reset kwargs) pairs; envs are built once per distinct options.
    ``max_episode_steps``: None keeps each env's own (map-sized) horizon.
    ``deadline``: a ``time.perf_counter()`` value; no episode starts after it and one running
    past it is dropped, so ``n`` (episodes finished) may be below ``len(tasks)`` (the rates
    are NaN when none finished).
    """
    from agents.execution.rollout import rollout
    from agents.learners.budget import Deadline, OutOfTime
    from disinfect_env.envs import DisinfectNavEnv, env_kwargs_from_config

    base = env_kwargs_from_config(robot_env_kwargs(env_config))
    base.update(env_kwargs if env_kwargs is not None else POLICY_ENV_KWARGS)
    if max_episode_steps is not None:
        base["max_episode_steps"] = max_episode_steps
    envs: dict[str, Any] = {}
    succ, coll, ret, steps, ratio = [], [], [], [], []
    if deadline is not None:
        policy = Deadline(policy, deadline)
    for opts, reset in tasks:
        if deadline is not None and time.perf_counter() > deadline:
            break
        key = json.dumps({k: (v.content_hash() if isinstance(v, GridMap) else v)
                          for k, v in opts.items()}, sort_keys=True)
        if key not in envs:
            envs[key] = DisinfectNavEnv(**{**base, **opts})
        try:
            ep = rollout(envs[key], policy, **reset)
        except OutOfTime:
            break
        succ.append(ep.success)
        if reference and ep.success:
            ratio.append(_length_ratio(envs[key].unwrapped, ep.trajectory))
        coll.append(int(ep.info["collisions"]))
        ret.append(ep.total_reward)
        steps.append(ep.steps)
    for e in envs.values():
        e.close()
    if not succ:
        nan = float("nan")
        out = {"success_rate": nan, "collisions": nan, "contact_share": nan,
               "mean_return": nan, "mean_steps": nan, "n": 0}
    else:
        out = {"success_rate": float(np.mean(succ)), "collisions": float(np.mean(coll)),
               "contact_share": float(np.mean(np.asarray(coll) > 0)),
               "mean_return": float(np.mean(ret)), "mean_steps": float(np.mean(steps)),
               "n": len(succ)}
    if reference:
        ok = [r for r in ratio if np.isfinite(r)]
        out["length_ratio"] = float(np.median(ok)) if ok else float("nan")
        out["length_ratio_max"] = float(np.max(ok)) if ok else float("nan")
    return out


def _length_ratio(env, trajectory) -> float:
    """Driven length over the exact shortest path of the env's current task (NaN if none)."""
    from agents.base import NoPathError, make_planner
    from disinfect_env.metrics import path_length

    try:
        res = make_planner("optimal", clearance=env.clearance).plan(
            env.grid, tuple(env.start), tuple(env.goal))
    except NoPathError:
        return float("nan")
    opt = float(res.info["exact_length"])
    return path_length(np.asarray(trajectory)) / opt if opt > 0 else float("nan")


def heldout_tasks(kind: str, n: int, offset: int = 0) -> list[tuple[dict, dict]]:
    """n held-out tasks of a generator: reset seeds TEST_SEED_BASE + offset + k."""
    return [({"random_maps": kind, "random_start_goal": True},
             {"seed": TEST_SEED_BASE + offset + k}) for k in range(n)]


def builtin_tasks(name: str, n: int, offset: int = 0) -> list[tuple[dict, dict]]:
    """n random start/goal tasks on a built-in map (reset seeds TEST_SEED_BASE + offset + k)."""
    return [({"map_name": name, "random_start_goal": True},
             {"seed": TEST_SEED_BASE + offset + k}) for k in range(n)]


def penalty_scale(cfg: PPOConfig, steps: int) -> float:
    """The contact penalties' scale after ``steps`` training steps (``penalty_warmup``)."""
    warm = cfg.penalty_warmup * cfg.total_timesteps
    if warm <= 0 or steps >= warm:
        return 1.0
    return cfg.penalty_start + (1.0 - cfg.penalty_start) * steps / warm


def train_ppo(
    grid: GridMap | None = None,
    env_config: dict | None = None,
    seed: int | None = None,
    progress: bool = False,
    log=None,
    **params: Any,
):
    """Train PPO; returns (policy, learning_curve dict).

    ``grid=None`` (and non-empty ``train_maps``): the generalist on random maps; else on the
    given map. ``seed`` overrides ``PPOConfig.seed``. The policy is a :class:`NormalizedPolicy`.
    ``log``: a callable receiving one line of text per learning-curve point.
    ``time_budget_s`` (PPOConfig) counts from this call's start.
    """
    t_start = time.perf_counter()
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.learners.budget import TrainingBudget

    cfg = ppo_config(**params)
    if seed is not None:
        cfg = dataclasses.replace(cfg, seed=int(seed))
    budget = TrainingBudget(cfg.time_budget_s, t0=t_start)
    seed = cfg.seed
    env_config = dict(env_config or {})
    if grid is None and not cfg.train_maps:
        raise ValueError("train_ppo needs a grid or PPOConfig.train_maps")
    torch.set_num_threads(1)
    set_random_seed(seed)
    venv = DummyVecEnv([_env_factory(grid, env_config, cfg, i) for i in range(cfg.n_envs)])
    venv.seed(seed)
    train_envs = [e.unwrapped for e in venv.envs]
    for e in train_envs:
        e.reward_config = dataclasses.replace(e.reward_config, **cfg.train_reward)
    full_reward = [e.reward_config for e in train_envs]
    if cfg.normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=cfg.gamma)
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
        policy_kwargs={"net_arch": list(cfg.net_arch), "log_std_init": float(cfg.log_std_init)},
        tensorboard_log=cfg.tensorboard_log,
        seed=seed,
        device="cpu",
        verbose=0,
    )
    env_kwargs = {**robot_env_kwargs_json(env_config), **POLICY_ENV_KWARGS}
    shield = None
    if cfg.shield:
        from agents.learners.shield import SpeedShield, StuckRecovery

        shield = SpeedShield.for_env(train_envs[0], cfg.shield_stop_margin_m,
                                     cfg.shield_side_margin_m)

    def frozen() -> NormalizedPolicy:
        rec = (StuckRecovery(shield, progress_steps=cfg.shield_progress_steps)
               if shield is not None and cfg.shield_recovery else None)
        if cfg.normalize:
            rms = venv.obs_rms
            return NormalizedPolicy(model, rms.mean.copy(), rms.var.copy(), venv.clip_obs,
                                    venv.epsilon, env_kwargs=env_kwargs, shield=shield,
                                    recovery=rec)
        return NormalizedPolicy(model, env_kwargs=env_kwargs, shield=shield, recovery=rec)

    if grid is None:
        eval_tasks = [t for k in cfg.train_maps for t in heldout_tasks(k, cfg.eval_episodes,
                                                                        offset=VALIDATION_OFFSET)]
    else:
        eval_tasks = [({"grid": grid, "random_start_goal": cfg.random_start_goal},
                       {"seed": 10_000 + seed + k}) for k in range(cfg.eval_episodes)]
    curve: dict[str, list] = {"timesteps": [], "success_rate": [], "mean_return": [],
                              "collisions": [], "wall_s": [], "episodes": []}
    t0 = time.perf_counter()
    horizon = cfg.max_episode_steps or max(e.max_episode_steps for e in train_envs)
    worst_eval_steps = len(eval_tasks) * horizon

    def record() -> None:
        t = time.perf_counter()
        deadline = None if cfg.time_budget_s is None else budget.deadline
        r = evaluate_tasks(frozen(), eval_tasks, env_config,
                           max_episode_steps=cfg.max_episode_steps, deadline=deadline)
        if r["n"] == len(eval_tasks):
            budget.note_eval(time.perf_counter() - t)
        curve["episodes"].append(r["n"])
        curve["timesteps"].append(int(model.num_timesteps))
        curve["success_rate"].append(r["success_rate"])
        curve["mean_return"].append(r["mean_return"])
        curve["collisions"].append(r["collisions"])
        curve["wall_s"].append(round(time.perf_counter() - t0, 1))
        if log is not None:
            log(f"{model.num_timesteps:>8d} steps {curve['wall_s'][-1]:7.0f} s: success "
                f"{r['success_rate']:.2f} collisions {r['collisions']:.2f} return "
                f"{r['mean_return']:.1f}")

    def set_penalty_scale(steps: int) -> None:
        f = penalty_scale(cfg, steps)
        for e, full in zip(train_envs, full_reward, strict=True):
            e.reward_config = dataclasses.replace(
                full, collision=full.collision * f, contact=full.contact * f,
                proximity=full.proximity * f)

    class _Curve(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self._next = cfg.eval_every
            self._rollout_end: float | None = None

        def _on_rollout_start(self) -> None:
            if self._rollout_end is not None:  # the gradient update ran in between
                budget.note_update(time.perf_counter() - self._rollout_end)
            if cfg.penalty_warmup > 0:
                set_penalty_scale(int(self.num_timesteps))
            self._t = time.perf_counter()

        def _on_step(self) -> bool:
            if self.num_timesteps > cfg.n_envs:  # the run's first step is warm-up, not a rate
                budget.note_steps(time.perf_counter() - self._t, cfg.n_envs)
            if cfg.eval_every and self.num_timesteps >= self._next:
                record()
                self._next += cfg.eval_every
            self._t = time.perf_counter()
            return not budget.should_stop(worst_eval_steps)

        def _on_rollout_end(self) -> None:
            self._rollout_end = time.perf_counter()

    model.learn(total_timesteps=cfg.total_timesteps, callback=_Curve(), progress_bar=progress)
    if not curve["timesteps"] or curve["timesteps"][-1] != model.num_timesteps:
        record()
    policy = frozen()
    if cfg.checkpoint:
        from agents.learners.policy_io import policy_dir

        policy.save(cfg.checkpoint)
        _write_json(os.path.join(policy_dir(cfg.checkpoint), "curve.json"), curve)
    venv.close()
    return policy, curve


def robot_env_kwargs_json(env_config: dict | None) -> dict:
    """robot_env_kwargs as plain JSON data (config dataclasses become dicts)."""
    out = {}
    for k, v in robot_env_kwargs(env_config).items():
        out[k] = dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v
    return out


def evaluate_policy_success(model, grid: GridMap, env_config: dict, episodes: int,
                            seed: int) -> tuple[float, float]:
    """(success rate, mean return) of deterministic episodes from the map's own query."""
    env_kwargs = getattr(model, "env_kwargs", None)
    tasks = [({"grid": grid}, {"seed": seed + k}) for k in range(episodes)]
    r = evaluate_tasks(model, tasks, env_config, env_kwargs)
    return r["success_rate"], r["mean_return"]


# ----------------------------------------------------------------------------- jobs
def _cache_key(cfg: PPOConfig, env_config: dict | None) -> str:
    d = dataclasses.asdict(cfg)
    for k in ("eval_every", "eval_episodes", "tensorboard_log", "checkpoint", "trust_pickle"):
        d.pop(k)
    blob = json.dumps({"ppo": d, "env": robot_env_kwargs_json(env_config),
                       "obs": POLICY_ENV_KWARGS}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


_MEMORY: dict[str, tuple[NormalizedPolicy, dict]] = {}


def policy_for_job(*, grid: GridMap, env_config: dict, seed: int, params: dict,
                   artifacts_dir: str | None) -> tuple[NormalizedPolicy, dict]:
    """The leaderboard's ppo for a job: one generalist per (params, robot env config).

    Trained on random maps (never on ``grid``) once and cached under
    ``artifacts_dir/ppo-<hash>/`` behind a file lock, so parallel ppo jobs train it once;
    later jobs load it (``train_time_s`` 0.0). ``params.pretrained`` loads a saved policy
    instead. ``seed`` (the job's) does not change the policy: the evaluation episode's seed
    is the job's. Returns (policy, {"train_time_s", "learning_curve", "env_kwargs"}).
    """
    del grid, seed  # the generalist never sees the job's map; the job seeds its episode
    cfg = ppo_config(**dict(params or {}))
    if cfg.pretrained:
        ref = resolve_pretrained(cfg.pretrained)
        pol = load_policy_ref(cfg.pretrained, trust_pickle=cfg.trust_pickle)
        from agents.learners.policy_io import policy_dir

        curve_path = os.path.join(policy_dir(ref), "curve.json")
        curve = None
        if os.path.exists(curve_path):
            with open(curve_path) as f:
                curve = json.load(f)
        return pol, {"train_time_s": 0.0, "learning_curve": curve,
                     "env_kwargs": dict(pol.env_kwargs)}
    key = _cache_key(cfg, env_config)
    params = {k: v for k, v in dataclasses.asdict(cfg).items()
              if k not in ("checkpoint", "pretrained", "trust_pickle")}
    if artifacts_dir is None:
        if key not in _MEMORY:
            t0 = time.perf_counter()
            pol, curve = train_ppo(None, env_config, **params)
            _MEMORY[key] = (pol, {"train_time_s": time.perf_counter() - t0,
                                  "learning_curve": curve})
            return pol, {**_MEMORY[key][1], "env_kwargs": dict(pol.env_kwargs)}
        pol, meta = _MEMORY[key]
        return pol, {"train_time_s": 0.0, "learning_curve": meta["learning_curve"],
                     "env_kwargs": dict(pol.env_kwargs)}
    from agents.learners.policy_io import cached_policy

    return cached_policy(artifacts_dir, key,
                         lambda d: train_ppo(None, env_config, **{**params, "checkpoint": d}),
                         NormalizedPolicy)
