"""Planner and Policy interfaces, results, errors and the planner registry (docs/design.md,
"Public API").

A *planner* maps (GridMap, start, goal) to a polyline of waypoints; every planner derives
from :class:`BasePlanner`, which validates the query, times the call, scores the path with
``disinfect_env.metrics`` and refuses to return a path that breaks the geometry rule.
A *policy* is anything that acts in the env through SB3's ``predict`` signature, so one
evaluation loop serves trackers, tabular agents and PPO alike.
"""

from __future__ import annotations

import importlib
import inspect
import time
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from disinfect_env.checks import check_int, check_positive
from disinfect_env.geometry import path_is_valid
from disinfect_env.maps import GridMap, Point
from disinfect_env.metrics import count_turns, path_length


class NoPathError(RuntimeError):
    """The query has no collision-free solution (or the planner found none within budget)."""


class PlanningBudgetError(NoPathError):
    """The planner's ``time_limit_s`` ran out before it returned a path."""


@dataclass
class PlanResult:
    """What every planner returns. ``waypoints`` (K, 2) world coords, first = start, last = goal."""

    waypoints: np.ndarray
    length: float
    turns: int
    plan_time_s: float
    method: str = ""
    info: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "waypoints": np.asarray(self.waypoints).tolist(),
            "length": self.length,
            "turns": self.turns,
            "plan_time_s": self.plan_time_s,
            "info": _jsonable(self.info),
        }


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


@runtime_checkable
class Planner(Protocol):
    name: str

    def plan(
        self, grid: GridMap, start: Point | None = None, goal: Point | None = None
    ) -> PlanResult: ...


@runtime_checkable
class Policy(Protocol):
    """SB3's PolicyPredictor signature."""

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]: ...


def crossable_cells(grid: GridMap, clearance: float) -> np.ndarray:
    """(H, W) bool, read-only: the cells whose centre is farther than ``clearance`` from the
    centre of every obstacle cell (the cells outside the map count as obstacles). The
    farthest point of a cell from an obstacle square at integer offset (a, b) is a corner at
    distance hypot(a, b), so every point of any other cell is within the clearance of an
    obstacle: a valid path crosses these cells only. Below a clearance of 1 they are the
    free cells. Computed once per (map, clearance), kept in the map's cache."""
    if clearance < 1.0:
        return grid.occupancy == 0
    key = ("crossable", float(clearance))
    out = grid._cache.get(key)
    if out is None:
        from scipy import ndimage

        padded = np.pad(grid.occupancy == 0, 1, constant_values=False)
        out = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] > clearance
        out.setflags(write=False)
        grid._cache[key] = out
    return out


def provably_unreachable(grid: GridMap, start: Point, goal: Point, clearance: float) -> bool:
    """True only if no path from start to goal keeps a distance > ``clearance`` from every
    obstacle square (border included); False means "maybe reachable".

    clearance < 0.5: the 4-connected components of the free cells are exact
    (:meth:`GridMap.components`). Otherwise a valid path only crosses the
    :func:`crossable_cells`, from one to the next through a shared edge or corner, so
    different 8-connected components of those cells for the start's and the goal's cells
    prove that no path exists.
    The labels are computed once per (map, clearance) and kept in the map's cache.
    """
    if clearance < 0.5:
        return not grid.is_reachable(start, goal)
    key = ("clearance_components", float(clearance))
    lab = grid._cache.get(key)
    if lab is None:
        from scipy import ndimage

        lab, _ = ndimage.label(crossable_cells(grid, clearance),
                               structure=np.ones((3, 3), dtype=bool))
        grid._cache[key] = lab
    a = lab[grid.cell_of(start)]
    b = lab[grid.cell_of(goal)]
    return bool(a == 0 or b == 0 or a != b)


