"""DisinfectNavEnv: a UV-C disinfection robot navigating a grid map (Gymnasium API).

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
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numba import njit
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from disinfect_env.checks import check_bool, check_int, check_positive, is_real, optional
from disinfect_env.disinfection import DoseModel, SprayConfig, UVConfig
from disinfect_env.geometry import seg_boxes_distance_nb
from disinfect_env.lidar import Lidar, LidarConfig, scan_kernel
from disinfect_env.maps import GENERATORS, GridMap, get_map, random_query
from disinfect_env.metrics import trajectory_turns
from disinfect_env.world import RobotConfig, World, WorldConfig, check_step_size, config_from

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
]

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


# ============================================================================ config
@dataclass(frozen=True)
class RewardConfig:
    """Reward weights (all >= 0; penalties are subtracted). See the module docstring.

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
    robot: RobotConfig = _opt(None, "RobotConfig: radius, speed and acceleration limits",
                              _config_check(RobotConfig), "RobotConfig | dict")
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
    goal_tolerance: float = _opt(0.5, "goal reached when the robot centre is this close, "
                                 "world units", check_positive, "float")
    terminate_on_collision: bool = _opt(False, "end the episode on the first contact",
                                        check_bool, "bool")
    random_start_goal: bool = _opt(False, "draw a reachable start/goal pair on every reset",
                                   check_bool, "bool")
    random_maps: str | None = _opt(None, "draw a new map on every reset from a generator: "
                                   "``blocks``, ``rooms`` or ``maze`` (None: fixed map)",
                                   _check_random_maps, "str | None")
    geodesic_observation: bool = _opt(
        False, "append ``geodesic_distance`` and the direction of the geodesic way (to the "
        "next cell centre of the shortest path: round walls, clear of corners) to the "
        "observation", check_bool, "bool")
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


# ============================================================================ kernels
@njit(cache=True, fastmath=False)
def _interp_field(field, x, y):  # pragma: no cover - jitted
    """Bilinear interpolation of a cell-centre field at (x, y) over finite entries; -1 if none."""
    h = field.shape[0]
    w = field.shape[1]
    fx = x - 0.5
    fy = y - 0.5
    c0 = math.floor(fx)
    r0 = math.floor(fy)
    tx = fx - c0
    ty = fy - r0
    acc = 0.0
    wsum = 0.0
    for dr in range(2):
        r = int(r0) + dr
        if r < 0 or r >= h:
            continue
        wy = ty if dr == 1 else 1.0 - ty
        for dc in range(2):
            c = int(c0) + dc
            if c < 0 or c >= w:
                continue
            v = field[r, c]
            if v < math.inf:
                wt = wy * (tx if dc == 1 else 1.0 - tx)
                acc += wt * v
                wsum += wt
    if wsum <= 1e-12:
        return -1.0
    return acc / wsum


@njit(cache=True, fastmath=False)
def _fill_obs(x, y, h, gx, gy, dist_scale, speed_n, omega_n, offsets, boxes, max_range, noise,
              sigma, out):  # pragma: no cover - jitted
    """The first N + 5 observation entries (see DisinfectNavEnv's Observation Space) into out;
    ``dist_scale`` converts world units to the observation's distance unit."""
    n = offsets.shape[0]
    scan_kernel(x, y, h, offsets, boxes, max_range, noise, sigma, out)
    dx = gx - x
    dy = gy - y
    d = math.hypot(dx, dy)
    if d > 0.0:
        ch = math.cos(h)
        sh = math.sin(h)
        cb = (dx * ch + dy * sh) / d
        sb = (dy * ch - dx * sh) / d
    else:
        cb = 1.0
        sb = 0.0
    out[n] = min(d * dist_scale, 5.0)
    out[n + 1] = min(max(sb, -1.0), 1.0)
    out[n + 2] = min(max(cb, -1.0), 1.0)
    out[n + 3] = min(max(speed_n, -1.0), 1.0)
    out[n + 4] = min(max(omega_n, -1.0), 1.0)


@njit(cache=True, fastmath=False)
def _next_centre_direction(field, x, y, gx, gy):  # pragma: no cover - jitted
    """Unit vector from (x, y) to the centre of the next cell on the shortest 8-connected
    cell-centre path to the goal: the neighbour of the robot's cell with the least geodesic
    distance (a diagonal neighbour only if both side cells are reachable, as in the field),
    or the goal itself from the goal's cell; (0, 0) where undefined (off the field)."""
    h = field.shape[0]
    w = field.shape[1]
    c = int(math.floor(x))
    r = int(math.floor(y))
    if r < 0 or r >= h or c < 0 or c >= w or not field[r, c] < math.inf:
        return 0.0, 0.0
    best = field[r, c]
    tx = gx
    ty = gy
    for dr in range(-1, 2):
        for dc in range(-1, 2):
            if dr == 0 and dc == 0:
                continue
            rr = r + dr
            cc = c + dc
            if rr < 0 or rr >= h or cc < 0 or cc >= w:
                continue
            if dr != 0 and dc != 0 and not (field[r, cc] < math.inf and field[rr, c] < math.inf):
                continue
            v = field[rr, cc]
            if v < best - 1e-12:
                best = v
                tx = cc + 0.5
                ty = rr + 0.5
    dx = tx - x
    dy = ty - y
    d = math.hypot(dx, dy)
    if d < 1e-9:
        return 0.0, 0.0
    return dx / d, dy / d


