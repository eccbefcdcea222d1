"""The task suite: a named, versioned, frozen set of navigation tasks (docs/experiments.md,
"The task suite").

A *task* is one map with one start-goal query. Suite ``v1`` draws its maps from the project's
own generators (:mod:`disinfect_env.maps.generators`), two sizes per family, and adds the
built-in maps:

========== ============================================== =================
family     map                                            cells (cell size)
========== ============================================== =================
blocks24   ``random_blocks(24, 24, density=0.2)``         24 x 24 (1 m)
blocks40   ``random_blocks(40, 40, density=0.2)``         40 x 40 (1 m)
rooms24    ``rooms(24, 24, room=8)``                      24 x 24 (1 m)
rooms40    ``rooms(40, 40, room=10)``                     40 x 40 (1 m)
maze15     ``maze(15, 15)``                               15 x 15 (1 m)
maze21     ``maze(21, 21)``                               21 x 21 (1 m)
ward80     ``ward(80, 80)``: an 8 m x 8 m ward            80 x 80 (0.1 m)
ward120    ``ward(120, 120)``: a 12 m x 12 m ward         120 x 120 (0.1 m)
builtin    ``paper20``, ``rooms30``, ``ward200``          (test split only)
========== ============================================== =================

Splits. ``dev`` (tune on it) uses map seeds ``0, 1, ...`` and ``test`` (report on it) map
seeds ``1000, 1001, ...`` of every generated family, so no map is in both; the built-in
maps are test tasks only (the project's history was tuned on none of the generated maps,
but the built-in maps are the ones every earlier table showed). Each generated map carries
:data:`QUERIES` queries: query 0 is the generator's own start and goal, the others are
drawn with :func:`disinfect_env.maps.random_query` from a stream seeded by (version,
family, map seed, query); a query the default robot cannot solve (no 8-connected path at
its clearance, ``RobotConfig().clearance_m / cell_size``) is redrawn from the same stream,
so every task has a path at the default clearance.

Identity. A task is named ``<version>-<family>-m<map seed>-q<query>`` (for example
``v1-blocks24-m1000-q0``); the built-in tasks keep their map names. That name is the map
column of every results row, and the row key hashes the map's content (occupancy, start,
goal, cell size), so rows of another suite version never mix in. The suite is *frozen*:
``experiments/suites/v1.json`` records every task's content hash, and :func:`task_map`
refuses a task whose regenerated map differs (a generator changed: make a ``v2`` instead
of silently changing ``v1``). ``python -m experiments.suite freeze v1`` writes that file.

In a config: ``suite = "v1"``, ``split = "test"`` (the default) or ``"dev"``, optionally
``families = [...]`` (default: all of the split) and ``limit = N`` (at most the first N
tasks of each generated family; the built-in maps are never left out). ``maps`` is then
optional; maps it lists are added to the suite's tasks. Method tables' ``maps`` may use
shell patterns (``"v1-maze*"``).
"""

from __future__ import annotations

import functools
import json
import math
import re
import sys
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from disinfect_env.maps import BUILTIN_NAMES, GridMap, get_map, load_map
from disinfect_env.maps.generators import maze, random_blocks, rooms, ward
from disinfect_env.maps.grid import random_query

__all__ = [
    "FAMILIES",
    "QUERIES",
    "SPLITS",
    "SUITES",
    "Task",
    "is_task_name",
    "resolve_map",
    "suite_tasks",
    "task_map",
]

SUITES = ("v1",)
SPLITS = ("dev", "test")
#: queries per generated map
QUERIES = 2
#: generated maps per family and split
MAPS_PER_SPLIT = 2
#: first map seed of each split
SPLIT_SEED0 = {"dev": 0, "test": 1000}
#: how many redraws a query gets before the map is declared unusable (never reached in v1)
MAX_REDRAWS = 200
SUITE_DIR = Path(__file__).resolve().parent / "suites"

#: family -> (generator, its keyword arguments); a map is ``gen(rng=..., **kwargs)``
_GENERATORS: dict[str, tuple[Callable[..., GridMap], dict[str, Any]]] = {
    "blocks24": (random_blocks, {"height": 24, "width": 24, "density": 0.2}),
    "blocks40": (random_blocks, {"height": 40, "width": 40, "density": 0.2}),
    "rooms24": (rooms, {"height": 24, "width": 24, "room": 8}),
    "rooms40": (rooms, {"height": 40, "width": 40, "room": 10}),
    "maze15": (maze, {"height": 15, "width": 15}),
    "maze21": (maze, {"height": 21, "width": 21}),
    "ward80": (ward, {"height": 80, "width": 80, "cell_size": 0.1}),
    "ward120": (ward, {"height": 120, "width": 120, "cell_size": 0.1}),
}
FAMILIES = (*_GENERATORS, "builtin")
_TASK_RE = re.compile(r"^(v\d+)-([a-z]+\d+)-m(\d+)-q(\d+)$")


