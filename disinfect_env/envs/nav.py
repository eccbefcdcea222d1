"""DisinfectNavEnv: a UV-C disinfection robot navigating a grid map (Gymnasium API). The
reward, the geodesic distance D and the option declarations are described in
:mod:`disinfect_env.envs` (the "module docstring" the class refers to).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from disinfect_env.checks import check_int
from disinfect_env.disinfection import DoseModel, SprayConfig, UVConfig
from disinfect_env.envs.actions import parse_action
from disinfect_env.envs.helpers import _LRU, _Bundle, _generator_span_m, _intrusion, _wrap_angle
from disinfect_env.envs.interface import (
    _OPTION_KEYS,
    DISCRETE_ACTIONS,
    GOAL_DISTANCE_CAP,
    GOAL_DISTANCE_SCALE_M,
    REWARD_TERMS,
    StepEvent,
    observation_names,
)
from disinfect_env.envs.kernels import (
    _fill_obs,
    _interp_field,
    _next_centre_direction,
    geodesic_distance_field,
)
from disinfect_env.envs.observation import dict_space, flat_space, to_dict
from disinfect_env.envs.options import (
    EnvOptions,
    RewardConfig,
    _as_real,
    _as_xy,
    _options_signature,
)
from disinfect_env.geometry import BoxIndex, seg_boxes_distance_nb, seg_boxes_nearest_idx_nb
from disinfect_env.lidar import Lidar, LidarConfig
from disinfect_env.maps import GENERATORS, GridMap, get_map, random_query
from disinfect_env.metrics import trajectory_turns
from disinfect_env.tasks import split_seed
from disinfect_env.world import RobotConfig, World, WorldConfig

#: maps with more boxes than this update the clearance through a bucket index
_CLEAR_INDEX_MIN_BOXES = 64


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
    :func:`observation_names`; ``observation_mode="dict"``: the same entries as a Dict of
    ``lidar``, ``goal`` and ``robot`` (:mod:`~disinfect_env.envs.observation`). Distances are
    metres / ``GOAL_DISTANCE_SCALE_M`` (20 m), so a value means the same distance on every map:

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
    ``self.np_random``; with ``random_maps`` in {"blocks", "rooms", "maze", "ward"} each reset also
    draws a new map from ``self.np_random`` (unless ``options["map"]`` is given;
    ``seed_split`` maps the reset seed, :mod:`~disinfect_env.tasks`). A map
    without a start or goal gets a random one. The robot starts at rest with zero dose.
    ``options["map"]`` (a GridMap or a map name) replaces the env's map for this and later
    resets, while ``start``, ``goal`` and ``heading`` apply to one reset only; a later reset
    without them uses the (new) map's start and goal. A reset that raises (a bad option, an
    unreachable goal) leaves the env exactly as it was, random generator included.

    ## Episode End
    Terminated when the robot centre is within ``goal_tolerance_m`` metres of the goal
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
    ``coverage``, ``mean_dose`` (J/m^2) and ``dose_sufficiency`` (``DoseModel.dose_sufficiency``)
    of the dose model; ``path_length`` (travelled, metres: the length of ``trajectory``
    times ``cell_size``); ``turns`` (``metrics.trajectory_turns`` of
    ``trajectory``, recomputed every ``turns_every`` control steps and exactly on the terminal
    or truncated step, held in between); ``time_s`` (simulated); ``min_clearance`` (minimum
    distance so far from the robot-centre path, the polyline ``trajectory``, to any obstacle
    square or wall, metres; the robot touches an obstacle at ``radius_m``); ``cost`` (1.0
    on a step that collides, touches or whose path segment comes within ``clearance =
    (radius_m + safety_margin_m) / cell_size`` (world units) of an obstacle, else 0.0);
    ``pose`` (x, y in world units, heading in [-pi, pi)) float64; plus ``geodesic_distance``
    and ``goal_distance`` (metres) and the reward terms. Every length in info is in metres,
    on every map; ``trajectory`` and ``pose`` are world coordinates (cells).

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
      map-sized horizon came in the RL-usability revision; the ``proximity`` reward term
      (weight 0 by default; RewardConfig keeps w_x = 2, w_k = 1: the larger weights 5, 2 and
      1 are ``PPOConfig.train_reward``'s, the learner's) and the next-cell-centre
      ``geodesic_dir`` (before: the steepest descent of the interpolated field, which led into
      corners) in the collision revision; ``dose_sufficiency`` in the step info after;
      ``goal_tolerance`` (world units) became ``goal_tolerance_m`` (metres) and the
      trajectory turn rule's lengths metres in the building-map revision (no change on maps
      of 1 m cells, the built-in and generated ones; on finer maps the episode ends 0.5 m
      from the goal, not half a cell).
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
        # metres (the option); ``goal_tolerance``, the same in world units, follows the map
        self.goal_tolerance_m = opts.goal_tolerance_m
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
        self._dict_obs = opts.observation_mode == "dict"
        space = dict_space if self._dict_obs else flat_space
        self.observation_space = space(n, self.geodesic_observation)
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
            if len(boxes) <= _CLEAR_INDEX_MIN_BOXES:
                return _Bundle(grid, lid, dose, nav, boxes)
            # each step's clearance tests the boxes near the step only (buckets of 0.5 m, at
            # least 4 cells): the same distance as every box tested, bit for bit
            index = BoxIndex(boxes, margin=0.0, size=max(4.0, 0.5 / float(grid.cell_size)))
            return _Bundle(grid, lid, dose, nav, boxes, index.arrays)

        b = self._map_cache.get_or(grid.content_hash(), make)
        return b if b.grid is grid else b._replace(grid=grid)

    def _apply_bundle(self, b: _Bundle) -> None:
        self.grid = b.grid
        self.cell_size = float(b.grid.cell_size)
        self.radius = float(self.robot_config.radius_m) / self.cell_size
        self.clearance = self.robot_config.clearance_m / self.cell_size
        self.goal_tolerance = self.goal_tolerance_m / self.cell_size
        self.lidar, self.dose_model, self._nav_grid = b.lidar, b.dose_model, b.nav_grid
        self._boxes = b.boxes
        self._clear_index = b.clear_index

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
        w = self.world
        if (w is not None and w.grid is grid and w.config is self.world_config
                and w.robot is self.robot_config):
            world = None  # the same map: reset restarts the world (World.restart, same bits)
        else:
            world = World(grid, start, float(heading), self.world_config, self.robot_config)
        return dict(bundle=bundle, start=start, goal=goal, heading=float(heading), field=field,
                    d0=float(d0), world=world)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:  # gymnasium's own check raises its Error, not a ValueError
            check_int("seed", seed, 0)
        opts = self._check_reset_options(options)
        old_rng = self._np_random
        old_seed = self._np_random_seed
        old_state = old_rng.bit_generator.state if old_rng is not None else None
        try:
            super().reset(seed=split_seed(seed, self.options.seed_split))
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
        if plan["world"] is None:
            self.world.restart(start, heading)
        else:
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
        self._seg_guess = self._min_clearance
        self._turns = 0
        self._coverage = self.dose_model.coverage
        self._success = False
        self._x, self._y, self._h = start[0], start[1], heading
        obs = self._observe()
        if self._dict_obs:
            obs = self._as_dict(obs)
        info = self._minimal_info(0.0) if self.minimal_info else self._info(
            dict.fromkeys(self.reward_term_names, 0.0), 0.0)
        if self.render_mode == "human":
            self.render()
        return obs, info

    # ----------------------------------------------------------------- step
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
        vn, wn = parse_action(action, self.discrete, self.robot_config.reverse)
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
        moved = math.hypot(x - px, y - py)
        self._path_length += moved
        # the step's distance to the nearest box, exact (gap_m, cost, min_clearance)
        if self._clear_index is not None:
            # the buckets near the step first; the last step's distance plus its length
            # bounds this one (it starts where that one ended), so one round answers
            seg = seg_boxes_nearest_idx_nb(px, py, x, y, *self._clear_index, self._seg_guess)
        else:
            seg = seg_boxes_distance_nb(px, py, x, y, self._boxes)
        self._seg_guess = seg + moved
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
            self._turns = trajectory_turns(self._traj[: n + 1], cell_size=self.cell_size)
        reward = 0.0
        for v in terms.values():
            reward += v
        obs = self._observe(speed)
        if self._dict_obs:
            obs = self._as_dict(obs)
        if self.minimal_info and not (terminated or truncated):
            info = self._minimal_info(cost)
        else:
            info = self._info(terms, cost, goal_d)
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, truncated, info

    # ----------------------------------------------------------------- observation / info
    def _as_dict(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """The Dict observation of a flat one (``observation_mode="dict"``; subclasses add
        entries)."""
        return to_dict(obs, self.lidar.n_rays, self.geodesic_observation)

    def _observe(self, speed: float = 0.0) -> np.ndarray:
        lid = self.lidar
        n = lid.n_rays
        obs = np.empty(len(self.observation_names), dtype=np.float32)
        rc = self.robot_config
        omega = self.world.omega if self._n else 0.0
        scale = self.cell_size / GOAL_DISTANCE_SCALE_M
        _fill_obs(self._x, self._y, self._h, self.goal[0], self.goal[1], scale,
                  speed / rc.v_max, omega / rc.omega_max, lid.offsets,
                  lid.boxes_near(self._x, self._y), lid.max_range,
                  lid.draw_noise(self.np_random), lid.noise_std, obs[: n + 5])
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
        cs = self.cell_size  # info lengths are metres on every map; internals are cells
        info = {
            "success": self._success,
            "is_success": self._success,
            "collisions": self.world.contacts.collisions,
            "coverage": dm.coverage,
            "mean_dose": dm.mean_dose,
            "dose_sufficiency": dm.dose_sufficiency,
            "path_length": self._path_length * cs,
            "turns": self._turns,
            "time_s": self._n * self.world.control_dt,
            "min_clearance": self._min_clearance * cs,
            "cost": cost,
            "pose": np.array([self._x, self._y, _wrap_angle(self._h)]),
            "geodesic_distance": self._last_geo * cs,
            "goal_distance": goal_d * cs,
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
        lidar = obs["lidar"] if isinstance(obs, dict) else np.asarray(obs)[: self.lidar.n_rays]
        return float(np.min(lidar)) * self.lidar.max_range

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


DisinfectNavEnv.__init__.__signature__ = _options_signature()
if DisinfectNavEnv.__doc__:
    DisinfectNavEnv.__doc__ = DisinfectNavEnv.__doc__.replace("<<OPTIONS>>",
                                                              EnvOptions.doc_table())
