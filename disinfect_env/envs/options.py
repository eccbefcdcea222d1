"""The navigation env's constructor options, declared once: :class:`EnvOptions` (type,
default, validation and documentation of every option), :class:`RewardConfig` (the reward
weights), :func:`env_kwargs_from_config` (a TOML ``[env]`` table validated into keyword
arguments), the argument checks they share with ``reset`` and the constructor signature
derived from the options.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from disinfect_env.checks import check_bool, check_int, check_positive, is_real, optional
from disinfect_env.disinfection import SprayConfig, UVConfig
from disinfect_env.envs.interface import RANDOM_MAP_KINDS
from disinfect_env.lidar import LidarConfig
from disinfect_env.world import (
    RobotConfig,
    WorldConfig,
    check_step_size,
    config_from,
    robot_config,
)


# ============================================================================ checks
def _as_real(name: str, v: object) -> float:
    """A real number (not a bool, string, complex or None), as float; ValueError naming it."""
    if not is_real(v):
        raise ValueError(f"{name} must be a real number, got {v!r} ({type(v).__name__})")
    return float(v)


def _as_xy(name: str, v: object, allow_heading: bool = False) -> tuple[float, ...]:
    """(x, y) (or (x, y, heading)) of finite reals; ValueError naming the argument."""
    if isinstance(v, str | bytes) or not hasattr(v, "__len__"):
        raise ValueError(f"{name} must be a pair of numbers (x, y), got {v!r}")
    arr = np.asarray(v, dtype=object).reshape(-1)
    sizes = (2, 3) if allow_heading else (2,)
    if arr.size not in sizes or not all(is_real(a) for a in arr):
        what = "(x, y) or (x, y, heading)" if allow_heading else "(x, y)"
        raise ValueError(f"{name} must be {what} of real numbers, got {v!r}")
    out = tuple(float(a) for a in arr)
    if not all(math.isfinite(a) for a in out):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return out


def _check_map_name(name: str, v: object) -> str:
    if not isinstance(v, str):
        raise ValueError(f"{name} must be a string (a built-in map name or a file), got {v!r}")
    return v


def _check_random_maps(name: str, v: object):
    if v is not None and (not isinstance(v, str) or v not in RANDOM_MAP_KINDS):
        raise ValueError(f"{name} must be None or one of {RANDOM_MAP_KINDS}, got {v!r}")
    return v



@dataclass(frozen=True)
class RewardConfig:
    """Reward weights (all >= 0; penalties are subtracted). The reward is described in
    :mod:`disinfect_env.envs`.

    The scale: reaching the goal is worth ``goal`` plus ``progress`` per metre of geodesic
    distance covered (potential-based, so it sums to ``progress * (D(start) - D(end))`` over an
    episode whatever the route); the penalties are per second (time, contact, proximity) or per
    event (collision), so they do not depend on ``control_dt``. With the defaults a run that
    reaches the goal without contacts ends well above zero, and standing still until the
    default horizon costs ``time * horizon_s`` (4x the time of the path at v_max): the goal
    dominates.

    The proximity cost is the dense warning before a contact: ``proximity`` per second when
    the robot's body touches an obstacle, falling linearly to 0 at a gap of
    ``proximity_margin_m``. The gap is the exact distance from the robot-centre path of the
    step (its closest point to any obstacle square or wall, as ``info["min_clearance"]``)
    minus ``RobotConfig.radius_m``, in metres: what the lidar's nearest return approximates,
    without the gaps between rays or the range noise. The default margin (0.15 m) is below
    the 0.2 m gap on each side of a robot centred in a one-cell (1 m) corridor, so driving
    down the middle of a corridor is free.

    Attributes:
        progress: w_p, reward per metre of geodesic distance gained.
        coverage: w_c, reward per unit of coverage fraction gained (full coverage = w_c).
        collision: w_x, penalty when a new contact begins (a pymunk contact episode).
        contact: w_k, penalty per second spent touching an obstacle.
        proximity: w_q, penalty per second at zero gap (linear in the gap below the margin).
        proximity_margin_m: m, the gap (m) below which the proximity cost applies (0: off).
        time: w_t, penalty per second of simulated time.
        goal: w_g, bonus on the step that reaches the goal.
        discount: gamma of the shaping term in (0, 1]; 1 gives w_p (D(s) - D(s')).
    """

    progress: float = 1.0
    coverage: float = 10.0
    collision: float = 2.0
    contact: float = 1.0
    proximity: float = 0.0
    proximity_margin_m: float = 0.15
    time: float = 0.1
    goal: float = 20.0
    discount: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = _as_real(f"RewardConfig.{f.name}", getattr(self, f.name))
            if not math.isfinite(v) or v < 0:
                raise ValueError(f"RewardConfig.{f.name} must be finite and >= 0, got {v!r}")
        if not 0.0 < self.discount <= 1.0:
            raise ValueError(f"RewardConfig.discount must be in (0, 1], got {self.discount}")


def _config_check(cls: type) -> Callable[[str, object], Any]:
    def inner(name: str, v: object):
        return config_from(cls, v, name)

    return inner


def _check_choice(choices: tuple):
    def check(name: str, v: object):
        if v not in choices:
            raise ValueError(f"{name} must be one of {choices}, got {v!r}")
        return v
    return check


def _opt(default: Any, doc: str, check: Callable[[str, object], Any], kind: str):
    return field(default=default, metadata={"doc": doc, "check": check, "kind": kind})


@dataclass(frozen=True)
class EnvOptions:
    """The env's constructor options, declared once (validated in ``__post_init__``).

    ``DisinfectNavEnv(**kw)`` builds one of these from its keyword arguments (an unknown
    keyword is a TypeError naming it); :func:`env_kwargs_from_config` validates a TOML ``[env]``
    table with it; the Arguments table of the env's docstring is generated from the ``doc``
    metadata. The six config options take a config dataclass, a dict of its field overrides
    or None (defaults) and hold the frozen dataclass after validation.
    """

    map_name: str = _opt("paper20", "built-in map name or map file (ignored if ``grid`` is "
                         "given)", _check_map_name, "str")
    discrete: bool = _opt(False, "discrete actions (``DISCRETE_ACTIONS``) instead of the Box",
                          check_bool, "bool")
    world: WorldConfig = _opt(None, "WorldConfig: physics_dt, control_dt, solver",
                              _config_check(WorldConfig), "WorldConfig | dict")
    robot: RobotConfig = _opt(None, "RobotConfig: radius, speed and acceleration limits; or "
                              "a preset name of ``ROBOT_PRESETS`` (``turtlebot3-burger``), or a "
                              "dict of overrides that may start from ``preset``",
                              lambda n, v: robot_config(v, n), "RobotConfig | str | dict")
    lidar: LidarConfig = _opt(None, "LidarConfig: rays, range, noise",
                              _config_check(LidarConfig), "LidarConfig | dict")
    uv: UVConfig = _opt(None, "UVConfig: the lamp and the target dose",
                        _config_check(UVConfig), "UVConfig | dict")
    spray: SprayConfig = _opt(None, "SprayConfig: the optional spray model",
                              _config_check(SprayConfig), "SprayConfig | dict")
    reward: RewardConfig = _opt(None, "RewardConfig: reward weights (see Rewards)",
                                _config_check(RewardConfig), "RewardConfig | dict")
    max_episode_steps: int | None = _opt(
        None, "episode length in control steps (None: ``time_limit_s`` or the map-sized "
        "default, see Episode End)", optional(lambda n, v: check_int(n, v, 1)), "int | None")
    time_limit_s: float | None = _opt(
        None, "episode length in simulated seconds, rounded up to whole control steps (an "
        "alternative to ``max_episode_steps``; not both)", optional(check_positive),
        "float | None")
    horizon_factor: float = _opt(
        4.0, "the default horizon in multiples of the time the start-goal geodesic path takes "
        "at v_max (see Episode End)", check_positive, "float")
    goal_tolerance_m: float = _opt(0.5, "goal reached when the robot centre is this close, "
                                   "metres (on every map)", check_positive, "float")
    terminate_on_collision: bool = _opt(False, "end the episode on the first contact",
                                        check_bool, "bool")
    random_start_goal: bool = _opt(False, "draw a reachable start/goal pair on every reset",
                                   check_bool, "bool")
    random_maps: str | None = _opt(None, "draw a new map on every reset from a generator: "
                                   "``blocks``, ``rooms``, ``maze`` or ``ward`` (None: fixed map)",
                                   _check_random_maps, "str | None")
    geodesic_observation: bool = _opt(
        False, "append ``geodesic_distance`` and the direction of the geodesic way (to the "
        "next cell centre of the shortest path: round walls, clear of corners) to the "
        "observation", check_bool, "bool")
    observation_mode: str = _opt(
        "flat", "``flat``: the Box of Observation Space; ``dict``: the same entries as a Dict "
        "of ``lidar``, ``goal`` and ``robot`` (:mod:`disinfect_env.envs.observation`)",
        _check_choice(("flat", "dict")), "str")
    seed_split: str | None = _opt(
        None, "``train`` or ``test``: reset seeds in [0, 2**31) draw the split's tasks "
        "(:mod:`disinfect_env.tasks`); None: no rule", _check_choice((None, "train",
                                                                          "test")),
        "str | None")
    minimal_info: bool = _opt(
        False, "per-step info holds only ``MINIMAL_INFO_KEYS``; the full info comes on the "
        "terminal or truncated step (fast vector envs)", check_bool, "bool")
    turns_every: int = _opt(50, "recompute ``info['turns']`` every this many steps (exact "
                            "on the last step)", lambda n, v: check_int(n, v, 1), "int")
    render_px_per_cell: int = _opt(20, "pixels per cell of ``rgb_array`` frames, 1..200",
                                   lambda n, v: check_int(n, v, 1, 200), "int")

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, f.metadata["check"](f.name, getattr(self, f.name)))
        if self.max_episode_steps is not None and self.time_limit_s is not None:
            raise ValueError("give max_episode_steps or time_limit_s, not both")
        check_step_size(self.world, self.robot)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_kwargs(cls, kw: dict[str, Any], where: str = "DisinfectNavEnv") -> EnvOptions:
        """EnvOptions from keyword arguments; an unknown one is a TypeError naming it."""
        names = cls.names()
        for k in kw:
            if k == "goal_tolerance":
                raise TypeError(f"{where}: 'goal_tolerance' (world units) is now "
                                f"'goal_tolerance_m', in metres on every map (0.5 by default)")
            if k not in names:
                raise TypeError(f"{where} got an unknown option {k!r} (known: "
                                f"{', '.join(names)})")
        return cls(**kw)

    @classmethod
    def doc_table(cls) -> str:
        """The reST table of the options (name, type, default, meaning)."""
        rows = []
        for f in fields(cls):
            d = "None" if f.default is None else repr(f.default)
            rows.append((f"``{f.name}``", f.metadata["kind"], d, f.metadata["doc"]))
        w = [max(len(r[i]) for r in rows + [("option", "type", "default", "")]) for i in
             range(3)]
        rule = "    " + "  ".join("=" * n for n in w) + "  " + "=" * 40
        head = ("option", "type", "default")
        lines = [rule, "    " + "  ".join(h.ljust(n) for h, n in zip(head, w)) + "  meaning",
                 rule]
        for r in rows:
            lines.append("    " + "  ".join(c.ljust(n) for c, n in zip(r[:3], w)) + "  " + r[3])
        lines.append(rule)
        return "\n".join(lines)


_CONFIGURABLE = EnvOptions.names()


def env_kwargs_from_config(d: dict) -> dict:
    """Validate an experiment config's ``[env]`` table and return env keyword arguments.

    Keys are the fields of :class:`EnvOptions`; the six config tables are dicts of
    dataclass-field overrides and come back as the frozen dataclasses. Only the keys given come
    back. An unknown key (top level or in a table) or a bad value raises ValueError naming it.
    """
    if not isinstance(d, dict):
        raise ValueError(f"the [env] table must be a dict, got {type(d).__name__}")
    for k in d:
        if k not in _CONFIGURABLE:
            raise ValueError(f"unknown key {k!r} in [env] (known: {', '.join(_CONFIGURABLE)})")
    label = {f.name: f for f in fields(EnvOptions)}
    out = {}
    for k, v in d.items():
        name = f"[env.{k}]" if label[k].metadata["kind"].endswith("| dict") else k
        out[k] = label[k].metadata["check"](name, v)
    EnvOptions(**out)  # the cross-field checks (horizon, step size)
    return out



def _options_signature() -> inspect.Signature:
    params = [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    for name, default in (("map_name", EnvOptions.map_name), ("grid", None),
                          ("render_mode", None)):
        params.append(inspect.Parameter(name, inspect.Parameter.POSITIONAL_OR_KEYWORD,
                                        default=default))
    for f in fields(EnvOptions):
        if f.name == "map_name":
            continue
        params.append(inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY,
                                        default=f.default))
    return inspect.Signature(params)
