"""The shipped policy: agents.learners.ppo.load_pretrained("nav-generalist") loads the files
in the package (no code runs, sha256 checked), builds its env from env_kwargs and reaches the
goal on a held-out task; its card records what bench/ppo_generalise.py measured."""

import json
import os

import gymnasium as gym
import numpy as np
import pytest

import disinfect_env  # noqa: F401
from agents.execution.rollout import rollout
from agents.learners.policy_io import SETTINGS_FILE, WEIGHTS_FILE, sha256_file
from agents.learners.ppo import (
    CARD_FILE,
    PRETRAINED,
    PRETRAINED_DIR,
    evaluate_tasks,
    heldout_tasks,
    load_pretrained,
    policy_for_job,
)

D = os.path.join(PRETRAINED_DIR, "nav-generalist")


def test_every_shipped_name_has_its_files_and_they_are_small():
    for name in PRETRAINED:
        d = os.path.join(PRETRAINED_DIR, name)
        for f in (SETTINGS_FILE, WEIGHTS_FILE, CARD_FILE, "curve.json"):
            assert os.path.isfile(os.path.join(d, f)), (name, f)
        size = sum(os.path.getsize(os.path.join(d, f)) for f in os.listdir(d))
        assert size < 1_000_000, size


def test_load_round_trips_and_checks_the_weights():
    pol = load_pretrained("nav-generalist")
    with open(os.path.join(D, SETTINGS_FILE)) as f:
        settings = json.load(f)
    assert settings["weights_sha256"] == sha256_file(os.path.join(D, WEIGHTS_FILE))
    assert pol.shield is not None and pol.recovery is not None  # the shield is inside predict
    env = gym.make("DisinfectNav-v0", map_name="paper20", **pol.env_kwargs)
    obs, _ = env.reset(seed=0)
    a, state = pol.predict(obs, deterministic=True)
    assert a.shape == env.action_space.shape and state is None
    assert env.action_space.contains(np.asarray(a, dtype=np.float32))
    a2, _ = pol.predict(obs, deterministic=True)
    assert np.array_equal(a, a2)
    env.close()


def test_it_reaches_the_goal_on_a_held_out_task():
    pol = load_pretrained("nav-generalist")
    (opts, reset), = heldout_tasks("blocks", 1)
    env = gym.make("DisinfectNav-v0", **pol.env_kwargs, **opts)
    ep = rollout(env, pol, **reset)
    assert ep.success and ep.info["collisions"] == 0
    env.close()


def test_the_card_records_the_command_and_the_first_figures_reproduce():
    pol = load_pretrained("nav-generalist")
    card = pol.card
    assert card["command"].startswith("python bench/ppo_generalise.py")
    assert str(card["seed"]) in card["seeds"] and len(card["seeds"]) == 3
    assert "median" in card["chosen_as"]
    # the held-out rates are counts over the test sets: re-evaluate the first ten blocks tasks
    # and check they are consistent with the card's rate over 100 (at most 10 fewer successes)
    r = evaluate_tasks(pol, heldout_tasks("blocks", 10), env_kwargs=pol.env_kwargs)
    full = card["results"]["blocks (held-out)"]
    assert full["n"] == 100
    assert r["success_rate"] * 10 <= full["success_rate"] * 100 + 1e-9
    assert (1 - r["success_rate"]) * 10 <= (1 - full["success_rate"]) * 100 + 1e-9


def test_unknown_and_unshipped_names_are_clear_errors():
    with pytest.raises(ValueError, match="shipped: nav-generalist, room-generalist"):
        load_pretrained("nav-specialist")
    with pytest.raises(TypeError):
        load_pretrained(3)


def test_the_runner_scores_the_shipped_policy_without_training():
    pol, meta = policy_for_job(grid=None, env_config={}, seed=0,
                               params={"pretrained": "nav-generalist"}, artifacts_dir=None)
    assert meta["train_time_s"] == 0.0 and meta["learning_curve"]["timesteps"]
    assert meta["env_kwargs"] == pol.env_kwargs


def test_the_default_experiment_uses_the_shipped_policy():
    from experiments.config import load_config

    ppo = [m for m in load_config("default").methods if m.method == "ppo"]
    assert ppo and all(m.params.get("pretrained") == "nav-generalist" for m in ppo)
