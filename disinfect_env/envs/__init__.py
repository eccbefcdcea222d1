"""The Gymnasium environments: DisinfectNavEnv, a UV-C disinfection robot navigating a grid
map to a goal, and DisinfectRoomEnv, the whole-room mission without a goal.

The robot is the pymunk unicycle disc of :mod:`disinfect_env.world`, it senses with the lidar of
:mod:`disinfect_env.lidar` and carries the UV-C lamp of :mod:`disinfect_env.disinfection`; the
paper it follows is Pu et al., "A Nature-Inspired Algorithm to Adaptively Safe Navigation of a
Covid-19 Disinfection Robot" (``paper/cuckoo-search-disinfection-robot.md``).

Reward (every term is reported in ``info`` under ``reward_<term>``; weights in
:class:`RewardConfig`, lengths in metres, times in seconds)::

    r = w_p (D(s) - gamma D(s'))          progress: potential-based shaping with Phi = -w_p D
                                          (Ng, Harada & Russell 1999), D = geodesic distance, m
      + w_c (coverage(s') - coverage(s))  coverage gain
      - w_x [a new contact began]         collision (a pymunk contact episode starts)
      - w_k dt [in contact]               contact: a small cost per second spent touching
      - w_q dt clip((m - g) / m, 0, 1)    proximity: a cost per second of coming closer than
                                          the margin m to an obstacle (g: the gap, m, between
                                          the robot's body and the nearest obstacle)
      - w_t dt                            time, per second
      + w_g [goal reached]                goal bonus

``D`` is the geodesic distance to the goal: an 8-connected Dijkstra over the free cell centres
from the goal cell (unit and sqrt(2) edges; a diagonal move needs both side cells free: no
corner cutting), plus the goal's offset from its cell centre, interpolated bilinearly at the
robot position over the (up to four) surrounding reachable centres with the weights
renormalised. Fields are cached per (map content hash, goal).

Every constructor option is declared once, in :class:`EnvOptions` (type, default, validation,
documentation); the constructor, :func:`env_kwargs_from_config` and the Arguments table of
:class:`DisinfectNavEnv`'s docstring are derived from it.

Modules
-------
* :mod:`~disinfect_env.envs.nav`: :class:`DisinfectNavEnv` (``DisinfectNav-v0``,
  ``DisinfectNavDiscrete-v0``).
* :mod:`~disinfect_env.envs.room`: :class:`DisinfectRoomEnv` (``DisinfectRoom-v0``),
  :func:`candidate_stops` and :func:`reachable_faces`.
* :mod:`~disinfect_env.envs.options`: :class:`EnvOptions`, :class:`RewardConfig` and
  :func:`env_kwargs_from_config`.
* :mod:`~disinfect_env.envs.interface`: the action set, observation names, reward terms,
  info keys and :class:`StepEvent`.
* :mod:`~disinfect_env.envs.observation`: the flat Box and the Dict observation space.
* :mod:`~disinfect_env.envs.actions`: :func:`~disinfect_env.envs.actions.parse_action`.
* :mod:`~disinfect_env.envs.kernels`: the env's numba kernels and
  :func:`geodesic_distance_field`.
* :mod:`~disinfect_env.envs.helpers`: private helpers (caches, the per-map bundle).
* :mod:`~disinfect_env.envs.wrappers`: :class:`TimeLimitSync`.
"""

from __future__ import annotations

from disinfect_env.envs.interface import (
    DISCRETE_ACTION_NAMES,
    DISCRETE_ACTIONS,
    GOAL_DISTANCE_CAP,
    GOAL_DISTANCE_SCALE_M,
    INFO_KEYS,
    MINIMAL_INFO_KEYS,
    OBSERVATION_NAMES,
    RANDOM_MAP_KINDS,
    REWARD_TERMS,
    StepEvent,
    observation_names,
)
from disinfect_env.envs.kernels import geodesic_distance_field
from disinfect_env.envs.nav import DisinfectNavEnv
from disinfect_env.envs.options import EnvOptions, RewardConfig, env_kwargs_from_config
from disinfect_env.envs.room import DisinfectRoomEnv, candidate_stops, reachable_faces
from disinfect_env.envs.wrappers import TimeLimitSync

__all__ = [
    "DisinfectNavEnv",
    "EnvOptions",
    "RewardConfig",
    "StepEvent",
    "OBSERVATION_NAMES",
    "INFO_KEYS",
    "MINIMAL_INFO_KEYS",
    "REWARD_TERMS",
    "DISCRETE_ACTIONS",
    "DISCRETE_ACTION_NAMES",
    "GOAL_DISTANCE_SCALE_M",
    "observation_names",
    "env_kwargs_from_config",
    "geodesic_distance_field",
    "TimeLimitSync",
    "GOAL_DISTANCE_CAP",
    "RANDOM_MAP_KINDS",
    "DisinfectRoomEnv",
    "candidate_stops",
    "reachable_faces",
]
