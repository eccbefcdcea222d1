"""The pymunk world of a grid map: static obstacle boxes, a circular unicycle robot, fixed dt.

The obstacles are the merged rectangles of ``GridMap.obstacle_rects`` plus the four border
walls of ``GridMap.boxes``, each a static ``pymunk.Poly``. The robot is a dynamic circle of
radius ``RobotConfig.radius_m / cell_size`` (world units = cells) with infinite moment of
inertia and zero friction, driven as a unicycle (e.g. Siegwart, Nourbakhsh & Scaramuzza,
"Introduction to Autonomous Mobile Robots", 2011, Sect. 3.2):

    x' = v cos(theta),   y' = v sin(theta),   theta' = omega,
    |v| <= v_max, |omega| <= omega_max, |dv/dt| <= a_max, |domega/dt| <= alpha_max.

Commands (v, omega) are held for one control step of ``control_dt`` seconds, which is a whole
number ``n = control_dt / physics_dt`` of physics steps (else ValueError; dm_control's
divisibility rule). The acceleration limits are applied once per control step: the commanded
speed moves from the previous command towards the requested one by at most
``a_max * control_dt`` (likewise omega).

How the drive reaches pymunk: Chipmunk integrates positions with the current velocity *before*
it detects and resolves contacts, so overwriting ``body.velocity`` before each step would push
the robot ``v * physics_dt`` into a wall on every step. Instead the body's ``velocity_func``
sets the unicycle velocity ``v (cos theta, sin theta)`` during velocity integration, the contact
solver then removes the component into the obstacle, and the next position update uses the
solved velocity: a robot driven into a wall stops at it (to within the collision slop) and
slides along it (zero friction). At the start of a control step the new velocity is also
written to the body directly when the robot is not touching anything, so free motion follows
forward-Euler unicycle kinematics exactly (a straight drive at v for t seconds covers v t).

Collisions are pymunk's: a collision handler between the robot and obstacle collision types
counts ``begin`` and ``separate`` events. ``collisions`` counts contact episodes (the robot
going from touching nothing to touching an obstacle); ``touching`` says whether it is in
contact now. A reset on another map builds a new World (a new ``pymunk.Space``); on the map
already loaded it restarts this one (:meth:`World.restart`: a new robot body and disc, the
obstacles kept), which drives exactly as a new World would.
Pickling and deep copies: pymunk can pickle a Space, but it does not restore the contact
solver's cached state bit for bit (a restored copy drifts slightly while in contact), so a World
pickles as its inputs (map, start, heading, configs) plus the log of requested commands, and
unpickling rebuilds the Space and replays the log. The simulation is deterministic, so the
copy is bit-identical to the original (contacts, counters and all) and continues identically;
the cost is one replay: unpickling re-runs the physics of every control step taken so far.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
import pymunk

from disinfect_env.checks import check_bool, check_int, check_positive
from disinfect_env.maps import GridMap

__all__ = [
    "WorldConfig",
    "RobotConfig",
    "ROBOT_PRESETS",
    "robot_config",
    "World",
    "ROBOT_TYPE",
    "OBSTACLE_TYPE",
    "MAX_STEP_FRACTION",
    "check_step_size",
]

ROBOT_TYPE = 1
OBSTACLE_TYPE = 2
ROBOT_CATEGORY = 0b01
OBSTACLE_CATEGORY = 0b10


def config_from(cls: type, value: object, label: str | None = None):
    """Build a frozen config dataclass from an instance, None (defaults) or a dict of overrides.

    Unknown keys raise ValueError naming the key (the experiment config passes TOML tables).
    """
    label = label or cls.__name__
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if isinstance(value, dict):
        names = {f.name for f in fields(cls)}
        for k in value:
            if k not in names:
                raise ValueError(
                    f"unknown key {k!r} in {label} (known: {', '.join(sorted(names))})"
                )
        return cls(**value)
    raise ValueError(f"{label} must be a {cls.__name__} or a dict, got {type(value).__name__}")


@dataclass(frozen=True)
class WorldConfig:
    """Time stepping and solver settings.

    Attributes:
        physics_dt: pymunk step, s (> 0).
        control_dt: duration of one env step, s; a whole multiple of physics_dt.
        iterations: pymunk solver iterations (>= 1).
        collision_slop: allowed overlap of shapes, world units (>= 0); pymunk's default 0.1
            would let the robot sink a tenth of a cell into walls.
    """

    physics_dt: float = 0.025
    control_dt: float = 0.1
    iterations: int = 10
    collision_slop: float = 1e-4

    def __post_init__(self) -> None:
        check_positive("WorldConfig.physics_dt", self.physics_dt)
        check_positive("WorldConfig.control_dt", self.control_dt)
        check_positive("WorldConfig.collision_slop", self.collision_slop, allow_zero=True)
        check_int("WorldConfig.iterations", self.iterations, 1)
        ratio = float(self.control_dt) / float(self.physics_dt)
        n = round(ratio)
        if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
            raise ValueError(
                f"WorldConfig.control_dt ({self.control_dt:g} s) must be a whole multiple of "
                f"physics_dt ({self.physics_dt:g} s); the ratio is {ratio:.12g}"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control step, control_dt / physics_dt (a whole number)."""
        return round(float(self.control_dt) / float(self.physics_dt))


