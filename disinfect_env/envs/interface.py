"""The public interface of the navigation env, as data: the discrete action set and its
names, the observation entry names and distance scale, the reward terms, the ``info`` keys,
the random-map kinds, and :class:`StepEvent`, what one control step did (the input of the
reward and termination hooks).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from disinfect_env.maps import GENERATORS

#: (v / v_max, omega / omega_max) of the discrete actions, in action-index order.
DISCRETE_ACTIONS = np.array(
    [
        [1.0, 0.0],
        [0.3, 0.0],
        [0.5, 0.5],
        [0.5, -0.5],
        [0.0, 1.0],
        [0.0, -1.0],
        [0.0, 0.0],
        [-0.5, 0.0],
    ]
)
DISCRETE_ACTION_NAMES = (
    "forward",
    "slow_forward",
    "forward_left",
    "forward_right",
    "turn_left",
    "turn_right",
    "stop",
    "reverse",
)

#: Distances in the observation are metres divided by this constant (the same value means the
#: same distance on every map), clipped to [0, GOAL_DISTANCE_CAP].
GOAL_DISTANCE_SCALE_M = 20.0
GOAL_DISTANCE_CAP = 5.0

_TAIL_NAMES = ("goal_distance", "goal_bearing_sin", "goal_bearing_cos", "speed_v", "speed_omega")
_GEODESIC_NAMES = ("geodesic_distance", "geodesic_dir_sin", "geodesic_dir_cos")


def observation_names(n_rays: int = 32, geodesic: bool = False) -> list[str]:
    """Names of the observation entries, in order, for a lidar with ``n_rays`` rays (and the
    three geodesic entries of ``geodesic_observation=True``)."""
    names = [f"lidar_{i:02d}" for i in range(n_rays)] + list(_TAIL_NAMES)
    return names + list(_GEODESIC_NAMES) if geodesic else names


#: Observation entry names for the default 32-ray lidar (see :class:`DisinfectNavEnv`).
OBSERVATION_NAMES = observation_names(32)

#: The reward terms, in the order they are summed; ``info`` holds ``reward_<term>``.
REWARD_TERMS = ("progress", "coverage", "collision", "contact", "proximity", "time", "goal")

#: Keys present in every full ``info`` dict (reset and step).
INFO_KEYS = (
    "success",
    "is_success",
    "collisions",
    "coverage",
    "mean_dose",
    "dose_sufficiency",
    "path_length",
    "turns",
    "time_s",
    "min_clearance",
    "cost",
    "pose",
    "geodesic_distance",
    "goal_distance",
    *(f"reward_{t}" for t in REWARD_TERMS),
)

#: The per-step info of ``minimal_info=True`` (the full dict comes on the episode's last step).
MINIMAL_INFO_KEYS = ("is_success", "cost")

RANDOM_MAP_KINDS = tuple(GENERATORS)
_OPTION_KEYS = ("map", "start", "goal", "heading")


class StepEvent(NamedTuple):
    """What happened in one control step: the input of the reward and termination hooks
    (:meth:`DisinfectNavEnv.reward_terms`, :meth:`DisinfectNavEnv.is_terminated`)."""

    dt: float  # control step, s
    new_contact: bool  # a pymunk contact episode began in this step
    touching: bool  # in contact at the end of the step
    geodesic_before: float  # geodesic distance to the goal, m
    geodesic_after: float
    coverage_before: float
    coverage_after: float
    goal_distance: float  # Euclidean, world units, after the step
    success: bool  # within goal_tolerance of the goal after the step
    gap_m: float = math.inf  # closest body-obstacle gap on the step's path, m (may be < 0)
