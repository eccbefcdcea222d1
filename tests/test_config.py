"""Experiment configs: the packaged configs, job expansion, stable keys, and every config
fault caught (and named) at load time."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from disinfect_env.maps import builtin_maps
from experiments.config import (
    ConfigError,
    Job,
    canonical_json,
    config_from_dict,
    expand_jobs,
    job_key,
    load_config,
    method_names,
    packaged_configs,
)

ALL_METHODS = [
    "csa", "csa-seeded", "csa-memetic", "random-search", "pso", "nli-pso", "sa-pso", "pso-dls",
    "prm", "rrt*", "dijkstra", "astar", "theta*", "grid-optimal", "optimal", "q-learning",
    "ppo",
]
DETERMINISTIC = ("dijkstra", "astar", "theta*", "grid-optimal", "optimal")


def _registered(*names: str) -> bool:
    from agents import planner_names

    return set(names) <= set(planner_names())


# the packaged configs name the planners of the honest-comparison issue (csa-memetic and
# pso-dls come from the algos branch); the config looks them up in agents' registry
needs_algos = pytest.mark.skipif(
    not _registered("csa-memetic", "pso-dls"),
    reason="csa-memetic / pso-dls are not registered in this version of agents",
)


def write(tmp_path: Path, text: str, name: str = "cfg.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def base(**over) -> dict:
    d = {"name": "t", "seeds": [0, 1], "maps": ["paper20"], "methods": ["astar"]}
    d.update(over)
    return d


# ----------------------------------------------------------------------------- packaged
def test_packaged_configs_exist():
    assert {"default", "paper", "ablation"} <= set(packaged_configs())


@needs_algos
def test_default_config_runs_every_planner_under_every_executor():
    import numpy as np

    from agents import planner_names
    from agents.execution.executors import EXECUTORS
    from disinfect_env.maps import floor_plan
    from experiments.suite import resolve_map

    cfg = load_config(None)
    assert cfg.name == "default"
    assert list(dict.fromkeys(m.label for m in cfg.methods)) == ALL_METHODS
    small = ["paper20", "rooms30"]
    tasks = ["v1-blocks24-m1000-q0", "v1-rooms24-m1000-q0", "v1-ward80-m1000-q0"]
    assert [m.name for m in cfg.maps] == [*small, "ward200", *tasks[:2], tasks[2], "floor20"]
    floor = resolve_map(cfg.maps[-1].spec)  # the shipped floor plan is the generator's
    assert floor.cell_size == 0.05 and floor == floor_plan(
        20.0, 20.0, cell_size=0.05, rng=np.random.default_rng(0)).replace(name=floor.name)
    assert cfg.executors == EXECUTORS  # every executor, the constant-time control included
    jobs = expand_jobs(cfg)
    assert len({j.key for j in jobs}) == len(jobs)
    for m in ALL_METHODS:
        mine = [j for j in jobs if j.method == m]
        seeds = [0] if m in DETERMINISTIC else [0, 1]
        # the small maps: every seed; ward200 and the suite tasks: seed 0
        runs = [(mp, s) for mp in small for s in seeds]
        runs += [(mp, 0) for mp in ["ward200", *tasks]]
        # floor20: every planner, no learner
        if m not in ("q-learning", "ppo"):
            runs.append(("floor20", 0))
        if m == "ppo":
            assert {j.executor for j in mine} == {"policy"} and mine[0].kind == "learner"
            assert sorted((j.map_name, j.seed) for j in mine) == sorted(runs)
            continue
        assert m in planner_names() and mine[0].kind == "planner"
        # every (map, seed) of a planner runs under every executor, nothing else
        assert sorted((j.map_name, j.seed, j.executor) for j in mine) == sorted(
            (mp, s, e) for mp, s in runs for e in EXECUTORS), m


@needs_algos
def test_paper_config_mirrors_tables_1_and_2():
    jobs = expand_jobs(load_config("paper"))
    by_map: dict[str, set[str]] = {}
    for j in jobs:
        by_map.setdefault(j.map_name, set()).add(j.label)
    assert by_map == {
        "paper20": {"csa", "csa-memetic", "pso-dls", "pso", "nli-pso", "sa-pso"},
        "rooms30": {"csa", "csa-memetic", "pso-dls", "prm", "rrt*", "q-learning"},
    }
    assert len({j.seed for j in jobs}) >= 10
    assert {j.executor for j in jobs} == {"raw", "adaptive"}


@needs_algos
def test_ablation_config_is_the_executor_factor_of_csa_and_astar():
    jobs = expand_jobs(load_config("ablation"))
    csa = {(j.map_name, j.seed): set() for j in jobs if j.method == "csa"}
    for j in jobs:
        if j.method == "csa":
            csa[(j.map_name, j.seed)].add(j.executor)
    assert all(v == {"raw", "spline", "adaptive"} for v in csa.values()) and len(csa) == 10
    # one plan per (method, map, seed): the executors share it
    assert len({j.plan_key for j in jobs if j.method == "csa"}) == 10


def test_room_config_loads_by_name_and_by_path():
    # its map paths are relative to the packaged folder, its [env] holds the room env's keys
    path = Path(__file__).resolve().parents[1] / "experiments" / "configs" / "room.toml"
    by_name, by_path = load_config("room"), load_config(path)
    assert by_name.mission == by_path.mission == "room"
    assert by_name.env == {"coverage_target": 1.0, "time_limit_s": 7200.0}
    jobs = expand_jobs(by_name)
    assert [j.key for j in jobs] == [j.key for j in expand_jobs(by_path)]
    assert len(jobs) == len(by_name.maps) * len(by_name.methods) == 25
    base = {"mission": "room", "maps": ["paper20"], "methods": ["conroy"], "seeds": [0]}
    for env, match in [({"coverage_target": 1.5}, "coverage_target is a fraction"),
                       ({"time_limit_s": 0}, "time_limit_s must be a positive"),
                       ({"coverage_target": "all"}, "coverage_target must be a positive")]:
        with pytest.raises(ConfigError, match=match):
            config_from_dict({**base, "env": env})
    # the room keys are not nav env keys
    with pytest.raises(ConfigError, match="unknown key 'coverage_target'"):
        config_from_dict({"maps": ["paper20"], "methods": ["astar"], "seeds": [0],
                          "env": {"coverage_target": 1.0}})


@needs_algos
def test_load_by_path_equals_load_by_name():
    path = Path(__file__).resolve().parents[1] / "experiments" / "configs" / "paper.toml"
    a = [j.key for j in expand_jobs(load_config(path))]
    b = [j.key for j in expand_jobs(load_config("paper"))]
    assert a == b


# ----------------------------------------------------------------------------- expansion
def test_expand_order_maps_then_methods_then_seeds_then_executors():
    cfg = config_from_dict(base(maps=["paper20", "rooms30"], methods=["astar", "dijkstra"],
                                executors=["raw", "adaptive"]))
    got = [(j.map_name, j.label, j.seed, j.executor) for j in expand_jobs(cfg)]
    want = [(m, meth, s, e) for m in ("paper20", "rooms30") for meth in ("astar", "dijkstra")
            for s in (0, 1) for e in ("raw", "adaptive")]
    assert got == want
    assert got == [(j.map_name, j.label, j.seed, j.executor) for j in expand_jobs(cfg)]


def test_executors_default_and_method_override_and_seeds_per_method():
    from agents.execution.executors import DEFAULT_EXECUTORS

    cfg = config_from_dict(base(
        maps=["paper20", "rooms30"],
        methods=["astar", {"label": "csa-raw", "method": "csa", "executors": ["raw"],
                           "maps": ["rooms30"], "seeds": [4, 5, 6]}, "ppo"],
    ))
    jobs = expand_jobs(cfg)
    assert {j.executor for j in jobs if j.method == "astar"} == set(DEFAULT_EXECUTORS)
    raw = [j for j in jobs if j.label == "csa-raw"]
    assert {j.map_name for j in raw} == {"rooms30"} and {j.seed for j in raw} == {4, 5, 6}
    assert all(j.method == "csa" and j.executor == "raw" for j in raw)
    ppo = [j for j in jobs if j.method == "ppo"]
    assert len(ppo) == 4 and {(j.kind, j.executor) for j in ppo} == {("learner", "policy")}


def test_one_label_in_tables_with_disjoint_maps_gets_seeds_per_map():
    cfg = config_from_dict(base(
        maps=["paper20", "rooms30"], seeds=[0, 1, 2], executors=["raw"],
        methods=[{"method": "csa", "maps": ["paper20"]},
                 {"method": "csa", "maps": ["rooms30"], "seeds": [0]}],
    ))
    got = sorted((j.label, j.map_name, j.seed) for j in expand_jobs(cfg))
    assert got == [("csa", "paper20", 0), ("csa", "paper20", 1), ("csa", "paper20", 2),
                   ("csa", "rooms30", 0)]


@pytest.mark.parametrize("methods, match", [
    ([{"method": "csa", "maps": ["paper20"]}, {"method": "csa"}], "csa.*used twice"),
    ([{"method": "csa", "maps": ["paper20"]}, {"method": "csa", "maps": ["paper20"]}],
     "given twice on map 'paper20'"),
    ([{"label": "x", "method": "csa", "maps": ["paper20"]},
      {"label": "x", "method": "prm", "maps": ["rooms30"]}], "different methods"),
])
def test_one_label_in_several_tables_needs_disjoint_maps(methods, match):
    with pytest.raises(ConfigError, match=match):
        config_from_dict(base(maps=["paper20", "rooms30"], methods=methods))


def test_jobs_that_differ_only_in_executor_share_a_plan():
    jobs = expand_jobs(config_from_dict(base(methods=["astar", "dijkstra"])))
    groups: dict[str, set] = {}
    for j in jobs:
        groups.setdefault(j.plan_key, set()).add((j.method, j.seed, j.executor))
    assert len(groups) == 4  # 2 methods x 2 seeds
    assert all(len(g) == 3 and len({(m, s) for m, s, _ in g}) == 1 for g in groups.values())
    assert len({j.key for j in jobs}) == len(jobs) == 12


def test_learner_jobs_share_one_policy_unit_that_runs_first():
    from experiments.runner import group_units

    jobs = expand_jobs(config_from_dict(base(methods=["astar", "ppo"])))
    ppo = [j for j in jobs if j.method == "ppo"]
    assert len(ppo) > 1 and len({j.key for j in ppo}) == len(ppo)
    assert len({j.plan_key for j in ppo}) == 1  # every map and seed: one trained policy
    units = group_units(jobs)
    assert [j.key for j in units[0]] == [j.key for j in ppo]
    assert all(j.method == "astar" for u in units[1:] for j in u)


def test_job_is_explicit_about_kind_executor_and_timing():
    j = _job(executor="spline")
    assert j.kind == "planner" and j.cold_start is True and j.timeout_s == 1800.0
    with pytest.raises(ValueError, match="needs an executor"):
        _job(executor="")
    with pytest.raises(ValueError, match="unknown executor 'warp'"):
        _job(executor="warp")
    with pytest.raises(ValueError, match="learner.*'policy'"):
        _job(method="ppo", params={}, executor="raw")
    assert _job(method="ppo", params={}, executor="").executor == "policy"
    with pytest.raises(ValueError, match="kind"):
        _job(kind="learner")
    # timeout, cold start and the artifacts directory do not change what a job computes
    k = j.key
    assert _job(executor="spline", timeout_s=5, artifacts_dir="/tmp/a").key == k
    assert _job(executor="spline", cold_start=False).key == k
    assert _job(executor="spline", tracker={"lookahead": 0.7}).key != k


def test_params_of_method_apply_to_its_labels_and_label_overrides(monkeypatch):
    import agents

    monkeypatch.setattr(agents, "planner_params", lambda name: ["seed", "clearance", "a", "b"])
    monkeypatch.setattr(agents, "make_planner", lambda name, seed=None, **kw: None)
    cfg = config_from_dict(base(
        methods=["csa", {"label": "csa-raw", "method": "csa"}],
        params={"csa": {"a": 1, "b": 2}, "csa-raw": {"b": 3}},
    ))
    p = {m.label: m.params for m in cfg.methods}
    assert p == {"csa": {"a": 1, "b": 2}, "csa-raw": {"a": 1, "b": 3}}


def test_map_path_relative_to_config_dir(tmp_path, monkeypatch):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "tiny.txt").write_text("S..\n.#.\n..T\n")
    cfg_path = write(tmp_path, """
        name = "t"
        seeds = [0]
        maps = [{ path = "maps/tiny.txt" }, { path = "maps/tiny.txt", name = "again" }]
        methods = ["astar"]
    """)
    monkeypatch.chdir("/")
    with pytest.raises(ConfigError, match="same content"):
        load_config(cfg_path)
    cfg_path.write_text(cfg_path.read_text().replace(
        ', { path = "maps/tiny.txt", name = "again" }', ""))
    cfg = load_config(cfg_path)
    assert cfg.maps[0].name == "tiny"
    assert cfg.maps[0].spec == {"path": str((tmp_path / "maps" / "tiny.txt").resolve())}
    job = expand_jobs(cfg)[0]
    assert job.grid().occupancy.tolist() == [[0, 0, 0], [0, 1, 0], [0, 0, 0]]


# ----------------------------------------------------------------------------- keys
def test_canonical_json_is_sorted_compact_and_exact():
    assert canonical_json({"b": [1, 2.5, True, None], "a": {"z": "é", "y": 0.1}}) == (
        '{"a":{"y":0.1,"z":"\\u00e9"},"b":[1,2.5,true,null]}'
    )
    with pytest.raises(ConfigError, match="non-finite"):
        canonical_json({"x": float("nan")})


def test_job_key_is_sha256_of_the_documented_payload():
    key = job_key("csa", "csa-raw", "abc", 3, {"n": 5}, "raw", {"uv": {"p": 1.5}},
                  {"lookahead": 0.5})
    payload = ('{"env":{"uv":{"p":1.5}},"executor":"raw","label":"csa-raw","map":"abc",'
               '"method":"csa","mission":"nav","params":{"n":5},"seed":3,'
               '"tracker":{"lookahead":0.5},"v":4}')
    assert key == hashlib.sha256(payload.encode()).hexdigest()
    # pinned literal: a change of the key format would orphan every stored row (version 4:
    # lengths, clearances and curvature of rows in metres; 3: the planner `optimal` and the
    # optimal_length column changed meaning, grid_gap is new)
    assert key == "58ea5bc535a68e077988b347f147c9733f42159cf193123b8c593aabd90ba26c"


def _job(**over) -> Job:
    kw = dict(method="astar", executor="raw", map_name="paper20", map_spec="paper20", seed=0,
              params={"x": 1, "y": 2.0}, env={"uv": {"power_w": 100.0}})
    kw.update(over)
    return Job(**kw)


def test_key_depends_on_every_identity_field_and_nothing_else(tmp_path):
    k = _job().key
    assert _job(params={"y": 2.0, "x": 1}).key == k  # order of params is irrelevant
    assert _job(map_name="renamed").key == k  # the display name is not identity
    changed = [
        _job(method="dijkstra"),
        _job(label="astar-2"),
        _job(map_spec="rooms30", map_name="rooms30"),
        _job(seed=1),
        _job(params={"x": 2, "y": 2.0}),
        _job(executor="spline"),
        _job(tracker={"lookahead": 0.7}),
        _job(env={"uv": {"power_w": 101.0}}),
    ]
    keys = [j.key for j in changed]
    assert k not in keys and len(set(keys)) == len(keys)


def test_key_follows_map_content_not_its_path(tmp_path):
    text = builtin_maps()["paper20"].to_text()
    a, b = tmp_path / "a.txt", tmp_path / "sub" / "b.txt"
    b.parent.mkdir()
    a.write_text(text)
    b.write_text(text)
    ka = _job(map_spec={"path": str(a)}).key
    assert ka == _job(map_spec={"path": str(b)}).key == _job().key
    b.write_text(text.replace(".", "#", 1))
    assert _job(map_spec={"path": str(b)}).key != ka


def test_job_checks_given_key_and_detects_changed_map(tmp_path):
    j = _job()
    assert Job(**j.to_dict()) == j
    with pytest.raises(ValueError, match="does not match"):
        Job(**{**j.to_dict(), "key": "0" * 64})
    p = tmp_path / "m.txt"
    p.write_text("S..\n...\n..T\n")
    j = _job(map_spec={"path": str(p)})
    p.write_text("S..\n.#.\n..T\n")
    with pytest.raises(ValueError, match="changed"):
        j.grid()


def test_keys_identical_in_a_fresh_process_with_another_hash_seed(tmp_path):
    cfg = write(tmp_path, """
        seeds = [0, 1]
        maps = ["paper20", "rooms30"]
        methods = ["astar", "csa", "ppo"]
        [tracker]
        lookahead = 0.7
    """)
    here = [j.key for j in expand_jobs(load_config(cfg))]
    code = ("import json, sys; from experiments.config import load_config, expand_jobs; "
            "print(json.dumps([j.key for j in expand_jobs(load_config(sys.argv[1]))]))")
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = subprocess.run([sys.executable, "-c", code, str(cfg)], capture_output=True,
                         text=True, env=env, check=True)
    assert json.loads(out.stdout) == here


# ----------------------------------------------------------------------------- faults
@pytest.mark.parametrize(
    "over, match",
    [
        ({"colour": "red"}, "unknown top-level key.*'colour'.*valid: name"),
        ({"methods": ["astar", "warp-drive"]},
         "unknown method 'warp-drive'; valid: csa, csa-memetic, csa-seeded, random-search, "
         "pso-dls, pso"),
        ({"maps": ["paper20", "atlantis"]}, "unknown built-in map 'atlantis'.*paper20, rooms30"),
        ({"maps": [{"path": "/no/such/map.txt"}]}, "map file not found: /no/such/map.txt"),
        ({"maps": [{"file": "x.txt"}]}, "unknown key.*'file'.*valid: path, name"),
        ({"seeds": []}, "seeds is empty"),
        ({"seeds": [0, 1, 1]}, "seeds repeated: \\[1\\]"),
        ({"seeds": [-1]}, "non-negative"),
        ({"seeds": None}, "missing key 'seeds'"),
        ({"methods": []}, "methods is empty"),
        ({"methods": ["astar", "astar"]}, "label.*astar.*used twice"),
        ({"methods": [{"method": "astar", "speed": 2}]}, "unknown key.*'speed'"),
        ({"methods": [{"label": "x"}]}, "needs method"),
        ({"methods": [{"method": "astar", "smooth": False}]}, "replaced by the executor"),
        ({"executors": ["raw", "warp"]}, "executors: unknown executor 'warp'; valid: raw"),
        ({"executors": []}, "executors must be a non-empty list"),
        ({"executors": ["raw", "raw"]}, "listed twice"),
        ({"methods": [{"method": "astar", "executors": ["fast"]}]},
         r"methods\[0\] \(astar\).executors: unknown executor 'fast'"),
        ({"methods": [{"method": "ppo", "executors": ["raw"]}]}, "ppo is a learner"),
        ({"methods": [{"method": "astar", "seeds": [1, 1]}]}, "seeds repeated"),
        ({"methods": [{"method": "astar", "seeds": "0"}]}, "seeds must be a list"),
        ({"timeout_s": 0}, "timeout_s must be a positive"),
        ({"timeout_s": "1h"}, "timeout_s must be a positive"),
        ({"cold_start": "yes"}, "cold_start must be true or false"),
        ({"mission": "moon"}, "mission must be one of"),
        ({"tracker": {"smooth": True}}, r"\[tracker\]: smooth is set by the executor"),
        ({"tracker": 3}, r"\[tracker\] must be a table"),
        ({"methods": [{"method": "astar", "maps": ["rooms30"]}]}, "match no map in maps"),
        ({"params": {"dijkstra": {}}}, "\\[params.dijkstra\\] matches no method"),
        ({"params": {"astar": {"seed": 3}}}, "'seed' comes from the seeds list"),
        ({"name": "a/b"}, "name must be"),
        ({"env": {"uv": {"power_w": float("inf")}}}, "non-finite"),
        ({"env": {"tracker": {"lookahead": 1.0}}}, r"\[env.tracker\] moved to a top-level"),
    ],
)
def test_config_faults_are_named(over, match):
    with pytest.raises(ConfigError, match=match):
        config_from_dict(base(**over))


def test_unknown_planner_parameter_names_key_and_lists_valid():
    from agents import planner_params

    valid = [k for k in planner_params("astar") if k != "seed"]
    with pytest.raises(ConfigError, match=r"\[params.astar\].*'bogus'.*valid: ") as e:
        config_from_dict(base(params={"astar": {"bogus": 1}}))
    assert all(k in str(e.value) for k in valid)


def test_bad_planner_parameter_value_is_a_config_error():
    from agents import planner_params

    assert "clearance" in planner_params("astar")
    with pytest.raises(ConfigError, match="clearance"):
        config_from_dict(base(params={"astar": {"clearance": -1.0}}))


def test_unknown_ppo_parameter_lists_ppoconfig_fields():
    with pytest.raises(ConfigError, match=r"\[params.ppo\].*'epochz'.*total_timesteps"):
        config_from_dict(base(methods=["ppo"], params={"ppo": {"epochz": 3}}))


def test_unknown_env_key_is_named():
    with pytest.raises(ConfigError, match=r"\[env\].*'gravity'"):
        config_from_dict(base(env={"gravity": 9.81}))


def test_unknown_tracker_key_is_named():
    with pytest.raises(ConfigError, match=r"\[tracker\].*'wobble'.*valid: kmax"):
        config_from_dict(base(tracker={"wobble": 1}))
    cfg = config_from_dict(base(tracker={"lookahead": 0.8}))
    assert all(j.tracker == {"lookahead": 0.8} for j in expand_jobs(cfg))


def test_dose_optimal_is_known_but_needs_its_module():
    import importlib.util

    from agents.execution.executors import DEFAULT_EXECUTORS, EXECUTORS

    assert "dose-optimal" in EXECUTORS and "dose-optimal" not in DEFAULT_EXECUTORS
    if importlib.util.find_spec("agents.execution.dose_speed") is None:
        with pytest.raises(ConfigError, match="dose-optimal.*needs agents.execution.dose_speed"):
            config_from_dict(base(executors=["raw", "dose-optimal"]))
    else:
        cfg = config_from_dict(base(executors=["dose-optimal"]))
        assert {j.executor for j in expand_jobs(cfg)} == {"dose-optimal"}


@pytest.mark.parametrize("text, match", [
    ("....\n.##.\n....\n", "has no start S and no target T"),
    ("S...\n.##.\n....\n", "has no target T"),
])
def test_map_without_start_or_goal_is_a_config_error(tmp_path, text, match):
    (tmp_path / "m.txt").write_text(text)
    with pytest.raises(ConfigError, match=f"maps\\[0\\] \\(m\\) {match}"):
        config_from_dict(base(maps=[{"path": str(tmp_path / "m.txt")}]))


def test_file_faults(tmp_path):
    with pytest.raises(ConfigError, match="config file not found.*packaged configs"):
        load_config(tmp_path / "missing.toml")
    bad = write(tmp_path, "name = \n")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_config(bad)
    # the first design brief's sketch (docs/design.md, "Where the code differs from the first
    # brief"), methods = [...] plus [methods.csa], is not valid TOML
    both = write(tmp_path, """
        seeds = [0]
        maps = ["paper20"]
        methods = ["csa"]
        [methods.csa]
        n = 1
    """)
    with pytest.raises(ConfigError, match=r"\[params.<method>\]"):
        load_config(both)
    unknown = write(tmp_path, 'seeds = [0]\nmaps = ["paper20"]\nmethods = ["astar"]\nfoo = 1\n')
    with pytest.raises(ConfigError, match=f"{unknown}.*'foo'"):
        load_config(unknown)


def test_method_names_are_the_registered_planners_plus_ppo(monkeypatch):
    import agents.base
    from agents import planner_names

    assert method_names() == [*planner_names(), "ppo"]
    # a planner registered later (e.g. by another module) is accepted by configs at once
    monkeypatch.setitem(agents.base._MODULES, "astar-copy", agents.base._MODULES["astar"])
    monkeypatch.setitem(agents.base._REGISTRY, "astar-copy", agents.base.planner_class("astar"))
    cfg = config_from_dict(base(methods=["astar-copy"]))
    assert {j.method for j in expand_jobs(cfg)} == {"astar-copy"}


def test_robot_table_and_presets_become_the_env_robot():
    from dataclasses import asdict

    from disinfect_env.world import ROBOT_PRESETS

    base = {"seeds": [0], "maps": ["paper20"], "methods": ["astar"]}
    burger = asdict(ROBOT_PRESETS["turtlebot3-burger"])
    # a preset becomes its values (the job key says which robot ran), wherever it is given
    for extra in ({"robot": "turtlebot3-burger"}, {"robot": {"preset": "turtlebot3-burger"}},
                  {"env": {"robot": "turtlebot3-burger"}}):
        cfg = config_from_dict({**base, **extra})
        assert cfg.env == {"robot": burger}
    keys = {expand_jobs(config_from_dict({**base, **e}))[0].key
            for e in ({"robot": "turtlebot3-burger"}, {"env": {"robot": burger}})}
    assert len(keys) == 1
    cfg = config_from_dict({**base, "robot": {"preset": "turtlebot3-burger", "clearance_m": 0.3}})
    assert cfg.env["robot"]["radius_m"] == 0.105
    assert cfg.env["robot"]["safety_margin_m"] == pytest.approx(0.195)
    cfg = config_from_dict({**base, "robot": {"radius_m": 0.2, "clearance_m": 0.25}})
    assert cfg.env["robot"] == {"radius_m": 0.2, "safety_margin_m": 0.05}
    for extra, match in [
        ({"robot": {"clearance_m": 0.1}}, "clearance_m must be a number >= radius_m"),
        ({"robot": {"clearance_m": 0.5, "safety_margin_m": 0.1}}, "not both"),
        ({"robot": "roomba"}, "unknown robot preset 'roomba'"),
        ({"robot": {"radius": 0.2}}, "unknown key 'radius'"),
        ({"robot": "paper", "env": {"robot": {}}}, "give the robot once"),
    ]:
        with pytest.raises(ConfigError, match=match):
            config_from_dict({**base, **extra})


def test_plan_robot_sets_the_clearance_in_cells(capsys):
    from disinfect_env.world import ROBOT_PRESETS
    from experiments.cli import main

    grid = builtin_maps()["ward200"]
    c = ROBOT_PRESETS["turtlebot3-waffle-pi"].clearance_m / grid.cell_size
    assert main(["plan", "--map", "ward200", "--method", "astar", "--json", "--robot",
                 "turtlebot3-waffle-pi"]) == 0
    out = json.loads(capsys.readouterr().out)
    from agents import make_planner

    # the same plan as astar at the robot's clearance in cells, and not the point robot's
    assert out["length"] == make_planner("astar", clearance=c).plan(grid).length
    assert out["length"] != make_planner("astar").plan(grid).length
    assert main(["plan", "--map", "ward200", "--method", "astar", "--robot", "roomba"]) == 2
    assert "unknown robot preset 'roomba'" in capsys.readouterr().err
    assert main(["plan", "--map", "ward200", "--method", "astar", "--robot", "paper",
                 "-p", "clearance=1"]) == 2
    assert "do not also pass --param clearance" in capsys.readouterr().err


def test_map_tables_carry_cell_size_and_downsampling_into_the_jobs(tmp_path):
    """A text map at 0.1 m reaches the jobs with its cell size and the map a job loads is the
    one the table says; a job keeps a ROS map's downsampling (before: Job refused both)."""
    from disinfect_env.maps import floor_plan, save_ros_map
    from experiments.suite import resolve_map

    g = floor_plan(12.0, 12.0, cell_size=0.1)
    (tmp_path / "f.txt").write_text(g.to_text())
    cfg = config_from_dict({
        "name": "t", "seeds": [0], "executors": ["raw"], "methods": ["astar"],
        "maps": [{"path": "f.txt", "name": "f", "cell_size": 0.1}],
    }, base_dir=tmp_path)
    (job,) = expand_jobs(cfg)
    assert job.map_spec["cell_size"] == 0.1
    text = resolve_map(job.map_spec)
    assert text.cell_size == 0.1 and text == g.replace(name=text.name)
    save_ros_map(g, tmp_path / "f.yaml")
    spec = {"path": str(tmp_path / "f.yaml"), "downsample": 2}
    half = Job(method="astar", executor="raw", map_name="half", map_spec=spec, seed=0)
    assert half.map_spec == spec
    assert resolve_map(half.map_spec).shape == (60, 60)
    with pytest.raises(ValueError, match="map_spec table"):
        Job(method="astar", executor="raw", map_name="f", map_spec={"path": "f.txt", "x": 1},
            seed=0)


