"""Validation of the per-method and shared tables of an experiment config at load time:
``[params.<label>]`` (checked against the planner's, room planner's or PPO's parameters by
building it once), ``[env]`` (through the env's own option checks) and ``[tracker]`` (the
executor's TrackerConfig). Every fault is a :class:`~experiments.config.ConfigError`.
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from experiments.config_jobs import ConfigError


def _validate_params(method: str, label: str, params: dict[str, Any],
                     mission: str = "nav") -> None:
    """Unknown keys name the key and list the valid ones; values are checked by building the
    planner (or the PPO config) once. Nothing is imported for a method without parameters."""
    if not params:
        return
    where = f"[params.{label}]" + (f" (method {method!r})" if label != method else "")
    if "seed" in params:
        raise ConfigError(f"{where}: 'seed' comes from the seeds list, not params")
    if mission == "room":
        from agents import make_room_planner  # type: ignore[attr-defined]

        if method == "ppo":
            unknown = [k for k in params if k != "pretrained"]
            if unknown:
                raise ConfigError(f"{where}: the room mission's ppo takes only 'pretrained' "
                                  f"(a shipped room policy or a directory), got "
                                  f"{', '.join(map(repr, unknown))}")
            return
        try:
            make_room_planner(method, seed=0, **params)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{where}: {e}") from None
        return
    if method == "ppo":
        _validate_ppo(where, params)
        return
    from agents import make_planner, planner_params

    try:
        valid = [k for k in planner_params(method) if k != "seed"]
    except ImportError as e:
        raise ConfigError(f"{where}: cannot check parameters, planner {method!r} failed to "
                          f"import: {e}") from None
    unknown = [k for k in params if k not in valid]
    if unknown:
        raise ConfigError(
            f"{where}: unknown parameter(s) {', '.join(map(repr, unknown))}; valid: "
            f"{', '.join(valid)}"
        )
    try:
        make_planner(method, seed=0, **params)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{where}: {e}") from None


def _check_dataclass_kwargs(cls: type, params: Mapping[str, Any], where: str,
                            what: str = "parameter", exclude: tuple[str, ...] = ()) -> None:
    """ConfigError naming unknown keys (and listing the valid ones) or a rejected value."""
    valid = [f.name for f in fields(cls) if f.init and f.name not in exclude]
    unknown = [k for k in params if k not in valid]
    if unknown:
        raise ConfigError(
            f"{where}: unknown {what}(s) {', '.join(map(repr, unknown))}; valid: "
            f"{', '.join(valid)}"
        )
    try:
        cls(**params)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{where}: {e}") from None


def _validate_ppo(where: str, params: dict[str, Any]) -> None:
    from agents.learners.ppo import PPOConfig

    if "checkpoint" in params:
        raise ConfigError(
            f"{where}: checkpoint is not a config key: the runner keeps the trained policy "
            "in <out>/artifacts/ppo-<hash>/ (policy.json + policy.pt); load it elsewhere "
            "with pretrained = \"<that directory>\", or call train_ppo(checkpoint=...)")
    _check_dataclass_kwargs(PPOConfig, params, where)
    pre = params.get("pretrained")
    if isinstance(pre, str) and pre.lower().endswith(".zip") and os.path.isfile(pre) and (
            params.get("trust_pickle") is not True):
        from agents.learners.policy_io import SETTINGS_FILE

        if not os.path.exists(os.path.join(os.path.dirname(pre) or ".", SETTINGS_FILE)):
            raise ConfigError(
                f"{where}: pretrained = {pre!r} is a stable-baselines3 zip, which holds "
                "pickles (loading it runs code): set trust_pickle = true only if you trust "
                "its source, or use a policy saved in the policy format")


ROOM_ENV_KEYS = ("coverage_target", "time_limit_s")


def _validate_env(env: dict[str, Any], mission: str = "nav") -> None:
    """``[env]`` goes through ``disinfect_env.envs.env_kwargs_from_config``; with
    ``mission = "room"`` it may also hold DisinfectRoom-v0's own keys (``ROOM_ENV_KEYS``),
    which must be positive finite numbers. The first version's ``[env.tracker]`` is an
    error that says where it moved."""
    from disinfect_env.envs import env_kwargs_from_config

    if "tracker" in env:
        raise ConfigError(
            "[env.tracker] moved to a top-level [tracker] table (the executor's tracker "
            "settings are part of the job, not of the env); the smooth/adaptive_speed "
            "switches are now executors = [\"raw\", \"spline\", \"adaptive\"]"
        )
    env = dict(env)
    if mission == "room":
        for key in ROOM_ENV_KEYS:
            if key not in env:
                continue
            value = env.pop(key)
            if (isinstance(value, bool) or not isinstance(value, (int, float))
                    or not math.isfinite(value) or value <= 0):
                raise ConfigError(f"[env]: {key} must be a positive finite number, got {value!r}")
            if key == "coverage_target" and value > 1:
                raise ConfigError(f"[env]: coverage_target is a fraction in (0, 1], got {value!r}")
    try:
        env_kwargs_from_config(copy.deepcopy(env))
    except (TypeError, ValueError, KeyError) as e:
        raise ConfigError(f"[env]: {e}") from None


def _validate_tracker(tracker: Any) -> None:
    if not isinstance(tracker, Mapping):
        raise ConfigError("[tracker] must be a table")
    from agents.execution.executors import TRACKER_EXCLUDED

    per_executor = [k for k in tracker if k in TRACKER_EXCLUDED]
    if per_executor:
        raise ConfigError(
            f"[tracker]: {', '.join(per_executor)} is set by the executor "
            "(executors = [\"raw\", \"spline\", \"adaptive\"]), not in [tracker]"
        )
    from agents.execution.tracking import TrackerConfig

    _check_dataclass_kwargs(TrackerConfig, tracker, "[tracker]", "key", TRACKER_EXCLUDED)