@dataclass(frozen=True)
class Task:
    """One task of a suite: ``family``, ``map_seed`` and ``query`` (both -1 for a built-in
    map, whose ``name`` is the map's own)."""

    suite: str
    split: str
    family: str
    map_seed: int
    query: int
    name: str


def _check_suite(version: str) -> None:
    if version not in SUITES:
        raise ValueError(f"unknown suite {version!r}; valid: {', '.join(SUITES)}")


def suite_tasks(version: str = "v1", split: str = "test",
                families: Sequence[str] | None = None, limit: int | None = None) -> list[Task]:
    """The tasks of ``version``'s ``split`` in suite order (family by family), optionally
    only ``families`` and at most the first ``limit`` of each generated family (the
    built-in family is never thinned)."""
    _check_suite(version)
    if split not in SPLITS:
        raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
    if families is not None:
        bad = [f for f in families if f not in FAMILIES]
        if bad:
            raise ValueError(f"unknown suite famil{'ies' if len(bad) > 1 else 'y'} "
                             f"{', '.join(map(repr, bad))}; valid: {', '.join(FAMILIES)}")
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int)
                              or limit < 1):
        raise ValueError(f"limit must be a positive integer, got {limit!r}")
    out: list[Task] = []
    for fam in FAMILIES:
        if families is not None and fam not in families:
            continue
        if fam == "builtin":
            mine = [Task(version, split, fam, -1, -1, n) for n in BUILTIN_NAMES] \
                if split == "test" else []
        else:
            s0 = SPLIT_SEED0[split]
            mine = [Task(version, split, fam, s, q, f"{version}-{fam}-m{s}-q{q}")
                    for s in range(s0, s0 + MAPS_PER_SPLIT) for q in range(QUERIES)]
        # limit thins the generated families; the three built-in maps are always all in
        out.extend(mine[:limit] if limit is not None and fam != "builtin" else mine)
    return out


def is_task_name(name: str) -> bool:
    """True if ``name`` has the form of a generated suite task (``v1-blocks24-m1000-q0``)."""
    return bool(_TASK_RE.match(str(name)))


def _stream(*parts: int | str) -> np.random.Generator:
    words = [zlib.crc32(p.encode()) if isinstance(p, str) else int(p) for p in parts]
    return np.random.default_rng(words)


def _default_clearance_m() -> float:
    from disinfect_env.world import RobotConfig

    return RobotConfig().clearance_m


def _solvable(grid: GridMap) -> bool:
    from agents import NoPathError, make_planner

    try:
        make_planner("astar", clearance=_default_clearance_m() / grid.cell_size).plan(grid)
    except (NoPathError, ValueError):  # no path, or start/goal inside the clearance
        return False
    return True


@functools.lru_cache(maxsize=16)
def _generated_map(version: str, family: str, map_seed: int) -> GridMap:
    gen, kwargs = _GENERATORS[family]
    return gen(rng=_stream(version, family, map_seed), **kwargs)


def _generate(version: str, family: str, map_seed: int, query: int) -> GridMap:
    base = _generated_map(version, family, map_seed)
    name = f"{version}-{family}-m{map_seed}-q{query}"
    grid = base.replace(name=name)
    if query == 0 and _solvable(grid):
        return grid
    rng = _stream(version, family, map_seed, "query", query)
    for _ in range(MAX_REDRAWS):
        s, g = random_query(base, rng)
        cand = grid.replace(start=s, goal=g)
        if _solvable(cand):
            return cand
    raise RuntimeError(f"suite {version}: no solvable query for {name} in {MAX_REDRAWS} draws")


@functools.lru_cache(maxsize=1)
def _manifest(version: str) -> dict[str, str]:
    path = SUITE_DIR / f"{version}.json"
    data = json.loads(path.read_text(encoding="utf-8"))
    return {t["name"]: t["hash"] for t in data["tasks"]}


def task_map(name: str, *, check: bool = True) -> GridMap:
    """The map (with its query) of the generated task ``name``, checked against the suite's
    frozen content hash (``check=False`` skips that, for :func:`freeze`)."""
    m = _TASK_RE.match(str(name))
    if not m:
        raise ValueError(f"{name!r} is not a suite task name (<version>-<family>-m<seed>-q<k>)")
    version, family, seed, query = m.group(1), m.group(2), int(m.group(3)), int(m.group(4))
    _check_suite(version)
    if family not in _GENERATORS:
        raise ValueError(f"unknown suite family {family!r} in {name!r}; valid: "
                         f"{', '.join(_GENERATORS)}")
    if query >= QUERIES:
        raise ValueError(f"{name!r}: suite {version} has queries 0..{QUERIES - 1}")
    grid = _generate(version, family, seed, query)
    if check:
        frozen = _manifest(version).get(name)
        if frozen is None:
            raise ValueError(f"{name!r} is not a task of suite {version} (see "
                             f"experiments/suites/{version}.json)")
        if grid.content_hash() != frozen:
            raise ValueError(
                f"suite {version} task {name} no longer matches its frozen content hash (a "
                "map generator changed): the suite is frozen; add a new suite version instead"
            )
    return grid


