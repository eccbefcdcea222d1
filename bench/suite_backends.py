"""The task suite through both backends: the same rows, timing aside.

Runs one map of every family of suite v1's test split (``limit = 1``: eleven tasks, the
three built-in maps included) for a few planners under two executors, once with the local
process pool and once with Ray (a local instance on 127.0.0.1), then compares every row
field but the timing ones (``plan_time_s``, ``wall_time_s``, ``finished_at``, a learning
curve's ``wall_s``) and the fields that describe where it ran (NaN equals NaN). The whole
test split goes through Ray the same way (``disinfect run --config suite --backend ray``);
this checks the claim on a subset that runs in a few minutes, and with two folders it
compares two finished runs.

    python bench/suite_backends.py            # prints the table and "identical: N of N"
    python bench/suite_backends.py DIR_A DIR_B  # compares two finished runs' rows instead
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

from experiments.config import config_from_dict
from experiments.runner import TIMING_FIELDS, run

CONFIG = {
    "name": "suite-backends",
    "suite": "v1",
    "split": "test",
    "limit": 1,
    "seeds": [0, 1],
    "executors": ["raw", "adaptive"],
    "methods": [{"method": "astar", "seeds": [0]}, {"method": "theta*", "seeds": [0]},
                "csa", "rrt*"],
    "timeout_s": 600,
}
#: fields that say where or when a row ran, not what it measured
WHERE = set(TIMING_FIELDS)


def comparable(row: dict) -> str:
    """A row without the fields that say where or when it ran (the learning curve's
    wall-clock column included), as canonical JSON: NaN equals NaN, as it should here."""
    out = {k: v for k, v in row.items() if k not in WHERE}
    curve = out.get("learning_curve")
    if isinstance(curve, dict):
        out["learning_curve"] = {k: v for k, v in curve.items() if k != "wall_s"}
    return json.dumps(out, sort_keys=True)


def _rows(out: Path) -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text()) for p in sorted((out / "rows").glob("*.json"))}


def compare_dirs(a: Path, b: Path) -> int:
    """Compare the rows of two finished runs (e.g. the whole suite, local and Ray)."""
    ra, rb = _rows(a), _rows(b)
    same = sum(1 for k, r in ra.items() if k in rb and comparable(r) == comparable(rb[k]))
    print(f"rows {a}: {len(ra)}, {b}: {len(rb)}; identical (timing aside): {same} of "
          f"{len(ra)}")
    return 0 if same == len(ra) == len(rb) else 1


def main() -> int:
    import importlib.util
    import sys

    if len(sys.argv) == 3:
        return compare_dirs(Path(sys.argv[1]), Path(sys.argv[2]))

    if importlib.util.find_spec("ray") is None:
        print("ray is not installed (pip install -e '.[ray]')")
        return 1
    cfg = config_from_dict(CONFIG)
    with tempfile.TemporaryDirectory() as tmp:
        t = {}
        for backend in ("local", "ray"):
            t0 = time.perf_counter()
            run(cfg, Path(tmp) / backend, workers=2, backend=backend, quiet=True)
            t[backend] = time.perf_counter() - t0
        local, ray_ = _rows(Path(tmp) / "local"), _rows(Path(tmp) / "ray")
    same, differ = 0, []
    for key, row in local.items():
        other = ray_.get(key)
        if other is not None and comparable(row) == comparable(other):
            same += 1
        else:
            a, b = json.loads(comparable(row)), json.loads(comparable(other or {}))
            fields = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
            differ.append((key[:12], row["method"], row["map"], fields[:6]))
    print(f"{len(cfg.maps)} tasks, {len(local)} rows local, {len(ray_)} rows Ray")
    print(f"wall time: local {t['local']:.0f} s, ray {t['ray']:.0f} s (ray / local "
          f"{t['ray'] / t['local']:.2f})")
    for d in differ:
        print("differs:", *d)
    print(f"identical (timing aside): {same} of {len(local)}"
          + ("" if len(local) == len(ray_) else f"; Ray wrote {len(ray_)}"))
    return 0 if same == len(local) == len(ray_) else 1


if __name__ == "__main__":
    raise SystemExit(main())
