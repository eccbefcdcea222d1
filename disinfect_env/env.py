"""DisinfectNavEnv: a UV-C disinfection robot navigating a grid map (Gymnasium API).

The robot is the pymunk unicycle disc of :mod:`disinfect_env.world`, it senses with the lidar of
:mod:`disinfect_env.lidar` and carries the UV-C lamp of :mod:`disinfect_env.disinfection`; the
paper it follows is Pu et al., "A Nature-Inspired Algorithm to Adaptively Safe Navigation of a
Covid-19 Disinfection Robot" (``paper/cuckoo-search-disinfection-robot.md``).

Reward (every term is reported in ``info`` under ``reward_<term>``)::

    r = w_p (D(s) - gamma D(s'))          progress: potential-based shaping with Phi = -w_p D
                                          (Ng, Harada & Russell 1999), D = geodesic distance
      + w_c (coverage(s') - coverage(s))  coverage gain
      - w_x [step collided]               collision
      - w_t                               time
      + w_g [goal reached]                goal bonus

``D`` is the geodesic distance to the goal, world units: an 8-connected Dijkstra over the free
cell centres from the goal cell (unit and sqrt(2) edges; a diagonal move needs both side cells
free: no corner cutting), plus the goal's offset from its cell centre, interpolated bilinearly
at the robot position over the (up to four) surrounding reachable centres with the weights
renormalised. Fields are cached per (map content hash, goal).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, fields
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numba import njit
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from disinfect_env.disinfection import DoseModel, SprayConfig, UVConfig
from disinfect_env.geometry import seg_boxes_distance_nb
from disinfect_env.lidar import Lidar, LidarConfig, scan_kernel
from disinfect_env.maps import GENERATORS, GridMap, get_map, random_query
from disinfect_env.metrics import TRAJ_RDP_TOL, TRAJ_TURN_DEG
from disinfect_env.world import RobotConfig, World, WorldConfig, config_from

__all__ = [
    "DisinfectNavEnv",
    "RewardConfig",
    "OBSERVATION_NAMES",
    "INFO_KEYS",
    "DISCRETE_ACTIONS",
    "DISCRETE_ACTION_NAMES",
    "observation_names",
    "env_kwargs_from_config",
    "geodesic_distance_field",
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
)

_TAIL_NAMES = ("goal_distance", "goal_bearing_sin", "goal_bearing_cos", "speed_v", "speed_omega")


def observation_names(n_rays: int = 32) -> list[str]:
    """Names of the observation entries, in order, for a lidar with ``n_rays`` rays."""
    return [f"lidar_{i:02d}" for i in range(n_rays)] + list(_TAIL_NAMES)


#: Observation entry names for the default 32-ray lidar (see :class:`DisinfectNavEnv`).
OBSERVATION_NAMES = observation_names(32)

#: Keys present in every ``info`` dict (reset and step).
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
    "reward_progress",
    "reward_coverage",
    "reward_collision",
    "reward_time",
    "reward_goal",
)

RANDOM_MAP_KINDS = tuple(GENERATORS)
_TURN_RAD = float(np.deg2rad(TRAJ_TURN_DEG))
_OPTION_KEYS = ("map", "start", "goal", "heading")


# ============================================================================ config
@dataclass(frozen=True)
class RewardConfig:
    """Reward weights (all >= 0; penalties are subtracted). See the module docstring.

    Attributes:
        progress: w_p, reward per world unit of geodesic distance gained.
        coverage: w_c, reward per unit of coverage fraction gained (full coverage = w_c).
        collision: w_x, penalty on a step that collides (a new pymunk contact or touching).
        time: w_t, penalty per control step.
        goal: w_g, bonus on the step that reaches the goal.
        discount: gamma of the shaping term in (0, 1]; 1 gives w_p (D(s) - D(s')).
    """

    progress: float = 1.0
    coverage: float = 10.0
    collision: float = 1.0
    time: float = 0.01
    goal: float = 10.0
    discount: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
                raise ValueError(f"RewardConfig.{f.name} must be a number, got {v!r}")
            if not math.isfinite(v) or v < 0:
                raise ValueError(f"RewardConfig.{f.name} must be finite and >= 0, got {v!r}")
        if not 0.0 < self.discount <= 1.0:
            raise ValueError(f"RewardConfig.discount must be in (0, 1], got {self.discount}")


_CONFIG_KWARGS: dict[str, type] = {
    "world": WorldConfig,
    "robot": RobotConfig,
    "lidar": LidarConfig,
    "uv": UVConfig,
    "spray": SprayConfig,
    "reward": RewardConfig,
}


def _check_bool(name: str, v: object) -> bool:
    if not isinstance(v, bool | np.bool_):
        raise ValueError(f"{name} must be a bool, got {v!r}")
    return bool(v)


def _check_scalar_kwargs(kw: dict[str, Any]) -> dict[str, Any]:
    """Validate the non-dataclass env kwargs (shared by the env and env_kwargs_from_config)."""
    out = dict(kw)
    if "map_name" in out and not isinstance(out["map_name"], str):
        raise ValueError(f"map_name must be a string, got {out['map_name']!r}")
    for k in ("discrete", "terminate_on_collision", "random_start_goal"):
        if k in out:
            out[k] = _check_bool(k, out[k])
    if out.get("max_episode_steps") is not None:
        m = out["max_episode_steps"]
        if isinstance(m, bool) or not isinstance(m, int | np.integer) or m < 1:
            raise ValueError(f"max_episode_steps must be a positive int or None, got {m!r}")
        out["max_episode_steps"] = int(m)
    if "goal_tolerance" in out:
        g = out["goal_tolerance"]
        if isinstance(g, bool) or not isinstance(g, int | float | np.integer | np.floating):
            raise ValueError(f"goal_tolerance must be a number, got {g!r}")
        if not (math.isfinite(g) and g > 0):
            raise ValueError(f"goal_tolerance must be finite and > 0, got {g!r}")
        out["goal_tolerance"] = float(g)
    if out.get("random_maps") is not None and out["random_maps"] not in RANDOM_MAP_KINDS:
        raise ValueError(
            f"random_maps must be None or one of {RANDOM_MAP_KINDS}, got {out['random_maps']!r}"
        )
    if "turns_every" in out:
        t = out["turns_every"]
        if isinstance(t, bool) or not isinstance(t, int | np.integer) or t < 1:
            raise ValueError(f"turns_every must be a positive int, got {t!r}")
        out["turns_every"] = int(t)
    if "render_px_per_cell" in out:
        p = out["render_px_per_cell"]
        if isinstance(p, bool) or not isinstance(p, int | np.integer) or not 1 <= p <= 200:
            raise ValueError(f"render_px_per_cell must be an int in [1, 200], got {p!r}")
    return out


_CONFIGURABLE = (
    "map_name",
    "discrete",
    "world",
    "robot",
    "lidar",
    "uv",
    "spray",
    "reward",
    "max_episode_steps",
    "goal_tolerance",
    "terminate_on_collision",
    "random_start_goal",
    "random_maps",
    "turns_every",
    "render_px_per_cell",
)


def env_kwargs_from_config(d: dict) -> dict:
    """Validate an experiment config's ``[env]`` table and return env keyword arguments.

    Keys: ``map_name, discrete, world, robot, lidar, uv, spray, reward, max_episode_steps,
    goal_tolerance, terminate_on_collision, random_start_goal, random_maps, turns_every,
    render_px_per_cell``; the six config tables are dicts of dataclass-field overrides and come
    back as the frozen dataclasses. An unknown key (top level or in a table) raises ValueError
    naming it.
    """
    if not isinstance(d, dict):
        raise ValueError(f"the [env] table must be a dict, got {type(d).__name__}")
    for k in d:
        if k not in _CONFIGURABLE:
            raise ValueError(f"unknown key {k!r} in [env] (known: {', '.join(_CONFIGURABLE)})")
    out: dict[str, Any] = {}
    for k, v in d.items():
        if k in _CONFIG_KWARGS:
            out[k] = config_from(_CONFIG_KWARGS[k], v, f"[env.{k}]")
        else:
            out[k] = v
    return _check_scalar_kwargs(out)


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
def _rdp_keep(p, tol, keep, stack):  # pragma: no cover - jitted
    """metrics.rdp's keep mask (same arithmetic, explicit stack)."""
    n = p.shape[0]
    keep[:n] = False
    keep[0] = True
    keep[n - 1] = True
    stack[0, 0] = 0
    stack[0, 1] = n - 1
    top = 1
    while top > 0:
        top -= 1
        i = stack[top, 0]
        j = stack[top, 1]
        if j - i < 2:
            continue
        ax = p[i, 0]
        ay = p[i, 1]
        sx = p[j, 0] - ax
        sy = p[j, 1] - ay
        length = math.hypot(sx, sy)
        best = -1.0
        kbest = 0
        for m in range(i + 1, j):
            qx = p[m, 0] - ax
            qy = p[m, 1] - ay
            if length < 1e-12:
                d = math.hypot(qx, qy)
            else:
                d = abs(sx * qy - sy * qx) / length
            if d > best:
                best = d
                kbest = m
        if best > tol:
            keep[kbest] = True
            stack[top, 0] = i
            stack[top, 1] = kbest
            stack[top + 1, 0] = kbest
            stack[top + 1, 1] = j
            top += 2


@njit(cache=True, fastmath=False)
def _trajectory_turns(p, rdp_tol, min_turn, keep, stack):  # pragma: no cover - jitted
    """metrics.trajectory_turns (RDP, drop zero-length segments, count heading changes)."""
    n = p.shape[0]
    if n < 3:
        return 0
    _rdp_keep(p, rdp_tol, keep, stack)
    # the simplified points, then (as metrics.heading_changes) drop each point that is within
    # 1e-12 of its predecessor in the simplified sequence
    sx = np.empty(n)
    sy = np.empty(n)
    k = 0
    for i in range(n):
        if keep[i]:
            sx[k] = p[i, 0]
            sy[k] = p[i, 1]
            k += 1
    xs = np.empty(k)
    ys = np.empty(k)
    xs[0] = sx[0]
    ys[0] = sy[0]
    m = 1
    for i in range(1, k):
        if math.hypot(sx[i] - sx[i - 1], sy[i] - sy[i - 1]) > 1e-12:
            xs[m] = sx[i]
            ys[m] = sy[i]
            m += 1
    if m < 3:
        return 0
    turns = 0
    prev = math.atan2(ys[1] - ys[0], xs[1] - xs[0])
    for i in range(2, m):
        h = math.atan2(ys[i] - ys[i - 1], xs[i] - xs[i - 1])
        dh = h - prev
        a = abs((dh + math.pi) % (2.0 * math.pi) - math.pi)
        if a > min_turn:
            turns += 1
        prev = h
    return turns


@njit(cache=True, fastmath=False)
def _fill_obs(x, y, h, gx, gy, inv_diag, speed_n, omega_n, offsets, boxes, max_range, noise,
              sigma, out):  # pragma: no cover - jitted
    """The observation vector (see DisinfectNavEnv's Observation Space) into out."""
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
    out[n] = min(d * inv_diag, 1.0)
    out[n + 1] = min(max(sb, -1.0), 1.0)
    out[n + 2] = min(max(cb, -1.0), 1.0)
    out[n + 3] = min(max(speed_n, -1.0), 1.0)
    out[n + 4] = min(max(omega_n, -1.0), 1.0)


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


def _wrap_angle(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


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
    [-1, 1] are clipped; NaN, inf or a wrong shape raise ValueError. The acceleration limits of
    RobotConfig then apply per control step.

    ``DisinfectNavDiscrete-v0``: ``Discrete(7)``, rows of ``DISCRETE_ACTIONS`` as
    (v / v_max, omega / omega_max): 0 forward (1, 0), 1 slow forward (0.3, 0), 2 forward-left
    (0.5, 0.5), 3 forward-right (0.5, -0.5), 4 turn left (0, 1), 5 turn right (0, -1),
    6 stop (0, 0). An index outside 0..6, a non-integer or NaN raises ValueError.

    ## Observation Space
    ``Box(low, high, (N + 5,), float32)`` with N = ``LidarConfig.n_rays`` (32 by default);
    names in ``OBSERVATION_NAMES`` / :func:`observation_names`:

    ====================  ===========  =========================================================
    entry                 range        meaning
    ====================  ===========  =========================================================
    ``lidar_00..N-1``     [0, 1]       range / max_range of ray i from the robot centre (1 = no
                                       hit within range); ray angles in
                                       :func:`disinfect_env.lidar.ray_offsets` (360 deg: ray 0
                                       points backwards, ray N/2 ahead, counter-clockwise)
    ``goal_distance``     [0, 1]       Euclidean distance to the goal / map diagonal
    ``goal_bearing_sin``  [-1, 1]      sin of the goal's bearing relative to the heading
    ``goal_bearing_cos``  [-1, 1]      cos of that bearing (1 = goal straight ahead)
    ``speed_v``           [-1, 1]      actual forward speed after contacts / v_max
    ``speed_omega``       [-1, 1]      turn rate / omega_max
    ====================  ===========  =========================================================

    ## Rewards
    ``r = w_p (D(s) - gamma D(s')) + w_c (coverage' - coverage) - w_x [collided] - w_t
    + w_g [goal reached]`` with D the geodesic distance to the goal (world units; module
    docstring) and weights from :class:`RewardConfig` (defaults w_p = 1, w_c = 10, w_x = 1,
    w_t = 0.01, w_g = 10, gamma = 1). Each term is in ``info`` as ``reward_progress``,
    ``reward_coverage``, ``reward_collision`` (<= 0), ``reward_time`` (<= 0), ``reward_goal``;
    they sum to the reward.

    ## Starting State
    The map's start and goal (or ``reset(options=...)``'s ``start``, ``goal``, ``heading``;
    ``start`` may also be (x, y, heading)); the heading defaults to the goal's direction. With
    ``random_start_goal=True`` each reset draws a reachable (start, goal) pair of free cell
    centres at least a third of the map diagonal apart and a uniform heading from
    ``self.np_random``; with ``random_maps`` in {"blocks", "rooms", "maze"} each reset also
    draws a new map from ``self.np_random`` (unless ``options["map"]`` is given). A map
    without a start or goal gets a random one. The robot starts at rest with zero dose.
    ``options["map"]`` (a GridMap or a map name) replaces the env's map for this and later
    resets (like constructing the env on that map), while ``start``, ``goal`` and ``heading``
    apply to one reset only; a later reset without them uses the (new) map's start and goal.

    ## Episode End
    Terminated when the robot centre is within ``goal_tolerance`` (world units) of the goal
    (``info["success"]``), or on a collision if ``terminate_on_collision``. Truncated (inside
    the env) after ``max_episode_steps`` control steps; the default is sized to the map,
    ``ceil(8 (H + W) cell_size / (v_max control_dt))`` (6400 steps = 640 s on paper20): a
    path of twice the map's half-perimeter driven at a quarter of v_max, so that a robot that
    slows down to disinfect (adaptive speed) is not cut off. Learners usually want a shorter
    horizon (``agents.ppo`` trains with the old ``2 (H + W)`` budget).

    Step ``info`` (also returned by reset): ``success``/``is_success``; ``collisions`` (pymunk
    contact episodes so far); ``coverage`` and ``mean_dose`` (J/m^2) of the dose model;
    ``path_length`` (travelled, world units, the length of ``trajectory``); ``turns``
    (``metrics.trajectory_turns`` of ``trajectory``, recomputed every ``turns_every`` control
    steps and exactly on the terminal or truncated step, held in between); ``time_s``
    (simulated); ``min_clearance`` (minimum distance so far from the robot-centre path, the
    polyline ``trajectory``, to any obstacle square or wall, world units; the robot touches an
    obstacle at ``radius = radius_m / cell_size``); ``cost`` (1.0 on a step that collides or
    whose path segment comes within ``clearance = (radius_m + safety_margin_m) / cell_size``
    of an obstacle, else 0.0); ``pose`` (x, y, heading in (-pi, pi]) float64; plus
    ``geodesic_distance`` and ``goal_distance`` (world units) and the reward terms.

    ## Arguments
    ``map_name="paper20"`` (built-in name or map file) or ``grid=GridMap``; ``discrete``;
    ``render_mode`` (``"rgb_array"`` or ``"human"``); ``world``, ``robot``, ``lidar``, ``uv``,
    ``spray``, ``reward`` (each a config dataclass or a dict of overrides; unknown keys raise
    ValueError); ``max_episode_steps=None``; ``goal_tolerance=0.5`` (world units);
    ``terminate_on_collision=False``; ``random_start_goal=False``; ``random_maps=None``;
    ``turns_every=50``; ``render_px_per_cell=20``. :func:`env_kwargs_from_config` validates a
    TOML ``[env]`` table.

    Attributes for planners and rendering (on ``env.unwrapped``): ``grid``, ``start``,
    ``goal``, ``world``, ``lidar``, ``dose_model``, ``clearance``, ``trajectory`` (control-step
    positions so far, world units, a read-only view), ``speeds`` (actual forward speed at each
    of those, m/s), ``last_ranges`` (the latest lidar ranges, world units), ``distance_field``.

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        map_name: str = "paper20",
        grid: GridMap | None = None,
        discrete: bool = False,
        render_mode: str | None = None,
        world: WorldConfig | dict | None = None,
        robot: RobotConfig | dict | None = None,
        lidar: LidarConfig | dict | None = None,
        uv: UVConfig | dict | None = None,
        spray: SprayConfig | dict | None = None,
        reward: RewardConfig | dict | None = None,
        max_episode_steps: int | None = None,
        goal_tolerance: float = 0.5,
        terminate_on_collision: bool = False,
        random_start_goal: bool = False,
        random_maps: str | None = None,
        turns_every: int = 50,
        render_px_per_cell: int = 20,
    ) -> None:
        kw = _check_scalar_kwargs(
            dict(
                map_name=map_name,
                discrete=discrete,
                max_episode_steps=max_episode_steps,
                goal_tolerance=goal_tolerance,
                terminate_on_collision=terminate_on_collision,
                random_start_goal=random_start_goal,
                random_maps=random_maps,
                turns_every=turns_every,
                render_px_per_cell=render_px_per_cell,
            )
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.world_config: WorldConfig = config_from(WorldConfig, world, "world")
        self.robot_config: RobotConfig = config_from(RobotConfig, robot, "robot")
        self.lidar_config: LidarConfig = config_from(LidarConfig, lidar, "lidar")
        self.uv_config: UVConfig = config_from(UVConfig, uv, "uv")
        self.spray_config: SprayConfig = config_from(SprayConfig, spray, "spray")
        self.reward_config: RewardConfig = config_from(RewardConfig, reward, "reward")
        self.discrete = kw["discrete"]
        self.goal_tolerance = kw["goal_tolerance"]
        self.terminate_on_collision = kw["terminate_on_collision"]
        self.random_start_goal = kw["random_start_goal"]
        self.random_maps = kw["random_maps"]
        self.turns_every = kw["turns_every"]
        self.render_px_per_cell = int(render_px_per_cell)
        self._max_steps_arg = kw["max_episode_steps"]

        if grid is not None and not isinstance(grid, GridMap):
            raise ValueError(f"grid must be a GridMap, got {type(grid).__name__}")
        self._base_grid = grid if grid is not None else get_map(map_name)

        n = self.lidar_config.n_rays
        self.observation_names = observation_names(n)
        low = np.concatenate([np.zeros(n), [0.0, -1.0, -1.0, -1.0, -1.0]]).astype(np.float32)
        high = np.ones(n + 5, dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        if self.discrete:
            self.action_space = spaces.Discrete(len(DISCRETE_ACTIONS))
        else:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

        self._substeps = self.world_config.substeps
        self._substep_pos = np.zeros((self._substeps, 2))
        self._map_cache = _LRU(8)  # content hash -> (lidar, dose model, nav grid)
        self._field_cache = _LRU(64)  # (nav hash, goal) -> distance field
        self._viewer = None
        self.world: World | None = None
        self._traj = np.zeros((0, 2))
        self._speeds = np.zeros(0)
        self._set_grid(self._base_grid)

    # ----------------------------------------------------------------- map handling
    def _set_grid(self, grid: GridMap) -> None:
        self.grid = grid
        self.cell_size = float(grid.cell_size)
        rc = self.robot_config
        self.radius = float(rc.radius_m) / self.cell_size
        self.clearance = rc.clearance_m / self.cell_size
        key = grid.content_hash()

        def make():
            lid = Lidar(self.lidar_config, grid.boxes, self.cell_size)
            dose = DoseModel(grid, self.uv_config, self.spray_config)
            nav = grid.inflate(self.radius) if self.radius >= 0.5 else grid
            return lid, dose, nav

        self.lidar, self.dose_model, self._nav_grid = self._map_cache.get_or(key, make)
        self._boxes = np.ascontiguousarray(grid.boxes, dtype=np.float64)
        self._inv_diag = 1.0 / math.hypot(grid.width, grid.height)
        if self._max_steps_arg is not None:
            self.max_episode_steps = self._max_steps_arg
        else:
            span = 8.0 * (grid.width + grid.height) * self.cell_size
            self.max_episode_steps = int(
                math.ceil(span / (rc.v_max * self.world_config.control_dt) - 1e-9)
            )
        if len(self._traj) != self.max_episode_steps + 1:
            m = self.max_episode_steps + 1
            self._traj = np.zeros((m, 2))
            self._speeds = np.zeros(m)
            self._turn_keep = np.zeros(m, dtype=np.bool_)
            self._turn_stack = np.zeros((m + 1, 2), dtype=np.int64)

    def _field(self, goal: tuple[float, float]) -> np.ndarray:
        nav = self._nav_grid
        key = (nav.content_hash(), float(goal[0]), float(goal[1]))
        return self._field_cache.get_or(key, lambda: geodesic_distance_field(nav.occupancy, goal))

    def _geodesic(self, x: float, y: float) -> float:
        d = _interp_field(self.distance_field, x, y)
        return self._last_geo if d < 0.0 else d

    # ----------------------------------------------------------------- reset
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        opts = dict(options or {})
        for k in opts:
            if k not in _OPTION_KEYS:
                raise ValueError(f"unknown reset option {k!r} (known: {', '.join(_OPTION_KEYS)})")
        rng = self.np_random
        if opts.get("map") is not None:
            self._set_grid(get_map(opts["map"]))
        elif self.random_maps is not None:
            self._set_grid(GENERATORS[self.random_maps](rng=rng))
        grid = self.grid

        start = opts.get("start")
        heading = opts.get("heading")
        if start is not None:
            s = np.asarray(start, dtype=float).reshape(-1)
            if s.shape == (3,):
                if heading is None:
                    heading = float(s[2])
                start = (float(s[0]), float(s[1]))
        goal = opts.get("goal")
        need_random = (
            self.random_start_goal
            or (start is None and grid.start is None)
            or (goal is None and grid.goal is None)
        )
        if need_random and (start is None or goal is None):
            rs, rg = random_query(self._nav_grid, rng)
            if heading is None and start is None:
                heading = float(rng.uniform(-math.pi, math.pi))
            start = rs if start is None else start
            goal = rg if goal is None else goal
        start = grid.start if start is None else start
        goal = grid.goal if goal is None else goal
        start, goal = grid.validate_query(start, goal, clearance=self.radius)
        if heading is None:
            heading = math.atan2(goal[1] - start[1], goal[0] - start[0])
        heading = float(heading)
        if not math.isfinite(heading):
            raise ValueError(f"heading must be finite, got {heading!r}")
        self.start, self.goal = start, goal
        self.distance_field = self._field(goal)
        d0 = _interp_field(self.distance_field, start[0], start[1])
        own = self.distance_field[grid.cell_of(start)]
        # the start's own cell must connect to the goal (on an inflated navigation grid, for a
        # robot wider than a cell, a reachable neighbouring centre is enough)
        if d0 < 0.0 or (self._nav_grid is grid and not math.isfinite(own)):
            raise ValueError(
                f"goal ({goal[0]:g}, {goal[1]:g}) is not reachable from start "
                f"({start[0]:g}, {start[1]:g}) for a robot of radius {self.radius:g}"
            )

        self.world = World(grid, start, heading, self.world_config, self.robot_config)
        self.dose_model.reset()
        self._n = 0
        self._traj[0] = start
        self._speeds[0] = 0.0
        self._last_geo = d0
        self._path_length = 0.0
        self._min_clearance = float(
            seg_boxes_distance_nb(start[0], start[1], start[0], start[1], self._boxes)
        )
        self._turns = 0
        self._coverage = self.dose_model.coverage
        self._success = False
        self._x, self._y, self._h = start[0], start[1], heading
        obs = self._observe()
        info = self._info(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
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
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be a pair of numbers, got {action!r}") from None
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

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        if self._n >= self.max_episode_steps:
            raise RuntimeError("the episode is over (truncated); call reset()")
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

        cfg = self.reward_config
        geo = self._geodesic(x, y)
        r_progress = cfg.progress * (self._last_geo - cfg.discount * geo)
        self._last_geo = geo
        cov = self.dose_model.coverage
        r_coverage = cfg.coverage * (cov - self._coverage)
        self._coverage = cov
        collided = world.contacts.collisions > c0 or world.contacts.touching > 0
        r_collision = -cfg.collision if collided else 0.0
        r_time = -cfg.time
        goal_d = math.hypot(self.goal[0] - x, self.goal[1] - y)
        success = goal_d <= self.goal_tolerance
        r_goal = cfg.goal if success else 0.0
        self._success = self._success or success
        cost = 1.0 if (collided or seg <= self.clearance) else 0.0
        terminated = success or (self.terminate_on_collision and collided)
        truncated = (not terminated) and n >= self.max_episode_steps
        if terminated or truncated or n % self.turns_every == 0:
            self._turns = int(
                _trajectory_turns(self._traj[: n + 1], TRAJ_RDP_TOL, _TURN_RAD,
                                  self._turn_keep, self._turn_stack)
            )
        reward = r_progress + r_coverage + r_collision + r_time + r_goal
        obs = self._observe(speed)
        info = self._info(r_progress, r_coverage, r_collision, r_time, r_goal, cost, goal_d)
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), bool(terminated), bool(truncated), info

    # ----------------------------------------------------------------- observation / info
    def _observe(self, speed: float = 0.0) -> np.ndarray:
        lid = self.lidar
        obs = np.empty(lid.n_rays + 5, dtype=np.float32)
        rc = self.robot_config
        omega = self.world.omega if self._n else 0.0
        _fill_obs(self._x, self._y, self._h, self.goal[0], self.goal[1], self._inv_diag,
                  speed / rc.v_max, omega / rc.omega_max, lid.offsets, lid.scan_boxes,
                  lid.max_range, lid.draw_noise(self.np_random), lid.noise_std, obs)
        return obs

    def _info(
        self,
        r_progress: float,
        r_coverage: float,
        r_collision: float,
        r_time: float,
        r_goal: float,
        cost: float,
        goal_d: float | None = None,
    ) -> dict[str, Any]:
        if goal_d is None:
            goal_d = math.hypot(self.goal[0] - self._x, self.goal[1] - self._y)
        dm = self.dose_model
        return {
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
            "reward_progress": r_progress,
            "reward_coverage": r_coverage,
            "reward_collision": r_collision,
            "reward_time": r_time,
            "reward_goal": r_goal,
        }

    # ----------------------------------------------------------------- accessors
    @property
    def trajectory(self) -> np.ndarray:
        """(n + 1, 2) robot positions at the control steps so far (world units, read-only)."""
        v = self._traj[: self._n + 1] if self.world is not None else self._traj[:0]
        v = v.view()
        v.flags.writeable = False
        return v

    @property
    def speeds(self) -> np.ndarray:
        """(n + 1,) actual forward speed at each trajectory point, m/s (read-only)."""
        v = self._speeds[: self._n + 1] if self.world is not None else self._speeds[:0]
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
