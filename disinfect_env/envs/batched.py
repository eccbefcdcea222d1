"""``BatchedVectorEnv``: a Gymnasium vector env that steps its sub-envs in groups, one group
per CPU core, exchanging a step with each worker through shared memory.

Gymnasium's ``AsyncVectorEnv`` runs one process per sub-env and exchanges a message with
each on every step; with more envs than cores the processes take turns on the cores and the
messages cost more than a small env's step. Here the ``num_envs`` sub-envs are split into
``num_workers`` contiguous groups (default: one per core, at most one per env); group 0 is
stepped in the calling process while the other groups step in worker processes, so a step
costs one round trip per worker process and the caller's core is not idle while it waits.

The round trip: with a Box observation and a Box or Discrete action space (the default ids),
actions, observations, rewards and flags travel in a shared-memory block per worker and the
infos as one pickle in it; two semaphores per worker say "go" and "done", and each side first
polls its semaphore (``spin_s``, 5 ms by default: longer than a policy's forward pass, shorter
than a PPO update) before it blocks, so a step's hand-over costs microseconds instead of a pipe
wake-up (about 0.4 ms on a 2-core machine, several paper20 steps). A worker that is polling
keeps its core busy for at most ``spin_s`` after each step. Other spaces (``observation_mode=
"dict"``), resets and ``call``/``set_attr`` go through a pipe. bench/vector_throughput.py
measures both against one env and ``make_vec``.

The sub-envs are built with ``gymnasium.make(env_id, **kwargs)`` (the registered wrappers
included), so they are the envs ``make_vec(..., vectorization_mode="sync")`` builds.
Semantics are Gymnasium 1.x's ``SyncVectorEnv`` exactly: next-step autoreset
(``AutoresetMode.NEXT_STEP``: the step after a terminal or truncated one resets that sub-env
and returns its first observation with reward 0), ``reset(seed=s)`` seeds sub-env ``i``
with ``s + i``, and the infos are merged with the ``_key`` masks. Same seed and actions: the
same observations, rewards and flags as the sync vector env, bit for bit (tested).

    envs = disinfect_env.make_batched("DisinfectNav-v0", num_envs=16, minimal_info=True)

A sub-env's exception is raised in the caller: as itself for group 0, as ``RuntimeError``
with the worker's traceback for the others; every group answers first, so the env stays
usable. A worker process that dies closes the env (``RuntimeError``).
"""

from __future__ import annotations

import copy
import math
import multiprocessing as mp
import os
import pickle
import time
import traceback
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, concatenate, create_empty_array

__all__ = ["BatchedVectorEnv"]


class _Group:
    """A contiguous group of sub-envs stepped one after the other (next-step autoreset)."""

    def __init__(self, env_id: str, kwargs: dict, n: int) -> None:
        self.envs = [gym.make(env_id, **kwargs) for _ in range(n)]
        self.autoreset = np.zeros(n, dtype=bool)
        # a Box observation travels as one stacked array (one pickle, not one per env)
        self.stack = isinstance(self.envs[0].observation_space, gym.spaces.Box)

    def _pack(self, obs: list):
        return np.stack(obs) if self.stack else obs

    def reset(self, seeds: list, options: dict | None) -> tuple[list, list]:
        obs, infos = [], []
        for env, s in zip(self.envs, seeds, strict=True):
            o, info = env.reset(seed=s, options=options)
            obs.append(o)
            infos.append(info)
        self.autoreset[:] = False
        return self._pack(obs), infos

    def step(self, actions) -> tuple:
        n = len(self.envs)
        obs, infos = [], []
        rew = np.zeros(n, dtype=np.float64)
        term = np.zeros(n, dtype=bool)
        trunc = np.zeros(n, dtype=bool)
        for i, env in enumerate(self.envs):
            if self.autoreset[i]:
                o, info = env.reset()
            else:
                o, rew[i], term[i], trunc[i], info = env.step(actions[i])
            obs.append(o)
            infos.append(info)
        self.autoreset = term | trunc
        return self._pack(obs), rew, term, trunc, infos

    def call(self, name: str, args: tuple, kwargs: dict) -> list:
        out = []
        for env in self.envs:
            f = env.get_wrapper_attr(name)
            out.append(f(*args, **kwargs) if callable(f) else f)
        return out

    def set_attr(self, name: str, values: list) -> None:
        for env, v in zip(self.envs, values, strict=True):
            env.set_wrapper_attr(name, v)

    def close(self) -> None:
        for env in self.envs:
            env.close()


