"""The documentation runs: every ```python block of README.md and docs/, and every example.

How the blocks run: each ```python fenced block is a test of its own (its id names the file
and the line of the opening fence). It runs **alone**, in a fresh Python subprocess, as a
script file in an empty temporary directory (the current directory of the process), so a
block never depends on an earlier block of its page: every block has its own imports and
set-up. A block that starts worker processes (``experiments.runner.run``) therefore needs the
``if __name__ == "__main__":`` guard, as a user's script would.

Blocks meant only as illustration (a 30-minute training, a cluster) are fenced as ```text,
```bash or ```toml and are not run; a Python block under any other fence (```py, ```pycon)
fails the suite, so nothing is skipped silently. The video block needs the ``video`` extra,
which ``make`` installs. A block
that trains uses tiny sizes, so the whole module takes well under a minute of CPU per core.

The examples in examples/ run with their own command-line options for a short run (their
defaults are unchanged).

Also checked: the README stays short (under 200 lines) and every image or relative link in
the Markdown files points at a file that exists.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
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


#: fence languages that are not Python (not run); a Python block must say ```python
NOT_PYTHON = {"bash", "text", "toml", "console", "json", "yaml", ""}


@pytest.mark.parametrize("path", DOC_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_python_block_hides_under_another_fence(path: Path) -> None:
    """A block fenced ```py, ```python3, ```pycon or ```ipython would not run: only ```python
    blocks run, so every other fence must be a known non-Python language."""
    langs = {m.group(3) for ln in path.read_text(encoding="utf-8").split("\n")
             if (m := _FENCE.match(ln))}
    unknown = langs - NOT_PYTHON - {"python"}
    assert not unknown, f"{path.relative_to(ROOT)}: fences {sorted(unknown)} are not run"


def test_there_are_blocks_to_run() -> None:
    """The collection itself works: the README and the docs hold runnable blocks."""
    assert any(p == ROOT / "README.md" for p, *_ in (b.values for b in BLOCKS))
    assert len(BLOCKS) >= 5


@pytest.mark.parametrize(("path", "line", "code"), BLOCKS)
def test_python_block_runs(path: Path, line: int, code: str, tmp_path: Path) -> None:
    script = tmp_path / "block.py"
    script.write_text(code, encoding="utf-8")
    _run([sys.executable, str(script)], tmp_path, f"the python block at {path}:{line}")


# examples/<name>: the arguments of a short run.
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


_INTERVAL = re.compile(r"-?\d+\.\d+ \[-?\d+\.\d+, -?\d+\.\d+\]")
_PERCENT = re.compile(r"\d+\.\d+ %")
_COUNT = re.compile(r"\b\d+/\d+\b")


def test_readme_findings_are_the_generated_findings() -> None:
    """Every interval, gap and success count in the README's "What it says" is in the
    generated docs/findings.md, and the run size it quotes is that file's."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("## What it says", 1)[1].split("\n## ", 1)[0]
    findings = (ROOT / "docs" / "findings.md").read_text(encoding="utf-8")
    assert findings.startswith("# Findings\n\nGenerated by `disinfect findings`")
    runs = re.search(r"(\d+) runs", section).group(1)
    tasks = re.search(r"(\d+) tasks", section).group(1)
    assert f"from the {runs} rows of `disinfect run --config suite` ({tasks} tasks" in findings
    flat = " ".join(section.split())
    intervals = _INTERVAL.findall(flat)
    assert len(intervals) >= 10
    for text in intervals + _COUNT.findall(flat):
        assert text in findings, f"README quotes {text!r}, which docs/findings.md does not hold"
    gaps = re.findall(r"\| (\d+\.\d+ %) \|", findings)
    for text in _PERCENT.findall(flat):
        assert text in gaps, f"README quotes the gap {text!r}, not in docs/findings.md's table"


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


def _load_example(name: str):
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"example_{name[:-3]}", ROOT / "examples" / name)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # the examples run only under __main__
    return mod


def test_cleanrl_minibatches_cover_the_valid_samples_without_a_single_one():
    """The issue's numbers: 1021 valid samples in 4 minibatches. The old fixed-size slicing
    (1021 // 4 = 255 per batch) left a fifth batch of one sample, whose std is NaN."""
    split = _load_example("cleanrl_ppo.py").minibatch_indices
    rng = np.random.default_rng(0)
    for n, k in [(1021, 4), (1024, 4), (61, 4), (5, 4), (3, 4), (2, 4), (7, 1)]:
        parts = split(n, k, rng)
        sizes = [len(p) for p in parts]
        assert len(parts) == min(k, n // 2) and min(sizes) >= 2 and max(sizes) - min(sizes) <= 1
        assert sorted(np.concatenate(parts).tolist()) == list(range(n))  # each sample once
    assert sorted(len(p) for p in split(1021, 4, rng)) == [255, 255, 255, 256]
    assert split(1, 4, rng) == [] and split(0, 4, rng) == []


def test_cleanrl_example_survives_a_budget_that_made_a_one_sample_minibatch(tmp_path: Path):
    """One env, 64 steps per update, 20-step episodes: every update has 3 masked reset steps,
    61 valid samples, which the old slicing (61 // 4 = 15) split as 15, 15, 15, 15 and 1; that
    run ended in ``Normal(loc ...) found invalid values: nan``. Now every minibatch holds at
    least two samples and every loss is finite (the example raises on a non-finite one)."""
    proc = _run([sys.executable, str(ROOT / "examples" / "cleanrl_ppo.py"), "--num-envs", "1",
                 "--num-steps", "64", "--max-episode-steps", "20", "--total-timesteps", "192",
                 "--epochs", "2", "--minibatches", "4"], tmp_path, "examples/cleanrl_ppo.py")
    rows = re.findall(r"update (\d+): (\d+) valid samples, minibatch sizes \[([\d, ]+)\], "
                      r"mean loss (\S+)", proc.stdout)
    assert len(rows) == 3, proc.stdout
    old_rule_single = 0
    for _, n, sizes, loss in rows:
        n = int(n)
        old_rule_single += n % (n // 4) == 1
        assert min(int(x) for x in sizes.split(",")) >= 2
        assert math.isfinite(float(loss))
    assert old_rule_single >= 1, "the budget no longer reproduces the old one-sample batch"
