"""PPO generalisation: train one policy on random maps, test it on tasks it never saw.

Protocol (agents/ppo.py): train on ``random_maps`` draws (blocks and rooms generators, random
start/goal, geodesic observation, VecNormalize) for at most ``--timesteps`` steps (1M) or
``--minutes`` of wall clock, whichever comes first; then evaluate the deterministic policy on

* 100 held-out random-blocks tasks and 50 held-out rooms tasks (reset seeds from
  agents.ppo.TEST_SEED_BASE; the training envs never use these seeds), and
* paper20 and rooms30 with random start/goal pairs (25 each),

reporting success rate and mean collisions per episode against the targets (>= 90 % blocks,
>= 70 % rooms, collisions < 0.5). Saves ``results/ppo_generalise/ppo.zip`` with
``env_kwargs.json``, ``obs_norm.json``, ``curve.json``, ``report.json`` and the learning-curve
figure ``learning_curve.png``.

    python bench/ppo_generalise.py [--timesteps 1000000] [--minutes 30] [--seed 0]
    python bench/ppo_generalise.py --eval-only      # re-evaluate the saved policy
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from agents.ppo import builtin_tasks, evaluate_tasks, heldout_tasks, load_ppo, train_ppo

TARGETS = {"blocks": 0.90, "rooms": 0.70}


def _log(msg: str) -> None:
    print(msg, flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=1_000_000)
    ap.add_argument("--minutes", type=float, default=30.0, help="training wall-clock cap")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-every", type=int, default=100_000)
    ap.add_argument("--out", default="results/ppo_generalise")
    ap.add_argument("--eval-only", action="store_true")
    ap.add_argument("--quick", action="store_true", help="20k steps, 10 tasks each")
    a = ap.parse_args()
    steps = 20_000 if a.quick else a.timesteps
    n_blocks, n_rooms, n_builtin = (10, 10, 10) if a.quick else (100, 50, 25)
    os.makedirs(a.out, exist_ok=True)
    zpath = os.path.join(a.out, "ppo.zip")
    if a.eval_only:
        policy = load_ppo(zpath)
        with open(os.path.join(a.out, "curve.json")) as f:
            curve = json.load(f)
        train_s = float("nan")
    else:
        t0 = time.perf_counter()
        policy, curve = train_ppo(None, seed=a.seed, total_timesteps=steps,
                                  eval_every=max(min(a.eval_every, steps // 4), 1),
                                  eval_episodes=5, time_budget_s=a.minutes * 60.0,
                                  checkpoint=zpath, log=_log)
        train_s = time.perf_counter() - t0
        done = curve["timesteps"][-1]
        _log(f"trained {done} steps in {train_s:.0f} s ({done / train_s:.0f} steps/s), "
             f"budget {steps} steps / {a.minutes:g} min")
    t1 = time.perf_counter()
    rows = {
        "blocks (held-out)": evaluate_tasks(policy, heldout_tasks("blocks", n_blocks),
                                            env_kwargs=policy.env_kwargs),
        "rooms (held-out)": evaluate_tasks(policy, heldout_tasks("rooms", n_rooms),
                                           env_kwargs=policy.env_kwargs),
        "paper20 random start/goal": evaluate_tasks(policy, builtin_tasks("paper20", n_builtin),
                                                    env_kwargs=policy.env_kwargs),
        "rooms30 random start/goal": evaluate_tasks(policy, builtin_tasks("rooms30", n_builtin),
                                                    env_kwargs=policy.env_kwargs),
    }
    _log(f"evaluation: {time.perf_counter() - t1:.0f} s")
    _log(f"{'test set':28s} {'n':>4s} {'success':>8s} {'target':>7s} {'collisions':>11s} "
         f"{'mean steps':>11s}")
    ok = True
    for name, r in rows.items():
        kind = name.split()[0]
        tgt = TARGETS.get(kind)
        t = f"{tgt:.2f}" if tgt is not None else "-"
        _log(f"{name:28s} {r['n']:4d} {r['success_rate']:8.2f} {t:>7s} {r['collisions']:11.2f} "
             f"{r['mean_steps']:11.0f}")
        if tgt is not None:
            ok &= r["success_rate"] >= tgt and r["collisions"] < 0.5
    _log(f"targets (>= 0.90 blocks, >= 0.70 rooms, collisions < 0.5 on both): "
         f"{'met' if ok else 'NOT met'}")
    _log("learning curve (held-out tasks, 5 per generator; timesteps: success, collisions):")
    for t, s, c in zip(curve["timesteps"], curve["success_rate"], curve["collisions"]):
        _log(f"  {t:>8d}: {s:.2f}  {c:.2f}")
    with open(os.path.join(a.out, "report.json"), "w") as f:
        json.dump({"train_time_s": train_s, "results": rows, "curve": curve}, f, indent=1)
    try:
        from experiments.plots import plot_learning_curve

        png = plot_learning_curve([{"map": "held-out blocks+rooms", "seed": a.seed,
                                    "learning_curve": curve}],
                                  os.path.join(a.out, "learning_curve.png"))
        _log(f"figure: {png}")
    except ImportError as e:  # pragma: no cover
        print(f"no figure: {e}", file=sys.stderr)


if __name__ == "__main__":
    main()
