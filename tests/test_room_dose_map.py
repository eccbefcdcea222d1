"""The room task's Dict observation: ``dose_map``, the egocentric raster of the dose deficit,
against the dose model's own faces (hand-computed cells, rotation with the heading, zero once
the faces are done)."""

import math

import gymnasium as gym
import numpy as np
import pytest

import disinfect_env  # noqa: F401
from disinfect_env.envs.room import DOSE_MAP_CELL_M, DOSE_MAP_SIZE, DisinfectRoomEnv


def _expected(env) -> np.ndarray:
    """The raster from first principles: every reachable face short of the dose, by hand."""
    u = env.unwrapped
    k = DOSE_MAP_SIZE
    out = np.zeros((k, k), np.float32)
    ht = u.dose_model.uv.target_dose
    x, y, h = u._x, u._y, u._h
    for f in np.flatnonzero(u.reachable):
        deficit = 1.0 - min(u.dose_model.dose[f], ht) / ht
        if deficit <= 0:
            continue
        dx, dy = (u.dose_model.targets[f] - (x, y)) * u.cell_size
        fwd = math.cos(h) * dx + math.sin(h) * dy
        lat = -math.sin(h) * dx + math.cos(h) * dy
        i, j = math.floor(fwd / DOSE_MAP_CELL_M + k / 2), math.floor(lat / DOSE_MAP_CELL_M + k / 2)
        if 0 <= i < k and 0 <= j < k:
            out[i, j] = max(out[i, j], np.float32(deficit))
    return out


def test_dose_map_matches_the_faces_and_turns_with_the_robot():
    env = gym.make("DisinfectRoom-v0", map_name="paper20", observation_mode="dict")
    assert env.observation_space["dose_map"].shape == (DOSE_MAP_SIZE, DOSE_MAP_SIZE)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs["dose_map"].max() == 1.0  # nothing dosed yet: full deficits near the start
    np.testing.assert_array_equal(obs["dose_map"], _expected(env))
    rng = np.random.default_rng(0)
    for _ in range(40):
        obs, *_ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        np.testing.assert_array_equal(obs["dose_map"], _expected(env))
    # turning in place by 90 degrees left rotates the raster: what was ahead is now right
    u = env.unwrapped
    before = _expected(env)
    u._h += math.pi / 2
    after = u._dose_map()
    assert np.array_equal(after, _expected(env))
    assert not np.array_equal(after, before) or not before.any()
    env.close()


def test_dose_map_is_zero_when_the_faces_are_done():
    env = DisinfectRoomEnv(map_name="paper20", observation_mode="dict")
    env.reset(seed=0)
    env.dose_model._acc[0][:] = 2 * env.dose_model.uv.target_dose
    assert not env._dose_map().any()
    env.close()


def test_guidance_stays_flat():
    with pytest.raises(ValueError, match="flat"):
        DisinfectRoomEnv(map_name="paper20", guidance=True, observation_mode="dict")
