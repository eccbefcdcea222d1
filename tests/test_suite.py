"""The task suite (experiments.suite): frozen, split, solvable, and wired into configs."""

from __future__ import annotations

import json

import pytest

from agents import make_planner
from disinfect_env.maps import BUILTIN_NAMES, get_map
from disinfect_env.world import RobotConfig
from experiments import suite
from experiments.config import ConfigError, config_from_dict, expand_jobs
from experiments.suite import SUITE_DIR, suite_tasks, task_map


def test_splits_have_the_documented_tasks_and_no_map_in_both():
    dev, test = suite_tasks("v1", "dev"), suite_tasks("v1", "test")
    generated = len(suite.FAMILIES) - 1
    per_family = suite.MAPS_PER_SPLIT * suite.QUERIES
    assert len(dev) == generated * per_family
    assert len(test) == generated * per_family + len(BUILTIN_NAMES)
    names = [t.name for t in dev + test]
    assert len(set(names)) == len(names)
    dev_maps = {(t.family, t.map_seed) for t in dev}
    test_maps = {(t.family, t.map_seed) for t in test}
    assert not dev_maps & test_maps
    # the built-in maps are test tasks only
    assert {t.name for t in test if t.family == "builtin"} == set(BUILTIN_NAMES)
    assert not [t for t in dev if t.family == "builtin"]


def test_every_task_regenerates_to_its_frozen_hash_and_is_solvable():
    """The manifest was written by another process (python -m experiments.suite freeze v1):
    equal hashes mean the generators are deterministic across processes. Each task's query
    has a path at the default robot's clearance."""
    frozen = json.loads((SUITE_DIR / "v1.json").read_text())["tasks"]
    assert len(frozen) == len(suite_tasks("v1", "dev")) + len(suite_tasks("v1", "test"))
    for rec in frozen:
        grid = get_map(rec["name"]) if rec["family"] == "builtin" else task_map(rec["name"])
        assert grid.content_hash() == rec["hash"], rec["name"]
        assert list(grid.shape) == rec["shape"]
        if rec["family"] == "builtin":
            continue
        clearance = RobotConfig().clearance_m / grid.cell_size
        plan = make_planner("astar", clearance=clearance).plan(grid)
        assert plan.length > 0
        # queries of one map differ
    by_map: dict[tuple[str, int], set[tuple]] = {}
    for rec in frozen:
        if rec["family"] != "builtin":
            g = task_map(rec["name"])
            by_map.setdefault((rec["family"], rec["map_seed"]), set()).add((g.start, g.goal))
    assert all(len(v) == suite.QUERIES for v in by_map.values())


def test_a_changed_generator_is_refused(monkeypatch):
    name = "v1-blocks24-m0-q0"
    real = suite._manifest("v1")
    monkeypatch.setattr(suite, "_manifest", lambda v: {**real, name: "0" * 64})
    with pytest.raises(ValueError, match="frozen content hash"):
        task_map(name)


@pytest.mark.parametrize("name, match", [
    ("v2-blocks24-m0-q0", "unknown suite"),
    ("v1-forest24-m0-q0", "unknown suite family"),
    ("v1-blocks24-m0-q7", "queries 0..1"),
    ("v1-blocks24-m5-q0", "not a task of suite v1"),
    ("blocks24", "not a suite task name"),
])
def test_bad_task_names(name, match):
    with pytest.raises(ValueError, match=match):
        task_map(name)


def test_config_takes_the_suite_with_families_limit_and_patterns():
    cfg = config_from_dict({
        "suite": "v1", "split": "dev", "families": ["maze15", "rooms24"], "limit": 3,
        "seeds": [0], "executors": ["raw"],
        "methods": ["astar", {"method": "theta*", "maps": ["v1-maze*"]}],
    })
    names = [m.name for m in cfg.maps]
    assert names == [t.name for t in suite_tasks("v1", "dev", ["maze15", "rooms24"], 3)]
    assert len(names) == 6
    jobs = expand_jobs(cfg)
    theta = {j.map_name for j in jobs if j.method == "theta*"}
    assert theta == {n for n in names if n.startswith("v1-maze")}
    assert cfg.to_dict()["suite"] == {"suite": "v1", "split": "dev",
                                      "families": ["maze15", "rooms24"], "limit": 3}
    # maps named next to the suite come first; a built-in already listed is not added twice
    cfg = config_from_dict({"suite": "v1", "families": ["builtin"], "maps": ["paper20"],
                            "seeds": [0], "methods": ["astar"]})
    assert [m.name for m in cfg.maps] == list(BUILTIN_NAMES)
    # limit thins the generated families only
    tasks = suite_tasks("v1", "test", limit=1)
    assert [t.name for t in tasks if t.family == "builtin"] == list(BUILTIN_NAMES)
    assert len(tasks) == len(suite.FAMILIES) - 1 + len(BUILTIN_NAMES)


@pytest.mark.parametrize("extra, match", [
    ({"suite": "v9"}, "suite must be one of"),
    ({"suite": "v1", "split": "train"}, "split must be one of"),
    ({"suite": "v1", "families": ["forest"]}, "families: unknown"),
    ({"suite": "v1", "families": []}, "non-empty list"),
    ({"suite": "v1", "limit": 0}, "limit must be a positive integer"),
    ({"split": "dev"}, "task suite only"),
    ({"suite": "v1", "methods": [{"method": "astar", "maps": ["v1-nothing*"]}]},
     "match no map"),
])
def test_config_suite_faults(extra, match):
    data = {"seeds": [0], "methods": ["astar"], "maps": ["paper20"], **extra}
    if "suite" in data and "families" not in data:
        data.setdefault("families", ["maze15"])
    with pytest.raises(ConfigError, match=match):
        config_from_dict(data)


def test_a_task_name_is_a_map_everywhere():
    """The runner, the CLI and the plots resolve a task by its name (the map column)."""
    from experiments.evaluate import resolve_map

    g = resolve_map("v1-ward80-m1000-q1")
    assert g.cell_size == pytest.approx(0.1) and g.name == "v1-ward80-m1000-q1"
    cfg = config_from_dict({"seeds": [0], "methods": ["astar"],
                            "maps": ["v1-ward80-m1000-q1"]})
    assert cfg.maps[0].map_hash == g.content_hash()
