"""Tabular Q-learning on the grid MDP (paper Sec. 4.2, Table 2 comparator).

Reference: Watkins & Dayan (1992), "Q-learning"; Sutton & Barto (2018), Sec. 6.5.

MDP
---
* States: the usable free cells (farther than ``clearance`` from every obstacle at their
  centre; all free cells when clearance < 0.5).
* Actions: the 8 king moves between cell centres. A move is allowed iff the segment between
  the two centres is collision-free under the geometry rule (docs/design.md); for clearance < 0.5
  that is exactly "target free and, for a diagonal, both side cells free" (no corner
  cutting), which is what is used then (a diagonal past a blocked side cell touches its
  corner; any other move between free centres stays 0.5 away from every obstacle); larger
  clearances test the segments with :func:`disinfect_env.geometry.segments_free`.
* Dynamics: deterministic. A blocked move leaves the agent where it is.
* Reward: ``-length`` of the move (1 or sqrt 2); a blocked move ``-collision_penalty``;
  entering the goal cell adds ``goal_reward`` and ends the episode. Episodes start at the
  start cell and are truncated after ``max_steps`` (bootstrapping through the cut).

Learning
--------
    Q(s, a) <- Q(s, a) + alpha * (r + gamma * max_a' Q(s', a') - Q(s, a))
(no bootstrap at the goal), epsilon-greedy behaviour with ties broken at random,
``epsilon_k = max(epsilon_min, epsilon_0 * epsilon_decay^k)`` in episode k. Defaults:
``alpha = 1`` (exact for deterministic dynamics), ``gamma = 1`` (undiscounted episodic
task: the values converge to minus the shortest 8-connected path length, so the greedy path
is a shortest grid path), ``Q`` initialised optimistically to ``q_init = goal_reward``
(every true value is below it, so untried actions get tried).

The training loop is numba-compiled; its random numbers come from a SplitMix64 stream seeded
by one draw from the planner's ``numpy.random.Generator`` (bit-reproducible).

Planning
--------
``plan()`` trains ``episodes`` episodes, then follows the greedy policy (ties broken by
action order) from the start cell: start point -> cell centres -> goal point. If the greedy
walk revisits a cell, hits a blocked move or does not reach the goal cell, training
continues for another ``episodes`` episodes, at most ``max_rounds`` rounds; then
:class:`~agents.base.NoPathError`. An unreachable goal (``grid.is_reachable``, clearance
< 0.5) is a NoPathError at once. With an off-centre start or goal and clearance > 0 the
first or last segment may collide; that is a NoPathError too.

``info``: ``episodes`` (trained), ``steps`` (total environment steps), ``returns`` (return
of each episode, the learning curve), ``episode_steps``, ``rounds``.

A tabular agent acting in ``DisinfectNavDiscrete-v0`` is not provided here (that env's
action set is the env's concern); this planner's greedy path is what the runner tracks.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from agents.base import BasePlanner, NoPathError, register
from disinfect_env.checks import check_int, check_real
from disinfect_env.geometry import points_distance, segments_free
from disinfect_env.maps import GridMap, Point

__all__ = ["QLearningPlanner", "grid_mdp", "train_q", "greedy_walk"]

# action order: E, N, W, S, NE, NW, SW, SE as (drow, dcol)
MOVES = np.array(
    [(0, 1), (1, 0), (0, -1), (-1, 0), (1, 1), (1, -1), (-1, -1), (-1, 1)], dtype=np.int64
)
MOVE_LENGTH = np.hypot(MOVES[:, 0], MOVES[:, 1]).astype(float)

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


@njit(cache=True, inline="always")
def _splitmix(state: np.uint64) -> tuple[np.uint64, float]:
    state = state + _GOLDEN
    z = state
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    z = z ^ (z >> np.uint64(31))
    return state, float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def _train(Q, nxt, move_len, start, goal, episodes, max_steps, alpha, gamma, eps0, eps_min,
           eps_decay, eps_k0, collision_penalty, goal_reward, seed, returns, ep_steps):
    """Q-learning episodes in place; returns (total steps, rng state)."""
    state = np.uint64(seed)
    n_act = Q.shape[1]
    total = 0
    for ep in range(episodes):
        eps = max(eps_min, eps0 * eps_decay ** (eps_k0 + ep))
        s = start
        G = 0.0
        t = 0
        while t < max_steps:
            t += 1
            state, u = _splitmix(state)
            if u < eps:
                state, u = _splitmix(state)
                a = min(int(u * n_act), n_act - 1)
            else:
                best = Q[s, 0]
                for b in range(1, n_act):
                    if Q[s, b] > best:
                        best = Q[s, b]
                n_best = 0
                for b in range(n_act):
                    if Q[s, b] == best:
                        n_best += 1
                state, u = _splitmix(state)
                pick = min(int(u * n_best), n_best - 1)
                a = 0
                for b in range(n_act):
                    if Q[s, b] == best:
                        if pick == 0:
                            a = b
                            break
                        pick -= 1
            s2 = nxt[s, a]
            done = False
            if s2 < 0:
                r = -collision_penalty
                s2 = s
            else:
                r = -move_len[a]
                if s2 == goal:
                    r += goal_reward
                    done = True
            if done:
                target = r
            else:
                m = Q[s2, 0]
                for b in range(1, n_act):
                    if Q[s2, b] > m:
                        m = Q[s2, b]
                target = r + gamma * m
            Q[s, a] += alpha * (target - Q[s, a])
            G += r
            s = s2
            if done:
                break
        returns[ep] = G
        ep_steps[ep] = t
        total += t
    return total


_WARM = False


def _warmup() -> None:
    """Load (or compile) the numba training loop once per process, outside plan()."""
    global _WARM
    if not _WARM:
        nxt = np.array([[1, -1, -1, -1, -1, -1, -1, -1], [-1, -1, 0, -1, -1, -1, -1, -1]])
        train_q(nxt, 0, 1, 1, max_steps=2)
        _WARM = True


def grid_mdp(grid: GridMap, clearance: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(cells (K, 2) of usable (row, col), nxt (K, 8) next state index or -1 if blocked)."""
    cells = grid.free_cells()
    if clearance > 0 and len(cells):
        centres = grid.free_centers()
        cells = cells[points_distance(centres, grid.boxes) > clearance]
    H, W = grid.shape
    index = np.full((H, W), -1, dtype=np.int64)
    index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
    r2 = cells[:, None, 0] + MOVES[None, :, 0]
    c2 = cells[:, None, 1] + MOVES[None, :, 1]
    inside = (r2 >= 0) & (r2 < H) & (c2 >= 0) & (c2 < W)
    rr = np.clip(r2, 0, H - 1)
    cc = np.clip(c2, 0, W - 1)
    nxt = np.where(inside, index[rr, cc], -1)
    if clearance < 0.5:
        free = grid.occupancy == 0
        side_r = free[rr, np.clip(cells[:, None, 1], 0, W - 1)]  # (r + dr, c)
        side_c = free[np.clip(cells[:, None, 0], 0, H - 1), cc]  # (r, c + dc)
        diag = (MOVES[:, 0] != 0) & (MOVES[:, 1] != 0)
        nxt = np.where(diag[None, :] & ~(side_r & side_c), -1, nxt)
    else:
        k, a = np.nonzero(nxt >= 0)
        if len(k):
            p0 = np.column_stack([cells[k, 1] + 0.5, cells[k, 0] + 0.5])
            p1 = p0 + MOVES[a][:, ::-1]
            ok = segments_free(p0, p1, grid.boxes, clearance)
            nxt[k[~ok], a[~ok]] = -1
    return cells, nxt


