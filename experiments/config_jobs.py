"""The data model of an experiment config (format in :mod:`experiments.config`): the
constants of the format, :class:`ConfigError`, the canonical JSON and the job keys
(``key = sha256(canonical JSON of (method, label, executor, mission, map content hash, seed,
params, tracker, env))``, the same in every process), :class:`Job`, the validated
:class:`ExperimentConfig` with its :class:`MapEntry` and :class:`MethodEntry` tables, and
:func:`expand_jobs`, which turns a config into its jobs.
"""

from __future__ import annotations

import copy
import datetime as _dt
import fnmatch
import hashlib
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from disinfect_env.limits import DURATION_CAP_S
from disinfect_env.maps import GridMap
from experiments.suite import MAP_LOAD_OPTIONS, MAP_QUERY_KEYS, resolve_map

KEY_VERSION = 4  # 4: lengths, clearances and curvature of rows in metres
TOP_LEVEL_KEYS = ("name", "description", "mission", "seeds", "maps", "methods", "executors",
                  "tracker", "env", "params", "timeout_s", "cold_start", "suite", "split",
                  "families", "limit", "robot")
METHOD_TABLE_KEYS = ("label", "method", "maps", "executors", "seeds")
MAP_TABLE_KEYS = ("path", "name", *MAP_LOAD_OPTIONS, *MAP_QUERY_KEYS)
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
        from experiments.room import ROOM_LEARNERS

        return [*names(), *ROOM_LEARNERS]
    from agents import planner_names

    return [*planner_names(), *LEARNERS]


def _resolve_map_spec(spec: str | Mapping[str, Any]) -> GridMap:
    return resolve_map(spec)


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
        executor: how a planner's path is driven (:data:`agents.execution.executors.EXECUTORS`);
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
            from agents.execution.executors import DEFAULT_EXECUTORS, EXECUTORS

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
            optional = (*MAP_LOAD_OPTIONS, *MAP_QUERY_KEYS)
            if "path" not in self.map_spec or set(self.map_spec) - {"path", *optional}:
                raise ValueError(f"map_spec table must be {{'path': ...}} with optional "
                                 f"{', '.join(optional)}, got {self.map_spec!r}")
            spec = {"path": str(self.map_spec["path"])}
            spec.update({k: self.map_spec[k] for k in optional if k in self.map_spec})
            object.__setattr__(self, "map_spec", spec)
        elif not isinstance(self.map_spec, str):
            raise ValueError(
                f"map_spec must be a map name or {{'path': ...}}, got {self.map_spec!r}"
            )
        if not isinstance(self.cold_start, bool):
            raise ValueError(f"cold_start must be true or false, got {self.cold_start!r}")
        t = self.timeout_s
        if (isinstance(t, bool) or not isinstance(t, int | float) or not t > 0
                or not t <= DURATION_CAP_S):
            raise ValueError(f"timeout_s must be a positive number of seconds <= "
                             f"{DURATION_CAP_S:g} (its cap), got {t!r}")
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
    #: the task suite the maps came from (``suite``, ``split``, ``families``, ``limit`` of
    #: the config; empty when the config names its maps only)
    suite: dict[str, Any] = field(default_factory=dict)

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
            from agents.execution.executors import DEFAULT_EXECUTORS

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
                missing = [n for n in m.maps if not any(map_matches(x, n) for x in names)]
                if missing:
                    shown = ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")
                    raise ConfigError(
                        f"method {m.label!r} lists map(s) {missing} that match no map in "
                        f"maps ({shown})"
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
            "suite": self.suite,
        }


def map_matches(name: str, pattern: str) -> bool:
    """A method table's ``maps`` entry names a map exactly or is a shell pattern
    (``fnmatch``: ``*``, ``?``, ``[...]``) over map names, e.g. ``"v1-maze*"``."""
    return name == pattern or fnmatch.fnmatchcase(name, pattern)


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
            if entry.maps is not None and not any(map_matches(m.name, p) for p in entry.maps):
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
