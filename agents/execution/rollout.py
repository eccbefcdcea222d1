"""One evaluation loop for every agent that acts in the env (trackers, tabular, PPO).

Any object with SB3's ``predict(obs, state, episode_start, deterministic)`` works; an agent
that needs the ground-truth pose also defines ``observe_info(info)``, called before each
``predict`` with the latest info dict.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Episode:
    """The record of one rollout."""

    steps: int
    total_reward: float
    terminated: bool
    truncated: bool
    info: dict[str, Any]
    trajectory: np.ndarray  # (T, 2) world units, at control steps (start included)
    speeds: np.ndarray  # (T,) m/s
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return bool(self.info.get("success", False))


def rollout(
    env,
    policy,
    *,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    max_steps: int | None = None,
    deterministic: bool = True,
) -> Episode:
    """Run one episode of ``policy`` in ``env`` until termination or truncation."""
    obs, info = env.reset(seed=seed, options=options)
    if hasattr(policy, "reset"):
        policy.reset()
    state = None
    start = np.ones((1,), dtype=bool)
    total = 0.0
    steps = 0
    terminated = truncated = False
    while not (terminated or truncated):
        if hasattr(policy, "observe_info"):
            policy.observe_info(info)
        action, state = policy.predict(
            obs, state=state, episode_start=start, deterministic=deterministic
        )
        start = np.zeros((1,), dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        steps += 1
        if max_steps is not None and steps >= max_steps:
            break
    u = env.unwrapped
    traj = np.asarray(u.trajectory, dtype=float).copy()
    speeds = np.asarray(u.speeds, dtype=float).copy()
    return Episode(steps, total, bool(terminated), bool(truncated), dict(info), traj, speeds)