@dataclass(frozen=True)
class RobotConfig:
    """The disc robot, SI units (world units are cells: divide lengths by ``cell_size``).

    Attributes:
        radius_m: body radius, m.
        safety_margin_m: extra distance the robot should keep; the env's safety clearance is
            ``radius_m + safety_margin_m`` (docs/design.md, "Geometry rule": paths run at it).
        v_max: speed limit, m/s.
        omega_max: turn-rate limit, rad/s.
        a_max: linear acceleration limit, m/s^2 (``inf`` disables it).
        alpha_max: angular acceleration limit, rad/s^2 (``inf`` disables it).
        reverse: allow driving backwards (v in [-v_max, v_max], else [0, v_max]).
        mass_kg: body mass (only matters for contact impulses).
    """

    radius_m: float = 0.3
    safety_margin_m: float = 0.1
    v_max: float = 0.5
    omega_max: float = 1.5
    a_max: float = 1.0
    alpha_max: float = 4.0
    reverse: bool = True
    mass_kg: float = 30.0

    def __post_init__(self) -> None:
        check_positive("RobotConfig.radius_m", self.radius_m)
        check_positive("RobotConfig.safety_margin_m", self.safety_margin_m, allow_zero=True)
        check_positive("RobotConfig.v_max", self.v_max)
        check_positive("RobotConfig.omega_max", self.omega_max)
        check_positive("RobotConfig.a_max", self.a_max, allow_inf=True)
        check_positive("RobotConfig.alpha_max", self.alpha_max, allow_inf=True)
        check_positive("RobotConfig.mass_kg", self.mass_kg)
        check_bool("RobotConfig.reverse", self.reverse)

    @property
    def clearance_m(self) -> float:
        """Safety clearance radius + margin, m."""
        return float(self.radius_m) + float(self.safety_margin_m)


#: Named robots (``robot_config``, ``[env.robot] preset = ...``, ``disinfect plan --robot``).
#: ``paper``: the defaults (a 0.3 m disc at 0.5 m/s, the paper's scale). The TurtleBot3
#: entries take ROBOTIS's published speed limits (Burger 0.22 m/s and 2.84 rad/s, Waffle Pi
#: 0.26 m/s and 1.82 rad/s) and masses (1.0 kg, 1.8 kg), the footprint radius of TurtleBot3's
#: navigation parameter files (0.105 m, 0.22 m), their acceleration limits (2.5 m/s^2,
#: 3.2 rad/s^2) and a 0.05 m safety margin (ours).
ROBOT_PRESETS: dict[str, RobotConfig] = {
    "paper": RobotConfig(),
    "turtlebot3-burger": RobotConfig(radius_m=0.105, safety_margin_m=0.05, v_max=0.22,
                                     omega_max=2.84, a_max=2.5, alpha_max=3.2, mass_kg=1.0),
    "turtlebot3-waffle-pi": RobotConfig(radius_m=0.22, safety_margin_m=0.05, v_max=0.26,
                                        omega_max=1.82, a_max=2.5, alpha_max=3.2,
                                        mass_kg=1.8),
}


