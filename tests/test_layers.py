"""The import graph: layers bench -> experiments -> agents -> disinfect_env, and no circle.

Every module of the four layers is parsed with ``ast`` (nothing is imported). An import
anywhere in a module counts, a function-level (lazy) one too: a lazy import hides a circle
from the interpreter, not from a reader.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("disinfect_env", "agents", "experiments", "bench")  # lowest first


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    out = {}
    for layer in LAYERS:
        for path in sorted((ROOT / layer).rglob("*.py")):
            out[_module_name(path)] = path
    return out


def _imported(name: str, path: Path, known: set[str]) -> set[str]:
    """The project modules that module ``name`` imports (the longest known dotted prefix)."""
    is_pkg = path.name == "__init__.py"
    targets: list[str] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            targets += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = name.split(".") if is_pkg else name.split(".")[:-1]
                pkg = pkg[: len(pkg) - (node.level - 1)]
                base = ".".join([*pkg, base] if base else pkg)
            # ``from pkg import mod`` imports the module pkg.mod when there is one, else a
            # name defined in pkg (or pkg.sub)
            targets += [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base
                        for a in node.names]
    out = set()
    for t in targets:
        parts = t.split(".")
        for k in range(len(parts), 0, -1):
            cand = ".".join(parts[:k])
            if cand in known:
                if cand != name:
                    out.add(cand)
                break
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    return {name: _imported(name, path, known) for name, path in mods.items()}


def _layer(module: str) -> int:
    return LAYERS.index(module.split(".")[0])


def test_the_graph_sees_the_known_edges():
    g = _graph()
    assert "disinfect_env.maps" in g["disinfect_env.envs.nav"]
    assert "disinfect_env.checks" in g["agents.planners.pso"]
    assert "agents.base" in g["agents.planners.pso"]
    assert any(m.startswith("agents") for m in g["experiments.evaluate"])
    for layer in LAYERS:
        assert sum(m.split(".")[0] == layer for m in g) > 5, layer


def test_no_module_imports_from_a_higher_layer():
    g = _graph()
    upward = sorted(f"{a} -> {b}" for a, bs in g.items() for b in bs if _layer(b) > _layer(a))
    assert upward == []


def test_checks_is_the_lowest_module():
    # with the caps it applies (disinfect_env.limits, which imports nothing)
    g = _graph()
    assert g["disinfect_env.checks"] <= {"disinfect_env.limits"}
    assert g["disinfect_env.limits"] == set()


def _cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def test_cycle_finder_finds_a_circle():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(g) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle():
    assert _cycles(_graph()) == []


@pytest.mark.parametrize("src, name, want", [
    ("from . import maps", "disinfect_env.world", {"disinfect_env.maps"}),
    ("from .maps import GridMap", "disinfect_env.world", {"disinfect_env.maps"}),
    ("from agents import make_planner", "experiments.runner", {"agents"}),
    ("import agents.planners.pso as p", "experiments.runner", {"agents.planners.pso"}),
    ("def f():\n    from experiments import io", "agents.base", {"experiments.io"}),
    ("from experiments import io, runner, nothing", "agents.base",
     {"experiments.io", "experiments.runner", "experiments"}),
    ("from agents.planners.pso import SwarmPlanner", "agents.base", {"agents.planners.pso"}),
])
def test_import_resolution(tmp_path, src, name, want):
    path = tmp_path / "m.py"
    path.write_text(src)
    known = {"disinfect_env.maps", "disinfect_env.world", "agents", "agents.planners.pso",
             "agents.base", "experiments", "experiments.io", "experiments.runner"}
    assert _imported(name, path, known) == want
