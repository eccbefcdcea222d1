"""PPO on paper20: success rate of evaluation episodes after a training budget, and the
learning curve (saved as a PNG next to the output).

Target (issue 4): >= 80 % of evaluation episodes reach the goal within 300k steps.
Evaluation episodes are deterministic-policy rollouts through the shared loop
(agents.execution.rollout.rollout) from the map's start, each with its own env seed; training and
evaluation use Gaussian lidar noise (--noise metres, default 0.02) so that the evaluation
episodes differ from each other (without noise they would all be the same episode).

    python bench/ppo_paper20.py [--timesteps 300000] [--seed 0] [--out results/ppo_bench]
"""

from __future__ import annotations

import argparse
import json
import os
import time

from agents.learners.ppo import evaluate_policy_success, train_ppo
from disinfect_env.maps import builtin_maps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=300_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--out", default="results/ppo_bench")
    ap.add_argument("--noise", type=float, default=0.02, help="lidar noise std, m")
    ap.add_argument("--quick", action="store_true", help="20k steps")
    a = ap.parse_args()
    steps = 20_000 if a.quick else a.timesteps
    grid = builtin_maps()["paper20"]
    os.makedirs(a.out, exist_ok=True)
    t0 = time.perf_counter()
    env_config = {"lidar": {"noise_std_m": a.noise}}
    model, curve = train_ppo(grid, env_config=env_config, seed=a.seed, total_timesteps=steps,
                             eval_every=max(steps // 12, 1), progress=False,
                             tensorboard_log=os.path.join(a.out, "tb"),
                             checkpoint=os.path.join(a.out, "ppo_paper20.zip"))
    train_s = time.perf_counter() - t0
    rate, ret = evaluate_policy_success(model, grid, env_config, a.episodes, seed=50_000)
    print(f"PPO paper20: {steps} steps in {train_s:.0f} s ({steps / train_s:.0f} steps/s)")
    print(f"success rate over {a.episodes} evaluation episodes: {rate:.2f} "
          f"(target >= 0.80)  mean return {ret:.2f}")
    print("learning curve (timesteps: success rate, mean return):")
    for t, s, r in zip(curve["timesteps"], curve["success_rate"], curve["mean_return"]):
        print(f"  {t:>8d}: {s:.2f}  {r:8.2f}")
    with open(os.path.join(a.out, "curve.json"), "w") as f:
        json.dump(curve, f)
    try:
        from experiments.plots import plot_learning_curve

        row = {"map": "paper20", "seed": a.seed, "learning_curve": curve}
        png = plot_learning_curve([row], os.path.join(a.out, "ppo_learning_curve.png"))
        print(f"figure: {png}")
    except ImportError:
        pass


if __name__ == "__main__":
    main()