def train_q(
    nxt: np.ndarray,
    start: int,
    goal: int,
    episodes: int,
    *,
    Q: np.ndarray | None = None,
    episode_offset: int = 0,
    max_steps: int = 1000,
    alpha: float = 1.0,
    gamma: float = 1.0,
    epsilon: float = 1.0,
    epsilon_min: float = 0.05,
    epsilon_decay: float = 0.99,
    collision_penalty: float = 2.0,
    goal_reward: float = 0.0,
    q_init: float | None = None,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Train (or continue training) a Q table; returns (Q, returns, episode_steps, steps)."""
    if Q is None:
        Q = np.full(nxt.shape, goal_reward if q_init is None else q_init, dtype=float)
    returns = np.zeros(episodes)
    ep_steps = np.zeros(episodes, dtype=np.int64)
    steps = _train(Q, np.ascontiguousarray(nxt, dtype=np.int64), MOVE_LENGTH, int(start),
                   int(goal), int(episodes), int(max_steps), float(alpha), float(gamma),
                   float(epsilon), float(epsilon_min), float(epsilon_decay),
                   int(episode_offset), float(collision_penalty), float(goal_reward),
                   np.uint64(seed), returns, ep_steps)
    return Q, returns, ep_steps, int(steps)


def greedy_walk(Q: np.ndarray, nxt: np.ndarray, start: int, goal: int) -> list[int] | None:
    """States visited by the greedy policy from start to goal, or None if it loops/blocks."""
    path = [start]
    seen = {start}
    s = start
    while s != goal:
        a = int(np.argmax(Q[s]))
        s = int(nxt[s, a])
        if s < 0 or s in seen:
            return None
        seen.add(s)
        path.append(s)
    return path


@register("q-learning")
class QLearningPlanner(BasePlanner):
    """Tabular Q-learning on the 8-connected grid; the plan is the greedy path."""

    grid_based = True

    def __init__(
        self,
        *,
        seed: int | None = None,
        clearance: float = 0.0,
        episodes: int = 1000,
        max_steps: int | None = None,
        alpha: float = 1.0,
        gamma: float = 1.0,
        epsilon: float = 1.0,
        epsilon_min: float = 0.05,
        epsilon_decay: float = 0.98,
        collision_penalty: float = 2.0,
        goal_reward: float = 10.0,
        q_init: float | None = None,
        max_rounds: int = 5,
    ) -> None:
        super().__init__(seed=seed, clearance=clearance)
        self.episodes = check_int("episodes", episodes, 1)
        self.max_steps = None if max_steps is None else check_int("max_steps", max_steps, 1)
        self.alpha = check_real("alpha", alpha, 0.0, 1.0, lo_open=True)
        self.gamma = check_real("gamma", gamma, 0.0, 1.0, lo_open=True)
        self.epsilon = check_real("epsilon", epsilon, 0.0, 1.0)
        self.epsilon_min = check_real("epsilon_min", epsilon_min, 0.0, self.epsilon)
        self.epsilon_decay = check_real("epsilon_decay", epsilon_decay, 0.0, 1.0, lo_open=True)
        self.collision_penalty = check_real("collision_penalty", collision_penalty, 0.0)
        self.goal_reward = check_real("goal_reward", goal_reward)
        self.q_init = None if q_init is None else check_real("q_init", q_init)
        self.max_rounds = check_int("max_rounds", max_rounds, 1)
        _warmup()

    def _plan(
        self, grid: GridMap, start: Point, goal: Point, rng: np.random.Generator
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if start == goal:
            return np.array([start, goal], dtype=float), {
                "episodes": 0, "steps": 0, "returns": [], "episode_steps": [], "rounds": 0,
            }
        if self.clearance < 0.5 and not grid.is_reachable(start, goal):
            raise NoPathError(f"{self.name}: the goal is not reachable from the start")
        cells, nxt = grid_mdp(grid, self.clearance)
        index = {(int(r), int(c)): i for i, (r, c) in enumerate(cells)}
        s0 = index.get(grid.cell_of(start))
        g0 = index.get(grid.cell_of(goal))
        if s0 is None or g0 is None:
            raise NoPathError(f"{self.name}: start or goal cell centre unusable at this clearance")
        max_steps = self.max_steps if self.max_steps is not None else 4 * len(cells)
        seed = int(rng.integers(0, 2**63 - 1))
        Q = None
        returns, ep_steps = [], []
        steps = 0
        walk = None
        rounds = 0
        while rounds < self.max_rounds:
            Q, ret, eps_, st = train_q(
                nxt, s0, g0, self.episodes, Q=Q, episode_offset=rounds * self.episodes,
                max_steps=max_steps, alpha=self.alpha, gamma=self.gamma,
                epsilon=self.epsilon, epsilon_min=self.epsilon_min,
                epsilon_decay=self.epsilon_decay, collision_penalty=self.collision_penalty,
                goal_reward=self.goal_reward, q_init=self.q_init, seed=seed + rounds,
            )
            rounds += 1
            returns.extend(ret.tolist())
            ep_steps.extend(eps_.tolist())
            steps += st
            walk = greedy_walk(Q, nxt, s0, g0)
            if walk is not None:
                break
        info: dict[str, Any] = {
            "episodes": len(returns),
            "steps": steps,
            "returns": returns,
            "episode_steps": ep_steps,
            "rounds": rounds,
        }
        if walk is None:
            raise NoPathError(
                f"{self.name}: the greedy policy does not reach the goal after "
                f"{len(returns)} episodes"
            )
        centres = np.column_stack([cells[walk, 1] + 0.5, cells[walk, 0] + 0.5]).astype(float)
        pts = np.vstack([start, centres, goal])
        keep = np.ones(len(pts), dtype=bool)
        keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
        pts = pts[keep]
        if len(pts) < 2:
            pts = np.vstack([pts, pts])
        ends = segments_free(pts[[0, -2]], pts[[1, -1]], grid.boxes, self.clearance)
        if not ends.all():
            raise NoPathError(
                f"{self.name}: the segment from the start to its cell centre, or from the goal "
                "cell centre to the goal, collides at this clearance"
            )
        return pts, info
