"""Experiment configuration: a TOML file -> :class:`ExperimentConfig` -> a list of :class:`Job`.

The format (DESIGN.md "Experiment config", read with the standard library's ``tomllib``)::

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
    [tracker]                            # agents.tracking.TrackerConfig fields (not the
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
* ``executor``: one of :data:`agents.executors.EXECUTORS` for a planner job. Every path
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
``[methods.<name>]`` as DESIGN.md first sketched: TOML cannot hold both an array
``methods = [...]`` and tables ``[methods.csa]`` in one file. A labelled entry takes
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
"""

from __future__ import annotations

import copy
import datetime as _dt
import hashlib
import json
import math
import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from disinfect_env.maps import BUILTIN_NAMES, GridMap, get_map, load_map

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

KEY_VERSION = 2
TOP_LEVEL_KEYS = ("name", "description", "mission", "seeds", "maps", "methods", "executors",
                  "tracker", "env", "params", "timeout_s", "cold_start")
METHOD_TABLE_KEYS = ("label", "method", "maps", "executors", "seeds")
MAP_TABLE_KEYS = ("path", "name")
MISSIONS = ("nav", "room")
KINDS = ("planner", "learner", "room")
#: learners (they act in the env themselves) and what their executor column holds
LEARNERS = {"ppo": "policy"}
DEFAULT_TIMEOUT_S = 1800.0
_OLD_EXECUTION_KEYS = ("smooth", "adaptive_speed")
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+*-]*$")


class ConfigError(ValueError):
    """A bad experiment config; the message names the fault (and the file, when known)."""


