"""Experiment configuration: a TOML file -> :class:`ExperimentConfig` -> a list of :class:`Job`.

The format (docs/design.md "Experiment config (TOML)", read with the standard library's
``tomllib``)::

    name = "paper"                       # also the default output directory results/<name>
    description = "optional free text"
    mission = "nav"                      # "nav" (default) or "room" (whole-room disinfection)
    seeds = [0, 1, 2]
    maps = ["paper20", "rooms30", { path = "maps/x.txt", name = "office" }]
    executors = ["raw", "spline", "adaptive"]   # the default when absent
    timeout_s = 1800                     # per job; a job over it becomes an error row
    cold_start = true                    # plan from a cold line-of-sight cache (fair timing)
    methods = [
        "csa", "pso", "ppo",
        # a table runs one method under another label, on a subset of maps, with its own
        # executors or seeds:
        { label = "csa-5", method = "csa", seeds = [0, 1, 2, 3, 4] },
        { method = "prm", maps = ["rooms30"], executors = ["raw"] },
    ]
    [tracker]                            # agents.execution.tracking.TrackerConfig fields (not the
                                         # smooth/adaptive_speed switches: executors set them)
    [env]                                # overrides of the env config (validated by the env)
    [params.csa]                         # keyword arguments of method (or label) "csa"
    [params.ppo]
    total_timesteps = 100000

A job is (method, executor, map, seed) and says explicitly how it runs (:class:`Job`):

* ``kind``: ``"planner"`` (plan a path, then drive it with the job's executor),
  ``"learner"`` (``ppo``: train or load a policy, which drives the robot itself; its
  ``executor`` column holds ``"policy"``, and method-level ``executors`` do not apply) or
  ``"room"`` (``mission = "room"``: ``experiments.room.run_room_job``; no executor, the
  column is empty).
* ``executor``: one of :data:`agents.execution.executors.EXECUTORS` for a planner job. Every path
  planner runs under every executor of the config (or of its method table).
* ``tracker``: the top-level ``[tracker]`` table, the executor's tracker settings. The first
  version read it from ``[env.tracker]``; that form is now a ConfigError saying where it went.
* ``cold_start``: the planner's line-of-sight cache is cleared before it plans, so
  ``plan_time_s`` includes its build whichever job the worker ran before.
* ``timeout_s``: wall-clock limit of the job (not part of the key).

Jobs that share (method, params, map, seed, env) share one plan (``Job.plan_key``): the
runner hands them to one worker, which plans once and drives the plan under each executor;
every row reports that plan's measured ``plan_time_s``.

Per-method keyword arguments live under ``[params.<label or method>]``, not under
``[methods.<name>]`` as the first design brief sketched (docs/design.md, "Where the code
differs from the first brief"): TOML cannot hold both an array ``methods = [...]`` and
tables ``[methods.csa]`` in one file. A labelled entry takes
``[params.<method>]`` first and then ``[params.<label>]`` on top.

Map paths are relative to the config file's directory (then to the current directory).
Every fault (unknown top-level key, unknown method or executor, unknown parameter, unknown
built-in map, missing map file, a map without start S or target T or without a free cell,
empty or repeated seeds, ...) is a :class:`ConfigError` (a ``ValueError``) naming the fault,
raised by :func:`load_config` before any job runs.

Job keys: ``key = sha256(canonical JSON of (method, label, executor, mission, map content
hash, seed, params, tracker, env))``. The canonical JSON sorts keys, has no whitespace and
forbids NaN/inf, so a key is the same in every process and every Python version. Moving or
renaming a map file does not change the key; editing it does.

The config is split in three modules: this one reads and validates a config
(:func:`load_config`, :func:`config_from_dict`, the packaged configs);
:mod:`experiments.config_jobs` holds the data model (:class:`Job`, :class:`ExperimentConfig`,
the keys, :func:`expand_jobs`) and :mod:`experiments.config_params` the validation of the
``[params.*]``, ``[env]`` and ``[tracker]`` tables. Every public name of the three is
importable from ``experiments.config``.
"""

from __future__ import annotations

