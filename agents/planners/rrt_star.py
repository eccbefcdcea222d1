"""``rrt*``: RRT* (Karaman & Frazzoli 2011).

RRT* (Karaman & Frazzoli 2011)
------------------------------
Each iteration samples a free point (the goal itself with probability ``goal_bias``), steers
from the nearest node by at most ``step`` (eta), and if the segment is free inserts the new
node with the parent that minimises its cost among the nodes within

    r_n = min(gamma * sqrt(log n / n), step)

(``n`` = tree size; ``gamma`` defaults to 1.1 times the bound
``gamma* = sqrt(3 * mu_free / pi)`` of Karaman & Frazzoli for d = 2, ``mu_free`` = free area),
then rewires every node of that ball through it when that is shorter (costs propagate to the
subtree). Nodes within ``goal_radius`` (default ``step``) of the goal that see it are goal
candidates; the path is the tree path to the best candidate plus the exact segment to the
goal, shortcut by line of sight (``shortcut=True``, the default; ``shortcut=False`` returns
the tree path raw; ``info["tree_cost"]`` is the tree path's length either way). The run
does not stop at the first solution: it always spends ``max_iter`` iterations
improving (default :func:`default_iterations`: 8 per free cell on small maps, 2 per free
cell beyond, at least 3000; on maps finer than 0.1 m the cells counted and ``step`` are
those of the same floor at 0.1 m, :func:`agents.planners.sampling.free_at_ref`, so a 0.03 m
building plans in seconds, not in a tree of 3 cm steps). ``step`` defaults to one cell
(0.1 m on finer maps). The loop runs in numba (the random samples are drawn
beforehand from the planner's Generator, so runs are bit-reproducible). Nearest neighbour
and the rewiring ball come from a bucket grid of the tree's nodes (bucket side = ``step``,
at least the ball radius) with the tie-breaking of a linear scan, so the tree is the one a
brute-force scan builds.

Budgets, failure and shortcutting: :mod:`agents.planners.sampling`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agents.base import BasePlanner, NoPathError, register
from agents.planners.sampling import (
    MARGIN,
    REF_CELL_M,
    _Clock,
    _dedupe,
    _free_area,
    _index,
    _rrt_extend,
    _sample_free,
    _seg_clear,
    _warmup,
    default_iterations,
    free_at_ref,
    shortcut_path,
)
from disinfect_env.checks import check_bool, check_int, check_positive, check_real, optional
from disinfect_env.maps import GridMap, Point

__all__ = ["RRTStarPlanner"]


# --------------------------------------------------------------------------- RRT*
#: RRT* iterations per compiled call: the wall-clock budget and Ctrl-C act between chunks
_CHUNK = 4096


@register("rrt*")
class RRTStarPlanner(BasePlanner):
    """RRT* with goal bias, choose-parent and rewiring in a shrinking ball."""

    grid_based = False

    def __init__(
        self,
        *,
        seed: int | None = None,
        clearance: float = 0.0,
        max_iter: int | None = None,
        step: float | None = None,
        goal_bias: float = 0.05,
        gamma: float | None = None,
        goal_radius: float | None = None,
        shortcut: bool = True,
        max_extensions: int = 6,
        time_limit_s: float | None = 60.0,
    ) -> None:
        super().__init__(seed=seed, clearance=clearance)
        self.max_iter = None if max_iter is None else check_int("max_iter", max_iter, 1)
        self.step = optional(check_positive)("step", step)
        self.goal_bias = check_real("goal_bias", goal_bias, 0.0, 1.0, hi_open=True)
        self.gamma = optional(check_positive)("gamma", gamma)
        self.goal_radius = optional(check_positive)("goal_radius", goal_radius)
        self.shortcut = check_bool("shortcut", shortcut)
        self.max_extensions = check_int("max_extensions", max_extensions, 0)
        self.time_limit_s = optional(check_positive)("time_limit_s", time_limit_s)
        _warmup()

    def _plan(
        self, grid: GridMap, start: Point, goal: Point, rng: np.random.Generator
    ) -> tuple[np.ndarray, dict[str, Any]]:
        clock = _Clock(self.name, self.time_limit_s)
        # world units; default 1 cell, and 0.1 m on finer maps (the tree of that floor at 0.1 m)
        step = (max(1.0, REF_CELL_M / float(grid.cell_size)) if self.step is None
                else self.step)
        thr = self.clearance + MARGIN
        idx = _index(grid, thr)
        W, H = grid.width, grid.height
        gamma = (1.1 * math.sqrt(3.0 * _free_area(grid) / math.pi)
                 if self.gamma is None else self.gamma)
        goal_r = step if self.goal_radius is None else self.goal_radius
        gx, gy = float(goal[0]), float(goal[1])
        # bucket grid of the tree's nodes, buckets no smaller than the rewiring ball (<= step)
        cs = max(step, 1e-9)
        nbx = int(math.floor(W / cs)) + 1
        nby = int(math.floor(H / cs)) + 1
        if nbx * nby > 4 * W * H + 16:  # tiny steps: coarser buckets (correct at any size)
            cs = math.sqrt(W * H / (4.0 * W * H + 16)) * max(W, H)
            nbx = int(math.floor(W / cs)) + 1
            nby = int(math.floor(H / cs)) + 1
        head = np.full(nbx * nby, -1, dtype=np.int64)
        cap = 1
        nodes = np.zeros((cap, 2))
        nodes[0] = start
        parent = np.full(cap, -1, dtype=np.int64)
        cost = np.zeros(cap)
        child_head = np.full(cap, -1, dtype=np.int64)
        child_next = np.full(cap, -1, dtype=np.int64)
        nxt = np.full(cap, -1, dtype=np.int64)
        bi = min(max(int(math.floor(start[0] / cs)), 0), nbx - 1)
        bj = min(max(int(math.floor(start[1] / cs)), 0), nby - 1)
        head[bj * nbx + bi] = 0
        cand = np.zeros(cap, dtype=np.int64)
        dgoal = np.zeros(cap)
        n, n_cand = 1, 0
        if math.hypot(gx - start[0], gy - start[1]) <= goal_r and _seg_clear(
            start[0], start[1], gx, gy, idx, thr
        ):
            cand[0] = 0
            dgoal[0] = math.hypot(gx - start[0], gy - start[1])
            n_cand = 1
        curves = []
        done = 0
        n_free = free_at_ref(grid)  # the free cells, or of the floor at 0.1 m on finer maps
        budget = self.max_iter if self.max_iter is not None else default_iterations(n_free)
        extensions = 0
        while True:
            m = budget - done
            flags = rng.random(m) < self.goal_bias
            samples = _sample_free(rng, m, W, H, idx, thr)
            samples[flags] = (gx, gy)
            grow = n + m - len(nodes)
            if grow > 0:
                nodes = np.vstack([nodes, np.zeros((grow, 2))])
                parent, cost, child_head, child_next, cand, dgoal, nxt = (
                    np.concatenate([a, np.full(grow, f, dtype=a.dtype)])
                    for a, f in ((parent, -1), (cost, 0), (child_head, -1), (child_next, -1),
                                 (cand, 0), (dgoal, 0), (nxt, -1))
                )
            curve = np.empty(m)
            near = np.empty(len(nodes), dtype=np.int64)
            stack = np.empty(len(nodes), dtype=np.int64)
            for c0 in range(0, m, _CHUNK):
                c1 = min(c0 + _CHUNK, m)
                n, n_cand = _rrt_extend(nodes, parent, cost, child_head, child_next, n,
                                        samples[c0:c1], idx, thr, step, gamma, gx, gy,
                                        goal_r, cand, n_cand, dgoal, curve[c0:c1], near, stack,
                                        head, nxt, cs, nbx, nby)
                if n_cand == 0:
                    clock.check(f"{done + c1} iterations, {n} nodes")
            curves.append(curve)
            done = budget
            if n_cand > 0 or extensions >= self.max_extensions:
                break
            extensions += 1
            budget *= 2
        curve = np.concatenate(curves)
        if n_cand == 0:
            raise NoPathError(
                f"{self.name}: goal not reached in {done} iterations ({n} nodes)"
            )
        cs_ = cand[:n_cand]
        totals = cost[cs_] + dgoal[cs_]
        b = int(cs_[int(np.argmin(totals))])
        path_idx = [b]
        while parent[path_idx[-1]] >= 0:
            path_idx.append(int(parent[path_idx[-1]]))
        path = np.vstack([nodes[path_idx[::-1]], [gx, gy]])
        found = np.isfinite(curve)
        first = int(np.argmax(found))
        info: dict[str, Any] = {
            "iterations": done,
            "step": step,
            "extensions": extensions,
            "n_nodes": n,
            "first_solution_iter": first + 1,
            "cost_curve": curve[first:].tolist(),
            "tree_cost": float(totals.min()),
        }
        if self.shortcut:
            path = shortcut_path(path, grid.boxes, self.clearance)
        return _dedupe(path), info