# ----------------------------------------------------------------------------- keys
def _canonical(obj: Any, where: str = "value") -> Any:
    """Plain JSON types only (dict/list/str/int/float/bool/None), finite floats."""
    if isinstance(obj, Mapping):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise ConfigError(f"{where}: keys must be strings, got {k!r}")
            out[k] = _canonical(v, f"{where}.{k}")
        return out
    if isinstance(obj, list | tuple):
        return [_canonical(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        if not math.isfinite(obj):
            raise ConfigError(f"{where}: non-finite number {obj!r} is not allowed")
        return float(obj)
    if hasattr(obj, "item") and callable(obj.item):  # numpy scalar
        return _canonical(obj.item(), where)
    if isinstance(obj, _dt.date | _dt.time):
        raise ConfigError(f"{where}: dates and times are not allowed, got {obj!r}")
    raise ConfigError(f"{where}: unsupported value {obj!r} ({type(obj).__name__})")


def canonical_json(obj: Any) -> str:
    """Deterministic JSON: sorted keys, no whitespace, ASCII only, no NaN/inf."""
    return json.dumps(
        _canonical(obj), sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False
    )


def _sha(payload: Mapping[str, Any]) -> str:
    return hashlib.sha256(canonical_json(payload).encode("ascii")).hexdigest()


def job_key(
    method: str,
    label: str,
    map_hash: str,
    seed: int,
    params: Mapping[str, Any],
    executor: str,
    env: Mapping[str, Any],
    tracker: Mapping[str, Any] | None = None,
    mission: str = "nav",
) -> str:
    """SHA-256 hex digest of the canonical JSON of a job's identity."""
    return _sha({
        "v": KEY_VERSION,
        "method": method,
        "label": label,
        "executor": executor,
        "mission": mission,
        "map": map_hash,
        "seed": int(seed),
        "params": dict(params),
        "tracker": dict(tracker or {}),
        "env": dict(env),
    })


# ----------------------------------------------------------------------------- methods
def method_names(mission: str = "nav") -> list[str]:
    """Every method a config of ``mission`` may name: the registered planners plus the
    learners (nav), or the registered room planners (room)."""
    if mission == "room":
        import agents

        names = getattr(agents, "room_planner_names", None)
        if names is None:
            raise ConfigError(
                "mission = \"room\" needs agents.room_planner_names (the room planners), "
                "which this version does not have"
            )
        return list(names())
    from agents import planner_names

    return [*planner_names(), *LEARNERS]


def _resolve_map_spec(spec: str | Mapping[str, Any]) -> GridMap:
    if isinstance(spec, Mapping):
        return load_map(spec["path"])
    return get_map(spec)


def _kind(method: str, mission: str) -> str:
    if mission == "room":
        return "room"
    return "learner" if method in LEARNERS else "planner"


@dataclass(frozen=True, kw_only=True)
class Job:
    """One (method, executor, map, seed) run. Built by :func:`expand_jobs`; picklable.

    Attributes:
        method: planner name, learner name (``"ppo"``) or room planner name.
        label: display name (the ``method`` column of the results); defaults to ``method``.
        executor: how a planner's path is driven (:data:`agents.executors.EXECUTORS`);
            ``"policy"`` for a learner (it drives itself); ``""`` for a room job.
        kind: ``"planner"``, ``"learner"`` or ``"room"``; follows from ``method`` and
            ``mission`` (given explicitly, it must agree).
        mission: ``"nav"`` or ``"room"``.
        map_name: display name of the map.
        map_spec: a built-in map name or ``{"path": absolute path}``.
        seed: the run's seed.
        params: keyword arguments of the planner (or the learner). Treat as read-only.
        tracker: the executor's tracker settings (``[tracker]``; empty for non-planners).
        env: the config's ``[env]`` table as written.
        cold_start: clear the planner's line-of-sight cache before planning, so the plan
            time includes its build (fair timing whatever the worker ran before).
        timeout_s: wall-clock limit of the job in seconds (not part of the key).
        artifacts_dir: where a learner may cache what it trained (the runner sets
            ``<out>/artifacts``; not part of the key).
        map_hash: ``GridMap.content_hash()`` of the map; resolved from ``map_spec`` if empty.
        key: the row key (see the module docstring); computed if empty, checked if given.
    """

    method: str
    label: str = ""
    executor: str = ""
    kind: str = ""
    mission: str = "nav"
    map_name: str
    map_spec: str | dict[str, Any]
    seed: int
    params: dict[str, Any] = field(default_factory=dict)
    tracker: dict[str, Any] = field(default_factory=dict)
    env: dict[str, Any] = field(default_factory=dict)
    cold_start: bool = True
    timeout_s: float = DEFAULT_TIMEOUT_S
    artifacts_dir: str = ""
    map_hash: str = ""
    key: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.method, str) or not self.method:
            raise ValueError(f"method must be a non-empty string, got {self.method!r}")
        if not self.label:
            object.__setattr__(self, "label", self.method)
        if self.mission not in MISSIONS:
            raise ValueError(f"mission must be one of {MISSIONS}, got {self.mission!r}")
        kind = _kind(self.method, self.mission)
        if self.kind and self.kind != kind:
            raise ValueError(f"kind of a {self.method!r} job is {kind!r}, got {self.kind!r}")
        object.__setattr__(self, "kind", kind)
        if kind == "learner":
            want = LEARNERS[self.method]
            if self.executor not in ("", want):
                raise ValueError(
                    f"{self.method} is a learner: it drives the robot itself, so its executor "
                    f"is {want!r}, got {self.executor!r}"
                )
            object.__setattr__(self, "executor", want)
        elif kind == "room":
            if self.executor:
                raise ValueError(f"a room job has no executor, got {self.executor!r}")
        else:
            from agents.executors import DEFAULT_EXECUTORS, EXECUTORS

            if not self.executor:
                raise ValueError(f"a planner job needs an executor (e.g. "
                                 f"{', '.join(DEFAULT_EXECUTORS)})")
            if self.executor not in EXECUTORS:
                raise ValueError(
                    f"unknown executor {self.executor!r}; valid: {', '.join(EXECUTORS)}"
                )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative int, got {self.seed!r}")
        if isinstance(self.map_spec, Mapping):
            if set(self.map_spec) != {"path"}:
                raise ValueError(f"map_spec table must be {{'path': ...}}, got {self.map_spec!r}")
            object.__setattr__(self, "map_spec", {"path": str(self.map_spec["path"])})
        elif not isinstance(self.map_spec, str):
            raise ValueError(
                f"map_spec must be a map name or {{'path': ...}}, got {self.map_spec!r}"
            )
        if not isinstance(self.cold_start, bool):
            raise ValueError(f"cold_start must be true or false, got {self.cold_start!r}")
        t = self.timeout_s
        if isinstance(t, bool) or not isinstance(t, int | float) or not t > 0:
            raise ValueError(f"timeout_s must be a positive number of seconds, got {t!r}")
        object.__setattr__(self, "timeout_s", float(t))
        if not isinstance(self.artifacts_dir, str):
            raise ValueError(f"artifacts_dir must be a string, got {self.artifacts_dir!r}")
        object.__setattr__(self, "params", copy.deepcopy(dict(self.params)))
        tracker = copy.deepcopy(dict(self.tracker)) if kind == "planner" else {}
        object.__setattr__(self, "tracker", tracker)
        object.__setattr__(self, "env", copy.deepcopy(dict(self.env)))
        if not self.map_hash:
            object.__setattr__(self, "map_hash", _resolve_map_spec(self.map_spec).content_hash())
        key = job_key(self.method, self.label, self.map_hash, self.seed, self.params,
                      self.executor, self.env, self.tracker, self.mission)
        if self.key and self.key != key:
            raise ValueError(f"job key {self.key!r} does not match its fields (expected {key!r})")
        object.__setattr__(self, "key", key)

    def __hash__(self) -> int:
        return hash(self.key)

    @property
    def plan_key(self) -> str:
        """Jobs with the same plan key plan the same path (method, params, map, seed, env):
        they differ only in how it is executed (and label), so one plan serves them all.
        A learner's jobs share one trained policy (method, params, env: the policy is trained
        on generated maps, never on the map it is scored on), so all of them form one unit
        and the policy is trained once, by the worker that runs them."""
        if self.kind == "learner":
            return _sha({"v": KEY_VERSION, "learn": self.method, "params": self.params,
                         "env": self.env})
        if self.kind != "planner":
            return self.key
        return _sha({"v": KEY_VERSION, "plan": self.method, "map": self.map_hash,
                     "seed": self.seed, "params": self.params, "env": self.env})

    def grid(self) -> GridMap:
        """The job's map; ValueError if the map's content changed since the job was made."""
        grid = _resolve_map_spec(self.map_spec)
        if grid.content_hash() != self.map_hash:
            raise ValueError(
                f"map {self.map_spec!r} changed since the job was created "
                f"(content hash {grid.content_hash()[:12]} != {self.map_hash[:12]})"
            )
        return grid.replace(name=self.map_name) if grid.name != self.map_name else grid

    def to_dict(self) -> dict[str, Any]:
        """The job as plain JSON data (``Job(**job.to_dict())`` rebuilds it)."""
        return {
            "method": self.method,
            "label": self.label,
            "executor": self.executor,
            "kind": self.kind,
            "mission": self.mission,
            "map_name": self.map_name,
            "map_spec": copy.deepcopy(self.map_spec),
            "seed": self.seed,
            "params": copy.deepcopy(self.params),
            "tracker": copy.deepcopy(self.tracker),
            "env": copy.deepcopy(self.env),
            "cold_start": self.cold_start,
            "timeout_s": self.timeout_s,
            "artifacts_dir": self.artifacts_dir,
            "map_hash": self.map_hash,
            "key": self.key,
        }


# ----------------------------------------------------------------------------- config
@dataclass(frozen=True)
class MapEntry:
    """A map of the sweep: display ``name``, ``spec`` (built-in name or {"path": abs path})
    and the content hash of the map it resolved to."""

    name: str
    spec: str | dict[str, Any]
    map_hash: str


@dataclass(frozen=True)
class MethodEntry:
    """A method of the sweep under a ``label`` with its keyword ``params``; optionally its
    own executors, seeds and subset of maps (None = the config's)."""

    label: str
    method: str
    params: dict[str, Any] = field(default_factory=dict)
    executors: tuple[str, ...] | None = None
    seeds: tuple[int, ...] | None = None
    maps: tuple[str, ...] | None = None


@dataclass(frozen=True)
class ExperimentConfig:
    """A validated sweep: methods x executors x maps x seeds, with shared env overrides."""

    name: str
    seeds: tuple[int, ...]
    maps: tuple[MapEntry, ...]
    methods: tuple[MethodEntry, ...]
    env: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    source: str | None = None
    mission: str = "nav"
    executors: tuple[str, ...] = ()
    tracker: dict[str, Any] = field(default_factory=dict)
    timeout_s: float = DEFAULT_TIMEOUT_S
    cold_start: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME_RE.match(self.name):
            raise ConfigError(
                f"name must be a non-empty string of letters, digits, '.', '_', '-', got "
                f"{self.name!r}"
            )
        if self.mission not in MISSIONS:
            raise ConfigError(f"mission must be one of {', '.join(MISSIONS)}, got "
                              f"{self.mission!r}")
        if self.mission == "nav" and not self.executors:
            from agents.executors import DEFAULT_EXECUTORS

            object.__setattr__(self, "executors", tuple(DEFAULT_EXECUTORS))
        _check_seeds(self.seeds, "seeds")
        if not self.maps:
            raise ConfigError("maps is empty: give at least one map")
        if not self.methods:
            raise ConfigError("methods is empty: give at least one method")
        names = [m.name for m in self.maps]
        dup_maps = sorted({n for n in names if names.count(n) > 1})
        if dup_maps:
            raise ConfigError(
                f"map name(s) {dup_maps} used twice; give one of them a distinct name = ..."
            )
        hashes = {}
        for m in self.maps:
            if m.map_hash in hashes:
                raise ConfigError(
                    f"maps {hashes[m.map_hash]!r} and {m.name!r} have the same content; "
                    "list each map once"
                )
            hashes[m.map_hash] = m.name
        _check_labels(self.methods)
        for m in self.methods:
            if m.maps is not None:
                missing = [n for n in m.maps if n not in names]
                if missing:
                    raise ConfigError(
                        f"method {m.label!r} lists map(s) {missing} that are not in maps "
                        f"({', '.join(names)})"
                    )

    def executors_of(self, entry: MethodEntry) -> tuple[str, ...]:
        """The executors a method runs under: ``("policy",)`` for a learner, ``("",)`` for
        a room planner, else its own list or the config's."""
        if self.mission == "room":
            return ("",)
        if entry.method in LEARNERS:
            return (LEARNERS[entry.method],)
        return entry.executors if entry.executors is not None else self.executors

    def seeds_of(self, entry: MethodEntry) -> tuple[int, ...]:
        return entry.seeds if entry.seeds is not None else self.seeds

    def to_dict(self) -> dict[str, Any]:
        """Plain data, for the run's provenance file."""
        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "mission": self.mission,
            "seeds": list(self.seeds),
            "maps": [{"name": m.name, "spec": m.spec, "map_hash": m.map_hash} for m in self.maps],
            "executors": list(self.executors),
            "methods": [
                {
                    "label": m.label,
                    "method": m.method,
                    "kind": _kind(m.method, self.mission),
                    "params": m.params,
                    "executors": list(self.executors_of(m)),
                    "seeds": list(self.seeds_of(m)),
                    "maps": None if m.maps is None else list(m.maps),
                }
                for m in self.methods
            ],
            "tracker": self.tracker,
            "env": self.env,
            "timeout_s": self.timeout_s,
            "cold_start": self.cold_start,
        }