import math
import os
import tomllib
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from disinfect_env.maps import BUILTIN_NAMES, GridMap
from experiments.config_jobs import (
    _NAME_RE,
    _OLD_EXECUTION_KEYS,
    DEFAULT_TIMEOUT_S,
    KINDS,
    LEARNERS,
    MAP_TABLE_KEYS,
    METHOD_TABLE_KEYS,
    MISSIONS,
    TOP_LEVEL_KEYS,
    ConfigError,
    ExperimentConfig,
    Job,
    MapEntry,
    MethodEntry,
    _canonical,
    _check_seeds,
    _resolve_map_spec,
    canonical_json,
    expand_jobs,
    job_key,
    method_names,
)
from experiments.config_params import _validate_env, _validate_params, _validate_tracker
from experiments.suite import MAP_LOAD_OPTIONS, is_task_name

__all__ = [
    "ConfigError",
    "DEFAULT_TIMEOUT_S",
    "ExperimentConfig",
    "Job",
    "KINDS",
    "LEARNERS",
    "MISSIONS",
    "MapEntry",
    "MethodEntry",
    "canonical_json",
    "config_from_dict",
    "expand_jobs",
    "job_key",
    "load_config",
    "method_names",
    "packaged_configs",
]

# ----------------------------------------------------------------------------- parsing
# next to this file rather than importlib.resources.files("experiments"): that fails when
# the package was installed in editable mode before it had an __init__.py (a namespace package)
CONFIG_DIR = Path(__file__).resolve().parent / "configs"


def packaged_configs() -> list[str]:
    """Names of the configs shipped in experiments/configs (without .toml)."""
    return sorted(p.stem for p in CONFIG_DIR.glob("*.toml"))


def load_config(path: str | os.PathLike | None = None) -> ExperimentConfig:
    """Read and validate a config file. ``None`` is the packaged ``default.toml``; a bare
    name such as ``"paper"`` that is not a file is a packaged config."""
    if path is None:
        path = "default"
    p = Path(path)
    if p.is_file():
        source, base_dir = str(p), p.resolve().parent
        raw = p.read_bytes()
    else:
        stem = p.name[:-5] if p.name.endswith(".toml") else p.name
        if str(p) in (stem, f"{stem}.toml") and stem in packaged_configs():
            # a packaged config's relative map paths are relative to its folder
            source, base_dir = f"<packaged {stem}.toml>", CONFIG_DIR
            raw = (CONFIG_DIR / f"{stem}.toml").read_bytes()
        else:
            raise ConfigError(
                f"config file not found: {p} (packaged configs: {', '.join(packaged_configs())})"
            )
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise ConfigError(f"{source}: not UTF-8 text ({e})") from None
    except tomllib.TOMLDecodeError as e:
        hint = ""
        if "('methods'," in str(e):
            hint = (
                "; per-method parameters go under [params.<method>], since TOML cannot have "
                "both methods = [...] and [methods.<name>]"
            )
        raise ConfigError(f"{source}: invalid TOML: {e}{hint}") from None
    default_name = p.name[:-5] if p.name.endswith(".toml") else p.name
    return config_from_dict(data, base_dir=base_dir, source=source, default_name=default_name)


def config_from_dict(
    data: Mapping[str, Any],
    base_dir: str | os.PathLike | None = None,
    source: str | None = None,
    default_name: str = "experiment",
) -> ExperimentConfig:
    """Validate parsed TOML data (see the module docstring) into an ExperimentConfig."""
    where = f"{source}: " if source else ""
    try:
        return _parse(data, Path(base_dir) if base_dir is not None else None, source, default_name)
    except ConfigError as e:
        if where and not str(e).startswith(where):
            raise ConfigError(f"{where}{e}") from None
        raise