class BasePlanner:
    """Base class: subclasses set ``name``, take their parameters as keyword-only arguments
    in ``__init__`` (calling ``super().__init__(seed=seed, clearance=clearance)``) and
    implement ``_plan(grid, start, goal, rng) -> (waypoints, info)``.

    ``grid_based`` planners put their waypoints at free cell centres (plus start and goal), so
    none can beat ``grid-optimal``, and no planner can beat ``optimal`` (docs/design.md).
    """

    name: ClassVar[str] = ""
    grid_based: ClassVar[bool] = True
    #: a budget enforced from outside (agents.budget), set by make_planner for planners
    #: without a time_limit_s of their own; None: no limit
    time_limit_s: float | None = None

    def __init__(self, *, seed: int | None = None, clearance: float = 0.0) -> None:
        self.seed = None if seed is None else check_int("seed", seed, 0)
        self.clearance = check_positive("clearance", clearance, allow_zero=True,
                                        wrong_type=TypeError)

    def params(self) -> dict[str, Any]:
        """The constructor parameters of this instance (for result keys and logs)."""
        sig = inspect.signature(type(self).__init__)
        return {k: getattr(self, k) for k in sig.parameters if k != "self" and hasattr(self, k)}

    def plan(
        self, grid: GridMap, start: Point | None = None, goal: Point | None = None
    ) -> PlanResult:
        if not isinstance(grid, GridMap):
            hint = " (wrap it with GridMap.from_array)" if isinstance(grid, np.ndarray) else ""
            raise TypeError(f"grid must be a GridMap, got {type(grid).__name__}{hint}")
        start, goal = grid.validate_query(start, goal, self.clearance)
        if provably_unreachable(grid, start, goal, self.clearance):
            # at once, for every planner: no budget is spent on a query without a path
            raise NoPathError(f"{self.name}: the goal is not reachable from the start at "
                              f"clearance {self.clearance:g} (checked before planning)")
        rng = np.random.default_rng(self.seed)
        if self.time_limit_s is not None and not _has_own_clock(type(self)):
            from agents.budget import run_with_budget

            limit = self.time_limit_s
            wp, info, elapsed = run_with_budget(
                self._plan_checked, limit,
                lambda: PlanningBudgetError(
                    f"{self.name}: time_limit_s = {limit:g} s spent without a path (the "
                    "search ran in a child process, stopped at the limit)"),
                grid, start, goal, rng)
        else:
            wp, info, elapsed = self._plan_checked(grid, start, goal, rng)
        return PlanResult(wp, path_length(wp), count_turns(wp), elapsed, self.name, dict(info))

    def _plan_checked(self, grid: GridMap, start: Point, goal: Point,
                      rng: np.random.Generator) -> tuple[np.ndarray, dict[str, Any], float]:
        """(waypoints, info, plan time) of ``_plan``, the path checked against the rule."""
        t0 = time.perf_counter()
        waypoints, info = self._plan(grid, start, goal, rng)
        elapsed = time.perf_counter() - t0
        wp = np.asarray(waypoints, dtype=float).reshape(-1, 2)
        if not path_is_valid(wp, grid.boxes, start, goal, self.clearance):
            raise RuntimeError(
                f"{self.name} produced an invalid path (a bug); it is never returned"
            )
        return wp, info, elapsed

    def _plan(
        self, grid: GridMap, start: Point, goal: Point, rng: np.random.Generator
    ) -> tuple[np.ndarray, dict[str, Any]]:
        raise NotImplementedError

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.params().items())
        return f"{type(self).__name__}({args})"


# name -> module defining it (imported on first use, so `import agents` stays light)
_MODULES: dict[str, str] = {
    "csa": "agents.planners.csa",
    "csa-memetic": "agents.planners.csa",
    "csa-seeded": "agents.planners.csa",
    "random-search": "agents.planners.csa",
    "pso-dls": "agents.planners.pso",
    "pso": "agents.planners.pso",
    "nli-pso": "agents.planners.pso",
    "sa-pso": "agents.planners.pso",
    "prm": "agents.planners.prm",
    "rrt*": "agents.planners.rrt_star",
    "dijkstra": "agents.planners.grid_search",
    "astar": "agents.planners.grid_search",
    "theta*": "agents.planners.grid_search",
    "grid-optimal": "agents.planners.grid_optimal",
    "optimal": "agents.planners.tangent_graph",
    "q-learning": "agents.planners.qlearning",
}
_REGISTRY: dict[str, type[BasePlanner]] = {}


def register(name: str):
    """Class decorator adding a planner to the registry under ``name``."""

    def deco(cls: type[BasePlanner]) -> type[BasePlanner]:
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return deco


def planner_names() -> list[str]:
    """Every planner name accepted by :func:`make_planner`."""
    return list(_MODULES)


def planner_class(name: str) -> type[BasePlanner]:
    if name not in _MODULES:
        raise ValueError(f"unknown planner {name!r}; valid: {', '.join(planner_names())}")
    if name not in _REGISTRY:
        importlib.import_module(_MODULES[name])
    return _REGISTRY[name]


def _has_own_clock(cls: type) -> bool:
    return "time_limit_s" in inspect.signature(cls.__init__).parameters


def planner_params(name: str) -> list[str]:
    """The keyword parameters planner ``name`` accepts (``time_limit_s`` for every planner:
    its own clock, or a budget enforced from outside, :mod:`agents.budget`)."""
    cls = planner_class(name)
    params = [k for k in inspect.signature(cls.__init__).parameters if k != "self"]
    return params if "time_limit_s" in params else [*params, "time_limit_s"]


def make_planner(name: str, seed: int | None = None, **params: Any) -> BasePlanner:
    """Build a planner by name; an unknown parameter is a TypeError listing the valid ones."""
    cls = planner_class(name)
    valid = planner_params(name)
    unknown = [k for k in params if k not in valid]
    if unknown:
        raise TypeError(
            f"planner {name!r} got unknown parameter(s) {', '.join(map(repr, unknown))}; "
            f"valid: {', '.join(valid)}"
        )
    if _has_own_clock(cls):
        return cls(seed=seed, **params)
    limit = params.pop("time_limit_s", None)
    planner = cls(seed=seed, **params)
    if limit is not None:
        planner.time_limit_s = check_positive("time_limit_s", limit)
    return planner
