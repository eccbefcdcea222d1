"""PPO generalisation: train one policy on random maps, test it on tasks it never saw.

Protocol (agents/learners/ppo.py): train on ``random_maps`` draws (blocks and rooms generators,
random start/goal, geodesic observation, VecNormalize) for at most ``--timesteps`` steps (1M) or
``--minutes`` of wall clock, whichever comes first; then evaluate the deterministic policy on

* 100 held-out random-blocks tasks and 50 held-out rooms tasks (reset seeds from
  agents.learners.ppo.TEST_SEED_BASE; the training envs never use these seeds), and
* paper20 and rooms30 with random start/goal pairs (25 each),

reporting success rate and mean collisions per episode (``info["collisions"]`` at the
episode's end: pymunk contact episodes, i.e. new contacts, not steps in contact; a robot
that scrapes along a wall can make dozens in one episode, so the share of episodes with any
contact is printed beside it) against the targets (>= 90 % blocks, >= 70 % rooms,
collisions < 0.5 on both). The training throughput (steps/s, evaluation pauses included)
and the machine's load (``os.getloadavg``, before and after) are printed: the machine may
be shared. Saves the policy in ``results/ppo_generalise/`` (``policy.json`` and
``policy.pt``, :mod:`agents.learners.policy_io`, which load no code), ``curve.json``,
``report.json`` and the learning curves (success rate and
collisions per episode against training steps, on held-out
validation tasks that are not the test tasks) in ``learning_curve.png``.

    python bench/ppo_generalise.py [--timesteps 1000000] [--minutes 28] [--seed 0]
    python bench/ppo_generalise.py --eval-only      # re-evaluate the saved policy
"""

from __future__ import annotations

import argparse
import json
import os
import time

from agents.learners.ppo import (
    VALIDATION_OFFSET,
    builtin_tasks,
    evaluate_tasks,
    heldout_tasks,
    load_ppo,
    train_ppo,
)

TARGETS = {"blocks": 0.90, "rooms": 0.70}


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
    return {
        "blocks (held-out)": evaluate_tasks(policy, heldout_tasks("blocks", n_blocks, offset),
                                            env_kwargs=kw),
        "rooms (held-out)": evaluate_tasks(policy, heldout_tasks("rooms", n_rooms, offset),
                                           env_kwargs=kw),
        "paper20 random start/goal": evaluate_tasks(
            policy, builtin_tasks("paper20", n_builtin, offset), env_kwargs=kw),
        "rooms30 random start/goal": evaluate_tasks(
            policy, builtin_tasks("rooms30", n_builtin, offset), env_kwargs=kw),
    }


def print_table(rows: dict[str, dict]) -> bool:
    """Print the results table; True if the targets are met (success and collisions on the
    held-out blocks and rooms sets)."""
    _log(f"{'test set':28s} {'n':>4s} {'success':>8s} {'target':>7s} {'collisions':>11s} "
         f"{'with contact':>12s} {'mean steps':>11s}")
    ok = True
    for name, r in rows.items():
        kind = name.split()[0]
        tgt = TARGETS.get(kind)
        t = f"{tgt:.2f}" if tgt is not None else "-"
        _log(f"{name:28s} {r['n']:4d} {r['success_rate']:8.2f} {t:>7s} {r['collisions']:11.2f} "
             f"{r['contact_share']:12.2f} {r['mean_steps']:11.0f}")
        if tgt is not None:
            ok &= r["success_rate"] >= tgt and r["collisions"] < 0.5
    _log(f"targets (>= 0.90 blocks, >= 0.70 rooms, collisions < 0.5 on both): "
         f"{'met' if ok else 'NOT met'}")
    return ok


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=1_000_000)
    ap.add_argument("--minutes", type=float, default=28.0, help="training wall-clock cap")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-every", type=int, default=50_000)
    ap.add_argument("--eval-episodes", type=int, default=10,
                    help="validation tasks per generator per learning-curve point")
    ap.add_argument("--out", default="results/ppo_generalise")
    ap.add_argument("--eval-only", action="store_true")
    ap.add_argument("--test-offset", type=int, default=0,
                    help="evaluate on another draw of test tasks (reset seeds from "
                         f"TEST_SEED_BASE + OFFSET; the validation tasks are at "
                         f"+{VALIDATION_OFFSET}): a confirmation set for a setting chosen "
                         "on the default test draw; "
                         "the report goes to report_offset<OFFSET>.json")
    ap.add_argument("--quick", action="store_true", help="20k steps, 10 tasks each")
    ap.add_argument("--env", default="{}", metavar="JSON",
                    help="env config overrides (robot, lidar, ...) for training and test, "
                         'e.g. \'{"robot": {"v_max": 0.4}}\'')
    ap.add_argument("--ppo", default="{}", metavar="JSON",
                    help="PPOConfig overrides, e.g. the training reward: "
                         '\'{"train_reward": {"collision": 10}}\' (the env\'s own reward: '
                         '\'{"train_reward": {}, "penalty_warmup": 0}\')')
    a = ap.parse_args()
    steps = 20_000 if a.quick else a.timesteps
    n_blocks, n_rooms, n_builtin = (10, 10, 10) if a.quick else (100, 50, 25)
    if not 0 <= a.test_offset <= VALIDATION_OFFSET - n_blocks:
        ap.error(f"--test-offset must be in [0, {VALIDATION_OFFSET - n_blocks}]: the "
                 f"validation tasks start at {VALIDATION_OFFSET}")
    os.makedirs(a.out, exist_ok=True)
    _log(f"start: {_load()}")
    zpath = os.path.join(a.out, "ppo.zip")
    if a.eval_only:
        policy = load_ppo(zpath)
        with open(os.path.join(a.out, "curve.json")) as f:
            curve = json.load(f)
        train_s = float("nan")
    else:
        t0 = time.perf_counter()
        env_cfg, ppo_kw = json.loads(a.env), json.loads(a.ppo)
        if env_cfg or ppo_kw:
            _log(f"overrides: env {env_cfg}, PPOConfig {ppo_kw}")
        policy, curve = train_ppo(None, env_config=env_cfg, **ppo_kw, seed=a.seed,
                                  total_timesteps=steps,
                                  eval_every=max(min(a.eval_every, steps // 4), 1),
                                  eval_episodes=a.eval_episodes,
                                  time_budget_s=a.minutes * 60.0,
                                  checkpoint=zpath, log=_log)
        train_s = time.perf_counter() - t0
        done = curve["timesteps"][-1]
        _log(f"trained {done} steps in {train_s:.0f} s ({done / train_s:.0f} steps/s, "
             f"learning-curve evaluations included), budget {steps} steps / {a.minutes:g} min; "
             f"{_load()}")
    sh = policy.shield
    rec = policy.recovery
    _log("shield: off" if sh is None else
         f"shield: on (stop margin {sh.stop_margin_m:g} m, side margin {sh.side_margin_m:g} m), "
         f"stuck recovery {'off' if rec is None else 'on'}")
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
        json.dump({"train_time_s": train_s, "results": rows, "curve": curve,
                   "shield": None if sh is None else sh.to_json(),
                   "recovery": None if rec is None else rec.to_json()}, f, indent=1)
    png = plot_curves(curve, os.path.join(a.out, "learning_curve.png"), a.eval_episodes)
    _log(f"figure: {png}")
    _log(f"end: {_load()}")

if __name__ == "__main__":
    main()