def _parse(
    data: Mapping[str, Any], base_dir: Path | None, source: str | None, default_name: str
) -> ExperimentConfig:
    if not isinstance(data, Mapping):
        raise ConfigError("the config must be a table")
    unknown = [k for k in data if k not in TOP_LEVEL_KEYS]
    if unknown:
        raise ConfigError(
            f"unknown top-level key(s) {', '.join(map(repr, unknown))}; valid: "
            f"{', '.join(TOP_LEVEL_KEYS)}"
        )
    if isinstance(data.get("methods"), Mapping):
        raise ConfigError(
            "methods must be a list of names or tables; per-method parameters go under "
            "[params.<method>]"
        )
    name = data.get("name", default_name)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"description must be a string, got {description!r}")
    mission = data.get("mission", "nav")
    if mission not in MISSIONS:
        raise ConfigError(f"mission must be one of {', '.join(map(repr, MISSIONS))}, got "
                          f"{mission!r}")
    seeds = data.get("seeds")
    if seeds is None:
        raise ConfigError("missing key 'seeds' (a list of integers)")
    if not isinstance(seeds, list):
        raise ConfigError(f"seeds must be a list of integers, got {seeds!r}")
    timeout_s = data.get("timeout_s", DEFAULT_TIMEOUT_S)
    if (isinstance(timeout_s, bool) or not isinstance(timeout_s, int | float)
            or not math.isfinite(timeout_s) or timeout_s <= 0):
        raise ConfigError(f"timeout_s must be a positive number of seconds, got {timeout_s!r}")
    from disinfect_env.limits import DURATION_CAP_S

    if timeout_s > DURATION_CAP_S:
        raise ConfigError(f"timeout_s must be <= {DURATION_CAP_S:g} s (30 days, its cap), got "
                          f"{timeout_s!r}")
    cold_start = data.get("cold_start", True)
    if not isinstance(cold_start, bool):
        raise ConfigError(f"cold_start must be true or false, got {cold_start!r}")
    suite = _parse_suite(data, mission)
    if suite and "maps" not in data:
        maps = []
    else:
        maps = _parse_maps(data.get("maps"), base_dir, mission)
    if suite:
        maps = _suite_maps(suite, maps)
    executors: tuple[str, ...] = ()
    if mission == "nav":
        from agents.execution.executors import DEFAULT_EXECUTORS

        executors = _parse_executors(data.get("executors", list(DEFAULT_EXECUTORS)),
                                     "executors")
    elif "executors" in data:
        raise ConfigError("executors do not apply to mission = \"room\" (a room planner's "
                          "plan says how the robot moves)")
    param_tables = data.get("params", {})
    if not isinstance(param_tables, Mapping) or not all(
        isinstance(v, Mapping) for v in param_tables.values()
    ):
        raise ConfigError("params must hold one table per method: [params.<method>]")
    methods = _parse_methods(data.get("methods"), param_tables, mission)
    env = data.get("env", {})
    if not isinstance(env, Mapping):
        raise ConfigError("env must be a table: [env]")
    env = _canonical(env, "[env]")
    if "robot" in data:
        if "robot" in env:
            raise ConfigError("give the robot once: a [robot] table or [env] robot, not both")
        env = {**env, "robot": _robot_table(data["robot"])}
    _validate_env(env, mission)
    robot = env.get("robot")
    if isinstance(robot, str) or (isinstance(robot, Mapping) and "preset" in robot):
        # a preset becomes its values, so a job's key says which robot ran
        from dataclasses import asdict

        from disinfect_env.world import robot_config

        env = {**env, "robot": _canonical(asdict(robot_config(robot, "[env.robot]")),
                                          "[env.robot]")}
    tracker = data.get("tracker", {})
    _validate_tracker(tracker)
    if mission == "room" and tracker:
        raise ConfigError("[tracker] does not apply to mission = \"room\"")
    return ExperimentConfig(
        name=name,
        seeds=tuple(seeds),
        maps=tuple(maps),
        methods=tuple(methods),
        env=env,
        description=description,
        source=source,
        mission=mission,
        executors=executors,
        tracker=_canonical(tracker, "[tracker]"),
        timeout_s=float(timeout_s),
        cold_start=cold_start,
        suite=suite,
    )


