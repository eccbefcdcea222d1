"""Train stable-baselines3 PPO on DisinfectNav-v0 and evaluate it on a held-out map.

A short, self-contained example (the project's own trainer with the train/test protocol is
agents/learners/ppo.py; its benchmark is bench/ppo_generalise.py). Run:

    python examples/sb3_ppo.py --timesteps 50000
"""

import argparse

import gymnasium as gym
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import disinfect_env  # noqa: F401  (registers the ids)

ap = argparse.ArgumentParser()
ap.add_argument("--timesteps", type=int, default=50_000)
args = ap.parse_args()

# train on random 20x20 block maps with random start/goal; the geodesic observation tells
# the policy the way round walls; minimal_info keeps the vector env fast
train_kwargs = dict(random_maps="blocks", random_start_goal=True, geodesic_observation=True,
                    minimal_info=True, max_episode_steps=1000)
venv = VecNormalize(make_vec_env("DisinfectNav-v0", n_envs=4, seed=0, env_kwargs=train_kwargs))
model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, seed=0, device="cpu", verbose=1)
model.learn(total_timesteps=args.timesteps)

# evaluate on a map it never saw: paper20 with its own start and goal
venv.training = False
env = gym.make("DisinfectNav-v0", map_name="paper20", geodesic_observation=True)
obs, info = env.reset(seed=123)
done = False
while not done:
    action, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
    obs, reward, terminated, truncated, info = env.step(action)
    done = terminated or truncated
print(f"paper20: success={info['success']} collisions={info['collisions']} "
      f"time={info['time_s']:.1f} s")
