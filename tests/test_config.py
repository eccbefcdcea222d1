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
    "csa", "pso", "nli-pso", "sa-pso", "prm", "rrt*", "dijkstra", "astar", "theta*",
    "optimal", "q-learning", "ppo",
]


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


def test_default_config_runs_every_method_on_both_maps():
    cfg = load_config(None)
    assert cfg.name == "default"
    assert [m.label for m in cfg.methods] == ALL_METHODS
    assert sorted(m.name for m in cfg.maps) == ["paper20", "rooms30"]
    assert len(cfg.seeds) == 3
    jobs = expand_jobs(cfg)
    assert len(jobs) == len(ALL_METHODS) * 2 * 3
    assert len({j.key for j in jobs}) == len(jobs)
    csa = next(j for j in jobs if j.method == "csa")
    astar = next(j for j in jobs if j.method == "astar")
    assert csa.execution == {"smooth": True, "adaptive_speed": True}
    assert astar.execution == {"smooth": False, "adaptive_speed": False}


def test_paper_config_mirrors_tables_1_and_2():
    jobs = expand_jobs(load_config("paper"))
    by_map: dict[str, set[str]] = {}
    for j in jobs:
        by_map.setdefault(j.map_name, set()).add(j.label)
    assert by_map == {
        "paper20": {"csa", "pso", "nli-pso", "sa-pso"},
        "rooms30": {"csa", "prm", "rrt*", "q-learning"},
    }
    assert len({j.seed for j in jobs}) >= 10


def test_ablation_config_labels_and_execution():
    cfg = load_config("ablation")
    ex = {m.label: (m.method, m.execution()) for m in cfg.methods}
    assert ex["csa-raw"] == ("csa", {"smooth": False, "adaptive_speed": False})
    assert ex["csa-spline"] == ("csa", {"smooth": True, "adaptive_speed": False})
    assert ex["csa-adaptive"] == ("csa", {"smooth": True, "adaptive_speed": True})
    assert ex["astar-constant"][1]["adaptive_speed"] is False
    assert ex["astar-adaptive"][1]["adaptive_speed"] is True


def test_load_by_path_equals_load_by_name():
    path = Path(__file__).resolve().parents[1] / "experiments" / "configs" / "paper.toml"
    a = [j.key for j in expand_jobs(load_config(path))]
    b = [j.key for j in expand_jobs(load_config("paper"))]
    assert a == b


# ----------------------------------------------------------------------------- expansion
def test_expand_order_maps_then_methods_then_seeds():
    cfg = config_from_dict(base(maps=["paper20", "rooms30"], methods=["astar", "dijkstra"]))
    got = [(j.map_name, j.label, j.seed) for j in expand_jobs(cfg)]
    want = [(m, meth, s) for m in ("paper20", "rooms30") for meth in ("astar", "dijkstra")
            for s in (0, 1)]
    assert got == want
    assert got == [(j.map_name, j.label, j.seed) for j in expand_jobs(cfg)]


def test_method_table_label_and_map_subset():
    cfg = config_from_dict(base(
        maps=["paper20", "rooms30"],
        methods=["astar", {"label": "csa-raw", "method": "csa", "smooth": False,
                           "adaptive_speed": False, "maps": ["rooms30"]}],
    ))
    jobs = expand_jobs(cfg)
    raw = [j for j in jobs if j.label == "csa-raw"]
    assert {j.map_name for j in raw} == {"rooms30"} and len(raw) == 2
    assert all(j.method == "csa" and j.execution == {"smooth": False, "adaptive_speed": False}
               for j in raw)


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
    key = job_key("csa", "csa-raw", "abc", 3, {"n": 5}, {"smooth": False}, {"uv": {"p": 1.5}})
    payload = ('{"env":{"uv":{"p":1.5}},"execution":{"smooth":false},"label":"csa-raw",'
               '"map":"abc","method":"csa","params":{"n":5},"seed":3,"v":1}')
    assert key == hashlib.sha256(payload.encode()).hexdigest()
    # pinned literal: a change of the key format would orphan every stored row
    assert key == "46a575ce59f4e7e7a58fb002ed418688b050fbc41812737347c881594cd01b79"


def _job(**over) -> Job:
    kw = dict(method="astar", map_name="paper20", map_spec="paper20", seed=0,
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
        _job(execution={"smooth": True}),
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


def test_keys_identical_in_a_fresh_process_with_another_hash_seed():
    here = [j.key for j in expand_jobs(load_config("default"))]
    code = ("import json; from experiments.config import load_config, expand_jobs; "
            "print(json.dumps([j.key for j in expand_jobs(load_config('default'))]))")
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, check=True)
    assert json.loads(out.stdout) == here


# ----------------------------------------------------------------------------- faults
@pytest.mark.parametrize(
    "over, match",
    [
        ({"colour": "red"}, "unknown top-level key.*'colour'.*valid: name"),
        ({"methods": ["astar", "warp-drive"]}, "unknown method 'warp-drive'; valid: csa, pso"),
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
        ({"methods": [{"method": "astar", "smooth": "yes"}]}, "smooth must be true or false"),
        ({"methods": [{"method": "astar", "maps": ["rooms30"]}]}, "not in maps"),
        ({"params": {"dijkstra": {}}}, "\\[params.dijkstra\\] matches no method"),
        ({"params": {"astar": {"seed": 3}}}, "'seed' comes from the top-level seeds"),
        ({"name": "a/b"}, "name must be"),
        ({"env": {"uv": {"power_w": float("inf")}}}, "non-finite"),
        ({"env": {"tracker": {"smooth": True}}}, "set per method"),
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
    with pytest.raises(ConfigError, match=r"\[env.tracker\].*'wobble'.*valid: kmax"):
        config_from_dict(base(env={"tracker": {"wobble": 1}}))


def test_file_faults(tmp_path):
    with pytest.raises(ConfigError, match="config file not found.*packaged configs"):
        load_config(tmp_path / "missing.toml")
    bad = write(tmp_path, "name = \n")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_config(bad)
    # DESIGN.md's first sketch, methods = [...] plus [methods.csa], is not valid TOML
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


def test_method_names_are_planners_plus_ppo():
    from agents import planner_names

    assert method_names() == [*planner_names(), "ppo"]