def _parse_suite(data: Mapping[str, Any], mission: str) -> dict[str, Any]:
    """The config's suite keys, validated ({} without ``suite``)."""
    from experiments.suite import FAMILIES, SPLITS, SUITES

    keys = ("split", "families", "limit")
    if "suite" not in data:
        stray = [k for k in keys if k in data]
        if stray:
            raise ConfigError(f"{', '.join(stray)} appl{'y' if len(stray) > 1 else 'ies'} "
                              "to a task suite only: add suite = \"v1\"")
        return {}
    if mission != "nav":
        raise ConfigError("suite: the task suite holds navigation tasks (mission = \"nav\")")
    version = data["suite"]
    if version not in SUITES:
        raise ConfigError(f"suite must be one of {', '.join(map(repr, SUITES))}, got "
                          f"{version!r}")
    split = data.get("split", "test")
    if split not in SPLITS:
        raise ConfigError(f"split must be one of {', '.join(map(repr, SPLITS))}, got {split!r}")
    families = data.get("families")
    if families is not None:
        if not isinstance(families, list) or not families or not all(
                isinstance(f, str) for f in families):
            raise ConfigError(f"families must be a non-empty list of names, got {families!r}")
        bad = [f for f in families if f not in FAMILIES]
        if bad:
            raise ConfigError(f"families: unknown {', '.join(map(repr, bad))}; valid: "
                              f"{', '.join(FAMILIES)}")
    limit = data.get("limit")
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int)
                              or limit < 1):
        raise ConfigError(f"limit must be a positive integer (tasks per family), got "
                          f"{limit!r}")
    out: dict[str, Any] = {"suite": version, "split": split}
    if families is not None:
        out["families"] = list(families)
    if limit is not None:
        out["limit"] = limit
    return out


def _suite_maps(suite: Mapping[str, Any], maps: list[MapEntry]) -> list[MapEntry]:
    """The config's own maps followed by the suite's tasks (a built-in task that the config
    already lists is not added twice)."""
    from experiments.suite import suite_tasks

    tasks = suite_tasks(suite["suite"], suite["split"], suite.get("families"),
                        suite.get("limit"))
    if not tasks:
        raise ConfigError(f"suite {suite['suite']} split {suite['split']!r} has no task in "
                          f"families {suite.get('families')}")
    have = {m.name for m in maps}
    out = list(maps)
    for t in tasks:
        if t.name in have:
            continue
        try:
            grid = _resolve_map_spec(t.name)
        except ValueError as e:
            raise ConfigError(f"suite {suite['suite']}: {e}") from None
        out.append(MapEntry(name=t.name, spec=t.name, map_hash=grid.content_hash()))
    return out


def _parse_executors(value: Any, where: str) -> tuple[str, ...]:
    from agents.execution.executors import EXECUTORS, check_executor

    if not isinstance(value, list) or not value:
        raise ConfigError(f"{where} must be a non-empty list of executor names "
                          f"({', '.join(EXECUTORS)}), got {value!r}")
    for v in value:
        try:
            check_executor(v)
        except ValueError as e:
            raise ConfigError(f"{where}: {e}") from None
    dup = sorted({v for v in value if value.count(v) > 1})
    if dup:
        raise ConfigError(f"{where}: executor(s) {dup} listed twice")
    return tuple(value)


def _check_map(grid: GridMap, mission: str) -> str | None:
    """Why ``grid`` cannot host the mission's jobs (None if it can)."""
    if not len(grid.free_cells()):
        return "has no free cell"
    if mission == "nav":
        missing = [w for w, p in (("start S", grid.start), ("target T", grid.goal)) if p is None]
        if missing:
            return f"has no {' and no '.join(missing)} (a nav experiment needs both)"
    return None


def _warn_if_downsampling_disconnects(grid: GridMap, spec: dict[str, Any], where: str) -> None:
    """Warn when a downsampled map's start and goal lie in different free regions though the
    map at its own resolution connects them (the merge rule closed a door on the way)."""
    f = int(spec.get("downsample", 1))
    if f <= 1 or grid.is_reachable():
        return
    # the same points at the file's own resolution: through the map frame (metres), which
    # does not depend on the cell size
    start, goal = (tuple(float(v) for v in grid.to_map_frame(p)) for p in (grid.start,
                                                                              grid.goal))
    full_spec = {k: v for k, v in spec.items() if k not in ("downsample", "start", "goal",
                                                            "frame")}
    try:
        full = _resolve_map_spec({**full_spec, "start": list(start), "goal": list(goal),
                                  "frame": "map"})
        connected = full.is_reachable()
    except ValueError:  # a point on an obstacle at the finer resolution: no claim
        return
    if connected:
        rule = spec.get("downsample_rule", "any")
        warnings.warn(f"{where}: downsampling by {f} (rule {rule!r}) disconnects the start "
                      "and goal, which the map at its own resolution connects: every nav job "
                      "on it will find no path; try downsample_rule = \"majority\" or a "
                      "smaller factor", UserWarning, stacklevel=3)


