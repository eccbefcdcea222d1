"""DQN generalisation: the discrete-action baseline under the protocol of ppo_generalise.py.

Trains agents/learners/dqn.py's DQN (stable-baselines3, ``DisinfectNavDiscrete-v0``'s 8 actions,
``reverse`` included) on random blocks and rooms maps with random start/goal and the geodesic
observation, for at most ``--timesteps`` steps or ``--minutes`` of wall clock, then reports the
same table as bench/ppo_generalise.py on the same held-out test tasks (reset seeds from
agents.learners.ppo.TEST_SEED_BASE), with the same targets. Saves ``results/dqn_generalise/dqn.zip``
(with ``env_kwargs.json``, ``dqn_config.json``) and ``report.json``.

    python bench/dqn_generalise.py [--timesteps 200000] [--minutes 15] [--seed 0]
        [--tasks 100 50 25]
"""

from __future__ import annotations

import argparse
import json
import os
import time

from ppo_generalise import _load, _log, print_table, protocol_rows

from agents.learners.dqn import train_dqn


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=200_000)
    ap.add_argument("--minutes", type=float, default=15.0, help="training wall-clock cap")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="results/dqn_generalise")
    ap.add_argument("--tasks", type=int, nargs=3, default=(100, 50, 25),
                    metavar=("BLOCKS", "ROOMS", "BUILTIN"),
                    help="test tasks: held-out blocks, held-out rooms, per built-in map (the "
                         "first n of ppo_generalise's lists)")
    ap.add_argument("--quick", action="store_true", help="10k steps, 10 tasks each")
    a = ap.parse_args()
    steps = 10_000 if a.quick else a.timesteps
    n_blocks, n_rooms, n_builtin = (10, 10, 10) if a.quick else a.tasks
    os.makedirs(a.out, exist_ok=True)
    _log(f"start: {_load()}")
    t0 = time.perf_counter()
    policy = train_dqn(seed=a.seed, total_timesteps=steps, time_budget_s=a.minutes * 60.0,
                       checkpoint=os.path.join(a.out, "dqn.zip"))
    train_s = time.perf_counter() - t0
    done = int(policy.model.num_timesteps)
    _log(f"trained {done} steps in {train_s:.0f} s ({done / train_s:.0f} steps/s), budget "
         f"{steps} steps / {a.minutes:g} min; {_load()}")
    t1 = time.perf_counter()
    rows = protocol_rows(policy, n_blocks, n_rooms, n_builtin)
    _log(f"evaluation: {time.perf_counter() - t1:.0f} s")
    print_table(rows)
    with open(os.path.join(a.out, "report.json"), "w") as f:
        json.dump({"train_time_s": train_s, "timesteps": done, "results": rows}, f, indent=1)
    _log(f"end: {_load()}")


if __name__ == "__main__":
    main()
