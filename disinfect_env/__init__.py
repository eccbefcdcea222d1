"""disinfect-nav simulation: grid maps, a pymunk world with lidar, a UV-C dose model and
Gymnasium environments. Importing the package registers the environments (every one in
``REGISTERED_IDS``):

* ``DisinfectNav-v0``: continuous (v, omega) actions in [-1, 1]^2.
* ``DisinfectNavDiscrete-v0``: a small discrete action set (with ``reverse``).
* ``DisinfectRoom-v0``: the whole-room mission (no goal: bring every reachable obstacle face
  to the target dose), :class:`disinfect_env.envs.room.DisinfectRoomEnv`.
* ``DisinfectRoom-v1``: the same mission for learners (``guidance=True``): the observation
  adds the way to the next viewpoint with work left, the room coverage and that viewpoint's
  deficit; the reward pays 100 for a full room plus 50 on completion.
* Tasks by difficulty, ``DisinfectNav-v0`` with random start/goal and a train/test seed split
  (:mod:`disinfect_env.tasks`): a new generated map per reset in
  ``DisinfectNav-Blocks-v0``, ``DisinfectNav-Maze-v0``, ``DisinfectNav-Rooms-v0``,
  ``DisinfectNav-Ward-v0``; a built-in map in ``DisinfectNav-Paper20-v0``,
  ``DisinfectNav-Rooms30-v0``, ``DisinfectNav-Ward200-v0``.

The environments live in :mod:`disinfect_env.envs`, the maps in :mod:`disinfect_env.maps` and
the dose model in :mod:`disinfect_env.disinfection`. Every id is also reachable as
``gymnasium.make("disinfect_env:DisinfectNav-v0")``. The navigation env truncates its own
episodes at a map-sized horizon that ``env.spec.max_episode_steps`` reports;
``gymnasium.make(id, max_episode_steps=N)`` changes it to N in either direction (the
``TimeLimitSync`` wrapper registered with each navigation id passes N to the env).
:func:`make_batched` is a vector env that steps its sub-envs in one group per core, a step
handed to each worker through shared memory (:mod:`disinfect_env.envs.batched`): with 16
envs on 2 cores 1.2-1.9x one env's steps/s, 0.86-0.96 of what two independent processes get
on the same machine (docs/environments.md).
"""

from gymnasium.envs.registration import WrapperSpec, register, registry

__version__ = "0.1.0"

from disinfect_env.tasks import ROOM_V1_REWARD, TASKS

_ENVS = {
    "DisinfectNav-v0": {"discrete": False},
    "DisinfectNavDiscrete-v0": {"discrete": True},
    **{k: {"discrete": False, **v} for k, v in TASKS.items()},
}
_SYNC = WrapperSpec("TimeLimitSync", "disinfect_env.envs.wrappers:TimeLimitSync", {})

for _id, _kwargs in _ENVS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="disinfect_env.envs.nav:DisinfectNavEnv",
            max_episode_steps=None,
            kwargs=_kwargs,
            additional_wrappers=(_SYNC,),
        )

if "DisinfectRoom-v0" not in registry:  # whole-room mission (disinfect_env.envs.room)
    register(id="DisinfectRoom-v0", entry_point="disinfect_env.envs.room:DisinfectRoomEnv")
if "DisinfectRoom-v1" not in registry:
    register(id="DisinfectRoom-v1", entry_point="disinfect_env.envs.room:DisinfectRoomEnv",
             kwargs={"guidance": True, "reward": dict(ROOM_V1_REWARD)})

#: every id this package registers
REGISTERED_IDS = (*_ENVS, "DisinfectRoom-v0", "DisinfectRoom-v1")



def make_batched(env_id: str, num_envs: int, num_workers: int | None = None, **kwargs):
    """A vector env of ``gymnasium.make(env_id, **kwargs)`` stepped in one group of sub-envs
    per core (:class:`disinfect_env.envs.batched.BatchedVectorEnv`; imported when called, so
    importing the package stays light)."""
    from disinfect_env.envs.batched import BatchedVectorEnv

    return BatchedVectorEnv(env_id, num_envs, num_workers, **kwargs)


__all__ = ["REGISTERED_IDS", "__version__", "make_batched"]