def robot_config(value: object, label: str = "robot") -> RobotConfig:
    """A RobotConfig from an instance, None (the defaults), a preset name
    (``ROBOT_PRESETS``) or a dict of field overrides, which may start from ``preset``:
    ``{"preset": "turtlebot3-burger", "safety_margin_m": 0.1}``."""
    if isinstance(value, str):
        value = {"preset": value}
    if isinstance(value, dict) and "preset" in value:
        value = dict(value)
        name = value.pop("preset")
        if name not in ROBOT_PRESETS:
            raise ValueError(f"{label}: unknown robot preset {name!r} (known: "
                             f"{', '.join(ROBOT_PRESETS)})")
        base = ROBOT_PRESETS[name]
        over = config_from(RobotConfig, value, label)  # names checked, values validated
        given = {k: getattr(over, k) for k in value}
        return replace(base, **given)
    return config_from(RobotConfig, value, label)


#: The largest distance the robot may move in one physics step, as a fraction of its radius.
#: pymunk detects contacts at the discrete positions only; a step longer than the radius can
#: put the centre past a thin wall's midline (the solver then pushes it out on the far side)
#: or jump the wall entirely. Half the radius keeps every penetration shallow.
MAX_STEP_FRACTION = 0.5


def check_step_size(world: WorldConfig, robot: RobotConfig) -> None:
    """ValueError unless ``v_max * physics_dt <= MAX_STEP_FRACTION * radius_m`` (no tunnelling).

    Both sides are metres, so the rule does not depend on the map's cell size.
    """
    step = float(robot.v_max) * float(world.physics_dt)
    limit = MAX_STEP_FRACTION * float(robot.radius_m)
    if step > limit:
        raise ValueError(
            f"RobotConfig.v_max * WorldConfig.physics_dt = {step:g} m per physics step exceeds "
            f"the tunnelling limit MAX_STEP_FRACTION * radius_m = {limit:g} m (the robot could "
            f"pass through thin walls); use physics_dt <= {limit / float(robot.v_max):g} s or "
            f"v_max <= {limit / float(world.physics_dt):g} m/s"
        )


class _ContactLog:
    """Counters updated by pymunk's collision callbacks (pickled with the Space)."""

    __slots__ = ("touching", "collisions", "begins")

    def __init__(self) -> None:
        self.touching = 0
        self.collisions = 0
        self.begins = 0

    def __getstate__(self) -> tuple[int, int, int]:
        return (self.touching, self.collisions, self.begins)

    def __setstate__(self, state: tuple[int, int, int]) -> None:
        self.touching, self.collisions, self.begins = state


def _on_begin(arbiter: pymunk.Arbiter, space: pymunk.Space, log: _ContactLog) -> None:
    if log.touching == 0:
        log.collisions += 1
    log.touching += 1
    log.begins += 1


def _on_separate(arbiter: pymunk.Arbiter, space: pymunk.Space, log: _ContactLog) -> None:
    if log.touching > 0:
        log.touching -= 1


def _start_pose(start, heading) -> tuple[float, float, float]:
    """(x, y, heading) as floats; ValueError unless all are finite."""
    sx, sy, h = float(start[0]), float(start[1]), float(heading)
    if not (math.isfinite(sx) and math.isfinite(sy) and math.isfinite(h)):
        raise ValueError(f"start and heading must be finite, got {start!r}, {heading!r}")
    return sx, sy, h


def _unicycle_velocity(body: pymunk.Body, gravity, damping: float, dt: float) -> None:
    """pymunk velocity_func: v (cos theta, sin theta); omega is left as set (infinite moment)."""
    a = body.angle
    v = body.drive_v
    body.velocity = (v * math.cos(a), v * math.sin(a))


