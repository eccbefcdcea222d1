"""disinfect_env.make_batched: the same trajectories as gymnasium's SyncVectorEnv, bit for bit
(next-step autoreset, seeds s + i, info masks), for box and dict observations; worker errors
reach the caller."""

import gymnasium as gym
import numpy as np
import pytest

import disinfect_env
from disinfect_env.envs.batched import BatchedVectorEnv

KW = {"map_name": "paper20", "max_episode_steps": 40, "minimal_info": True}


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return np.array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize(("num_envs", "workers", "extra"), [
    (3, 2, {}),
    (2, 1, {}),
    (2, 2, {"observation_mode": "dict"}),
])
def test_matches_sync_vector_env(num_envs, workers, extra):
    kw = {**KW, **extra}
    b = disinfect_env.make_batched("DisinfectNav-v0", num_envs, workers, **kw)
    s = gym.make_vec("DisinfectNav-v0", num_envs, vectorization_mode="sync", **kw)
    try:
        assert b.single_observation_space == s.single_observation_space
        assert b.action_space == s.action_space
        o1, i1 = b.reset(seed=7)
        o2, i2 = s.reset(seed=7)
        assert _same(o1, o2) and _same(i1, i2)
        rng = np.random.default_rng(1)
        ends = 0
        for _ in range(130):  # three episodes of 40 steps: autoresets included
            a = rng.uniform(-1, 1, (num_envs, 2)).astype(np.float32)
            r1, r2 = b.step(a), s.step(a)
            for x, y in zip(r1, r2, strict=True):
                assert _same(x, y)
            ends += int(np.sum(r1[2] | r1[3]))
        assert ends >= 3 * num_envs
        assert b.get_attr("goal_tolerance") == s.get_attr("goal_tolerance")
    finally:
        b.close()
        s.close()


def test_step_returns_copies_and_set_attr_reaches_workers():
    b = BatchedVectorEnv("DisinfectNav-v0", 2, 2, **KW)
    try:
        obs, _ = b.reset(seed=0)
        before = obs.copy()
        b.step(np.zeros((2, 2), np.float32))
        assert np.array_equal(obs, before)  # the caller's array is not the buffer
        b.set_attr("goal_tolerance", [0.25, 0.75])
        assert b.get_attr("goal_tolerance") == (0.25, 0.75)
    finally:
        b.close()
    b.close()  # closing twice is a no-op


def test_errors_reach_the_caller_and_the_env_stays_usable():
    b = BatchedVectorEnv("DisinfectNav-v0", 2, 2, **KW)
    try:
        b.reset(seed=0)
        with pytest.raises(AttributeError):  # group 0, in this process
            b.call("no_such_method_or_attribute")
        goals = b.get_attr("goal")
        b.set_attr("goal", [goals[0], None])  # breaks the worker's env only
        with pytest.raises(RuntimeError, match="worker failed"):
            b.step(np.zeros((2, 2), np.float32))
        b.set_attr("goal", list(goals))
        b.reset(seed=0)
        obs, *_ = b.step(np.zeros((2, 2), np.float32))  # the pipes are still in step
        assert obs.shape == (2, *b.single_observation_space.shape)
    finally:
        b.close()


@pytest.mark.parametrize(("n", "w"), [(0, None), (2, 3), (2, 0), (True, None)])
def test_bad_sizes_are_clear_errors(n, w):
    with pytest.raises(ValueError, match="num_"):
        BatchedVectorEnv("DisinfectNav-v0", n, w, **KW)


def test_a_bad_env_option_fails_at_construction():
    with pytest.raises((RuntimeError, TypeError, ValueError)):
        BatchedVectorEnv("DisinfectNav-v0", 2, 2, map_name="no-such-map")


def _run_both(b, s, actions) -> None:
    o1, i1 = b.reset(seed=3)
    o2, i2 = s.reset(seed=3)
    assert _same(o1, o2) and _same(i1, i2)
    for a in actions:
        for x, y in zip(b.step(a), s.step(a), strict=True):
            assert _same(x, y)


def test_discrete_and_float64_actions_match_sync():
    """Discrete actions travel through the shared block; float64 Box actions (which the
    float32 block cannot hold exactly) through the pipe: both as SyncVectorEnv gives them."""
    rng = np.random.default_rng(2)
    for env_id, acts in (
            ("DisinfectNavDiscrete-v0", rng.integers(0, 8, (60, 3))),
            ("DisinfectNav-v0", rng.uniform(-1, 1, (60, 3, 2))),  # float64
    ):
        b = disinfect_env.make_batched(env_id, 3, 2, **KW)
        s = gym.make_vec(env_id, 3, vectorization_mode="sync", **KW)
        try:
            assert bool(b._shared)
            _run_both(b, s, acts)
        finally:
            b.close()
            s.close()


