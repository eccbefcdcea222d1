"""The navigation env's action mapping: :func:`parse_action`, a continuous or discrete action
to the normalised command (v / v_max, omega / omega_max), with the validation the env's
Action Space section describes."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from disinfect_env.checks import is_real
from disinfect_env.envs.interface import DISCRETE_ACTIONS


def _discrete(action: Any) -> tuple[float, float]:
    if isinstance(action, np.ndarray):
        if action.size != 1 or action.ndim > 1:
            raise ValueError(f"discrete action must be a scalar, got shape {action.shape}")
        action = action.reshape(()).item()
    if isinstance(action, bool | np.bool_):
        raise ValueError(f"discrete action must be an integer, got {action!r}")
    if isinstance(action, float | np.floating):
        if not math.isfinite(action) or action != int(action):
            raise ValueError(f"discrete action must be an integer, got {action!r}")
        action = int(action)
    if not isinstance(action, int | np.integer):
        raise ValueError(f"discrete action must be an integer, got {action!r}")
    i = int(action)
    if not 0 <= i < len(DISCRETE_ACTIONS):
        raise ValueError(f"discrete action {i} out of range 0..{len(DISCRETE_ACTIONS) - 1}")
    row = DISCRETE_ACTIONS[i]
    return float(row[0]), float(row[1])


def parse_action(action: Any, discrete: bool, reverse: bool) -> tuple[float, float]:
    """Normalised (v / v_max, omega / omega_max) of an action: a row of ``DISCRETE_ACTIONS``
    for an index, else the pair clipped to [-1, 1] (with ``reverse=False`` the speed maps
    [-1, 1] to [0, 1]). NaN, inf, non-real entries or a wrong shape raise ValueError."""
    if discrete:
        return _discrete(action)
    if isinstance(action, np.ndarray) and action.dtype.kind not in "biuf":
        raise ValueError(f"action must be real numbers, got dtype {action.dtype}")
    if not isinstance(action, np.ndarray):
        seq = action if isinstance(action, list | tuple) else None
        if seq is None or not all(is_real(a) for a in seq):
            raise ValueError(f"action must be a pair of real numbers, got {action!r}")
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (2,):
        raise ValueError(f"action must have shape (2,), got {a.shape}")
    a0 = float(a[0])
    a1 = float(a[1])
    if not (math.isfinite(a0) and math.isfinite(a1)):
        raise ValueError(f"action must be finite, got {action!r}")
    a0 = min(max(a0, -1.0), 1.0)
    a1 = min(max(a1, -1.0), 1.0)
    if not reverse:
        a0 = 0.5 * (a0 + 1.0)
    return a0, a1
