"""``TimeLimitSync``: the wrapper registered with each navigation id, which sets the env's own
horizon to the ``TimeLimit`` below it, so ``gymnasium.make(id, max_episode_steps=N)`` gives
episodes of exactly N steps.
"""

from __future__ import annotations

import gymnasium as gym


class TimeLimitSync(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Make the env's own horizon equal to the ``TimeLimit`` below it (if any).

    Registered as the ids' additional wrapper, so ``gymnasium.make(id, max_episode_steps=N)``
    gives episodes of exactly N steps, longer or shorter than the env's default (without it
    the env would still truncate at its own default).
    """

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        e = env
        while isinstance(e, gym.Wrapper):
            if isinstance(e, gym.wrappers.TimeLimit):
                env.unwrapped.set_max_episode_steps(int(e._max_episode_steps))
                break
            e = e.env
