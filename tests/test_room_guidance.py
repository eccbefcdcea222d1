"""DisinfectRoom-v1 (DisinfectRoomEnv(guidance=True)): the observation says what is left to do
(the way to the nearest viewpoint that still serves a face below the target dose, the room
coverage, that viewpoint's deficit), the reward pays the sufficiency gained (100 for a full
room) plus 50 once on completion, and random_maps draws a room per reset."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import disinfect_env  # noqa: F401
from disinfect_env.envs.room import GUIDANCE_NAMES, DisinfectRoomEnv
from disinfect_env.maps import GridMap


def _room() -> GridMap:
    occ = np.zeros((8, 10), dtype=np.uint8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 1
    occ[3:5, 4:6] = 1
    return GridMap.from_array(occ, start=(1.5, 1.5), goal=(8.5, 6.5))


def _follow(obs: np.ndarray, n: int = 32) -> np.ndarray:
    ang = math.atan2(float(obs[n + 6]), float(obs[n + 7]))
    v = 0.0 if float(obs[n]) * 20.0 < 0.6 else (0.8 if abs(ang) < 0.6 else 0.1)
    return np.array([v, float(np.clip(2.0 * ang, -1, 1))], dtype=np.float32)


def test_the_observation_appends_coverage_and_deficit_and_passes_the_checker():
    env = gym.make("DisinfectRoom-v1", grid=_room(), time_limit_s=60)
    u = env.unwrapped
    assert u.observation_names[-2:] == list(GUIDANCE_NAMES)
    assert env.observation_space.shape == (32 + 5 + 3 + 2,)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs[-2] == 0.0 and obs[-1] == 1.0  # nothing dosed yet: the target's deficit is all
    check_env(u, skip_render_check=True)


def test_every_reachable_face_has_a_viewpoint_and_the_target_is_the_nearest_useful_one():
    env = gym.make("DisinfectRoom-v1", grid=_room(), time_limit_s=60)
    env.reset(seed=0)
    u = env.unwrapped
    assert u._serves.shape == (len(u.stops), int(u.reachable.sum()))
    assert u._serves.any(axis=0).all()
    # the target is a viewpoint that serves a face, and no useful viewpoint is nearer
    # (8-connected geodesic from the start cell; the start is a cell centre)
    from disinfect_env.envs.kernels import geodesic_distance_field

    field = geodesic_distance_field(u._nav_grid.occupancy, u.start)
    useful = u._serves.any(axis=1)
    d = np.array([field[int(p[1]), int(p[0])] for p in u.stops])
    k = int(np.flatnonzero((u.stops == np.asarray(u.target)).all(axis=1))[0])
    assert useful[k] and d[k] == d[useful].min()


def test_a_followed_episode_covers_the_room_and_the_reward_adds_up():
    env = gym.make("DisinfectRoom-v1", grid=_room(), time_limit_s=1200)
    obs, info = env.reset(seed=0)
    u = env.unwrapped
    s0 = u._room_sufficiency()
    sums: dict[str, float] = {}
    targets = set()
    total = 0.0
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(_follow(obs))
        total += r
        targets.add(u.target)
        for k, v in info.items():
            if k.startswith("reward_"):
                sums[k] = sums.get(k, 0.0) + v
        done = term or trunc
    assert term and info["room_coverage"] == 1.0 and info["success"]
    assert len(targets) > 2  # it moved on from viewpoint to viewpoint
    assert u.target is None and u.goal == u.start  # nothing left: home
    assert sums["reward_coverage"] == pytest.approx(100.0 * (1.0 - s0), abs=1e-9)
    assert sums["reward_goal"] == 50.0
    assert sum(sums.values()) == pytest.approx(total, abs=1e-9)


def test_random_rooms_per_reset_are_seeded():
    env = DisinfectRoomEnv(guidance=True, random_maps="rooms", time_limit_s=10)
    env.reset(seed=3)
    a = env.grid.content_hash()
    env.reset(seed=4)
    b = env.grid.content_hash()
    env.reset(seed=3)
    assert env.grid.content_hash() == a != b


def test_guidance_options_are_checked():
    with pytest.raises(ValueError, match="flat"):
        DisinfectRoomEnv(guidance=True, observation_mode="dict")
    with pytest.raises(ValueError, match="geodesic"):
        DisinfectRoomEnv(guidance=True, geodesic_observation=False)
    with pytest.raises(ValueError, match="bool"):
        DisinfectRoomEnv(guidance=1)


def test_v0_is_unchanged():
    env = gym.make("DisinfectRoom-v0", map_name="paper20")
    assert env.observation_space.shape == (37,)
    assert not env.unwrapped.guidance


def test_a_new_map_with_fewer_faces_resets_the_served_faces():
    # the parent's reset observes before the room's state is set: stale face indices of a
    # larger map once raised IndexError here
    env = DisinfectRoomEnv(guidance=True, time_limit_s=10)
    env.reset(seed=0, options={"map": "rooms30"})
    big = env.dose_model.n_targets
    obs, _ = env.reset(seed=0, options={"map": _room()})
    assert env.dose_model.n_targets < big and env.observation_space.contains(obs)
    assert all(i < env.dose_model.n_targets for i in env._served)