#: control words of a worker's shared block: the command, the step's status, the infos' size
_CMD, _STATUS, _INFO_LEN, _SEQ, _SEQ_DONE = 0, 1, 2, 3, 4
_STEP, _PIPE = 1, 2  # commands: a step from the shared block; a command waiting in the pipe
_OK, _ERROR, _INFO_IN_PIPE = 0, 1, 2  # statuses of a step
#: bytes for the pickled infos of a group's step; bigger infos travel through the pipe
INFO_BYTES = 1 << 16
#: seconds a side polls its semaphore before it blocks (module docstring)
SPIN_S = 0.005
#: the info value types ``VectorEnv._add_info`` stores in a plain array (numpy scalars too)
_PLAIN = frozenset((int, float, bool))


def shared_step_spaces(obs_space, act_space) -> bool:
    """Whether a step can travel through the shared block: a Box observation and a Box or
    Discrete action."""
    return (isinstance(obs_space, gym.spaces.Box)
            and isinstance(act_space, gym.spaces.Box | gym.spaces.Discrete))


class _Shared:
    """One worker's shared block: numpy views of the control words, the group's actions,
    observations, rewards, flags and pickled infos (one ``RawArray``, laid out here)."""

    def __init__(self, raw, n: int, obs_space, act_space) -> None:
        act_shape = () if isinstance(act_space, gym.spaces.Discrete) else act_space.shape
        parts = [("ctrl", (8,), np.int64), ("act", (n, *act_shape), act_space.dtype),
                 ("obs", (n, *obs_space.shape), obs_space.dtype),
                 ("rew", (n,), np.float64), ("term", (n,), np.bool_),
                 ("trunc", (n,), np.bool_), ("info", (INFO_BYTES,), np.uint8)]
        buf = np.frombuffer(raw, dtype=np.uint8) if raw is not None else None
        off = 0
        self.nbytes = 0
        for name, shape, dtype in parts:
            dt = np.dtype(dtype)
            off = -(-off // 8) * 8  # 8-byte aligned
            size = int(np.prod(shape, dtype=np.int64)) * dt.itemsize
            if buf is not None:
                setattr(self, name, buf[off:off + size].view(dt).reshape(shape))
            off += size
        self.nbytes = off

    @classmethod
    def size(cls, n: int, obs_space, act_space) -> int:
        return cls(None, n, obs_space, act_space).nbytes


def _acquire(sem, spin_s: float, alive) -> None:
    """Take ``sem``: poll it for ``spin_s`` seconds, then block in slices of 0.5 s, calling
    ``alive()`` between them (it raises when the other side is gone)."""
    if sem.acquire(False):
        return
    end = time.perf_counter() + spin_s
    while time.perf_counter() < end:
        if sem.acquire(False):
            return
    while not sem.acquire(timeout=0.5):
        alive()


def _worker(remote, parent, env_id: str, kwargs: dict, n: int, raw, go, done,
            spin_s: float) -> None:
    parent.close()
    group = None

    parent_proc = mp.parent_process()  # the creating process under fork, spawn, forkserver

    def parent_alive() -> None:
        if parent_proc is not None and not parent_proc.is_alive():
            raise EOFError  # the caller is gone: stop

    def serve() -> bool:
        """Answer the command waiting in the pipe; True once it was "close"."""
        cmd, data = remote.recv()
        if cmd == "close":
            group.close()
            remote.send(("ok", None))
            return True
        try:
            if cmd == "reset":
                remote.send(("ok", group.reset(*data)))
            elif cmd == "step":
                remote.send(("ok", group.step(data)))
            elif cmd == "call":
                remote.send(("ok", group.call(*data)))
            elif cmd == "set_attr":
                remote.send(("ok", group.set_attr(*data)))
            else:  # pragma: no cover - the driver sends only the commands above
                remote.send(("error", f"unknown command {cmd!r}"))
        except Exception:  # noqa: BLE001 - sent to the caller, which raises it
            remote.send(("error", traceback.format_exc()))
        return False

    try:
        group = _Group(env_id, kwargs, n)
        shared = None  # no shared block: every command through the pipe
        if raw is not None:
            e = group.envs[0]
            shared = _Shared(raw, n, e.observation_space, e.action_space)
        remote.send(("ok", None))
        if shared is None:  # every command through the pipe
            while not serve():
                pass
            return
        ctrl = shared.ctrl
        while True:
            _acquire(go, spin_s, parent_alive)
            if ctrl[_CMD] == _STEP:
                try:
                    obs, rew, term, trunc, infos = group.step(shared.act.copy())
                    shared.obs[...] = obs
                    shared.rew[...] = rew
                    shared.term[...] = term
                    shared.trunc[...] = trunc
                    blob = pickle.dumps(infos, protocol=pickle.HIGHEST_PROTOCOL)
                    if len(blob) <= INFO_BYTES:
                        shared.info[:len(blob)] = np.frombuffer(blob, np.uint8)
                        ctrl[_INFO_LEN] = len(blob)
                        ctrl[_STATUS] = _OK
                        late = None
                    else:
                        ctrl[_STATUS] = _INFO_IN_PIPE
                        late = ("ok", blob)
                except Exception:  # noqa: BLE001 - sent to the caller, which raises it
                    ctrl[_STATUS] = _ERROR
                    late = ("error", traceback.format_exc())
                # "done" first, then the pipe: the caller reads the pipe only after "done",
                # and a payload larger than the pipe's buffer would block this send
                done.release()
                ctrl[_SEQ_DONE] = ctrl[_SEQ]  # after "done": see BatchedVectorEnv._drain
                if late is not None:
                    remote.send(late)
            elif serve():  # a command in the pipe, answered through the pipe
                return
    except (EOFError, KeyboardInterrupt):
        if group is not None:
            try:
                group.close()
            except Exception:  # noqa: BLE001 - exiting anyway
                pass
    except Exception:  # noqa: BLE001 - building the envs failed
        try:
            remote.send(("error", traceback.format_exc()))
        except (BrokenPipeError, OSError):
            pass
    finally:
        remote.close()


class BatchedVectorEnv(VectorEnv):
    """``num_envs`` copies of ``gymnasium.make(env_id, **kwargs)`` stepped in ``num_workers``
    groups: group 0 in this process, the others in worker processes (module docstring).

    Args:
        env_id: a registered id, e.g. ``"DisinfectNav-v0"``.
        num_envs: sub-envs (>= 1).
        num_workers: groups, i.e. cores used (default ``min(num_envs, os.cpu_count())``);
            1 runs everything in this process (no worker process).
        context: the multiprocessing start method (None: the platform's default).
        spin_s: seconds each side polls for the other's answer before it blocks (module
            docstring); 0 blocks at once.
        **kwargs: passed to every ``gymnasium.make`` call.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, env_id: str, num_envs: int, num_workers: int | None = None,
                 context: str | None = None, spin_s: float = SPIN_S, **kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if num_workers is None:
            num_workers = min(num_envs, os.cpu_count() or 1)
        if (isinstance(num_workers, bool) or not isinstance(num_workers, int)
                or not 1 <= num_workers <= num_envs):
            raise ValueError(f"num_workers must be an integer in [1, num_envs={num_envs}], "
                             f"got {num_workers!r}")
        if (isinstance(spin_s, bool) or not isinstance(spin_s, int | float)
                or not 0 <= spin_s < math.inf):
            raise ValueError(f"spin_s must be a finite number >= 0, got {spin_s!r}")
        self.spin_s = float(spin_s)
        self.num_envs = num_envs
        self.num_workers = num_workers
        sizes = [num_envs // num_workers + (k < num_envs % num_workers)
                 for k in range(num_workers)]
        self._slices = []
        lo = 0
        for s in sizes:
            self._slices.append(slice(lo, lo + s))
            lo += s
        self._closed_workers = False
        self._remotes: list = []
        self._procs: list = []
        self._shared: list[_Shared] = []
        self._seq = 0  # shared steps sent
        self._go: list = []
        self._done: list = []
        self._local = _Group(env_id, kwargs, sizes[0])
        first = self._local.envs[0]
        use_shared = shared_step_spaces(first.observation_space, first.action_space)
        ctx = mp.get_context(context)
        try:
            for s in sizes[1:]:
                remote, child = ctx.Pipe()
                raw = go = done = None
                if use_shared:
                    raw = ctx.RawArray("b", _Shared.size(s, first.observation_space,
                                                         first.action_space))
                    go, done = ctx.Semaphore(0), ctx.Semaphore(0)
                    self._shared.append(_Shared(raw, s, first.observation_space,
                                                first.action_space))
                    self._go.append(go)
                    self._done.append(done)
                p = ctx.Process(target=_worker,
                                args=(child, remote, env_id, kwargs, s, raw, go, done,
                                      self.spin_s),
                                daemon=True)
                p.start()
                child.close()
                self._remotes.append(remote)
                self._procs.append(p)
            for r in self._remotes:
                status, payload = self._receive(r)
                if status == "error":
                    raise RuntimeError(f"a BatchedVectorEnv worker failed:\n{payload}")
        except BaseException:
            self.close()
            raise
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = first.render_mode
        self.spec = first.spec
        self.metadata = {**first.metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        self._obs = create_empty_array(self.single_observation_space, n=num_envs, fn=np.zeros)

    # ------------------------------------------------------------------ plumbing
    def _receive(self, remote) -> tuple[str, Any]:
        try:
            return remote.recv()
        except EOFError:
            self.close()
            raise RuntimeError("a BatchedVectorEnv worker process died") from None

    def _send(self, k: int, cmd: str, data: Any) -> None:
        """A command through worker ``k``'s pipe (woken through its semaphore if it has a
        shared block)."""
        if self._shared:  # wake the worker first: it then blocks in recv, so a payload
            self._shared[k].ctrl[_CMD] = _PIPE  # larger than the pipe's buffer cannot
            self._go[k].release()  # block this send while the worker waits for "go"
        self._remotes[k].send((cmd, data))

    def _drain(self, pending: list[int]) -> None:
        """After an interrupted shared step: wait for the workers still stepping and read
        what they sent through the pipe, so that the next step starts in step (a worker that
        died closes the env)."""
        for k in pending:
            try:
                ctrl = self._shared[k].ctrl
                # the worker marks the step done after releasing "done"; the token is then
                # taken here, unless the interrupted step took it already
                while ctrl[_SEQ_DONE] != self._seq:
                    if not self._procs[k].is_alive():
                        self.close()
                        return
                    time.sleep(0.001)
                self._done[k].acquire(False)
                if ctrl[_STATUS] in (_ERROR, _INFO_IN_PIPE):
                    self._remotes[k].recv()
            except BaseException:  # a second interrupt: the env cannot be trusted any more
                self.close()
                raise

    def _alive(self, k: int) -> None:
        if not self._procs[k].is_alive():
            self.close()
            raise RuntimeError("a BatchedVectorEnv worker process died")

    def _broadcast(self, cmd: str, per_worker: list, local) -> list:
        """Send each worker its part, run the local part meanwhile, gather in env order.
        Every worker's answer is read before an error is raised, so the pipes stay in step
        and the env stays usable after a failed call."""
        for k, data in enumerate(per_worker):
            self._send(k, cmd, data)
        local_error = None
        try:
            out = [local()]
        except Exception as e:  # noqa: BLE001 - raised below, after the workers answered
            local_error, out = e, [None]
        answers = [self._receive(r) for r in self._remotes]
        if local_error is not None:
            raise local_error
        for status, payload in answers:
            if status == "error":
                raise RuntimeError(f"a BatchedVectorEnv worker failed:\n{payload}")
            out.append(payload)
        return out

    def _gather(self, groups) -> None:
        """The groups' observations, in env order, into the batch buffer."""
        if self._local.stack:
            np.concatenate(list(groups), axis=0, out=self._obs)
        else:
            obs = [o for g in groups for o in g]
            self._obs = concatenate(self.single_observation_space, obs, self._obs)

    def _merge_infos(self, parts: list[list[dict]]) -> dict:
        """The sub-envs' infos merged as ``VectorEnv._add_info`` merges them, env by env; when
        every info has the same keys, in the same order, and only plain numbers (a
        ``minimal_info`` step), the same arrays and masks are built one key at a time."""
        flat = [info for infos_k in parts for info in infos_k]
        fast = self._merge_scalar_infos(flat)
        if fast is not None:
            return fast
        infos: dict = {}
        for i, info in enumerate(flat):
            infos = self._add_info(infos, info, i)
        return infos

    def _merge_scalar_infos(self, flat: list[dict]) -> dict | None:
        keys = tuple(flat[0])
        for info in flat:
            if tuple(info) != keys:
                return None
        out: dict = {}
        for k in keys:
            if k == "final_obs" or k.startswith("_"):  # _add_info's masks would collide
                return None
            values = [info[k] for info in flat]
            types = set(map(type, values))
            if not types <= _PLAIN and not all(t in _PLAIN or issubclass(t, np.number)
                                               for t in types):
                return None
            # the array _add_info makes (dtype of the first env's value), filled in env order
            out[k] = np.array(values, dtype=type(values[0]))
            out[f"_{k}"] = np.ones(self.num_envs, dtype=np.bool_)
        return out

    # ------------------------------------------------------------------ the API
    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset got {len(seeds)} seeds for {self.num_envs} envs")
        parts = self._broadcast(
            "reset", [(seeds[sl], options) for sl in self._slices[1:]],
            lambda: self._local.reset(seeds[self._slices[0]], options))
        self._gather(p[0] for p in parts)
        return copy.deepcopy(self._obs), self._merge_infos([p[1] for p in parts])

    def _step_shared(self, actions: np.ndarray):
        """A step through the shared blocks (module docstring). Every worker that was sent
        the step is answered before this returns or raises (an interrupt included), so the
        blocks and pipes stay in step."""
        pending = []
        try:
            self._seq += 1
            for k, sh in enumerate(self._shared):
                sh.act[...] = actions[self._slices[k + 1]]
                sh.ctrl[_CMD] = _STEP
                sh.ctrl[_SEQ] = self._seq
                self._go[k].release()
                pending.append(k)
            sl0 = self._slices[0]
            local_error = None
            try:
                obs0, rew0, term0, trunc0, infos0 = self._local.step(actions[sl0])
            except Exception as e:  # noqa: BLE001 - raised below, after the workers answered
                local_error = e
            n = self.num_envs
            rew = np.zeros(n, dtype=np.float64)
            term = np.zeros(n, dtype=bool)
            trunc = np.zeros(n, dtype=bool)
            parts, failures = [], []
            while pending:
                k = pending[0]
                sh = self._shared[k]
                _acquire(self._done[k], self.spin_s, lambda k=k: self._alive(k))
                pending.pop(0)
                status, sl = sh.ctrl[_STATUS], self._slices[k + 1]
                if status == _ERROR:
                    failures.append(self._receive(self._remotes[k])[1])
                    continue
                if status == _INFO_IN_PIPE:
                    parts.append(pickle.loads(self._receive(self._remotes[k])[1]))
                else:
                    parts.append(pickle.loads(sh.info[:sh.ctrl[_INFO_LEN]].tobytes()))
                self._obs[sl] = sh.obs
                rew[sl], term[sl], trunc[sl] = sh.rew, sh.term, sh.trunc
        except BaseException:
            self._drain(pending)
            raise
        if local_error is not None:
            raise local_error
        if failures:
            raise RuntimeError(f"a BatchedVectorEnv worker failed:\n{failures[0]}")
        self._obs[sl0] = obs0
        rew[sl0], term[sl0], trunc[sl0] = rew0, term0, trunc0
        return (self._obs.copy(), rew, term, trunc, self._merge_infos([infos0, *parts]))

    def step(self, actions):
        actions = np.asarray(actions) if not isinstance(actions, tuple | dict) else actions
        # the shared path only for actions the block holds exactly (others: the pipe, so a
        # sub-env sees what SyncVectorEnv would give it and raises its own errors)
        if (self._shared and isinstance(actions, np.ndarray)
                and actions.dtype == self._shared[0].act.dtype
                and actions.shape == self.action_space.shape):
            return self._step_shared(actions)
        parts = self._broadcast(
            "step", [actions[sl] for sl in self._slices[1:]],
            lambda: self._local.step(actions[self._slices[0]]))
        self._gather(p[0] for p in parts)
        rew = np.concatenate([p[1] for p in parts])
        term = np.concatenate([p[2] for p in parts])
        trunc = np.concatenate([p[3] for p in parts])
        return (copy.deepcopy(self._obs), rew, term, trunc,
                self._merge_infos([p[4] for p in parts]))

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple:
        """``name`` on every sub-env (a method is called, an attribute read), in env order."""
        parts = self._broadcast("call", [(name, args, kwargs)] * len(self._remotes),
                                lambda: self._local.call(name, args, kwargs))
        return tuple(x for p in parts for x in p)

    def get_attr(self, name: str) -> tuple:
        return self.call(name)

    def set_attr(self, name: str, values: Any) -> None:
        if not isinstance(values, list | tuple):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr got {len(values)} values for {self.num_envs} envs")
        self._broadcast("set_attr", [(name, list(values[sl])) for sl in self._slices[1:]],
                        lambda: self._local.set_attr(name, list(values[self._slices[0]])))

    def render(self):
        return self.call("render")

    def close_extras(self, **kwargs: Any) -> None:
        if self._closed_workers:
            return
        self._closed_workers = True
        for k in range(len(self._remotes)):
            try:
                self._send(k, "close", None)
            except (BrokenPipeError, OSError, ValueError):
                pass
        for r in self._remotes:
            try:
                if r.poll(5):
                    r.recv()
            except (EOFError, OSError):
                pass
            r.close()
        for p in self._procs:
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()
        if getattr(self, "_local", None) is not None:
            self._local.close()