def _robot_table(value: Any) -> dict[str, Any]:
    """The top-level ``[robot]`` table as ``[env] robot`` overrides: ``preset`` (a name of
    ``disinfect_env.world.ROBOT_PRESETS``), ``radius_m``, ``clearance_m`` (radius + safety
    margin: the distance paths keep from obstacles) and any other ``RobotConfig`` field."""
    if isinstance(value, str):
        value = {"preset": value}
    if not isinstance(value, Mapping):
        raise ConfigError(f"[robot] must be a table or a preset name, got {value!r}")
    table = _canonical(value, "[robot]")
    if "clearance_m" in table:
        if "safety_margin_m" in table:
            raise ConfigError("[robot]: give clearance_m or safety_margin_m, not both")
        from disinfect_env.world import robot_config

        clearance = table.pop("clearance_m")
        try:
            radius = robot_config(table, "[robot]").radius_m  # the preset's or the table's
        except (TypeError, ValueError) as e:
            raise ConfigError(str(e)) from None
        if (isinstance(clearance, bool) or not isinstance(clearance, int | float)
                or clearance < radius):
            raise ConfigError(f"[robot]: clearance_m must be a number >= radius_m ({radius!r}),"
                              f" got {clearance!r}")
        table["safety_margin_m"] = round(float(clearance) - float(radius), 12)
    return table


def _parse_maps(value: Any, base_dir: Path | None, mission: str = "nav") -> list[MapEntry]:
    if value is None:
        raise ConfigError("missing key 'maps' (built-in names or {path = ...} tables)")
    if not isinstance(value, list):
        raise ConfigError(f"maps must be a list, got {value!r}")
    out = []
    for i, item in enumerate(value):
        name = None
        if isinstance(item, Mapping):
            bad = [k for k in item if k not in MAP_TABLE_KEYS]
            if bad:
                raise ConfigError(
                    f"maps[{i}]: unknown key(s) {', '.join(map(repr, bad))}; valid: "
                    f"{', '.join(MAP_TABLE_KEYS)}"
                )
            if "path" not in item or not isinstance(item["path"], str):
                raise ConfigError(f"maps[{i}]: a map table needs path = \"file\"")
            name = item.get("name")
            if name is not None and (not isinstance(name, str) or not _NAME_RE.match(name)):
                raise ConfigError(f"maps[{i}]: bad map name {name!r}")
            path = _find_file(item["path"], base_dir)
            if path is None:
                raise ConfigError(f"maps[{i}]: map file not found: {item['path']}"
                                  + _tried(item["path"], base_dir))
            spec: str | dict[str, Any] = {"path": str(path)}
            for key in MAP_LOAD_OPTIONS:  # load_map's options (cell size, downsampling)
                if key in item:
                    spec[key] = item[key]
            for key in ("start", "goal"):  # a query for a map file without one (a ROS map)
                if key in item:
                    spec[key] = list(item[key]) if isinstance(item[key], list) else item[key]
            if "frame" in item:
                if "start" not in item and "goal" not in item:
                    raise ConfigError(f"maps[{i}]: frame applies to start and goal, and this "
                                      "table has neither")
                spec["frame"] = item["frame"]
            name = name or path.stem
        elif isinstance(item, str):
            if item in BUILTIN_NAMES or is_task_name(item):
                spec, name = item, item
            else:
                path = _find_file(item, base_dir)
                if path is None:
                    raise ConfigError(
                        f"maps[{i}]: unknown built-in map {item!r} and no such file; built-in "
                        f"maps: {', '.join(BUILTIN_NAMES)} (or use {{path = \"file\"}})"
                    )
                spec, name = {"path": str(path)}, path.stem
        else:
            raise ConfigError(f"maps[{i}]: expected a map name or {{path = ...}}, got {item!r}")
        try:
            grid = _resolve_map_spec(spec)
        except (ValueError, TypeError, OSError) as e:  # MapFormatError is a ValueError
            raise ConfigError(f"maps[{i}]: {e}") from None
        why = _check_map(grid, mission)
        if why:
            raise ConfigError(f"maps[{i}] ({name}) {why}")
        if mission == "nav" and isinstance(spec, dict):
            _warn_if_downsampling_disconnects(grid, spec, f"maps[{i}] ({name})")
        out.append(MapEntry(name=name, spec=spec, map_hash=grid.content_hash()))
    return out


