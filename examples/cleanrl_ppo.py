"""A CleanRL-style PPO loop (one file, plain torch) against gymnasium 1.x vector envs.

After the structure of CleanRL's ppo_continuous_action.py (Huang et al. 2022), written for
gymnasium 1.x: ``gymnasium.make_vec`` with next-step autoreset (the step after a terminal
step is a reset step, whose transition is masked out), observation normalisation by the
wrapper ``NormalizeObservation``, GAE, clipped surrogate. The minibatches split the valid
(non-masked) samples into near-equal parts of at least two samples each
(:func:`minibatch_indices`), so the advantage normalisation never sees a single sample (whose
std is NaN). Run:

    python examples/cleanrl_ppo.py --total-timesteps 50000

Each update prints its number of valid samples, its minibatch sizes and its mean loss; a
non-finite loss stops the run with FloatingPointError.
"""

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
from torch.distributions.normal import Normal

import disinfect_env  # noqa: F401  (registers the ids)


def parse_args(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--total-timesteps", type=int, default=50_000)
    p.add_argument("--num-envs", type=int, default=4)
    p.add_argument("--num-steps", type=int, default=256)
    p.add_argument("--max-episode-steps", type=int, default=1000)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--minibatches", type=int, default=4)
    p.add_argument("--clip", type=float, default=0.2)
    p.add_argument("--seed", type=int, default=0)
    return p.parse_args(argv)


def minibatch_indices(n_valid, n_minibatches, rng):
    """A shuffled split of range(n_valid) into min(n_minibatches, n_valid // 2) near-equal
    parts (sizes differ by at most one), each of at least two samples; [] below two samples.

    Two samples at least, so a minibatch's advantage std is finite: slicing by a fixed size
    n // k leaves a remainder batch, and with 1021 valid samples and 4 minibatches that is one
    sample (255 * 4 + 1), whose std is NaN and poisons the network.
    """
    k = min(n_minibatches, n_valid // 2)
    if k < 1:
        return []
    return np.array_split(rng.permutation(n_valid), k)


def layer(i, o, std=2**0.5):
    lin = nn.Linear(i, o)
    nn.init.orthogonal_(lin.weight, std)
    nn.init.zeros_(lin.bias)
    return lin


class Agent(nn.Module):
    def __init__(self, n_obs, n_act):
        super().__init__()
        self.critic = nn.Sequential(layer(n_obs, 64), nn.Tanh(), layer(64, 64), nn.Tanh(),
                                    layer(64, 1, 1.0))
        self.actor = nn.Sequential(layer(n_obs, 64), nn.Tanh(), layer(64, 64), nn.Tanh(),
                                   layer(64, n_act, 0.01))
        self.log_std = nn.Parameter(torch.zeros(1, n_act))

    def value(self, x):
        return self.critic(x)

    def act(self, x, action=None):
        mean = self.actor(x)
        dist = Normal(mean, self.log_std.expand_as(mean).exp())
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action).sum(1), dist.entropy().sum(1), self.critic(x)


def main(argv=None):
    args = parse_args(argv)
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    envs = gym.make_vec("DisinfectNav-v0", num_envs=args.num_envs, vectorization_mode="sync",
                        random_maps="blocks", random_start_goal=True, geodesic_observation=True,
                        minimal_info=True, max_episode_steps=args.max_episode_steps,
                        wrappers=[gym.wrappers.RecordEpisodeStatistics])
    envs = gym.wrappers.vector.NormalizeObservation(envs)
    n_obs = envs.single_observation_space.shape[0]
    n_act = envs.single_action_space.shape[0]

    agent = Agent(n_obs, n_act)
    opt = torch.optim.Adam(agent.parameters(), lr=args.lr, eps=1e-5)
    T, N = args.num_steps, args.num_envs
    obs_b = torch.zeros((T, N, n_obs))
    act_b = torch.zeros((T, N, n_act))
    logp_b, rew_b, done_b, val_b, valid_b = (torch.zeros((T, N)) for _ in range(5))

    obs, _ = envs.reset(seed=args.seed)
    obs = torch.tensor(obs, dtype=torch.float32)
    done = torch.zeros(N)
    reset_next = np.zeros(N, dtype=bool)  # gymnasium 1.x: these envs reset on the next step
    global_step, start, returns, successes = 0, time.time(), [], []
    for update in range(args.total_timesteps // (T * N)):
        for t in range(T):
            global_step += N
            obs_b[t], done_b[t] = obs, done
            valid_b[t] = torch.tensor(~reset_next, dtype=torch.float32)
            with torch.no_grad():
                action, logp, _, value = agent.act(obs)
            val_b[t], act_b[t], logp_b[t] = value.flatten(), action, logp
            nobs, reward, term, trunc, info = envs.step(action.numpy())
            rew_b[t] = torch.tensor(reward, dtype=torch.float32)
            reset_next = np.logical_or(term, trunc)
            obs = torch.tensor(nobs, dtype=torch.float32)
            done = torch.tensor(term, dtype=torch.float32)  # truncation is not a terminal state
            if "episode" in info:
                for i in np.flatnonzero(info["_episode"]):
                    returns.append(float(info["episode"]["r"][i]))
                    successes.append(bool(info["is_success"][i]))
        with torch.no_grad():  # GAE; a reset step's transition (valid = 0) is left out
            next_v = agent.value(obs).flatten()
            adv = torch.zeros((T, N))
            last = torch.zeros(N)
            for t in reversed(range(T)):
                nv = next_v if t == T - 1 else val_b[t + 1]
                nd = done if t == T - 1 else done_b[t + 1]
                nvalid = torch.ones(N) if t == T - 1 else valid_b[t + 1]
                # bootstrap from s_{t+1} unless it is terminal (a truncated episode's last obs
                # is not); a reset step after t stops the recursion but not the bootstrap
                delta = rew_b[t] + args.gamma * nv * (1 - nd) - val_b[t]
                last = delta + args.gamma * args.gae_lambda * (1 - nd) * nvalid * last
                adv[t] = last
            ret = adv + val_b
        mask = valid_b.reshape(-1) > 0
        b_obs, b_act = obs_b.reshape(-1, n_obs)[mask], act_b.reshape(-1, n_act)[mask]
        b_logp, b_adv = logp_b.reshape(-1)[mask], adv.reshape(-1)[mask]
        b_ret = ret.reshape(-1)[mask]
        rng = np.random.default_rng([args.seed, update])
        losses, sizes = [], []
        for _ in range(args.epochs):
            for j in minibatch_indices(len(b_obs), args.minibatches, rng):
                j = torch.as_tensor(j)
                _, logp, _, v = agent.act(b_obs[j], b_act[j])
                ratio = (logp - b_logp[j]).exp()
                a = (b_adv[j] - b_adv[j].mean()) / (b_adv[j].std() + 1e-8)
                pg = torch.max(-a * ratio, -a * ratio.clamp(1 - args.clip, 1 + args.clip)).mean()
                loss = pg + 0.5 * ((v.flatten() - b_ret[j]) ** 2).mean()
                if not torch.isfinite(loss):
                    raise FloatingPointError(f"non-finite loss {loss.item()} at update {update}")
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), 0.5)
                opt.step()
                losses.append(loss.item())
                sizes.append(len(j))
        sizes = sorted(set(sizes))
        print(f"update {update}: {len(b_obs)} valid samples, minibatch sizes {sizes}, "
              f"mean loss {np.mean(losses) if losses else float('nan'):.4g}")
        if returns:
            print(f"step {global_step}: mean return {np.mean(returns[-20:]):.1f}, success "
                  f"{np.mean(successes[-20:]):.2f}, "
                  f"{global_step / (time.time() - start):.0f} steps/s")
    envs.close()


if __name__ == "__main__":
    main()
