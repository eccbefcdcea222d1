"""The shipped room policy (load_pretrained("room-generalist")) acts in DisinfectRoom-v1's
default observation, and the room mission's ppo method scores it like an executed plan,
never below the certified lower bound."""

import gymnasium as gym
import numpy as np
import pytest

import disinfect_env  # noqa: F401
from agents.learners.ppo import load_pretrained
from experiments.config import ConfigError, load_config
from experiments.config_jobs import expand_jobs
from experiments.room import run_room_job
from experiments.schema import ROOM_METRIC_COLUMNS


def test_the_room_policy_acts_in_the_v1_observation():
    pol = load_pretrained("room-generalist")
    assert pol.env_id == "DisinfectRoom-v1" and pol.card["env_id"] == "DisinfectRoom-v1"
    env = gym.make(pol.env_id, map_name="paper20", **pol.env_kwargs)
    obs, _ = env.reset(seed=0)
    a, _ = pol.predict(obs, deterministic=True)
    assert env.action_space.contains(np.asarray(a, dtype=np.float32))
    assert "median" in pol.card["chosen_as"] and len(pol.card["seeds"]) == 3
    env.close()


def _room_config(tmp_path, extra: str = ""):
    p = tmp_path / "room.toml"
    p.write_text('name = "r"\nmission = "room"\nseeds = [0]\nmaps = ["paper20"]\n'
                 'methods = ["ppo"]\n' + extra)
    return load_config(str(p))


def test_the_room_mission_runs_the_shipped_policy_and_respects_the_bound(tmp_path):
    (job,) = expand_jobs(_room_config(tmp_path))
    row = run_room_job(job)
    for c in ROOM_METRIC_COLUMNS:
        assert c in row, c
    assert row["success"] and row["collisions"] == 0 and row["room_coverage"] == 1.0
    # the certified bound holds for a learner's trajectory too
    assert row["time_to_full_coverage_s"] >= row["lower_bound_s"] > 0
    assert row["time_over_bound"] >= 1.0


def test_room_ppo_takes_only_pretrained(tmp_path):
    with pytest.raises(ConfigError, match="only 'pretrained'"):
        _room_config(tmp_path, "[params.ppo]\ntotal_timesteps = 5\n")