#: the load options a ``{"path": ...}`` map spec may carry (load_map's keywords): a text or
#: MovingAI map's cell size, a ROS map's downsampling
MAP_LOAD_OPTIONS = ("cell_size", "downsample", "downsample_rule")
#: a map table's query for a map file without one (a ROS map): start and goal in frame
MAP_QUERY_KEYS = ("start", "goal", "frame")


#: the frames a map table's ``start`` and ``goal`` may be given in (``disinfect plan
#: --frame``'s): world units, cell indices (column, row: the cell's centre) or ROS map-frame
#: metres (the map's origin, y up)
QUERY_FRAMES = ("world", "cells", "map")


def query_point(grid: GridMap, point: Any, frame: str, what: str) -> tuple[float, float]:
    """A map table's ``start`` or ``goal`` (an [x, y] pair in ``frame``) in world units;
    a point off the map or a non-integer cell index is a ValueError naming ``what``."""
    if frame not in QUERY_FRAMES:
        raise ValueError(f"frame must be one of {', '.join(QUERY_FRAMES)}, got {frame!r}")
    if (not isinstance(point, list | tuple) or len(point) != 2
            or not all(isinstance(v, int | float | np.integer | np.floating)
                       and not isinstance(v, bool | np.bool_) and math.isfinite(v)
                       for v in point)):
        raise ValueError(f"{what} must be a pair of numbers [x, y], got {point!r}")
    if frame == "cells":
        if not all(float(v).is_integer() for v in point):
            raise ValueError(f"{what} in frame \"cells\" takes cell indices [column, row] "
                             f"(integers), got {point!r}")
        col, row = int(point[0]), int(point[1])
        if not (0 <= col < grid.width and 0 <= row < grid.height):
            raise ValueError(f"{what} cell [{col}, {row}] lies outside the {grid.width} x "
                             f"{grid.height} map")
        x, y = grid.cell_center(row, col)
    elif frame == "map":
        x, y = (float(v) for v in grid.from_map_frame(point))
    else:
        x, y = float(point[0]), float(point[1])
    if not grid.in_bounds((x, y)):
        raise ValueError(f"{what} {list(point)} ({frame} frame) lies outside the map "
                         f"(world point {x:.3f}, {y:.3f}; the map is {grid.width} x "
                         f"{grid.height} cells)")
    return x, y


def resolve_map(spec: Any) -> GridMap:
    """A GridMap from any map spec of a job or config: a built-in name, a suite task name,
    a path, a ``{"path": ...}`` table (with load options, and ``start``/``goal`` in
    ``frame`` that replace the file's), or a GridMap as it is."""
    if isinstance(spec, GridMap):
        return spec
    if isinstance(spec, Mapping):
        options = {k: spec[k] for k in MAP_LOAD_OPTIONS if k in spec}
        grid = load_map(spec["path"], **options)
        frame = spec.get("frame", "world")
        query = {w: query_point(grid, spec[w], frame, w) for w in ("start", "goal")
                 if w in spec}
        return grid.replace(**query) if query else grid
    if is_task_name(spec):
        return task_map(spec)
    return get_map(spec)


def freeze(version: str) -> Path:
    """Write ``experiments/suites/<version>.json``: every task of every split with its
    content hash, size and cell size (run once when a version is created)."""
    _check_suite(version)
    tasks = []
    for split in SPLITS:
        for t in suite_tasks(version, split):
            grid = get_map(t.name) if t.family == "builtin" else task_map(t.name, check=False)
            tasks.append({"name": t.name, "split": split, "family": t.family,
                          "map_seed": t.map_seed, "query": t.query,
                          "shape": list(grid.shape), "cell_size": grid.cell_size,
                          "hash": grid.content_hash()})
    SUITE_DIR.mkdir(exist_ok=True)
    path = SUITE_DIR / f"{version}.json"
    text = json.dumps({"suite": version, "queries": QUERIES, "maps_per_split": MAPS_PER_SPLIT,
                       "tasks": tasks}, indent=1)
    path.write_text(text + "\n", encoding="utf-8")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m experiments.suite freeze v1`` | ``list v1 [dev|test]``."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) >= 2 and args[0] == "freeze":
        print(freeze(args[1]).name)
        return 0
    if len(args) >= 2 and args[0] == "list":
        for t in suite_tasks(args[1], args[2] if len(args) > 2 else "test"):
            print(t.name)
        return 0
    print("usage: python -m experiments.suite freeze VERSION | list VERSION [dev|test]",
          file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
