"""Registered tasks by difficulty, and their train/test seed split.

Each id is ``DisinfectNav-v0`` with fixed keyword arguments (``gymnasium.make(id, **kw)``
overrides them):

=============================  ==========================================================
id                             task
=============================  ==========================================================
``DisinfectNav-Blocks-v0``     a new ``random_blocks`` map (20 x 20 cells of 1 m, 25 %
                               blocks) and a random start/goal on every reset
``DisinfectNav-Maze-v0``       a new ``maze`` (21 x 21, one-cell corridors) per reset
``DisinfectNav-Rooms-v0``      a new ``rooms`` map (30 x 30, rooms of 10 joined by doors,
                               furniture) per reset
``DisinfectNav-Ward-v0``       a new ``ward`` (a hospital ward, 200 x 200 cells of 0.1 m)
                               per reset
``DisinfectNav-Paper20-v0``    the built-in ``paper20`` map, random start/goal per reset
``DisinfectNav-Rooms30-v0``    the built-in ``rooms30``, random start/goal per reset
``DisinfectNav-Ward200-v0``    the built-in ``ward200``, random start/goal per reset
=============================  ==========================================================

The generated maps are those of :data:`disinfect_env.maps.GENERATORS` at their default sizes,
the maps the PPO generalist trains on; the start and goal are free cell centres at least a
third of the map diagonal apart, the heading uniform; the horizon is the env's default for
random tasks (4x the time of half the map's height + width at v_max: 1600 steps on blocks
and ward, 1680 on the maze, 2400 on rooms). Difficulty grows from blocks (open, short
detours) through the maze (long corridors) and rooms (doors) to the ward (0.1 m cells:
narrow gaps at the robot's scale).

Train/test split (``seed_split``, an env option): every map, start and goal comes from the
env's ``np_random``, seeded by ``reset(seed=s)``. These ids are registered with
``seed_split="train"``: ``s`` must lie in ``[0, 2**31)`` and seeds the generator as given.
``gymnasium.make(id, seed_split="test")`` gives the held-out tasks: the same ``s`` in
``[0, 2**31)`` seeds the generator with ``2**31 + s``, so test episodes come from seeds no
training run of the train split can use (task ``k`` of a test set is ``reset(seed=k)``). An
unseeded reset continues the stream of the last seeded one, as in Gymnasium. ``seed_split``
None (``DisinfectNav-v0``'s default) applies no rule.
"""

from __future__ import annotations

#: the first seed of the test split's generator seeds; train seeds lie below it
TEST_SPLIT_OFFSET = 2**31
SEED_SPLITS = ("train", "test")

#: id -> DisinfectNav-v0 keyword arguments
#: DisinfectRoom-v1's reward weights (RewardConfig overrides): a full room's sufficiency is
#: worth 100, completing it 50 more, against 2 per contact and 0.1 per second
ROOM_V1_REWARD = {"coverage": 100.0, "goal": 50.0}

TASKS: dict[str, dict] = {
    "DisinfectNav-Blocks-v0": {"random_maps": "blocks"},
    "DisinfectNav-Maze-v0": {"random_maps": "maze"},
    "DisinfectNav-Rooms-v0": {"random_maps": "rooms"},
    "DisinfectNav-Ward-v0": {"random_maps": "ward"},
    "DisinfectNav-Paper20-v0": {"map_name": "paper20"},
    "DisinfectNav-Rooms30-v0": {"map_name": "rooms30"},
    "DisinfectNav-Ward200-v0": {"map_name": "ward200"},
}
for _kw in TASKS.values():
    _kw.update(random_start_goal=True, seed_split="train")


def split_seed(seed: int | None, split: str | None) -> int | None:
    """The generator seed of ``reset(seed=seed)`` under ``split`` (module docstring); a seed
    outside ``[0, 2**31)`` under a split is a ValueError naming ``seed``."""
    if split is None or seed is None:
        return seed
    if not 0 <= seed < TEST_SPLIT_OFFSET:
        raise ValueError(f"seed must lie in [0, 2**31) with seed_split={split!r}, got {seed}")
    return seed + TEST_SPLIT_OFFSET if split == "test" else seed
