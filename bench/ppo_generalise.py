"""PPO generalisation: train one policy on random maps, test it on tasks it never saw.

Protocol (agents/learners/ppo.py): train on ``random_maps`` draws (blocks and rooms generators,
random start/goal, geodesic observation, VecNormalize, the speed shield) for ``--timesteps``
steps (1M; ``--minutes`` caps the wall clock, off by default so that the step count binds and
a rerun with the same seed, torch build and thread count trains the same weights); then
evaluate the deterministic policy on

* 100 held-out random-blocks tasks and 50 held-out rooms tasks (reset seeds from
  agents.learners.ppo.TEST_SEED_BASE; the training envs never use these seeds),
* paper20 and rooms30 with random start/goal pairs (25 each), and ward200's own query,

reporting success rate, mean collisions per episode (``info["collisions"]`` at the
episode's end: pymunk contact episodes, i.e. new contacts, not steps in contact; the share of
episodes with any contact is printed beside it) and the driven length over the exact
shortest path (``optimal`` at the robot's clearance, successes only) against issue 25's
targets (>= 90 % blocks, >= 80 % rooms, collisions < 0.2 on both, ward200 reached). The
training throughput and the machine's load (``os.getloadavg``, before and after) are
printed: the machine may be shared. Saves the policy in ``--out`` (``policy.json`` and
``policy.pt``, :mod:`agents.learners.policy_io`, which load no code), ``curve.json``,
``report.json`` and the learning curves (success rate and collisions per episode against
training steps, on held-out validation tasks that are not the test tasks) in
``learning_curve.png``.

The shipped policy (``agents.learners.ppo.load_pretrained("nav-generalist")``) is the median
of three training seeds, never the best:

    python bench/ppo_generalise.py --seed 0 --out results/ppo/s0     # and seeds 1, 2
    python bench/ppo_generalise.py --ship results/ppo/s0 results/ppo/s1 results/ppo/s2

    python bench/ppo_generalise.py [--timesteps 1000000] [--minutes M] [--seed 0]
    python bench/ppo_generalise.py --eval-only      # re-evaluate the saved policy
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from agents.learners.ppo import (
    TEST_SEED_BASE,
    VALIDATION_OFFSET,
    builtin_tasks,
    evaluate_tasks,
    heldout_tasks,
    load_ppo,
    train_ppo,
)

#: issue 25's targets: success on held-out generated tasks, and contacts per episode
TARGETS = {"blocks": 0.90, "rooms": 0.80}
CONTACT_TARGET = 0.2
#: the training command, written in the output directory when training starts
COMMAND_FILE = "command.txt"


def _log(msg: str) -> None:
    print(msg, flush=True)


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f} on {os.cpu_count()} cores"


def plot_curves(curve: dict, out_png: str, per_generator: int) -> str:
    """Success rate and collisions per episode against training steps, side by side."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter

    fig = Figure(figsize=(10, 3.6))
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    t = curve["timesteps"]
    ax1.plot(t, curve["success_rate"], "o-", color="C0")
    ax1.set_ylim(-0.02, 1.02)
    ax1.set_ylabel("success rate")
    ax2.plot(t, curve["collisions"], "o-", color="C3")
    ax2.axhline(0.5, color="0.5", ls="--", lw=1, label="target < 0.5")
    ax2.set_ylabel("collisions per episode")
    ax2.legend(fontsize=8)
    for ax in (ax1, ax2):
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v / 1e3:.0f}k"))
        ax.set_xlabel("training steps")
        ax.grid(alpha=0.3)
    fig.suptitle(f"PPO generalist on held-out validation tasks ({per_generator} blocks + "
                 f"{per_generator} rooms per point)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    return out_png


def protocol_rows(policy, n_blocks: int, n_rooms: int, n_builtin: int,
                  offset: int = 0) -> dict[str, dict]:
    """The test sets of the protocol, evaluated with the policy's own env options.
    ``offset``: another draw of test tasks (reset seeds TEST_SEED_BASE + offset + k)."""
    kw = policy.env_kwargs

    def ev(tasks):
        return evaluate_tasks(policy, tasks, env_kwargs=kw, reference=True)

    return {
        "blocks (held-out)": ev(heldout_tasks("blocks", n_blocks, offset)),
        "rooms (held-out)": ev(heldout_tasks("rooms", n_rooms, offset)),
        "paper20 random start/goal": ev(builtin_tasks("paper20", n_builtin, offset)),
        "rooms30 random start/goal": ev(builtin_tasks("rooms30", n_builtin, offset)),
        # ward200's own query (a 0.1 m map; training saw 1 m maps only)
        "ward200 (its query)": ev([({"map_name": "ward200"}, {"seed": TEST_SEED_BASE})]),
    }


def targets_met(rows: dict[str, dict]) -> bool:
    """Issue 25's targets: success on the held-out blocks and rooms sets, contacts below
    CONTACT_TARGET per episode on both, and ward200 reached."""
    ok = rows["ward200 (its query)"]["success_rate"] == 1.0
    for name, r in rows.items():
        tgt = TARGETS.get(name.split()[0])
        if tgt is not None and name.endswith("(held-out)"):
            ok &= r["success_rate"] >= tgt and r["collisions"] < CONTACT_TARGET
    return bool(ok)


def print_table(rows: dict[str, dict]) -> bool:
    """Print the results table; True if the targets are met (targets_met)."""
    _log(f"{'test set':28s} {'n':>4s} {'success':>8s} {'target':>7s} {'collisions':>11s} "
         f"{'with contact':>12s} {'mean steps':>11s} {'length/opt':>11s} {'max':>6s}")
    for name, r in rows.items():
        tgt = TARGETS.get(name.split()[0]) if name.endswith("(held-out)") else None
        t = f"{tgt:.2f}" if tgt is not None else ("1.00" if name.startswith("ward200") else "-")
        _log(f"{name:28s} {r['n']:4d} {r['success_rate']:8.2f} {t:>7s} {r['collisions']:11.2f} "
             f"{r['contact_share']:12.2f} {r['mean_steps']:11.0f} "
             f"{r.get('length_ratio', float('nan')):11.3f} "
             f"{r.get('length_ratio_max', float('nan')):6.3f}")
    ok = targets_met(rows)
    _log(f"targets (>= {TARGETS['blocks']:.2f} blocks, >= {TARGETS['rooms']:.2f} rooms, "
         f"collisions < {CONTACT_TARGET} on both, ward200 reached): "
         f"{'met' if ok else 'NOT met'}")
    return ok


def _score(report: dict) -> float:
    """The number the shipped run is chosen by: mean success on the held-out blocks and rooms
    sets (the median run of the seeds by this, never the best)."""
    r = report["results"]
    return 0.5 * (r["blocks (held-out)"]["success_rate"] + r["rooms (held-out)"]["success_rate"])


def install_policy(src: str, name: str, card: dict) -> str:
    """Copy a finished run's policy (``src``) into the package as ``load_pretrained(name)``
    with ``card`` plus the torch build and thread count, the command's output and baseline
    flags dropped (the runner's choice, not part of what was trained). Returns the folder."""
    import re
    import shutil

    import torch

    from agents.learners.policy_io import SETTINGS_FILE, WEIGHTS_FILE
    from agents.learners.ppo import CARD_FILE, PRETRAINED_DIR

    dst = os.path.join(PRETRAINED_DIR, name)
    os.makedirs(dst, exist_ok=True)
    for fn in (SETTINGS_FILE, WEIGHTS_FILE, "curve.json"):
        shutil.copyfile(os.path.join(src, fn), os.path.join(dst, fn))
    command = re.sub(r"\s--out(=|\s+)\S+", "",
                     re.sub(r"\s--no-baselines\b", "", card.get("command") or "")).strip()
    card = {"name": name, **card, "command": command, "torch": torch.__version__,
            "torch_threads": 1}
    with open(os.path.join(dst, CARD_FILE), "w") as f:
        json.dump(card, f, indent=1, default=float)
    return dst


def ship(run_dirs: list[str], name: str = "nav-generalist") -> None:
    """Copy the median run (by :func:`_score`) of ``run_dirs`` (each a finished run of this
    script, one training seed each) into the package as ``load_pretrained(name)``, with a
    card.json that records every run's figures (the spread) and the command."""
    runs = []
    for d in run_dirs:
        with open(os.path.join(d, "report.json")) as f:
            rep = json.load(f)
        runs.append((_score(rep), rep.get("seed"), d, rep))
    if len(runs) % 2 == 0:
        raise SystemExit("--ship takes an odd number of runs (the median run is shipped)")
    runs.sort(key=lambda r: (r[0], r[1]))
    score, seed, src, rep = runs[len(runs) // 2]
    dst = install_policy(src, name, {
        "command": rep.get("command"),
        "seed": seed,
        "timesteps": rep["curve"]["timesteps"][-1],
        "chosen_as": f"the median of {len(runs)} training seeds by mean held-out blocks and "
                     "rooms success (never the best)",
        "results": rep["results"],
        "targets_met": targets_met(rep["results"]),
        "seeds": {str(r[1]): {k: {"success_rate": v["success_rate"],
                                   "collisions": v["collisions"]}
                               for k, v in r[3]["results"].items()} for r in runs},
    })
    _log(f"{'seed':>4s} {'blocks':>7s} {'rooms':>7s} {'paper20':>8s} {'rooms30':>8s} "
         f"{'ward200':>8s} {'contacts b/r':>13s}")
    for _sc, sd, _, rp in runs:
        r = rp["results"]
        _log(f"{sd!s:>4s} " + " ".join(f"{r[k]['success_rate']:7.2f}" for k in (
            "blocks (held-out)", "rooms (held-out)")) + " " + " ".join(
            f"{r[k]['success_rate']:8.2f}" for k in ("paper20 random start/goal",
                                                      "rooms30 random start/goal",
                                                      "ward200 (its query)"))
            + f" {r['blocks (held-out)']['collisions']:6.2f}/"
              f"{r['rooms (held-out)']['collisions']:.2f}"
            + ("  <- shipped (median)" if sd == seed else ""))
    _log(f"shipped seed {seed} as {name!r} in {dst}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=1_000_000)
    ap.add_argument("--minutes", type=float, default=None,
                    help="training wall-clock cap (default none: the step count binds, so "
                         "a rerun trains the same policy)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-every", type=int, default=50_000)
    ap.add_argument("--eval-episodes", type=int, default=10,
                    help="validation tasks per generator per learning-curve point")
    ap.add_argument("--out", default="results/ppo_generalise")
    ap.add_argument("--eval-only", action="store_true")
    ap.add_argument("--ship", nargs="+", metavar="RUN_DIR",
                    help="ship the median of these finished runs (one per training seed) "
                         "as load_pretrained('nav-generalist'); trains nothing")
    ap.add_argument("--test-offset", type=int, default=0,
                    help="evaluate on another draw of test tasks (reset seeds from "
                         f"TEST_SEED_BASE + OFFSET; the validation tasks are at "
                         f"+{VALIDATION_OFFSET}): a confirmation set for a setting chosen "
                         "on the default test draw; "
                         "the report goes to report_offset<OFFSET>.json")
    ap.add_argument("--quick", action="store_true", help="20k steps, 10 tasks each")
    ap.add_argument("--progress-steps", type=int, default=None, metavar="K",
                    help="the stuck recovery's no-progress trigger (PPOConfig."
                         "shield_progress_steps; 0: off); with --eval-only it is set on the "
                         "saved policy, which is saved again with it")
    ap.add_argument("--env", default="{}", metavar="JSON",
                    help="env config overrides (robot, lidar, ...) for training and test, "
                         'e.g. \'{"robot": {"v_max": 0.4}}\'')
    ap.add_argument("--ppo", default="{}", metavar="JSON",
                    help="PPOConfig overrides, e.g. the training reward: "
                         '\'{"train_reward": {"collision": 10}}\' (the env\'s own reward: '
                         '\'{"train_reward": {}, "penalty_warmup": 0}\')')
    a = ap.parse_args()
    if a.ship:
        ship(a.ship)
        return
    steps = 20_000 if a.quick else a.timesteps
    n_blocks, n_rooms, n_builtin = (10, 10, 10) if a.quick else (100, 50, 25)
    if not 0 <= a.test_offset <= VALIDATION_OFFSET - n_blocks:
        ap.error(f"--test-offset must be in [0, {VALIDATION_OFFSET - n_blocks}]: the "
                 f"validation tasks start at {VALIDATION_OFFSET}")
    os.makedirs(a.out, exist_ok=True)
    _log(f"start: {_load()}")
    zpath = os.path.join(a.out, "ppo.zip")
    if a.progress_steps is not None and a.progress_steps < 0:
        ap.error("--progress-steps must be >= 0")
    if a.eval_only:
        policy = load_ppo(zpath)
        if a.progress_steps is not None and policy.recovery is not None:
            from agents.learners.shield import StuckRecovery

            policy.recovery = StuckRecovery.from_json(
                policy.shield, {**policy.recovery.to_json(), "progress_steps": a.progress_steps})
            policy.save(zpath)
        with open(os.path.join(a.out, "curve.json")) as f:
            curve = json.load(f)
        train_s = float("nan")
        command = None  # the training command, recorded when the training started
        if os.path.exists(os.path.join(a.out, COMMAND_FILE)):
            with open(os.path.join(a.out, COMMAND_FILE)) as f:
                command = f.read().strip()
    else:
        t0 = time.perf_counter()
        command = "python bench/ppo_generalise.py " + " ".join(sys.argv[1:])
        with open(os.path.join(a.out, COMMAND_FILE), "w") as f:
            f.write(command + "\n")
        env_cfg, ppo_kw = json.loads(a.env), json.loads(a.ppo)
        if a.progress_steps is not None:
            ppo_kw["shield_progress_steps"] = a.progress_steps
        if env_cfg or ppo_kw:
            _log(f"overrides: env {env_cfg}, PPOConfig {ppo_kw}")
        policy, curve = train_ppo(None, env_config=env_cfg, **ppo_kw, seed=a.seed,
                                  total_timesteps=steps,
                                  eval_every=max(min(a.eval_every, steps // 4), 1),
                                  eval_episodes=a.eval_episodes,
                                  time_budget_s=None if a.minutes is None else a.minutes * 60,
                                  checkpoint=zpath, log=_log)
        train_s = time.perf_counter() - t0
        done = curve["timesteps"][-1]
        _log(f"trained {done} steps in {train_s:.0f} s ({done / train_s:.0f} steps/s, "
             f"learning-curve evaluations included), budget {steps} steps"
             f"{'' if a.minutes is None else f' / {a.minutes:g} min'}; "
             f"{_load()}")
    sh = policy.shield
    rec = policy.recovery
    _log("shield: off" if sh is None else
         f"shield: on (stop margin {sh.stop_margin_m:g} m, side margin {sh.side_margin_m:g} m), "
         f"stuck recovery {'off' if rec is None else 'on'}"
         + ("" if rec is None else f", no-progress trigger {rec.progress_steps or 'off'}"))
    t1 = time.perf_counter()
    rows = protocol_rows(policy, n_blocks, n_rooms, n_builtin, a.test_offset)
    _log(f"evaluation: {time.perf_counter() - t1:.0f} s")
    print_table(rows)
    _log(f"learning curve (validation tasks, {a.eval_episodes} per generator; "
         f"timesteps: success, collisions):")
    for t, s, c in zip(curve["timesteps"], curve["success_rate"], curve["collisions"]):
        _log(f"  {t:>8d}: {s:.2f}  {c:.2f}")
    name = "report.json" if a.test_offset == 0 else f"report_offset{a.test_offset}.json"
    with open(os.path.join(a.out, name), "w") as f:
        json.dump({"train_time_s": train_s, "results": rows, "curve": curve, "seed": a.seed,
                   "command": command,
                   "shield": None if sh is None else sh.to_json(),
                   "recovery": None if rec is None else rec.to_json()}, f, indent=1)
    png = plot_curves(curve, os.path.join(a.out, "learning_curve.png"), a.eval_episodes)
    _log(f"figure: {png}")
    _log(f"end: {_load()}")

if __name__ == "__main__":
    main()