def _check_labels(methods: tuple[MethodEntry, ...]) -> None:
    """A label names one method. It may be given in several tables (e.g. fewer seeds on a
    large map) only if every one of them lists its ``maps`` and no map is in two of them,
    so that (label, map) still picks one table."""
    by_label: dict[str, list[MethodEntry]] = {}
    for m in methods:
        by_label.setdefault(m.label, []).append(m)
    for label, entries in by_label.items():
        if len(entries) == 1:
            continue
        methods_of = sorted({e.method for e in entries})
        if len(methods_of) > 1:
            raise ConfigError(f"method label {label!r} names different methods {methods_of}; "
                              "give each variant its own label")
        if any(e.maps is None for e in entries):
            raise ConfigError(
                f"method label {label!r} used twice; give each variant its own label, or give "
                "every table of it a disjoint maps = [...]"
            )
        seen: set[str] = set()
        for e in entries:
            for n in e.maps or ():
                if n in seen:
                    raise ConfigError(f"method label {label!r} is given twice on map {n!r}; "
                                      "its tables' maps must be disjoint")
                seen.add(n)


def _check_seeds(seeds: Any, where: str) -> None:
    if not seeds:
        raise ConfigError(f"{where} is empty: give at least one seed")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise ConfigError(f"{where} must be non-negative integers, got {s!r}")
    dup = sorted({s for s in seeds if list(seeds).count(s) > 1})
    if dup:
        raise ConfigError(f"{where}: seeds repeated: {dup}")