def test_a_ros_map_without_a_query_takes_one_from_its_map_table(tmp_path):
    """A ROS map carries no start or goal: the map table gives them in map-frame metres (or
    cell indices, or world units), the jobs keep them, and a downsampling that closes the way
    between them is a warning naming both (a door the "any" rule shut)."""
    import warnings as w

    import numpy as np

    from disinfect_env.maps import GridMap, save_ros_map
    from experiments.suite import resolve_map

    occ = np.zeros((20, 40), dtype=np.int8)
    occ[:, 20] = 1  # a wall with a one-pixel door at row 9
    occ[9, 20] = 0
    g = GridMap.from_array(occ, cell_size=0.1, origin=(-2.0, -1.0, 0.0))
    save_ros_map(g, tmp_path / "w.yaml")
    base = {"name": "t", "seeds": [0], "executors": ["raw"], "methods": ["astar"]}
    with pytest.raises(ConfigError, match="no start S and no target T"):
        config_from_dict({**base, "maps": [{"path": "w.yaml"}]}, base_dir=tmp_path)
    # world (x, y) covers cell [x] of row [y]; map frame: x = -2 + 0.1 u, y = -1 + 0.1 (20 - v)
    # for a world point (u, v), so the world point (5.5, 9.5), the centre of cell [5, 9]
    # (column, row), is the map point (-1.45, 0.05)
    for frame, start in (("map", [-1.45, 0.05]), ("cells", [5, 9]), ("world", [5.5, 9.5])):
        cfg = config_from_dict({**base, "maps": [
            {"path": "w.yaml", "start": start, "goal": [35, 9], "frame": "cells"}
            if frame == "cells" else
            {"path": "w.yaml", "start": start, "goal": [35.5, 9.5], "frame": frame}
            if frame == "world" else
            {"path": "w.yaml", "start": start, "goal": [1.55, 0.05], "frame": frame}]},
            base_dir=tmp_path)
        (job,) = expand_jobs(cfg)
        grid = resolve_map(job.map_spec)
        assert grid.start == pytest.approx((5.5, 9.5)), frame
        assert grid.goal == pytest.approx((35.5, 9.5)), frame
        assert grid.is_reachable()
    with pytest.raises(ConfigError, match="outside"):
        config_from_dict({**base, "maps": [{"path": "w.yaml", "start": [50, 1], "goal": [1, 1],
                                            "frame": "cells"}]}, base_dir=tmp_path)
    with pytest.raises(ConfigError, match="integers"):
        config_from_dict({**base, "maps": [{"path": "w.yaml", "start": [5.5, 1], "goal": [1, 1],
                                            "frame": "cells"}]}, base_dir=tmp_path)
    with pytest.raises(ConfigError, match="frame must be one of"):
        config_from_dict({**base, "maps": [{"path": "w.yaml", "start": [1, 1], "goal": [2, 2],
                                            "frame": "pixels"}]}, base_dir=tmp_path)
    with pytest.raises(ConfigError, match="neither"):
        config_from_dict({**base, "maps": [{"path": "w.yaml", "frame": "map"}]},
                         base_dir=tmp_path)
    # downsampled by 2 under "any" the one-pixel door closes: a warning, the jobs stay
    table = {"path": "w.yaml", "start": [5, 9], "goal": [35, 9], "frame": "cells"}
    with pytest.warns(UserWarning, match="disconnects the start and goal"):
        config_from_dict({**base, "maps": [{**table, "downsample": 2, "start": [2, 4],
                                            "goal": [17, 4]}]}, base_dir=tmp_path)
    with w.catch_warnings():
        w.simplefilter("error")
        config_from_dict({**base, "maps": [table]}, base_dir=tmp_path)
    # a wall without a door: disconnected at every resolution, so downsampling is not to blame
    occ[9, 20] = 1
    save_ros_map(GridMap.from_array(occ, cell_size=0.1, origin=(-2.0, -1.0, 0.0)),
                 tmp_path / "solid.yaml")
    with w.catch_warnings(record=True) as caught:
        w.simplefilter("always")
        config_from_dict({**base, "maps": [{**table, "path": "solid.yaml", "downsample": 2,
                                            "start": [2, 4], "goal": [17, 4]}]},
                         base_dir=tmp_path)
    assert not [c for c in caught if "disconnects the start" in str(c.message)]


def test_rows_of_a_map_table_with_a_query_are_not_stale(tmp_path):
    """The provenance check hashes the map as the jobs load it, query included: a row of a
    ROS map with a start and goal from its table is current, and one whose table's goal
    moved is not."""
    import numpy as np

    from disinfect_env.maps import GridMap, save_ros_map
    from experiments.provenance import MapCheck
    from experiments.suite import resolve_map

    save_ros_map(GridMap.from_array(np.zeros((10, 10), dtype=np.int8), cell_size=0.1),
                 tmp_path / "o.yaml")
    spec = {"path": str(tmp_path / "o.yaml"), "start": [1, 1], "goal": [8, 8],
            "frame": "cells"}
    row = {"map_spec": spec, "map_hash": resolve_map(spec).content_hash()}
    assert MapCheck().stale(row) is None
    moved = {**spec, "goal": [7, 8]}
    assert MapCheck().stale({"map_spec": moved, "map_hash": row["map_hash"]}) is not None