class World:
    """A pymunk Space built from a GridMap with one unicycle disc robot.

    Args:
        grid: the map (its ``boxes`` become static polygons).
        start: robot centre (x, y), world units.
        heading: initial heading, rad (0 = +x, counter-clockwise).
        world: time stepping (a WorldConfig or a dict of overrides).
        robot: robot parameters (a RobotConfig or a dict of overrides).

    Lengths inside are world units; ``v``/``omega`` commands are SI (m/s, rad/s).
    """

    def __init__(
        self,
        grid: GridMap,
        start: tuple[float, float],
        heading: float = 0.0,
        world: WorldConfig | dict | None = None,
        robot: RobotConfig | dict | None = None,
    ) -> None:
        if not isinstance(grid, GridMap):
            raise ValueError(f"grid must be a GridMap, got {type(grid).__name__}")
        self.grid = grid
        self.config = config_from(WorldConfig, world, "world")
        self.robot = config_from(RobotConfig, robot, "robot")
        check_step_size(self.config, self.robot)
        self.cell_size = float(grid.cell_size)
        self.radius = float(self.robot.radius_m) / self.cell_size
        self.physics_dt = float(self.config.physics_dt)
        self.control_dt = float(self.config.control_dt)
        self.substeps = self.config.substeps
        sx, sy, h = _start_pose(start, heading)
        self._build()
        self._log = np.empty((256, 2))  # requested (v, omega) per control step, for replay
        self._begin(sx, sy, h)

    # ----------------------------------------------------------------- pickling
    def __getstate__(self) -> dict:
        return {
            "grid": self.grid,
            "start": self.start,
            "heading": self.start_heading,
            "world": self.config,
            "robot": self.robot,
            "log": self._log[: self.steps].copy(),
        }

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["grid"], state["start"], state["heading"], state["world"],
                      state["robot"])
        for v, omega in state["log"]:
            self.step(float(v), float(omega))

    # ----------------------------------------------------------------- construction
    def _build(self) -> None:
        """The space and its static obstacles (the robot comes with :meth:`_begin`)."""
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.damping = 1.0
        space.iterations = int(self.config.iterations)
        space.collision_slop = float(self.config.collision_slop)
        static = space.static_body
        obstacle_filter = pymunk.ShapeFilter(categories=OBSTACLE_CATEGORY)
        shapes = []
        for x0, y0, x1, y1 in np.asarray(self.grid.boxes, dtype=float):
            poly = pymunk.Poly(static, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
            poly.friction = 0.0
            poly.elasticity = 0.0
            poly.collision_type = OBSTACLE_TYPE
            poly.filter = obstacle_filter
            shapes.append(poly)
        space.add(*shapes)
        self.space = space
        self.obstacle_shapes = shapes
        # the query filter that sees obstacles only (for lidar ground truth)
        self.obstacle_query_filter = pymunk.ShapeFilter(mask=OBSTACLE_CATEGORY)

    def _begin(self, x: float, y: float, heading: float) -> None:
        """A new drive: a new robot body and disc at (x, y), at rest, a new contact log, the
        counters at zero."""
        self.start = (x, y)
        self.start_heading = heading
        self.v_cmd = 0.0  # m/s, after limits
        self.omega_cmd = 0.0  # rad/s, after limits
        self.steps = 0  # control steps taken
        self.physics_steps = 0
        space = self.space
        mass = float(self.robot.mass_kg)
        body = pymunk.Body(mass, math.inf)
        body.position = (x, y)
        body.angle = heading
        body.drive_v = 0.0  # world units/s, read by _unicycle_velocity
        body.velocity_func = _unicycle_velocity
        circle = pymunk.Circle(body, self.radius)
        circle.friction = 0.0
        circle.elasticity = 0.0
        circle.collision_type = ROBOT_TYPE
        circle.filter = pymunk.ShapeFilter(categories=ROBOT_CATEGORY)
        space.add(body, circle)
        log = _ContactLog()
        space.on_collision(
            ROBOT_TYPE, OBSTACLE_TYPE, begin=_on_begin, separate=_on_separate, data=log
        )
        self.body = body
        self.shape = circle
        self.contacts = log

    def restart(self, start: tuple[float, float], heading: float = 0.0) -> None:
        """Begin a new drive on the same map: as ``World(grid, start, heading, ...)`` with
        this world's configs, without rebuilding the obstacles (on a floor plan's hundreds of
        boxes that is most of a reset: 1-4 ms against 0.1 ms).

        The old robot body and disc leave the space (Chipmunk drops their contacts with
        them) and new ones enter it. What a space keeps between steps besides its obstacles
        (a step counter, the last time step, memory pools) enters the solver only through
        contacts cached from earlier steps, and a new disc has none, so the drive is the
        one a new World gives, bit for bit (the tests compare whole drives with contacts,
        ones that end in contact included)."""
        sx, sy, h = _start_pose(start, heading)
        self.space.remove(self.body, self.shape)
        self._begin(sx, sy, h)

    # ----------------------------------------------------------------- state
    @property
    def position(self) -> tuple[float, float]:
        p = self.body.position
        return (p.x, p.y)

    @property
    def heading(self) -> float:
        return self.body.angle

    @property
    def speed(self) -> float:
        """Actual forward speed along the heading after contacts, m/s."""
        vel = self.body.velocity
        a = self.body.angle
        return (vel.x * math.cos(a) + vel.y * math.sin(a)) * self.cell_size

    @property
    def omega(self) -> float:
        return self.body.angular_velocity

    @property
    def collisions(self) -> int:
        """Contact episodes with obstacles so far (pymunk begin events from zero contacts)."""
        return self.contacts.collisions

    @property
    def touching(self) -> bool:
        return self.contacts.touching > 0

    @property
    def time_s(self) -> float:
        return self.physics_steps * self.physics_dt

    # ----------------------------------------------------------------- control
    def limit(self, v: float, omega: float) -> tuple[float, float]:
        """Apply speed and acceleration limits to a requested (v, omega), SI units."""
        rc = self.robot
        vmin = -rc.v_max if rc.reverse else 0.0
        v = min(max(v, vmin), rc.v_max)
        omega = min(max(omega, -rc.omega_max), rc.omega_max)
        dv = rc.a_max * self.control_dt
        dw = rc.alpha_max * self.control_dt
        v = min(max(v, self.v_cmd - dv), self.v_cmd + dv)
        omega = min(max(omega, self.omega_cmd - dw), self.omega_cmd + dw)
        return v, omega

    def step(self, v: float, omega: float, positions: np.ndarray | None = None) -> None:
        """Drive with the requested (v m/s, omega rad/s) for one control step.

        ``positions``, if given, is a (substeps, 2) float64 array that receives the robot
        position (world units) after each physics step.
        """
        if not (math.isfinite(v) and math.isfinite(omega)):
            raise ValueError(f"v and omega must be finite, got {v!r}, {omega!r}")
        v = float(v)
        omega = float(omega)
        k = self.steps
        if k == len(self._log):
            self._log = np.concatenate([self._log, np.empty_like(self._log)])
        self._log[k, 0] = v
        self._log[k, 1] = omega
        v, omega = self.limit(v, omega)
        self.v_cmd = v
        self.omega_cmd = omega
        body = self.body
        vu = v / self.cell_size
        body.drive_v = vu
        body.angular_velocity = omega
        if self.contacts.touching == 0:
            a = body.angle
            body.velocity = (vu * math.cos(a), vu * math.sin(a))
        space_step = self.space.step
        dt = self.physics_dt
        if positions is None:
            for _ in range(self.substeps):
                space_step(dt)
        else:
            for k in range(self.substeps):
                space_step(dt)
                p = body.position
                positions[k, 0] = p.x
                positions[k, 1] = p.y
        self.steps += 1
        self.physics_steps += self.substeps
