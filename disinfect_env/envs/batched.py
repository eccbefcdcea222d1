"""``BatchedVectorEnv``: a Gymnasium vector env that steps its sub-envs in groups, one group
per CPU core, with one message per group and step instead of one per env.

Gymnasium's ``AsyncVectorEnv`` runs one process per sub-env and exchanges a message with
each on every step; with more envs than cores the processes take turns on the cores and the
messages cost more than a small env's step. Here the ``num_envs`` sub-envs are split into
``num_workers`` contiguous groups (default: one per core, at most one per env); group 0 is
stepped in the calling process while the other groups step in worker processes, so a step
costs one round trip per worker process and the caller's core is not idle while it waits.
That round trip still costs about 0.4 ms on a 2-core machine, several paper20 steps: on small
maps one process (``make_vec``'s sync mode) is faster (bench/vector_throughput.py).

The sub-envs are built with ``gymnasium.make(env_id, **kwargs)`` (the registered wrappers
included), so they are the envs ``make_vec(..., vectorization_mode="sync")`` builds.
Semantics are Gymnasium 1.x's ``SyncVectorEnv`` exactly: next-step autoreset
(``AutoresetMode.NEXT_STEP``: the step after a terminal or truncated one resets that sub-env
and returns its first observation with reward 0), ``reset(seed=s)`` seeds sub-env ``i``
with ``s + i``, and the infos are merged with the ``_key`` masks. Same seed and actions: the
same observations, rewards and flags as the sync vector env, bit for bit (tested).

    envs = disinfect_env.make_batched("DisinfectNav-v0", num_envs=8, minimal_info=True)

A sub-env's exception is raised in the caller: as itself for group 0, as ``RuntimeError``
with the worker's traceback for the others; every group answers first, so the env stays
usable. A worker process that dies closes the env (``RuntimeError``).
"""

from __future__ import annotations

import copy
import multiprocessing as mp
import os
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


def _worker(remote, parent, env_id: str, kwargs: dict, n: int) -> None:
    parent.close()
    group = None
    try:
        group = _Group(env_id, kwargs, n)
        remote.send(("ok", None))
        while True:
            cmd, data = remote.recv()
            try:
                if cmd == "step":
                    remote.send(("ok", group.step(data)))
                elif cmd == "reset":
                    remote.send(("ok", group.reset(*data)))
                elif cmd == "call":
                    remote.send(("ok", group.call(*data)))
                elif cmd == "set_attr":
                    remote.send(("ok", group.set_attr(*data)))
                elif cmd == "close":
                    group.close()
                    remote.send(("ok", None))
                    return
                else:  # pragma: no cover - the driver sends only the commands above
                    remote.send(("error", f"unknown command {cmd!r}"))
            except Exception:  # noqa: BLE001 - sent to the caller, which raises it
                remote.send(("error", traceback.format_exc()))
    except (EOFError, KeyboardInterrupt):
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
        **kwargs: passed to every ``gymnasium.make`` call.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, env_id: str, num_envs: int, num_workers: int | None = None,
                 context: str | None = None, **kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if num_workers is None:
            num_workers = min(num_envs, os.cpu_count() or 1)
        if (isinstance(num_workers, bool) or not isinstance(num_workers, int)
                or not 1 <= num_workers <= num_envs):
            raise ValueError(f"num_workers must be an integer in [1, num_envs={num_envs}], "
                             f"got {num_workers!r}")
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
        self._local = _Group(env_id, kwargs, sizes[0])
        ctx = mp.get_context(context)
        try:
            for s in sizes[1:]:
                remote, child = ctx.Pipe()
                p = ctx.Process(target=_worker, args=(child, remote, env_id, kwargs, s),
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
        first = self._local.envs[0]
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

    def _broadcast(self, cmd: str, per_worker: list, local) -> list:
        """Send each worker its part, run the local part meanwhile, gather in env order.
        Every worker's answer is read before an error is raised, so the pipes stay in step
        and the env stays usable after a failed call."""
        for r, data in zip(self._remotes, per_worker, strict=True):
            r.send((cmd, data))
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
        infos: dict = {}
        i = 0
        for infos_k in parts:
            for info in infos_k:
                infos = self._add_info(infos, info, i)
                i += 1
        return infos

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

    def step(self, actions):
        actions = np.asarray(actions) if not isinstance(actions, tuple | dict) else actions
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
        for r in self._remotes:
            try:
                r.send(("close", None))
            except (BrokenPipeError, OSError):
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