def test_infos_too_big_for_the_block_travel_through_the_pipe(monkeypatch):
    import disinfect_env.envs.batched as bm

    monkeypatch.setattr(bm, "INFO_BYTES", 8)  # the forked worker lays out the same block
    b = BatchedVectorEnv("DisinfectNav-v0", 2, 2, context="fork",
                         **{**KW, "minimal_info": False})
    s = gym.make_vec("DisinfectNav-v0", 2, vectorization_mode="sync",
                     **{**KW, "minimal_info": False})
    try:
        _run_both(b, s, np.random.default_rng(4).uniform(-1, 1, (45, 2, 2)).astype(np.float32))
    finally:
        b.close()
        s.close()


def test_a_dead_worker_is_an_error_not_a_hang():
    b = BatchedVectorEnv("DisinfectNav-v0", 2, 2, spin_s=0, **KW)
    try:
        b.reset(seed=0)
        b._procs[0].kill()
        b._procs[0].join(5)
        with pytest.raises(RuntimeError, match="died"):
            b.step(np.zeros((2, 2), np.float32))
    finally:
        b.close()


@pytest.mark.parametrize("spin", [-1, "0", True, float("nan")])
def test_bad_spin_is_a_clear_error(spin):
    with pytest.raises(ValueError, match="spin_s"):
        BatchedVectorEnv("DisinfectNav-v0", 2, 2, spin_s=spin, **KW)


class _Counter(gym.Env):
    """Counts its steps; infos of ``info_bytes`` bytes; raises KeyboardInterrupt on demand."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, info_bytes: int = 0):
        self.info_bytes, self.t, self.interrupt = info_bytes, 0, False

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(3, np.float32), {}

    def step(self, action):
        if self.interrupt:
            raise KeyboardInterrupt
        self.t += 1
        info = {"blob": np.full(self.info_bytes, self.t % 251, np.uint8)} if self.info_bytes else {}
        return np.full(3, self.t, np.float32), 1.0, False, False, info


gym.register("BatchedCounter-v0", entry_point=_Counter, disable_env_checker=True)


def test_payloads_larger_than_the_pipe_buffer_do_not_deadlock():
    """Infos of 300 kB per step (beyond the block and a socket's buffer) come back through the
    pipe, and a 1 MB set_attr reaches the worker: neither side sends before the other reads."""
    b = BatchedVectorEnv("BatchedCounter-v0", 2, 2, context="fork", info_bytes=300_000)
    try:
        b.reset(seed=0)
        for t in (1, 2):
            obs, _, _, _, infos = b.step(np.zeros(2, np.int64))
            assert obs[:, 0].tolist() == [t, t] and infos["blob"].shape == (2, 300_000)
            assert int(infos["blob"][1, -1]) == t
        b.set_attr("payload", [np.zeros(1 << 20, np.uint8)] * 2)
        assert [len(p) for p in b.get_attr("payload")] == [1 << 20] * 2
    finally:
        b.close()


def test_an_interrupted_step_leaves_the_workers_in_step():
    """A KeyboardInterrupt in the caller's own group (a notebook's interrupt) after the worker
    was sent its step: the next steps read each worker's own answer, not a stale one."""
    b = BatchedVectorEnv("BatchedCounter-v0", 2, 2, context="fork")
    try:
        b.reset(seed=0)
        b._local.envs[0].unwrapped.interrupt = True
        with pytest.raises(KeyboardInterrupt):
            b.step(np.zeros(2, np.int64))
        b._local.envs[0].unwrapped.interrupt = False
        for _ in range(3):  # the worker stepped once more than the interrupted caller
            obs, *_ = b.step(np.zeros(2, np.int64))
            assert obs[1, 0] == obs[0, 0] + 1
            assert b.get_attr("t") == (int(obs[0, 0]), int(obs[1, 0]))
    finally:
        b.close()


@pytest.mark.parametrize("context", ["spawn", "forkserver"])
def test_workers_outlive_an_idle_caller_under_every_start_method(context):
    """A worker checks that its caller is alive while it waits; under forkserver its OS parent
    is the fork server, not the caller (an idle second once ended every worker)."""
    import time

    b = BatchedVectorEnv("DisinfectNav-v0", 2, 2, context=context, spin_s=0, **KW)
    try:
        b.reset(seed=0)
        time.sleep(1.2)  # longer than a worker's blocking slice
        obs, *_ = b.step(np.zeros((2, 2), np.float32))
        assert obs.shape == (2, *b.single_observation_space.shape)
    finally:
        b.close()