def geodesic_distance_field(occupancy: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
    """(H, W) geodesic distance (world units) from each free cell centre to ``goal``.

    8-connected Dijkstra from the goal's cell (edges 1 and sqrt(2); a diagonal step needs both
    side cells free), plus the goal's distance from its cell centre; ``inf`` on obstacle cells
    and cells not connected to the goal.
    """
    occ = np.asarray(occupancy) == 0
    h, w = occ.shape
    idx = np.full((h, w), -1, dtype=np.int64)
    n = int(occ.sum())
    idx[occ] = np.arange(n)
    gc = min(int(math.floor(goal[0])), w - 1)
    gr = min(int(math.floor(goal[1])), h - 1)
    field = np.full((h, w), np.inf)
    if not occ[gr, gc]:
        return field
    rows, cols, wts = [], [], []

    def link(a: np.ndarray, b: np.ndarray, ok: np.ndarray, weight: float) -> None:
        rows.append(a[ok])
        cols.append(b[ok])
        wts.append(np.full(int(ok.sum()), weight))

    # right, up, up-right, up-left
    link(idx[:, :-1], idx[:, 1:], occ[:, :-1] & occ[:, 1:], 1.0)
    link(idx[:-1, :], idx[1:, :], occ[:-1, :] & occ[1:, :], 1.0)
    diag = math.sqrt(2.0)
    ok = occ[:-1, :-1] & occ[1:, 1:] & occ[1:, :-1] & occ[:-1, 1:]
    link(idx[:-1, :-1], idx[1:, 1:], ok, diag)
    link(idx[:-1, 1:], idx[1:, :-1], ok, diag)
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    g = coo_matrix((np.concatenate(wts), (r, c)), shape=(n, n)).tocsr()
    d = dijkstra(g, directed=False, indices=int(idx[gr, gc]))
    field[occ] = d + math.hypot(goal[0] - (gc + 0.5), goal[1] - (gr + 0.5))
    field.setflags(write=False)
    return field


class _LRU(OrderedDict):
    """A tiny bounded cache (keeps memory flat when maps are drawn at random)."""

    def __init__(self, size: int) -> None:
        super().__init__()
        self.size = size

    def get_or(self, key, make):
        if key in self:
            self.move_to_end(key)
            return self[key]
        val = make()
        self[key] = val
        while len(self) > self.size:
            self.popitem(last=False)
        return val

    def __reduce__(self):
        return (self.__class__, (self.size,), None, None, iter(self.items()))


def _intrusion(gap: float, margin: float) -> float:
    """(margin - gap) / margin clipped to [0, 1]: 0 at or beyond the margin, 1 at contact."""
    if margin <= 0.0 or gap >= margin:
        return 0.0
    return 1.0 if gap <= 0.0 else (margin - gap) / margin


def _wrap_angle(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi




def _generator_span_m(kind: str) -> float:
    """Height + width (m) of the maps a generator draws with its default size."""
    p = inspect.signature(GENERATORS[kind]).parameters
    cell = p["cell_size"].default if "cell_size" in p else 1.0
    return (p["height"].default + p["width"].default) * float(cell)


class _Bundle(NamedTuple):
    grid: GridMap
    lidar: Lidar
    dose_model: DoseModel
    nav_grid: GridMap
    boxes: np.ndarray


# ============================================================================ env
class DisinfectNavEnv(gym.Env):
    """Navigate a UV-C disinfection robot to a goal on a grid map, disinfecting on the way.

    ## Description
    A disc robot (radius 0.3 m by default) drives as a unicycle through a pymunk world built
    from a :class:`~disinfect_env.maps.GridMap` (one world unit = one cell of ``cell_size``
    metres). It carries a UV-C point lamp whose dose accumulates on the faces of the obstacles
    that face free space (:class:`~disinfect_env.disinfection.DoseModel`), and a 2-D lidar. The
    task, after the paper's adaptive-speed navigation, is to reach the goal quickly without
    collisions while disinfecting the obstacle faces along the way (slowing down near them
    raises the dose). Obstacles and walls are static; contacts are pymunk's.

    ## Action Space
    ``DisinfectNav-v0``: ``Box(-1, 1, (2,), float32)``; ``a[0]`` maps to the speed
    ``v = a[0] v_max`` (``RobotConfig.reverse=False``: ``v = (a[0] + 1) / 2 v_max``) and ``a[1]``
    to the turn rate ``omega = a[1] omega_max`` (counter-clockwise positive). Values outside
    [-1, 1] are clipped; NaN, inf, complex numbers or a wrong shape raise ValueError. The
    acceleration limits of RobotConfig then apply per control step.

    ``DisinfectNavDiscrete-v0``: ``Discrete(8)``, rows of ``DISCRETE_ACTIONS`` as
    (v / v_max, omega / omega_max), names in ``DISCRETE_ACTION_NAMES``: 0 ``forward`` (1, 0),
    1 ``slow_forward`` (0.3, 0), 2 ``forward_left`` (0.5, 0.5), 3 ``forward_right``
    (0.5, -0.5), 4 ``turn_left`` (0, 1), 5 ``turn_right`` (0, -1), 6 ``stop`` (0, 0),
    7 ``reverse`` (-0.5, 0) (with ``RobotConfig.reverse=False`` it stops instead). An index
    outside 0..7, a non-integer or NaN raises ValueError.

    ## Observation Space
    ``Box(low, high, (N + 5,), float32)`` with N = ``LidarConfig.n_rays`` (32 by default), or
    ``(N + 8,)`` with ``geodesic_observation=True``; names in ``env.observation_names`` /
    :func:`observation_names`. Distances are metres / ``GOAL_DISTANCE_SCALE_M`` (20 m), so a
    value means the same distance on every map:

    ======================  ===========  ======================================================
    entry                   range        meaning
    ======================  ===========  ======================================================
    ``lidar_00..N-1``       [0, 1]       range / max_range of ray i from the robot centre (1 =
                                         no hit within range); ray angles in
                                         :func:`disinfect_env.lidar.ray_offsets` (360 deg: ray
                                         0 points backwards, ray N/2 ahead, counter-clockwise)
    ``goal_distance``       [0, 5]       Euclidean distance to the goal, m / 20, clipped at 5
    ``goal_bearing_sin``    [-1, 1]      sin of the goal's bearing relative to the heading
    ``goal_bearing_cos``    [-1, 1]      cos of that bearing (1 = goal straight ahead)
    ``speed_v``             [-1, 1]      actual forward speed after contacts / v_max
    ``speed_omega``         [-1, 1]      turn rate / omega_max
    ``geodesic_distance``   [0, 5]       (option) geodesic distance to the goal round the
                                         walls (module docstring), m / 20, clipped at 5
    ``geodesic_dir_sin``    [-1, 1]      (option) sin of the direction, relative to the
                                         heading, to the centre of the next cell on the
                                         shortest 8-connected cell-centre path (the neighbour
                                         of the robot's cell with the least geodesic distance;
                                         the goal itself from the goal's cell): the way round
                                         walls, clear of corners
    ``geodesic_dir_cos``    [-1, 1]      (option) its cos (1 = the way is straight ahead); at
                                         the goal or where undefined, the goal's bearing
    ======================  ===========  ======================================================

    ## Rewards
    ``r = w_p (D(s) - gamma D(s')) + w_c (coverage' - coverage) - w_x [new contact]
    - w_k dt [touching] - w_q dt clip((m - g) / m, 0, 1) - w_t dt + w_g [goal reached]`` with
    D the geodesic distance to the goal in metres (module docstring), dt = ``control_dt`` in
    seconds, g the gap in metres between the robot's body and the nearest obstacle on the
    step's path, m = ``proximity_margin_m`` and the weights of :class:`RewardConfig` (defaults
    w_p = 1 per m, w_c = 10, w_x = 2 per new contact, w_k = 1 per second touching, w_q = 0
    (opt-in, e.g. 1 per second at zero gap), m = 0.15 m, w_t = 0.1 per second, w_g = 20,
    gamma = 1). Each term is in ``info`` as ``reward_progress``, ``reward_coverage``,
    ``reward_collision`` (<= 0),
    ``reward_contact`` (<= 0), ``reward_proximity`` (<= 0), ``reward_time`` (<= 0),
    ``reward_goal``; they sum to the reward. Scale: reaching the goal earns w_g plus w_p per
    metre of the start's geodesic distance; standing still until truncation costs w_t times
    the horizon in seconds (less the dose it gathers); a uniformly random policy pays mostly
    the contact, proximity and time costs. tests/test_env.py checks that following optimal's
    path beats standing still by ``REWARD_MARGIN`` on both built-in maps and that the mean
    random-policy return on paper20 lies in ``RANDOM_RETURN_BAND`` (-300 to -20 per
    episode). Subclasses change the reward by overriding
    :meth:`reward_terms` (and ``reward_term_names``) and the episode end by overriding
    :meth:`is_terminated`; both receive a :class:`StepEvent`.

    ## Starting State
    The map's start and goal (or ``reset(options=...)``'s ``start``, ``goal``, ``heading``;
    ``start`` may also be (x, y, heading)); the heading defaults to the goal's direction. With
    ``random_start_goal=True`` each reset draws a reachable (start, goal) pair of free cell
    centres at least a third of the map diagonal apart and a uniform heading from
    ``self.np_random``; with ``random_maps`` in {"blocks", "rooms", "maze"} each reset also
    draws a new map from ``self.np_random`` (unless ``options["map"]`` is given). A map
    without a start or goal gets a random one. The robot starts at rest with zero dose.
    ``options["map"]`` (a GridMap or a map name) replaces the env's map for this and later
    resets, while ``start``, ``goal`` and ``heading`` apply to one reset only; a later reset
    without them uses the (new) map's start and goal. A reset that raises (a bad option, an
    unreachable goal) leaves the env exactly as it was, random generator included.

    ## Episode End
    Terminated when the robot centre is within ``goal_tolerance`` (world units) of the goal
    (``info["success"]``), or on a contact if ``terminate_on_collision``. Truncated (inside the
    env) after ``env.max_episode_steps`` control steps, which ``env.spec.max_episode_steps``
    reports; ``gymnasium.make(id, max_episode_steps=N)`` sets it to N, longer or shorter than
    the default (the registered ``TimeLimitSync`` wrapper passes N to the env). The horizon
    is fixed when the env is built: ``max_episode_steps``, else ``ceil(time_limit_s /
    control_dt)``, else the default ``ceil(horizon_factor * L / (v_max * control_dt))`` with
    ``horizon_factor = 4`` and L (m) the geodesic start-goal distance of the map's own query
    (the 8-connected geodesic is at least the optimal path, so the default is at least four
    times the optimal path's time at v_max), or, with random start/goal, random maps or a map
    without a start or goal, half the map's height + width. A map given by
    ``reset(options={"map": ...})`` keeps the horizon (``env.spec`` stays true); call
    ``set_max_episode_steps(n)`` between episodes to change it. Executors that drive slowly
    (the adaptive executor crawls at 0.1-0.15 m/s near walls) pass their own
    ``max_episode_steps`` or ``time_limit_s``. ``step()`` after the
    episode ended (terminated or truncated) raises RuntimeError: call ``reset()``.

    Step ``info`` (also returned by reset; with ``minimal_info=True`` only ``is_success`` and
    ``cost``, ``MINIMAL_INFO_KEYS``, except on the terminal or truncated step, which carries the
    full dict): ``success``/``is_success``; ``collisions`` (pymunk contact episodes so far);
    ``coverage`` and ``mean_dose`` (J/m^2) of the dose model; ``path_length`` (travelled, world
    units, the length of ``trajectory``); ``turns`` (``metrics.trajectory_turns`` of
    ``trajectory``, recomputed every ``turns_every`` control steps and exactly on the terminal
    or truncated step, held in between); ``time_s`` (simulated); ``min_clearance`` (minimum
    distance so far from the robot-centre path, the polyline ``trajectory``, to any obstacle
    square or wall, world units; the robot touches an obstacle at ``radius = radius_m /
    cell_size``); ``cost`` (1.0 on a step that collides, touches or whose path segment comes
    within ``clearance = (radius_m + safety_margin_m) / cell_size`` of an obstacle, else 0.0);
    ``pose`` (x, y, heading in (-pi, pi]) float64; plus ``geodesic_distance`` and
    ``goal_distance`` (world units) and the reward terms.

    ## Arguments
    ``DisinfectNavEnv(map_name=None, grid=None, render_mode=None, **options)``: ``grid`` (a
    GridMap, instead of ``map_name``), ``render_mode`` (``"rgb_array"`` or ``"human"``) and the
    options of :class:`EnvOptions` (an unknown option is a TypeError naming it; a bad value a
    ValueError naming it). :func:`env_kwargs_from_config` validates a TOML ``[env]`` table.

<<OPTIONS>>

    Attributes for planners and rendering (on ``env.unwrapped``): ``grid``, ``start``,
    ``goal``, ``world``, ``lidar``, ``dose_model``, ``clearance``, ``trajectory`` (control-step
    positions so far, world units, a read-only view), ``speeds`` (actual forward speed at each
    of those, m/s), ``last_ranges`` (the latest lidar ranges, world units), ``distance_field``,
    ``max_episode_steps``, ``options`` (the EnvOptions).

    ## Version History
    * v0: initial version; the reward scale, the metre-based ``goal_distance``, the
      ``reverse`` discrete action, ``minimal_info``, ``geodesic_observation`` and the honest
      map-sized horizon came in the RL-usability revision; the ``proximity`` reward term, the
      larger contact penalties (w_x 2 -> 5, w_k 1 -> 2) and the next-cell-centre
      ``geodesic_dir`` (before: the steepest descent of the interpolated field, which led into
      corners) in the collision revision.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}
    #: names of the reward terms :meth:`reward_terms` returns (info keys ``reward_<name>``)
    reward_term_names: tuple[str, ...] = REWARD_TERMS

    def __init__(
        self,
        map_name: str | None = None,
        grid: GridMap | None = None,
        render_mode: str | None = None,
        **options: Any,
    ) -> None:
        if map_name is not None:
            options["map_name"] = map_name
        opts = EnvOptions.from_kwargs(options, type(self).__name__)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        if grid is not None and not isinstance(grid, GridMap):
            raise ValueError(f"grid must be a GridMap, got {type(grid).__name__}")
        self.options = opts
        self.render_mode = render_mode
        self.world_config: WorldConfig = opts.world
        self.robot_config: RobotConfig = opts.robot
        self.lidar_config: LidarConfig = opts.lidar
        self.uv_config: UVConfig = opts.uv
        self.spray_config: SprayConfig = opts.spray
        self.reward_config: RewardConfig = opts.reward
        self.discrete = opts.discrete
        self.goal_tolerance = opts.goal_tolerance
        self.terminate_on_collision = opts.terminate_on_collision
        self.random_start_goal = opts.random_start_goal
        self.random_maps = opts.random_maps
        self.turns_every = opts.turns_every
        self.render_px_per_cell = opts.render_px_per_cell
        self.minimal_info = opts.minimal_info
        self.geodesic_observation = opts.geodesic_observation
        self._base_grid = grid if grid is not None else get_map(opts.map_name)

        n = self.lidar_config.n_rays
        self.observation_names = observation_names(n, self.geodesic_observation)
        cap = GOAL_DISTANCE_CAP
        low = [0.0] * n + [0.0, -1.0, -1.0, -1.0, -1.0]
        high = [1.0] * n + [cap, 1.0, 1.0, 1.0, 1.0]
        if self.geodesic_observation:
            low += [0.0, -1.0, -1.0]
            high += [cap, 1.0, 1.0]
        self.observation_space = spaces.Box(np.array(low, dtype=np.float32),
                                            np.array(high, dtype=np.float32), dtype=np.float32)
        if self.discrete:
            self.action_space = spaces.Discrete(len(DISCRETE_ACTIONS))
        else:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

        self._substeps = self.world_config.substeps
        self._substep_pos = np.zeros((self._substeps, 2))
        self._map_cache = _LRU(8)  # content hash -> _Bundle
        self._field_cache = _LRU(64)  # (nav hash, goal) -> distance field
        self._viewer = None
        self.world: World | None = None
        self._over: str | None = None
        self._n = 0
        self._apply_bundle(self._bundle(self._base_grid))
        self._traj = np.zeros((0, 2))
        self._speeds = np.zeros(0)
        if opts.max_episode_steps is not None:
            steps = opts.max_episode_steps
        elif opts.time_limit_s is not None:
            steps = int(math.ceil(opts.time_limit_s / self.world_config.control_dt - 1e-9))
        else:
            steps = self._default_horizon(opts.horizon_factor)
        self.set_max_episode_steps(steps)

    # ----------------------------------------------------------------- spec and horizon
    @property
    def spec(self):
        """The EnvSpec (set by ``gymnasium.make``), its ``max_episode_steps`` the env's own."""
        s = self.__dict__.get("_spec")
        if s is not None and s.max_episode_steps != self.max_episode_steps:
            s = dataclasses.replace(s, max_episode_steps=self.max_episode_steps)
        return s

    @spec.setter
    def spec(self, value) -> None:
        self.__dict__["_spec"] = value

    def _default_horizon(self, factor: float) -> int:
        grid = self._base_grid
        if self.random_maps is not None:
            span_m = 0.5 * _generator_span_m(self.random_maps)
        else:
            span_m = 0.5 * (grid.width + grid.height) * grid.cell_size
        if self.random_maps is None and not self.random_start_goal and grid.start is not None \
                and grid.goal is not None:
            try:
                start, goal = grid.validate_query(clearance=self.radius)
                d = _interp_field(self._field(goal), start[0], start[1])
                if d > 0.0:
                    span_m = d * grid.cell_size
            except ValueError:
                pass  # reset will say what is wrong with the query
        rc, wc = self.robot_config, self.world_config
        return max(1, int(math.ceil(factor * span_m / (rc.v_max * wc.control_dt) - 1e-9)))

    def set_max_episode_steps(self, steps: int) -> None:
        """Set the horizon (control steps); takes effect for the episode running now too."""
        steps = check_int("max_episode_steps", steps, 1)
        self.max_episode_steps = steps
        m = steps + 1
        keep = min(len(self._traj), m)
        traj, speeds = np.zeros((m, 2)), np.zeros(m)
        traj[:keep] = self._traj[:keep]
        speeds[:keep] = self._speeds[:keep]
        self._traj, self._speeds = traj, speeds

    # ----------------------------------------------------------------- map handling
    def _bundle(self, grid: GridMap) -> _Bundle:
        """Lidar, dose model and navigation grid of a map (cached; does not change the env)."""
        radius = float(self.robot_config.radius_m) / float(grid.cell_size)

        def make():
            lid = Lidar(self.lidar_config, grid.boxes, float(grid.cell_size))
            dose = DoseModel(grid, self.uv_config, self.spray_config)
            nav = grid.inflate(radius) if radius >= 0.5 else grid
            boxes = np.ascontiguousarray(grid.boxes, dtype=np.float64)
            return _Bundle(grid, lid, dose, nav, boxes)

        b = self._map_cache.get_or(grid.content_hash(), make)
        return b if b.grid is grid else b._replace(grid=grid)

    def _apply_bundle(self, b: _Bundle) -> None:
        self.grid = b.grid
        self.cell_size = float(b.grid.cell_size)
        self.radius = float(self.robot_config.radius_m) / self.cell_size
        self.clearance = self.robot_config.clearance_m / self.cell_size
        self.lidar, self.dose_model, self._nav_grid = b.lidar, b.dose_model, b.nav_grid
        self._boxes = b.boxes

    def _field(self, goal: tuple[float, float], nav: GridMap | None = None) -> np.ndarray:
        nav = self._nav_grid if nav is None else nav
        key = (nav.content_hash(), float(goal[0]), float(goal[1]))
        return self._field_cache.get_or(key, lambda: geodesic_distance_field(nav.occupancy, goal))

    def _geodesic(self, x: float, y: float) -> float:
        d = _interp_field(self.distance_field, x, y)
        return self._last_geo if d < 0.0 else d

    # ----------------------------------------------------------------- reset
    @staticmethod
    def _check_reset_options(options: dict[str, Any] | None) -> dict[str, Any]:
        if options is None:
            return {}
        if not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None, got {type(options).__name__}")
        opts = dict(options)
        for k in opts:
            if k not in _OPTION_KEYS:
                raise ValueError(f"unknown reset option {k!r} (known: {', '.join(_OPTION_KEYS)})")
        if opts.get("start") is not None:
            opts["start"] = _as_xy("start", opts["start"], allow_heading=True)
        if opts.get("goal") is not None:
            opts["goal"] = _as_xy("goal", opts["goal"])
        if opts.get("heading") is not None:
            h = _as_real("heading", opts["heading"])
            if not math.isfinite(h):
                raise ValueError(f"heading must be finite, got {opts['heading']!r}")
            opts["heading"] = h
        m = opts.get("map")
        if m is not None and not isinstance(m, GridMap | str) and not hasattr(m, "__fspath__"):
            raise ValueError(f"map must be a GridMap, a map name or a path, got {m!r}")
        return opts

    def _plan_episode(self, opts: dict[str, Any], rng: np.random.Generator) -> dict[str, Any]:
        """Everything a reset sets, computed without changing the env (so a failure can't)."""
        if opts.get("map") is not None:
            bundle = self._bundle(get_map(opts["map"]))
        elif self.random_maps is not None:
            bundle = self._bundle(GENERATORS[self.random_maps](rng=rng))
        else:
            bundle = self._bundle(self.grid)
        grid = bundle.grid
        radius = float(self.robot_config.radius_m) / float(grid.cell_size)
        start = opts.get("start")
        heading = opts.get("heading")
        if start is not None and len(start) == 3:
            if heading is None:
                heading = start[2]
            start = start[:2]
        goal = opts.get("goal")
        need_random = (
            self.random_start_goal
            or (start is None and grid.start is None)
            or (goal is None and grid.goal is None)
        )
        if need_random and (start is None or goal is None):
            rs, rg = random_query(bundle.nav_grid, rng)
            if heading is None and start is None:
                heading = float(rng.uniform(-math.pi, math.pi))
            start = rs if start is None else start
            goal = rg if goal is None else goal
        start, goal = grid.validate_query(start, goal, clearance=radius)
        if heading is None:
            heading = math.atan2(goal[1] - start[1], goal[0] - start[0])
        field = self._field(goal, bundle.nav_grid)
        d0 = _interp_field(field, start[0], start[1])
        own = field[grid.cell_of(start)]
        # the start's own cell must connect to the goal (on an inflated navigation grid, for a
        # robot wider than a cell, a reachable neighbouring centre is enough)
        if d0 < 0.0 or (bundle.nav_grid is grid and not math.isfinite(own)):
            raise ValueError(
                f"goal ({goal[0]:g}, {goal[1]:g}) is not reachable from start "
                f"({start[0]:g}, {start[1]:g}) for a robot of radius {radius:g}"
            )
        world = World(grid, start, float(heading), self.world_config, self.robot_config)
        return dict(bundle=bundle, start=start, goal=goal, heading=float(heading), field=field,
                    d0=float(d0), world=world)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        opts = self._check_reset_options(options)
        old_rng = self._np_random
        old_seed = self._np_random_seed
        old_state = old_rng.bit_generator.state if old_rng is not None else None
        try:
            super().reset(seed=seed)
            plan = self._plan_episode(opts, self.np_random)
        except BaseException:
            self._np_random, self._np_random_seed = old_rng, old_seed
            if old_rng is not None:
                old_rng.bit_generator.state = old_state
            raise
        self._apply_bundle(plan["bundle"])
        start, goal, heading = plan["start"], plan["goal"], plan["heading"]
        self.start, self.goal = start, goal
        self.distance_field = plan["field"]
        self.world = plan["world"]
        self.dose_model.reset()
        self._over = None
        self._n = 0
        self._traj[0] = start
        self._speeds[0] = 0.0
        self._last_geo = plan["d0"]
        self._path_length = 0.0
        self._min_clearance = float(
            seg_boxes_distance_nb(start[0], start[1], start[0], start[1], self._boxes)
        )
        self._turns = 0
        self._coverage = self.dose_model.coverage
        self._success = False
        self._x, self._y, self._h = start[0], start[1], heading
        obs = self._observe()
        info = self._minimal_info(0.0) if self.minimal_info else self._info(
            dict.fromkeys(self.reward_term_names, 0.0), 0.0)
        if self.render_mode == "human":
            self.render()
        return obs, info

    # ----------------------------------------------------------------- step
    def _parse_action(self, action: Any) -> tuple[float, float]:
        """Normalised (v / v_max, omega / omega_max) of an action; see Action Space."""
        if self.discrete:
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
        if not self.robot_config.reverse:
            a0 = 0.5 * (a0 + 1.0)
        return a0, a1

    def reward_terms(self, ev: StepEvent) -> dict[str, float]:
        """The reward terms of one step (they are summed; info holds ``reward_<name>``).

        Override in a subclass to change the reward; keep ``reward_term_names`` in step.
        """
        cfg = self.reward_config
        return {
            "progress": cfg.progress * (ev.geodesic_before - cfg.discount * ev.geodesic_after),
            "coverage": cfg.coverage * (ev.coverage_after - ev.coverage_before),
            "collision": -cfg.collision if ev.new_contact else 0.0,
            "contact": -cfg.contact * ev.dt if ev.touching else 0.0,
            "proximity": -cfg.proximity * ev.dt * _intrusion(ev.gap_m, cfg.proximity_margin_m),
            "time": -cfg.time * ev.dt,
            "goal": cfg.goal if ev.success else 0.0,
        }

    def is_terminated(self, ev: StepEvent) -> bool:
        """Whether the step ends the episode (goal, or a contact with terminate_on_collision)."""
        return ev.success or (self.terminate_on_collision and (ev.new_contact or ev.touching))

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        if self._over is not None:
            raise RuntimeError(f"the episode is over ({self._over}); call reset()")
        vn, wn = self._parse_action(action)
        rc = self.robot_config
        world = self.world
        c0 = world.contacts.collisions
        pos = self._substep_pos
        world.step(vn * rc.v_max, wn * rc.omega_max, pos)
        self.dose_model.accumulate(pos, world.physics_dt)

        p = world.body.position
        x, y = p.x, p.y
        h = world.body.angle
        px, py = self._x, self._y
        self._x, self._y, self._h = x, y, h
        n = self._n + 1
        self._n = n
        self._traj[n, 0] = x
        self._traj[n, 1] = y
        speed = world.speed
        self._speeds[n] = speed
        self._path_length += math.hypot(x - px, y - py)
        seg = seg_boxes_distance_nb(px, py, x, y, self._boxes)
        if seg < self._min_clearance:
            self._min_clearance = seg

        geo = self._geodesic(x, y)
        cov = self.dose_model.coverage
        new_contact = world.contacts.collisions > c0
        touching = new_contact or world.contacts.touching > 0
        goal_d = math.hypot(self.goal[0] - x, self.goal[1] - y)
        success = goal_d <= self.goal_tolerance
        cs = self.cell_size
        ev = StepEvent(world.control_dt, new_contact, touching, self._last_geo * cs, geo * cs,
                       self._coverage, cov, goal_d, success, (seg - self.radius) * cs)
        self._last_geo = geo
        self._coverage = cov
        terms = self.reward_terms(ev)
        self._success = self._success or success
        cost = 1.0 if (touching or seg <= self.clearance) else 0.0
        terminated = bool(self.is_terminated(ev))
        truncated = (not terminated) and n >= self.max_episode_steps
        if terminated or truncated:
            self._over = "terminated" if terminated else "truncated"
        if terminated or truncated or n % self.turns_every == 0:
            self._turns = trajectory_turns(self._traj[: n + 1])
        reward = 0.0
        for v in terms.values():
            reward += v
        obs = self._observe(speed)
        if self.minimal_info and not (terminated or truncated):
            info = self._minimal_info(cost)
        else:
            info = self._info(terms, cost, goal_d)
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, truncated, info

    # ----------------------------------------------------------------- observation / info
    def _observe(self, speed: float = 0.0) -> np.ndarray:
        lid = self.lidar
        n = lid.n_rays
        obs = np.empty(len(self.observation_names), dtype=np.float32)
        rc = self.robot_config
        omega = self.world.omega if self._n else 0.0
        scale = self.cell_size / GOAL_DISTANCE_SCALE_M
        _fill_obs(self._x, self._y, self._h, self.goal[0], self.goal[1], scale,
                  speed / rc.v_max, omega / rc.omega_max, lid.offsets, lid.scan_boxes,
                  lid.max_range, lid.draw_noise(self.np_random), lid.noise_std, obs[: n + 5])
        if self.geodesic_observation:
            obs[n + 5] = min(self._last_geo * scale, GOAL_DISTANCE_CAP)
            ux, uy = _next_centre_direction(self.distance_field, self._x, self._y,
                                            self.goal[0], self.goal[1])
            if ux == 0.0 and uy == 0.0:
                obs[n + 6] = obs[n + 1]
                obs[n + 7] = obs[n + 2]
            else:
                ch, sh = math.cos(self._h), math.sin(self._h)
                obs[n + 6] = min(max(uy * ch - ux * sh, -1.0), 1.0)
                obs[n + 7] = min(max(ux * ch + uy * sh, -1.0), 1.0)
        return obs

    def _minimal_info(self, cost: float) -> dict[str, Any]:
        return {"is_success": self._success, "cost": cost}

    def _info(self, terms: dict[str, float], cost: float,
              goal_d: float | None = None) -> dict[str, Any]:
        if goal_d is None:
            goal_d = math.hypot(self.goal[0] - self._x, self.goal[1] - self._y)
        dm = self.dose_model
        info = {
            "success": self._success,
            "is_success": self._success,
            "collisions": self.world.contacts.collisions,
            "coverage": dm.coverage,
            "mean_dose": dm.mean_dose,
            "path_length": self._path_length,
            "turns": self._turns,
            "time_s": self._n * self.world.control_dt,
            "min_clearance": self._min_clearance,
            "cost": cost,
            "pose": np.array([self._x, self._y, _wrap_angle(self._h)]),
            "geodesic_distance": self._last_geo,
            "goal_distance": goal_d,
        }
        for k, v in terms.items():
            info[f"reward_{k}"] = v
        return info

    # ----------------------------------------------------------------- accessors
    @property
    def trajectory(self) -> np.ndarray:
        """(n + 1, 2) robot positions at the control steps so far (world units, read-only)."""
        return self._steps_so_far(self._traj)

    @property
    def speeds(self) -> np.ndarray:
        """(n + 1,) actual forward speed at each trajectory point, m/s (read-only)."""
        return self._steps_so_far(self._speeds)

    def _steps_so_far(self, log: np.ndarray) -> np.ndarray:
        """A read-only view of the first n + 1 entries of a per-step log (none before reset)."""
        v = log[: self._n + 1] if self.world is not None else log[:0]
        v = v.view()
        v.flags.writeable = False
        return v

    @property
    def last_ranges(self) -> np.ndarray:
        """Noise-free lidar ranges at the current pose, world units."""
        return self.lidar.ranges((self._x, self._y), self._h)

    @property
    def pose(self) -> np.ndarray:
        return np.array([self._x, self._y, _wrap_angle(self._h)])

    # ----------------------------------------------------------------- helpers for agents
    def command_to_action(self, v_mps: float, omega: float) -> np.ndarray:
        """The continuous action that commands forward speed ``v_mps`` (m/s) and turn rate
        ``omega`` (rad/s), the inverse of the Action Space mapping (clipped to the space)."""
        rc = self.robot_config
        vn = float(v_mps) / rc.v_max
        if not rc.reverse:
            vn = 2.0 * vn - 1.0
        a = np.array([vn, float(omega) / rc.omega_max], dtype=np.float32)
        return np.clip(a, -1.0, 1.0)

    def lidar_min_distance(self, obs: np.ndarray) -> float:
        """Nearest lidar return in an observation, world units from the robot centre."""
        n = self.lidar_config.n_rays
        return float(np.min(np.asarray(obs)[:n])) * self.lidar.max_range

    # ----------------------------------------------------------------- render / close
    def render(self):
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' or 'human'"
            )
            return None
        from disinfect_env import render as _render

        if self.world is None:
            raise RuntimeError("call reset() before render()")
        if self.render_mode == "rgb_array":
            return _render.render_rgb(self, self.render_px_per_cell)
        if self._viewer is None:
            self._viewer = _render.HumanViewer(title="DisinfectNav")
        self._viewer.show(_render.render_rgb(self, self.render_px_per_cell))
        return None

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_viewer"] = None
        return state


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


DisinfectNavEnv.__init__.__signature__ = _options_signature()
if DisinfectNavEnv.__doc__:
    DisinfectNavEnv.__doc__ = DisinfectNavEnv.__doc__.replace("<<OPTIONS>>",
                                                              EnvOptions.doc_table())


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
