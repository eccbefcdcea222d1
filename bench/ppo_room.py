"""PPO on the whole-room task: train on generated rooms maps, test on rooms it never saw.

The env is ``DisinfectRoom-v1`` (``DisinfectRoomEnv(guidance=True)``): the navigation
observation with the way (geodesic direction and distance) to the nearest viewpoint that
still serves a face below the target dose, plus the room coverage and that viewpoint's
remaining deficit; the reward pays the reachable faces' sufficiency gain (100 for a full
room), 50 on completion, progress towards the viewpoint, and charges time and contacts
(:class:`disinfect_env.envs.room.DisinfectRoomEnv`). Training: SB3 PPO (the generalist's
hyper-parameters, agents.learners.ppo.PPOConfig), 8 envs each drawing a new ``rooms`` map
per reset (``random_maps="rooms"``, seeds ``seed + i``), VecNormalize, the lidar speed
shield in the loop, ``--timesteps`` steps (default 2M), episodes of ``--train-limit-s``
simulated seconds. The saved policy has the shield and the stuck recovery inside
``predict``.

Test: ``--tasks`` held-out rooms maps (reset seeds agents.learners.ppo.TEST_SEED_BASE + k,
never a training seed), each driven once with the deterministic policy for up to
``--limit-s`` simulated seconds (default 3600, the env's). Beside it on the same maps: the
*guided follower* (turn towards the viewpoint's direction, drive, stop within 0.6 m of it:
the observation's own heuristic, no learning) and ``conroy`` (planned and driven in physics
by experiments.room.execute_room). Printed per map and as medians: final room coverage,
time to full coverage, contacts; and the learning curve (mean room coverage of validation
maps, reset seeds TEST_SEED_BASE + 500000 + k).

    python bench/ppo_room.py [--timesteps 2000000] [--seed 0] [--out results/ppo_room]
    python bench/ppo_room.py --eval-only --out results/ppo_room
    python bench/ppo_room.py --quick        # 20k steps, 3 maps: a smoke run

The shipped ``load_pretrained("room-generalist")`` is the median of three training seeds:

    python bench/ppo_room.py --seed 0 --out results/ppo_room/s0
    python bench/ppo_room.py --seed 1 --no-baselines --out results/ppo_room/s1   # and 2
    python bench/ppo_room.py --ship results/ppo_room/s0 results/ppo_room/s1 results/ppo_room/s2
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np
from ppo_generalise import _load, _log, install_policy

ROOM_ID = "DisinfectRoom-v1"
#: the stuck recovery's no-progress trigger of the saved room policy (steps without the way
#: to the target shrinking by 0.1 m or the room's dose work advancing; 0 off), chosen on 8
#: validation rooms (never the test rooms) over the three training seeds, between 0 and 100
PROGRESS_STEPS = 100


def room_env(time_limit_s: float, **kw):
    import gymnasium as gym

    import disinfect_env  # noqa: F401

    return gym.make(ROOM_ID, random_maps="rooms", time_limit_s=time_limit_s, **kw)


def follower_action(obs: np.ndarray, n_rays: int) -> np.ndarray:
    """The guided follower: turn towards the way to the viewpoint, drive when facing it,
    stop within 0.6 m of it (goal distance is m / 20)."""
    ang = math.atan2(float(obs[n_rays + 6]), float(obs[n_rays + 7]))
    w = float(np.clip(2.0 * ang, -1.0, 1.0))
    near = float(obs[n_rays]) * 20.0 < 0.6
    v = 0.0 if near else (0.8 if abs(ang) < 0.6 else 0.1)
    return np.array([v, w], dtype=np.float32)


class Follower:
    def __init__(self, n_rays: int) -> None:
        self.n = n_rays

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return follower_action(np.asarray(obs), self.n), state


def run_episode(policy, seed: int, limit_s: float) -> dict:
    """One held-out room (reset seed ``seed``) driven by ``policy``."""
    env = room_env(limit_s)
    obs, info = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    u = env.unwrapped
    t_full = math.nan
    done = False
    while not done:
        a, _ = policy.predict(obs, deterministic=True)
        obs, _, term, trunc, info = env.step(a)
        done = term or trunc
        if math.isnan(t_full) and info["room_coverage"] >= 1.0:
            t_full = float(info["time_s"])
    out = {"room_coverage": float(info["room_coverage"]), "time_to_full_s": t_full,
           "collisions": int(info["collisions"]), "time_s": float(info["time_s"]),
           "grid": u.grid, "start": tuple(u.start)}
    env.close()
    return out


def run_conroy(grid, start, limit_s: float, seed: int) -> dict:
    from agents.room import make_room_planner
    from experiments.room import _planner_kwargs, execute_room, make_room_env

    probe = make_room_env(grid)
    plan = make_room_planner("conroy", **_planner_kwargs(probe, None)).plan(grid, start)
    probe.close()
    env = make_room_env(grid, {"time_limit_s": max(limit_s, 2.0 * plan.total_time_s)})
    r = execute_room(env, plan, seed=seed)
    env.close()
    return {"room_coverage": float(r["room_coverage"]),
            "time_to_full_s": float(r["time_to_full_coverage_s"]),
            "collisions": int(r["collisions"])}


def train(a) -> tuple:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.learners.ppo import (
        TEST_SEED_BASE,
        VALIDATION_OFFSET,
        NormalizedPolicy,
        PPOConfig,
    )
    from agents.learners.shield import ShieldWrapper, SpeedShield, StuckRecovery

    cfg = PPOConfig()
    torch.set_num_threads(1)
    set_random_seed(a.seed)

    def factory(rank: int):
        def make():
            env = room_env(a.train_limit_s, minimal_info=True)
            env = ShieldWrapper(env, cfg.shield_stop_margin_m, cfg.shield_side_margin_m,
                                cfg.shield_penalty)
            return Monitor(env, info_keywords=("is_success",))
        return make

    venv = DummyVecEnv([factory(i) for i in range(cfg.n_envs)])
    venv.seed(a.seed)
    first = venv.envs[0]
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=a.gamma)
    model = PPO("MlpPolicy", venv, n_steps=cfg.n_steps, batch_size=cfg.batch_size,
                n_epochs=cfg.n_epochs, learning_rate=cfg.learning_rate, gamma=a.gamma,
                gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_range, ent_coef=cfg.ent_coef,
                policy_kwargs={"net_arch": list(cfg.net_arch),
                               "log_std_init": float(cfg.log_std_init)},
                seed=a.seed, device="cpu", verbose=0)
    shield = SpeedShield.for_env(first, cfg.shield_stop_margin_m, cfg.shield_side_margin_m)
    env_kwargs = {}

    def frozen() -> NormalizedPolicy:
        rms = venv.obs_rms
        return NormalizedPolicy(model, rms.mean.copy(), rms.var.copy(), venv.clip_obs,
                                venv.epsilon, env_kwargs=env_kwargs, shield=shield,
                                recovery=StuckRecovery(shield,
                                                       progress_steps=a.progress_steps))

    curve = {"timesteps": [], "room_coverage": [], "full": [], "wall_s": []}
    t0 = time.perf_counter()

    def record(steps: int) -> None:
        pol = frozen()
        rs = [run_episode(pol, TEST_SEED_BASE + VALIDATION_OFFSET + k, a.train_limit_s)
              for k in range(a.eval_episodes)]
        curve["timesteps"].append(int(steps))
        curve["room_coverage"].append(float(np.mean([r["room_coverage"] for r in rs])))
        curve["full"].append(float(np.mean([r["room_coverage"] >= 1.0 for r in rs])))
        curve["wall_s"].append(round(time.perf_counter() - t0, 1))
        _log(f"{steps:>8d} steps {curve['wall_s'][-1]:7.0f} s: validation room coverage "
             f"{curve['room_coverage'][-1]:.3f}, full {curve['full'][-1]:.2f}")

    class _Curve(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self._next = a.eval_every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self._next:
                record(self.num_timesteps)
                self._next += a.eval_every
            return True

    model.learn(total_timesteps=a.timesteps, callback=_Curve())
    if not curve["timesteps"] or curve["timesteps"][-1] != model.num_timesteps:
        record(model.num_timesteps)
    policy = frozen()
    policy.save(a.out)
    with open(os.path.join(a.out, "curve.json"), "w") as f:
        json.dump(curve, f, indent=1)
    return policy, curve


def plot_curve(curve: dict, png: str) -> str:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 3.4))
    ax = fig.add_subplot(1, 1, 1)
    t = np.asarray(curve["timesteps"]) / 1e3
    ax.plot(t, curve["room_coverage"], "o-", label="mean room coverage")
    ax.plot(t, curve["full"], "s--", label="share of rooms fully covered")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("training steps (k)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("PPO room policy on held-out validation rooms", fontsize=10)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    return png


def _room_score(rep: dict) -> tuple:
    """The shipped run is the median of the seeds by mean held-out room coverage, then by
    the median time to full coverage (shorter first), never the best."""
    sm = rep["summary"]["ppo"]
    t = sm["median_time_to_full_s"]
    return (sm["mean_room_coverage"], -(t if math.isfinite(t) else math.inf))


def ship(run_dirs: list[str], name: str = "room-generalist") -> None:
    """Copy the median run of ``run_dirs`` (one per training seed) into the package as
    ``load_pretrained(name)``, with a card.json of every seed's figures and the command; the
    ppo / conroy ratios come from the run that scored the baselines (they are the same maps)."""
    reps = []
    for d in run_dirs:
        with open(os.path.join(d, "report.json")) as f:
            reps.append((d, json.load(f)))
    if len(reps) % 2 == 0:
        raise SystemExit("--ship takes an odd number of runs (the median run is shipped)")
    conroy = next(([r["conroy"] for r in rep["rows"]] for _, rep in reps
                   if all(math.isfinite(r["conroy"]["time_to_full_s"]) for r in rep["rows"])),
                  None)
    ordered = sorted(reps, key=lambda x: (_room_score(x[1]), x[1]["seed"]))
    src, rep = ordered[len(ordered) // 2]
    ratios = None
    if conroy is not None:
        ratios = [r["ppo"]["time_to_full_s"] / c["time_to_full_s"]
                  for r, c in zip(rep["rows"], conroy, strict=True)]
    dst = install_policy(src, name, {
        "env_id": ROOM_ID,
        "command": rep["command"],
        "seed": rep["seed"],
        "timesteps": rep["curve"]["timesteps"][-1],
        "chosen_as": f"the median of {len(reps)} training seeds by mean held-out room "
                     "coverage, then median time to full coverage (never the best)",
        "results": rep["summary"],
        "ppo_over_conroy": ratios,
        "seeds": {str(r["seed"]): r["summary"]["ppo"] for _, r in reps},
    })
    for _, r in ordered:
        sm = r["summary"]["ppo"]
        _log(f"seed {r['seed']}: mean room coverage {sm['mean_room_coverage']:.3f}, full "
             f"{sm['full']}/{len(r['rows'])}, median time to full "
             f"{sm['median_time_to_full_s']:.0f} s, contacts {sm['contacts_per_episode']:.2f}"
             + ("  <- shipped (median)" if r is rep else ""))
    if ratios is not None:
        v = np.asarray(ratios, dtype=float)
        _log(f"shipped seed vs conroy, time to full coverage: median {np.nanmedian(v):.2f}, "
             f"max {np.nanmax(v):.2f} over {int(np.isfinite(v).sum())} maps")
    _log(f"shipped seed {rep['seed']} as {name!r} in {dst}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=2_000_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gamma", type=float, default=0.99)
    ap.add_argument("--train-limit-s", type=float, default=2400.0,
                    help="simulated seconds per training episode")
    ap.add_argument("--limit-s", type=float, default=3600.0,
                    help="simulated seconds per test episode")
    ap.add_argument("--tasks", type=int, default=20, help="held-out test rooms")
    ap.add_argument("--eval-every", type=int, default=250_000)
    ap.add_argument("--eval-episodes", type=int, default=4)
    ap.add_argument("--out", default="results/ppo_room")
    ap.add_argument("--eval-only", action="store_true")
    ap.add_argument("--progress-steps", type=int, default=PROGRESS_STEPS, metavar="K",
                    help="the stuck recovery's no-progress trigger (StuckRecovery."
                         "progress_steps, 0: off; default %(default)s); with --eval-only it is "
                         "set on the saved policy, which is saved again with it")
    ap.add_argument("--quick", action="store_true", help="20k steps, 3 test rooms")
    ap.add_argument("--no-baselines", action="store_true",
                    help="score the policy only (the follower and conroy do not depend on "
                         "the training seed)")
    ap.add_argument("--ship", nargs="+", metavar="RUN_DIR",
                    help="ship the median of these finished runs (one per training seed) as "
                         "load_pretrained('room-generalist'); trains nothing")
    a = ap.parse_args()
    if a.ship:
        ship(a.ship)
        return
    if a.quick:
        a.timesteps, a.tasks, a.eval_every, a.eval_episodes = 20_000, 3, 10_000, 1
        a.train_limit_s = a.limit_s = 300.0
    os.makedirs(a.out, exist_ok=True)
    from agents.learners.ppo import TEST_SEED_BASE, load_ppo

    _log(f"start: {_load()}")
    if a.progress_steps < 0:
        ap.error("--progress-steps must be >= 0")
    command = "python bench/ppo_room.py " + " ".join(sys.argv[1:])
    if a.eval_only:
        policy = load_ppo(a.out)
        from agents.learners.shield import StuckRecovery

        policy.recovery = StuckRecovery.from_json(
            policy.shield, {**policy.recovery.to_json(), "progress_steps": a.progress_steps})
        policy.save(a.out)
        with open(os.path.join(a.out, "curve.json")) as f:
            curve = json.load(f)
        train_s = math.nan
        old = os.path.join(a.out, "report.json")
        if os.path.exists(old):  # the training command, which the card names
            with open(old) as f:
                prev = json.load(f)
            command, train_s = prev.get("command", command), prev.get("train_time_s", train_s)
            a.seed = prev.get("seed", a.seed)  # the training seed, not --seed's default
    else:
        t0 = time.perf_counter()
        policy, curve = train(a)
        train_s = time.perf_counter() - t0
        _log(f"trained {curve['timesteps'][-1]} steps in {train_s:.0f} s; {_load()}")
    n_rays = len(policy.obs_mean) - 10  # 32 lidar + 5 + 3 geodesic + 2 room entries
    rows = []
    _log(f"{'room':>8s} | {'ppo cov':>7s} {'t_full':>7s} {'cont':>4s} | {'follow':>7s} "
         f"{'t_full':>7s} {'cont':>4s} | {'conroy':>7s} {'t_full':>7s} {'cont':>4s} | "
         f"{'ppo/conroy':>10s}")
    for k in range(a.tasks):
        seed = TEST_SEED_BASE + k
        p = run_episode(policy, seed, a.limit_s)
        if a.no_baselines:  # the same maps every run: the follower and conroy once suffice
            nan = {"room_coverage": math.nan, "time_to_full_s": math.nan, "collisions": -1}
            f, c = dict(nan), dict(nan)
        else:
            f = run_episode(Follower(n_rays), seed, a.limit_s)
            c = run_conroy(p["grid"], p["start"], a.limit_s, seed)
        ratio = p["time_to_full_s"] / c["time_to_full_s"]
        rows.append({"seed": seed, "ppo": {k2: v for k2, v in p.items()
                                           if k2 not in ("grid", "start")},
                     "follower": {k2: v for k2, v in f.items() if k2 not in ("grid", "start")},
                     "conroy": c, "ppo_over_conroy": ratio})
        _log(f"{seed:>8d} | {p['room_coverage']:7.3f} {p['time_to_full_s']:7.0f} "
             f"{p['collisions']:4d} | {f['room_coverage']:7.3f} {f['time_to_full_s']:7.0f} "
             f"{f['collisions']:4d} | {c['room_coverage']:7.3f} {c['time_to_full_s']:7.0f} "
             f"{c['collisions']:4d} | {ratio:10.2f}")

    def med(who: str, key: str) -> float:
        v = np.asarray([r[who][key] for r in rows], dtype=float)
        return float(np.nanmedian(v)) if np.isfinite(v).any() else math.nan

    summary = {}
    for who in ("ppo", "follower", "conroy"):
        cov = np.asarray([r[who]["room_coverage"] for r in rows])
        full = int(np.sum(cov >= 1.0))
        cont = np.asarray([r[who]["collisions"] for r in rows])
        summary[who] = {"mean_room_coverage": float(cov.mean()), "full": full,
                        "median_time_to_full_s": med(who, "time_to_full_s"),
                        "contacts_per_episode": float(cont.mean())}
        _log(f"{who:9s} mean room coverage {cov.mean():.3f} (min {cov.min():.3f}), full on "
             f"{full}/{len(rows)}, median time to full {med(who, 'time_to_full_s'):.0f} s, "
             f"contacts per episode {cont.mean():.2f}")
    rat = np.asarray([r["ppo_over_conroy"] for r in rows], dtype=float)
    _log(f"ppo / conroy time to full coverage (maps both finished): median "
         f"{np.nanmedian(rat) if np.isfinite(rat).any() else math.nan:.2f}")
    _log(f"target (issue 25): mean room coverage >= 0.90 on held-out rooms: "
         f"{'met' if summary['ppo']['mean_room_coverage'] >= 0.9 else 'NOT met'}")
    with open(os.path.join(a.out, "report.json"), "w") as fh:
        json.dump({"train_time_s": train_s, "rows": rows, "summary": summary, "curve": curve,
                   "seed": a.seed,
                   "progress_steps": a.progress_steps, "command": command}, fh,
                  indent=1, default=float)
    _log(f"figure: {plot_curve(curve, os.path.join(a.out, 'learning_curve.png'))}")
    _log(f"end: {_load()}")


if __name__ == "__main__":
    main()