def expand_jobs(config: ExperimentConfig, artifacts_dir: str = "") -> list[Job]:
    """All jobs of a config: maps outermost, then methods in config order, then seeds, then
    executors (so the jobs that share a plan are adjacent)."""
    jobs = []
    for m in config.maps:
        for entry in config.methods:
            if entry.maps is not None and m.name not in entry.maps:
                continue
            for seed in config.seeds_of(entry):
                for executor in config.executors_of(entry):
                    jobs.append(
                        Job(
                            method=entry.method,
                            label=entry.label,
                            executor=executor,
                            mission=config.mission,
                            map_name=m.name,
                            map_spec=m.spec,
                            seed=seed,
                            params=entry.params,
                            tracker=config.tracker,
                            env=config.env,
                            cold_start=config.cold_start,
                            timeout_s=config.timeout_s,
                            artifacts_dir=artifacts_dir,
                            map_hash=m.map_hash,
                        )
                    )
    return jobs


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
            source, base_dir = f"<packaged {stem}.toml>", None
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
    cold_start = data.get("cold_start", True)
    if not isinstance(cold_start, bool):
        raise ConfigError(f"cold_start must be true or false, got {cold_start!r}")
    maps = _parse_maps(data.get("maps"), base_dir, mission)
    executors: tuple[str, ...] = ()
    if mission == "nav":
        from agents.executors import DEFAULT_EXECUTORS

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
    _validate_env(env)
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
    )


