"""The documentation runs: every ```python block of README.md and docs/, and every example.

How the blocks run: each ```python fenced block is a test of its own (its id names the file
and the line of the opening fence). It runs **alone**, in a fresh Python subprocess, as a
script file in an empty temporary directory (the current directory of the process), so a
block never depends on an earlier block of its page: every block has its own imports and
set-up. A block that starts worker processes (``experiments.runner.run``) therefore needs the
``if __name__ == "__main__":`` guard, as a user's script would.

Blocks meant only as illustration (a 30-minute training, a cluster, an optional extra) are
fenced as ```text, ```bash or ```toml and are not run; nothing is skipped silently. A block
that trains uses tiny sizes, so the whole module takes well under a minute of CPU per core.

The examples in examples/ run with their own command-line options for a short run (their
defaults are unchanged).

Also checked: the README stays short (under 200 lines) and every image or relative link in
the Markdown files points at a file that exists.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC_FILES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
TIMEOUT_S = 300

_FENCE = re.compile(r"^(\s*)(`{3,}|~{3,})\s*([\w+-]*)")


def python_blocks(path: Path) -> list[tuple[int, str]]:
    """(line of the opening fence, 1-based; code) of every ```python block in ``path``."""
    blocks = []
    lines = path.read_text(encoding="utf-8").split("\n")
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, fence, lang = m.groups()
        j = i + 1
        while j < len(lines) and not lines[j].strip().startswith(fence):
            j += 1
        if lang == "python":
            body = [ln[len(indent):] if ln.startswith(indent) else ln for ln in lines[i + 1:j]]
            blocks.append((i + 1, "\n".join(body) + "\n"))
        i = j + 1
    return blocks


BLOCKS = [
    pytest.param(path, line, code, id=f"{path.relative_to(ROOT)}:{line}")
    for path in DOC_FILES
    for line, code in python_blocks(path)
]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["MPLBACKEND"] = "Agg"
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def _run(args: list[str], cwd: Path, what: str) -> subprocess.CompletedProcess:
    proc = subprocess.run(args, cwd=cwd, env=_env(), capture_output=True, text=True,
                          timeout=TIMEOUT_S)
    assert proc.returncode == 0, (
        f"{what} failed with status {proc.returncode}\n--- stdout\n{proc.stdout[-3000:]}"
        f"\n--- stderr\n{proc.stderr[-6000:]}"
    )
    return proc


def test_there_are_blocks_to_run() -> None:
    """The collection itself works: the README and the docs hold runnable blocks."""
    assert any(p == ROOT / "README.md" for p, *_ in (b.values for b in BLOCKS))
    assert len(BLOCKS) >= 5


@pytest.mark.parametrize(("path", "line", "code"), BLOCKS)
def test_python_block_runs(path: Path, line: int, code: str, tmp_path: Path) -> None:
    script = tmp_path / "block.py"
    script.write_text(code, encoding="utf-8")
    _run([sys.executable, str(script)], tmp_path, f"the python block at {path}:{line}")


# examples/<name>: the arguments of a short run. cleanrl_ppo.py has a known crash at update 20
# (about 19.5k steps: a NaN from a one-sample minibatch), fixed in another issue; these runs
# stay far below it (2 updates).
EXAMPLES = {
    "sb3_ppo.py": ["--timesteps", "512"],
    "cleanrl_ppo.py": ["--total-timesteps", "256", "--num-envs", "2", "--num-steps", "64",
                       "--epochs", "2"],
}


def test_every_example_has_a_short_run() -> None:
    found = sorted(p.name for p in (ROOT / "examples").glob("*.py"))
    assert found == sorted(EXAMPLES), f"examples without a short-run entry: {found}"


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_example_runs(name: str, tmp_path: Path) -> None:
    _run([sys.executable, str(ROOT / "examples" / name), *EXAMPLES[name]], tmp_path,
         f"examples/{name}")


def test_readme_is_short() -> None:
    n = len((ROOT / "README.md").read_text(encoding="utf-8").splitlines())
    assert n < 200, f"README.md has {n} lines; move details into docs/"


_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


@pytest.mark.parametrize("path", DOC_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_exist(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    text = re.sub(r"```.*?```", "", text, flags=re.S)  # links inside code are not links
    missing = []
    for target in _LINK.findall(text):
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue
        file = target.split("#", 1)[0]
        if file and not (path.parent / file).exists():
            missing.append(target)
    assert not missing, f"{path.relative_to(ROOT)}: missing link targets {missing}"