def _tried(path: str, base_dir: Path | None) -> str:
    if base_dir is None or Path(path).is_absolute():
        return ""
    return f" (looked in {base_dir} and {Path.cwd()})"


def _find_file(path: str, base_dir: Path | None) -> Path | None:
    p = Path(path).expanduser()
    candidates = [p] if p.is_absolute() else [*([base_dir / p] if base_dir else []), p]
    for c in candidates:
        if c.exists():  # a device, FIFO or directory is then refused by the map loader
            return c.resolve()
    return None


def _parse_methods(value: Any, param_tables: Mapping[str, Mapping[str, Any]],
                   mission: str = "nav") -> list[MethodEntry]:
    if value is None:
        raise ConfigError("missing key 'methods' (a list of method names)")
    if not isinstance(value, list):
        raise ConfigError(f"methods must be a list, got {value!r}")
    valid = method_names(mission)
    entries: list[tuple[str, str, dict[str, Any]]] = []
    for i, item in enumerate(value):
        if isinstance(item, str):
            table: dict[str, Any] = {"method": item}
        elif isinstance(item, Mapping):
            table = dict(item)
            old = [k for k in table if k in _OLD_EXECUTION_KEYS]
            if old:
                raise ConfigError(
                    f"methods[{i}]: {', '.join(old)} was replaced by the executor factor: "
                    "executors = [\"raw\"] (polyline, constant speed), [\"spline\"] "
                    "(smoothed, constant speed) or [\"adaptive\"] (smoothed, adaptive speed)"
                )
            bad = [k for k in table if k not in METHOD_TABLE_KEYS]
            if bad:
                raise ConfigError(
                    f"methods[{i}]: unknown key(s) {', '.join(map(repr, bad))}; valid: "
                    f"{', '.join(METHOD_TABLE_KEYS)} (parameters go under [params.<label>])"
                )
            if "method" not in table:
                raise ConfigError(f"methods[{i}]: a method table needs method = \"<name>\"")
        else:
            raise ConfigError(f"methods[{i}]: expected a method name or a table, got {item!r}")
        method = table["method"]
        if method not in valid:
            raise ConfigError(f"unknown method {method!r}; valid: {', '.join(valid)}")
        label = table.get("label", method)
        if not isinstance(label, str) or not label.strip() or any(ch in label for ch in "/\\\n"):
            raise ConfigError(f"methods[{i}]: bad label {label!r}")
        maps = table.get("maps")
        if maps is not None and (
            not isinstance(maps, list) or not maps or not all(isinstance(m, str) for m in maps)
        ):
            raise ConfigError(f"methods[{i}] ({label}): maps must be a non-empty list of names")
        if "executors" in table:
            if mission == "room":
                raise ConfigError(f"methods[{i}] ({label}): executors do not apply to "
                                  "mission = \"room\"")
            if method in LEARNERS:
                raise ConfigError(
                    f"methods[{i}] ({label}): {method} is a learner, it drives the robot "
                    f"itself (executor column {LEARNERS[method]!r}); executors do not apply"
                )
            table["executors"] = _parse_executors(table["executors"],
                                                  f"methods[{i}] ({label}).executors")
        if "seeds" in table:
            if not isinstance(table["seeds"], list):
                raise ConfigError(f"methods[{i}] ({label}): seeds must be a list of integers")
            _check_seeds(table["seeds"], f"methods[{i}] ({label}).seeds")
            table["seeds"] = tuple(table["seeds"])
        entries.append((label, method, table))
    labels = {lab for lab, _, _ in entries}
    used = labels | {m for _, m, _ in entries}
    stray = [k for k in param_tables if k not in used]
    if stray:
        raise ConfigError(
            f"[params.{stray[0]}] matches no method or label in methods "
            f"({', '.join(sorted(used))})"
        )
    out = []
    for label, method, table in entries:
        params: dict[str, Any] = {}
        if label != method:
            params.update(param_tables.get(method, {}))
        params.update(param_tables.get(label, {}))
        params = _canonical(params, f"[params.{label}]")
        _validate_params(method, label, params, mission)
        out.append(
            MethodEntry(
                label=label,
                method=method,
                params=params,
                executors=table.get("executors"),
                seeds=table.get("seeds"),
                maps=None if table.get("maps") is None else tuple(table["maps"]),
            )
        )
    return out