def _parse_executors(value: Any, where: str) -> tuple[str, ...]:
    from agents.executors import EXECUTORS, check_executor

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
            name = name or path.stem
        elif isinstance(item, str):
            if item in BUILTIN_NAMES:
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
        except (ValueError, OSError) as e:  # MapFormatError is a ValueError
            raise ConfigError(f"maps[{i}]: {e}") from None
        why = _check_map(grid, mission)
        if why:
            raise ConfigError(f"maps[{i}] ({name}) {why}")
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
        if c.is_file():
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
    from agents.ppo import PPOConfig

    _check_dataclass_kwargs(PPOConfig, params, where)


def _validate_env(env: dict[str, Any]) -> None:
    """``[env]`` goes through ``disinfect_env.env.env_kwargs_from_config``. The first
    version's ``[env.tracker]`` is an error that says where it moved."""
    from disinfect_env.env import env_kwargs_from_config

    if "tracker" in env:
        raise ConfigError(
            "[env.tracker] moved to a top-level [tracker] table (the executor's tracker "
            "settings are part of the job, not of the env); the smooth/adaptive_speed "
            "switches are now executors = [\"raw\", \"spline\", \"adaptive\"]"
        )
    try:
        env_kwargs_from_config(copy.deepcopy(env))
    except (TypeError, ValueError, KeyError) as e:
        raise ConfigError(f"[env]: {e}") from None


def _validate_tracker(tracker: Any) -> None:
    if not isinstance(tracker, Mapping):
        raise ConfigError("[tracker] must be a table")
    from agents.executors import TRACKER_EXCLUDED

    per_executor = [k for k in tracker if k in TRACKER_EXCLUDED]
    if per_executor:
        raise ConfigError(
            f"[tracker]: {', '.join(per_executor)} is set by the executor "
            "(executors = [\"raw\", \"spline\", \"adaptive\"]), not in [tracker]"
        )
    from agents.tracking import TrackerConfig

    _check_dataclass_kwargs(TrackerConfig, tracker, "[tracker]", "key", TRACKER_EXCLUDED)
