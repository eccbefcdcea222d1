"""Learners: agents trained in the env with stable-baselines3.

* :mod:`agents.learners.ppo`: PPO on ``DisinfectNav-v0`` (training, saving, loading).
* :mod:`agents.learners.dqn`: DQN on ``DisinfectNavDiscrete-v0``.
* :mod:`agents.learners.shield`: the lidar speed shield and its stuck recovery.

Tabular Q-learning plans over the grid and lives with the planners
(:mod:`agents.planners.qlearning`).
"""
