"""The navigation env's observation spaces: the flat ``Box`` (:func:`flat_space`, the default)
and the ``Dict`` of ``observation_mode="dict"`` (:func:`dict_space`), which splits the same
entries by what they describe:

* ``lidar``: the N normalised ranges (``lidar_00..N-1``), ``Box(0, 1, (N,))``;
* ``goal``: ``goal_distance``, ``goal_bearing_sin``, ``goal_bearing_cos`` and, with
  ``geodesic_observation=True``, ``geodesic_distance``, ``geodesic_dir_sin``,
  ``geodesic_dir_cos``: ``Box((3,))`` or ``Box((6,))``;
* ``robot``: ``speed_v``, ``speed_omega``, ``Box(-1, 1, (2,))``.

The values are the flat observation's, entry for entry (:func:`to_dict` only slices), so a
flat policy's input is ``np.concatenate([d["lidar"], d["goal"][:3], d["robot"],
d["goal"][3:]])``.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from disinfect_env.envs.interface import GOAL_DISTANCE_CAP

OBSERVATION_MODES = ("flat", "dict")


def flat_space(n_rays: int, geodesic: bool) -> spaces.Box:
    """The flat Box: N lidar entries, the goal's distance and bearing, the two speeds (and
    the three geodesic entries)."""
    cap = GOAL_DISTANCE_CAP
    low = [0.0] * n_rays + [0.0, -1.0, -1.0, -1.0, -1.0]
    high = [1.0] * n_rays + [cap, 1.0, 1.0, 1.0, 1.0]
    if geodesic:
        low += [0.0, -1.0, -1.0]
        high += [cap, 1.0, 1.0]
    return spaces.Box(np.array(low, dtype=np.float32), np.array(high, dtype=np.float32),
                      dtype=np.float32)


def _parts(n_rays: int, geodesic: bool) -> dict[str, np.ndarray]:
    """Indices of the flat observation that make each Dict entry."""
    goal = [n_rays, n_rays + 1, n_rays + 2] + ([n_rays + 5, n_rays + 6, n_rays + 7]
                                               if geodesic else [])
    return {"lidar": np.arange(n_rays), "goal": np.array(goal),
            "robot": np.array([n_rays + 3, n_rays + 4])}


def dict_space(n_rays: int, geodesic: bool) -> spaces.Dict:
    """The Dict space of ``observation_mode="dict"`` (module docstring)."""
    flat = flat_space(n_rays, geodesic)
    return spaces.Dict({k: spaces.Box(flat.low[i], flat.high[i], dtype=np.float32)
                        for k, i in _parts(n_rays, geodesic).items()})


def to_dict(obs: np.ndarray, n_rays: int, geodesic: bool) -> dict[str, np.ndarray]:
    """The Dict observation of a flat one (new arrays, float32)."""
    return {k: obs[i] for k, i in _parts(n_rays, geodesic).items()}
